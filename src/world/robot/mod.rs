//! The robot inside the physics world: the rapier multibody built by `rapier3d-urdf`, the map
//! from URDF joints to multibody degrees of freedom, and the control modes.

use super::error::WorldError;
use crate::assets::{JointKind, RobotModel};
use crate::math::{iso_from_pose, v32, v64};
use crate::scenario::{CollisionMeshes, ControlConfig, GravityCompensation, GripperConfig};
use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

mod build;
mod gripper;
use build::{build_multibody, cfg_err, dof_offsets, ee_carrier, joint_roles, make_dof};
use gripper::{FingerAxis, MimicDof};

/// Centring stiffness between the two fingers (N/m): 1 mm off-centre gives 2 N.
const FINGER_CENTRING_STIFFNESS: f64 = 2000.0;

/// How one joint is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlMode {
    /// PD motor towards a target (rad or m) with target velocity, effort-limited.
    Position {
        /// Target position.
        target: f64,
        /// Target velocity (feed-forward).
        velocity: f64,
    },
    /// Zero stiffness, small viscous damping, gravity compensated: a person can push it.
    Compliant,
}

/// What the gripper is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperCommand {
    /// Fingers to the open position.
    Open,
    /// Fingers close at the configured speed until the force limit holds them.
    Close,
}

impl GripperCommand {
    /// `open` or `close`, as recordings and skills name it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Close => "close",
        }
    }

    /// The command [`Self::as_str`] names, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Open, Self::Close]
            .into_iter()
            .find(|c| c.as_str() == name)
    }
}

/// One degree of freedom the controller drives.
#[derive(Debug, Clone)]
pub(crate) struct Dof {
    /// Index into `RobotModel::joints`.
    pub model_joint: usize,
    /// Rigid body of the joint's child link.
    pub body: RigidBodyHandle,
    /// Multibody link index of that body.
    pub link: usize,
    /// Index in the multibody's generalised coordinates.
    pub dof: usize,
    /// rapier axis of the DoF.
    pub axis: JointAxis,
}

/// Joint positions, velocities and efforts of the arm (and gripper), by name.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// Joint names.
    pub names: Vec<String>,
    /// Positions (rad or m).
    pub position: Vec<f64>,
    /// Velocities (rad/s or m/s).
    pub velocity: Vec<f64>,
    /// Commanded efforts (N·m or N): compensation torque plus the motor law's estimate.
    pub effort: Vec<f64>,
}

/// The robot in the world.
pub struct Robot {
    /// The checked URDF model.
    pub model: RobotModel,
    pub(crate) multibody: MultibodyIndex,
    /// Rigid body of every URDF link that rapier kept (empty frames are merged away).
    pub(crate) link_bodies: Vec<Option<RigidBodyHandle>>,
    pub(crate) arm: Vec<Dof>,
    pub(crate) gripper: Vec<Dof>,
    /// Open position and closing direction of each gripper joint.
    pub(crate) finger_axes: Vec<FingerAxis>,
    /// Every `<mimic>` joint, held to its leader.
    pub(crate) mimics: Vec<MimicDof>,
    pub(crate) modes: Vec<ControlMode>,
    pub(crate) gripper_cfg: Option<GripperConfig>,
    pub(crate) gripper_cmd: GripperCommand,
    pub(crate) control: ControlConfig,
    /// Position-mode stiffness and damping of each arm joint.
    pub(crate) gains: Vec<(f64, f64)>,
    /// `world_from_base` of the URDF root.
    pub world_from_base: Isometry3<f64>,
    /// End-effector link (URDF index) and the body carrying it, with `body_from_ee`.
    pub ee_link: usize,
    pub(crate) ee_body: RigidBodyHandle,
    pub(crate) body_from_ee: Isometry3<f64>,
    /// The tool centre point in the end-effector link's frame (`robot.tcp_offset`).
    pub link_from_tcp: Isometry3<f64>,
    pub(crate) efforts: Vec<f64>,
}

impl Robot {
    /// Loads the robot into the physics sets as a multibody with a fixed base.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn insert(
        model: RobotModel,
        world_from_base: Isometry3<f64>,
        (ee_link, link_from_tcp): (&str, Isometry3<f64>),
        arm_joints: Option<&[String]>,
        gripper_cfg: Option<GripperConfig>,
        (control, collision_meshes): (ControlConfig, CollisionMeshes),
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
    ) -> Result<Self, WorldError> {
        let (ee, arm_names, gripper_names) =
            joint_roles(&model, ee_link, arm_joints, gripper_cfg.as_ref())?;
        let (link_bodies, dof_of_joint) = build_multibody(
            &model,
            world_from_base,
            collision_meshes,
            bodies,
            colliders,
            multibodies,
        );
        let mut multibody = None;
        let mut dofs = |names: &[String], key: &str| -> Result<Vec<Dof>, WorldError> {
            names
                .iter()
                .map(|n| make_dof(&model, &dof_of_joint, n, key, &mut multibody))
                .collect()
        };
        let mut arm = dofs(&arm_names, "robot.arm_joints")?;
        let mut gripper = dofs(&gripper_names, "robot.gripper.joints")?;
        let finger_axes = match &gripper_cfg {
            Some(g) => gripper::finger_axes(&model, &gripper_names, g)?,
            None => Vec::new(),
        };
        let mut mimics = gripper::mimic_dofs(&model, &dof_of_joint, &mut multibody)?;
        let multibody =
            multibody.ok_or_else(|| cfg_err("robot.arm_joints", "no multibody joint".into()))?;
        let offsets = dof_offsets(multibodies, multibody, bodies)?;
        let mimic_dofs = mimics
            .iter_mut()
            .flat_map(|m| [&mut m.follower, &mut m.leader]);
        for d in arm.iter_mut().chain(gripper.iter_mut()).chain(mimic_dofs) {
            d.dof = offsets[d.link];
        }
        let (ee_body, body_from_link) = ee_carrier(&model, &link_bodies, ee)?;
        let body_from_ee = body_from_link * link_from_tcp;
        let n = arm.len() + gripper.len();
        let gains = position_gains(&control, arm.len())?;
        let mut robot = Self {
            model,
            multibody,
            link_bodies,
            arm,
            gripper,
            finger_axes,
            mimics,
            modes: Vec::new(),
            gripper_cfg,
            gripper_cmd: GripperCommand::Open,
            control,
            gains,
            world_from_base,
            ee_link: ee,
            ee_body,
            body_from_ee,
            link_from_tcp,
            efforts: vec![0.0; n],
        };
        robot.modes = vec![ControlMode::Compliant; robot.arm.len()];
        robot.configure_bodies(bodies, colliders, multibodies);
        Ok(robot)
    }

    /// Damping, sleeping, finger friction: what the URDF loader leaves to us.
    fn configure_bodies(
        &self,
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
    ) {
        for h in self.link_bodies.iter().flatten() {
            if let Some(rb) = bodies.get_mut(*h) {
                *rb.activation_mut() = RigidBodyActivation::cannot_sleep();
            }
        }
        if let Some(g) = &self.gripper_cfg {
            for d in &self.gripper {
                if let Some(rb) = bodies.get(d.body) {
                    for &c in rb.colliders() {
                        if let Some(col) = colliders.get_mut(c) {
                            col.set_friction(g.pad_friction.get() as f32);
                            col.set_friction_combine_rule(CoefficientCombineRule::Max);
                        }
                    }
                }
            }
        }
        if let Some(mb) = multibodies.get_multibody_mut(self.multibody) {
            mb.damping_mut().fill(0.0);
        }
    }

    /// Names of the arm joints, in order.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.arm
            .iter()
            .map(|d| self.model.joints[d.model_joint].name.clone())
            .collect()
    }

    /// Names of the gripper joints.
    pub fn gripper_joint_names(&self) -> Vec<String> {
        self.gripper
            .iter()
            .map(|d| self.model.joints[d.model_joint].name.clone())
            .collect()
    }

    /// Joint limits of the arm joints.
    pub fn arm_limits(&self) -> Vec<[f64; 2]> {
        self.arm
            .iter()
            .map(|d| self.model.joints[d.model_joint].limits)
            .collect()
    }

    /// URDF joint indices of the arm joints, in order.
    pub fn arm_model_joints(&self) -> Vec<usize> {
        self.arm.iter().map(|d| d.model_joint).collect()
    }

    /// Solves IK for a `world_from_ee` target from the arm posture `q0`.
    pub fn solve_ik(
        &self,
        world_from_ee: &Isometry3<f64>,
        q0: &[f64],
    ) -> Result<Vec<f64>, crate::assets::IkError> {
        let target = self.world_from_base.inverse() * world_from_ee * self.link_from_tcp.inverse();
        self.model
            .inverse_kinematics(self.ee_link, &self.arm_model_joints(), &target, q0, 1e-5)
    }

    /// `world_from_ee` for arm positions `q` (forward kinematics of the model, no physics).
    pub fn model_ee_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.world_from_base
            * self
                .model
                .link_pose(self.ee_link, &self.arm_model_joints(), q)
            * self.link_from_tcp
    }

    /// Each listed gripper joint (a `<mimic>` follower too, through its mimic): its name and its
    /// open and fully closed positions (rad or m).
    pub fn finger_strokes(&self) -> Vec<(String, f64, f64)> {
        (self.gripper.iter().zip(&self.finger_axes))
            .map(|(d, a)| {
                (
                    self.model.joints[d.model_joint].name.clone(),
                    a.full_open,
                    a.closed,
                )
            })
            .collect()
    }

    /// `world_from_link` of every URDF link for arm positions `arm_q` and gripper joint
    /// positions `gripper_q` (in `gripper_joint_names` order; mimics follow), from the model.
    pub fn model_link_poses(
        &self,
        arm_q: &[f64],
        gripper_q: &[f64],
    ) -> Vec<(String, Isometry3<f64>)> {
        let mut q = vec![0.0; self.model.joints.len()];
        for (d, v) in self
            .arm
            .iter()
            .zip(arm_q)
            .chain(self.gripper.iter().zip(gripper_q))
        {
            q[d.model_joint] = *v;
        }
        (self.model.forward_kinematics(&q).into_iter().enumerate())
            .map(|(l, pose)| (self.model.links[l].clone(), self.world_from_base * pose))
            .collect()
    }

    /// Number of arm joints.
    pub fn arm_dofs(&self) -> usize {
        self.arm.len()
    }

    /// The gripper settings, if there is a gripper.
    pub fn gripper_config(&self) -> Option<&GripperConfig> {
        self.gripper_cfg.as_ref()
    }

    /// The current gripper command.
    pub fn gripper_command(&self) -> GripperCommand {
        self.gripper_cmd
    }

    /// The rigid body of a URDF link (None for frames rapier merged away).
    pub fn link_body(&self, link: usize) -> Option<RigidBodyHandle> {
        self.link_bodies.get(link).copied().flatten()
    }

    pub(crate) fn dof_positions(&self, dofs: &[Dof], multibodies: &MultibodyJointSet) -> Vec<f64> {
        let Some(mb) = multibodies.get_multibody(self.multibody) else {
            return vec![f64::NAN; dofs.len()];
        };
        dofs.iter()
            .map(|d| {
                let c = mb
                    .link(d.link)
                    .map(|l| l.joint.coords())
                    .unwrap_or_default();
                c[d.axis as usize] as f64
            })
            .collect()
    }

    pub(crate) fn dof_velocities(&self, dofs: &[Dof], multibodies: &MultibodyJointSet) -> Vec<f64> {
        let Some(mb) = multibodies.get_multibody(self.multibody) else {
            return vec![f64::NAN; dofs.len()];
        };
        let v = mb.generalized_velocity();
        dofs.iter().map(|d| v[d.dof] as f64).collect()
    }

    /// Sets joint positions directly (teleport, zero velocity): used to start at `home`.
    pub(crate) fn set_positions(
        &self,
        arm_q: &[f64],
        gripper_q: Option<f64>,
        bodies: &mut RigidBodySet,
        multibodies: &mut MultibodyJointSet,
    ) {
        let current_arm = self.dof_positions(&self.arm, multibodies);
        let current_grip = self.dof_positions(&self.gripper, multibodies);
        let Some(mb) = multibodies.get_multibody_mut(self.multibody) else {
            return;
        };
        let mut disp = vec![0.0_f32; mb.ndofs()];
        for (i, d) in self.arm.iter().enumerate() {
            disp[d.dof] = (arm_q[i] - current_arm[i]) as Real;
        }
        if let Some(g) = gripper_q {
            for (i, d) in self.gripper.iter().enumerate() {
                if !self.finger_axes[i].mimic {
                    disp[d.dof] = (g - current_grip[i]) as Real;
                }
            }
        }
        mb.apply_displacements(&disp);
        // Then every mimic joint where its leader now is.
        disp.fill(0.0);
        for m in &self.mimics {
            let coord = |d: &Dof| {
                mb.link(d.link)
                    .map_or(0.0, |l| l.joint.coords()[d.axis as usize] as f64)
            };
            disp[m.follower.dof] =
                (m.multiplier * coord(&m.leader) + m.offset - coord(&m.follower)) as Real;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, false);
    }

    /// Applies the control modes and compensation for the coming step.
    pub(crate) fn apply_control(
        &mut self,
        gravity: Vector3<f64>,
        bodies: &mut RigidBodySet,
        multibodies: &mut MultibodyJointSet,
    ) {
        let q = self.dof_positions(&self.arm, multibodies);
        let qd = self.dof_velocities(&self.arm, multibodies);
        let gq = self.dof_positions(&self.gripper, multibodies);
        self.reset_forces(bodies);
        let Some(mb) = multibodies.get_multibody_mut(self.multibody) else {
            return;
        };
        let tau_g = match self.control.compliant.gravity_compensation {
            GravityCompensation::Model => self.model_gravity(mb, bodies, gravity),
            _ => vec![0.0; mb.ndofs()],
        };
        self.arm_motors(mb, &q, &qd, &tau_g);
        self.mimic_motors(mb);
        if let Some(g) = self.gripper_cfg.clone() {
            self.gripper_motors(mb, &g, &gq);
            // Independent fingers let a held part slide sideways with both of them. A real
            // parallel gripper couples its jaws (rack and pinion, or a `<mimic>`, which the
            // mimic motors hold); for two independent prismatic fingers a centring force
            // K·(mean − qᵢ) on each does it while closed.
            let independent = gq.len() >= 2
                && self.finger_axes.iter().all(|a| !a.mimic)
                && self
                    .gripper
                    .iter()
                    .all(|d| self.model.joints[d.model_joint].kind == JointKind::Prismatic);
            if self.gripper_cmd == GripperCommand::Close && independent {
                let mean = gq.iter().sum::<f64>() / gq.len() as f64;
                for (i, d) in self.gripper.iter().enumerate() {
                    let force = FINGER_CENTRING_STIFFNESS * (mean - gq[i]);
                    self.apply_prismatic_force(d, force, bodies);
                    self.efforts[self.arm.len() + i] += force;
                }
            }
        }
    }

    /// Clears the forces rapier accumulated, and turns gravity off on the links under exact
    /// compensation.
    fn reset_forces(&self, bodies: &mut RigidBodySet) {
        let exact = self.control.compliant.gravity_compensation == GravityCompensation::Exact;
        let scale = if exact { 0.0 } else { 1.0 };
        for h in self.link_bodies.iter().flatten() {
            if let Some(rb) = bodies.get_mut(*h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
                if rb.gravity_scale() != scale {
                    rb.set_gravity_scale(scale, false);
                }
            }
        }
    }

    /// Model-based compensation: τ = −Σ Jᵢᵀ (s·mᵢ) g, from the URDF inertials, applied as a
    /// force −s·mᵢ·g at each link's URDF centre of mass — the same generalised force. Returns τ.
    fn model_gravity(
        &self,
        mb: &mut Multibody,
        bodies: &mut RigidBodySet,
        gravity: Vector3<f64>,
    ) -> Vec<f64> {
        let s = self.control.compliant.model_mass_scale.get();
        let mut tau_g = vec![0.0; mb.ndofs()];
        for (li, body) in self.link_bodies.iter().enumerate() {
            let (Some(h), inertial) = (body, self.model.inertials[li]) else {
                continue;
            };
            if let (Some(rb), Some(link)) = (bodies.get_mut(*h), multibodies_link(mb, *h)) {
                let f = -s * inertial.mass * gravity;
                let com_world = iso_from_pose(rb.position()) * inertial.com;
                add_force_at_point(rb, f, com_world.coords);
                let jac = mb.body_jacobian(link);
                for k in 0..mb.ndofs() {
                    tau_g[k] += (0..3).map(|r| jac[(r, k)] as f64 * f[r]).sum::<f64>();
                }
            }
        }
        tau_g
    }

    /// The arm joints' motors (position mode) or none (compliant, damped), and the efforts.
    fn arm_motors(&mut self, mb: &mut Multibody, q: &[f64], qd: &[f64], tau_g: &[f64]) {
        for (i, d) in self.arm.iter().enumerate() {
            let (kp, kd) = self.gains[i];
            let joint = &self.model.joints[d.model_joint];
            let effort = if joint.effort > 0.0 {
                joint.effort
            } else {
                f64::MAX
            };
            let Some(link) = mb.link_mut(d.link) else {
                continue;
            };
            let data = &mut link.joint.data;
            match self.modes[i] {
                ControlMode::Position { target, velocity } => {
                    data.set_motor_model(d.axis, MotorModel::ForceBased);
                    data.set_motor(
                        d.axis,
                        target as Real,
                        velocity as Real,
                        kp as Real,
                        kd as Real,
                    );
                    data.set_motor_max_force(d.axis, effort.min(1e9) as Real);
                    self.efforts[i] =
                        (kp * (target - q[i]) + kd * (velocity - qd[i])).clamp(-effort, effort);
                }
                ControlMode::Compliant => {
                    data.motor_axes.remove(d.axis.into());
                    self.efforts[i] = 0.0;
                }
            }
            self.efforts[i] += tau_g[d.dof];
        }
        let damping = self.control.compliant.damping.get();
        for (i, d) in self.arm.iter().enumerate() {
            mb.damping_mut()[d.dof] = if matches!(self.modes[i], ControlMode::Compliant) {
                damping as Real
            } else {
                0.0
            };
        }
    }

    /// Applies a generalised force on a prismatic DoF: equal and opposite forces along the joint
    /// axis, at the same point, on the child and the parent link.
    fn apply_prismatic_force(&self, d: &Dof, force: f64, bodies: &mut RigidBodySet) {
        let joint = &self.model.joints[d.model_joint];
        let Some(parent) = self.link_body(joint.parent) else {
            return;
        };
        let Some(parent_pose) = bodies.get(parent).map(|rb| iso_from_pose(rb.position())) else {
            return;
        };
        let axis_world = parent_pose.rotation * (joint.origin.rotation * joint.axis.into_inner());
        let Some(point) = bodies.get(d.body).map(|rb| {
            (iso_from_pose(rb.position()) * nalgebra::Point3::from(v64(rb.local_center_of_mass())))
                .coords
        }) else {
            return;
        };
        let fv = axis_world * force;
        if let Some(rb) = bodies.get_mut(d.body) {
            add_force_at_point(rb, fv, point);
        }
        if let Some(rb) = bodies.get_mut(parent) {
            add_force_at_point(rb, -fv, point);
        }
    }

    /// `world_from_ee` from the rapier bodies.
    pub fn ee_pose(&self, bodies: &RigidBodySet) -> Isometry3<f64> {
        bodies
            .get(self.ee_body)
            .map(|rb| iso_from_pose(rb.position()) * self.body_from_ee)
            .unwrap_or_else(Isometry3::identity)
    }

    /// Linear and angular velocity of the end effector point in the world.
    pub fn ee_velocity(&self, bodies: &RigidBodySet) -> (Vector3<f64>, Vector3<f64>) {
        let Some(rb) = bodies.get(self.ee_body) else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        let p = self.ee_pose(bodies).translation.vector;
        let v = rb.velocity_at_point(v32(&p));
        (v64(v), v64(rb.angvel()))
    }
}

/// `rb.add_force_at_point` measures the lever arm from `mprops.world_com`, which rapier does not
/// refresh for multibody links when it moves them: compute the centre of mass from the pose.
pub(crate) fn add_force_at_point(rb: &mut RigidBody, force: Vector3<f64>, point: Vector3<f64>) {
    let com = iso_from_pose(rb.position()) * nalgebra::Point3::from(v64(rb.local_center_of_mass()));
    let torque = (point - com.coords).cross(&force);
    rb.add_force(v32(&force), true);
    rb.add_torque(v32(&torque), true);
}

/// ROS descriptions often start with an empty `base_link` fixed to the first real link with a
/// rotated origin (the UR `base_link -> base_link_inertia` joint turns by π), often beside other
/// empty frames (the UR's `base`). rapier3d-urdf 0.36 anchors an empty root's fixed children to
/// the world *without* their joint's origin, so the whole arm comes out rotated. Drop the empty
/// root here: one fixed child (the one that carries the arm) becomes the root, its origin folds
/// into the loader's shift, and the root's other joints move onto it with composed origins.
fn reroot_empty_root(
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
) -> (rapier3d_urdf::urdf_rs::Robot, Isometry3<f64>) {
    let root = &model.urdf.links[model.root];
    let inertial_empty = root.inertial.mass.value == 0.0;
    let children: Vec<usize> = (0..model.joints.len())
        .filter(|&j| model.joints[j].parent == model.root)
        .collect();
    let has_children = |link: usize| model.joints.iter().any(|j| j.parent == link);
    let carrier = children
        .iter()
        .copied()
        .filter(|&j| model.joints[j].kind == JointKind::Fixed)
        .max_by_key(|&j| has_children(model.joints[j].child));
    let (true, Some(j)) = (
        root.visual.is_empty() && root.collision.is_empty() && inertial_empty,
        carrier,
    ) else {
        return (model.urdf.clone(), world_from_base);
    };
    let root_from_carrier = model.joints[j].origin;
    let carrier_name = model.links[model.joints[j].child].clone();
    let mut urdf = model.urdf.clone();
    for &other in children.iter().filter(|&&o| o != j) {
        let joint = &mut urdf.joints[other];
        let origin = root_from_carrier.inverse() * model.joints[other].origin;
        let (r, p, y) = origin.rotation.euler_angles();
        joint.parent.link = carrier_name.clone();
        joint.origin = rapier3d_urdf::urdf_rs::Pose {
            xyz: rapier3d_urdf::urdf_rs::Vec3(origin.translation.vector.into()),
            rpy: rapier3d_urdf::urdf_rs::Vec3([r, p, y]),
        };
    }
    urdf.joints.remove(j);
    urdf.links.remove(model.root);
    (urdf, world_from_base * root_from_carrier)
}

/// Each arm joint's position-mode (stiffness, damping), checked against the arm's joint count.
fn position_gains(control: &ControlConfig, n: usize) -> Result<Vec<(f64, f64)>, WorldError> {
    let key = "robot.control.position";
    let kp = (control.position.stiffness.per_joint(n))
        .map_err(|m| cfg_err(&format!("{key}.stiffness"), m))?;
    let kd = (control.position.damping.per_joint(n))
        .map_err(|m| cfg_err(&format!("{key}.damping"), m))?;
    Ok(kp
        .iter()
        .zip(&kd)
        .map(|(p, d)| (p.get(), d.get()))
        .collect())
}

fn multibodies_link(mb: &Multibody, body: RigidBodyHandle) -> Option<usize> {
    mb.links().position(|l| l.rigid_body_handle() == body)
}
