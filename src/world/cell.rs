//! The world: physics sets, the robot, the table, the tray and the part, stepped at a fixed dt.

use super::error::WorldError;
use super::robot::{ControlMode, GripperCommand, JointState, Robot};
use crate::assets::{CollisionShape, PartModel, RobotModel, ToolMount};
use crate::math::{iso_from_pose, pose_from_iso, v32, v64};
use crate::scenario::{CellConfig, Scenario};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use std::path::Path;

/// Speculative contact margin in metres.
const PREDICTION_DISTANCE_M: Real = 0.002;

/// How far a contact pair's relative pose may drift before rapier recomputes its contacts (m).
/// rapier keeps a pair's manifold while the pair moves less than this ("contact recycling");
/// its default, 5 % of the length unit, is 5 cm in a metre-unit world: a finger that reached
/// a 3 mm plate's speculative margin kept its first, still-separated contacts and closed
/// straight through the plate (the L-bracket, 11 of 50 trials). A tenth of a millimetre still
/// recycles a part at rest.
const CONTACT_RECYCLE_M: Real = 1.0e-4;

/// How far up the tool's axis a guiding hand holds a tool whose body starts at its tip (m).
pub const HOLD_ABOVE_TOOL_M: f64 = 0.08;

/// The table as (centre, half extents) in the world.
pub fn table_box(cell: &CellConfig) -> ([f64; 3], [f64; 3]) {
    let t = &cell.table;
    let [sx, sy, sz] = t.size.map(|v| v.get());
    (
        [t.center_xy[0], t.center_xy[1], t.top_z - sz / 2.0],
        [sx / 2.0, sy / 2.0, sz / 2.0],
    )
}

/// `world_from_place`: the place target on the table top, turned by its yaw (the frame of
/// `place` waypoints, in teaching and in trials alike).
pub fn place_frame(cell: &CellConfig) -> Isometry3<f64> {
    let p = &cell.place_target;
    Isometry3::from_parts(
        Translation3::new(p.xy[0], p.xy[1], cell.table.top_z),
        UnitQuaternion::from_euler_angles(0.0, 0.0, p.yaw),
    )
}

/// The tray's floor and four walls as (centre, half extents) in the world.
pub fn tray_boxes(cell: &CellConfig) -> Vec<([f64; 3], [f64; 3])> {
    let tr = &cell.tray;
    let (cx, cy, z0) = (tr.center_xy[0], tr.center_xy[1], cell.table.top_z);
    let [ix, iy] = tr.inner_size.map(|v| v.get());
    let (th, wh) = (tr.thickness.get(), tr.wall_height.get());
    let wz = z0 + th + wh / 2.0;
    vec![
        (
            [cx, cy, z0 + th / 2.0],
            [ix / 2.0 + th, iy / 2.0 + th, th / 2.0],
        ),
        (
            [cx + ix / 2.0 + th / 2.0, cy, wz],
            [th / 2.0, iy / 2.0 + th, wh / 2.0],
        ),
        (
            [cx - ix / 2.0 - th / 2.0, cy, wz],
            [th / 2.0, iy / 2.0 + th, wh / 2.0],
        ),
        (
            [cx, cy + iy / 2.0 + th / 2.0, wz],
            [ix / 2.0, th / 2.0, wh / 2.0],
        ),
        (
            [cx, cy - iy / 2.0 - th / 2.0, wz],
            [ix / 2.0, th / 2.0, wh / 2.0],
        ),
    ]
}

/// Handles of the cell's static furniture and the part.
#[derive(Debug, Clone)]
pub struct CellBodies {
    /// The table (fixed).
    pub table: RigidBodyHandle,
    /// The tray (fixed).
    pub tray: RigidBodyHandle,
    /// The part (dynamic), if one is loaded.
    pub part: Option<RigidBodyHandle>,
    /// Height of the tray floor's top face (world z).
    pub tray_floor_z: f64,
}

/// The simulated cell.
pub struct World {
    /// rapier's world (bodies, colliders, multibody joints, pipelines).
    pub physics: PhysicsWorld,
    /// The robot.
    pub robot: Robot,
    /// Table, tray, part.
    pub cell: CellBodies,
    /// The part model, if loaded.
    pub part_model: Option<PartModel>,
    /// Simulation time in seconds.
    pub time: f64,
    /// Fixed time step.
    pub dt: f64,
    gravity: Vector3<f64>,
    tray_center: [f64; 2],
}

impl World {
    /// Builds the cell of a scenario: robot (URDF resolved relative to the scenario), furniture,
    /// and the part placed at its teaching placement. The arm starts at `robot.home`, compliant.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, WorldError> {
        let f = &scenario.file;
        let in_scenario = |key: &str, e: WorldError| WorldError::Asset {
            scenario: scenario.path.clone(),
            key: key.into(),
            error: Box::new(e),
        };
        let resolve = |key: &str, path: &Path| {
            scenario.resolve_asset(path).map_err(|message| {
                let config = WorldError::Config {
                    key: key.into(),
                    message,
                };
                in_scenario(key, config)
            })
        };
        let urdf = resolve("robot.urdf", &f.robot.urdf)?;
        let tool = (f.robot.tool.as_ref())
            .map(|t| {
                Ok::<_, WorldError>(ToolMount {
                    urdf: resolve("robot.tool.urdf", &t.urdf)?,
                    parent_link: t.parent_link.clone(),
                    xyz: t.origin.position,
                    rpy: t.origin.rpy,
                    prefix: t.prefix.clone(),
                })
            })
            .transpose()?;
        let model = RobotModel::load_with_tool(&urdf, tool.as_ref()).map_err(|e| {
            let key = if e.path() == urdf {
                "robot.urdf"
            } else {
                "robot.tool.urdf"
            };
            in_scenario(key, e.into())
        })?;
        let part = scenario_part(scenario)?;
        let mut world = Self::new(scenario, model, Some(part)).map_err(|e| match e {
            WorldError::Config { .. } => WorldError::InScenario {
                scenario: scenario.path.clone(),
                error: Box::new(e),
            },
            other => other,
        })?;
        let p = f.part.teach_placement;
        world.place_part(p.offset_xy, p.yaw);
        Ok(world)
    }

    /// Builds a world from already loaded models.
    pub fn new(
        scenario: &Scenario,
        model: RobotModel,
        part: Option<PartModel>,
    ) -> Result<Self, WorldError> {
        let f = &scenario.file;
        let mut physics = physics_world(&f.cell);
        let world_from_base = f.robot.base_pose.isometry();
        let link_from_tcp = f.robot.tcp_offset.isometry();
        let robot = Robot::insert(
            model,
            world_from_base,
            (&f.robot.ee_link, link_from_tcp),
            f.robot.arm_joints.as_deref(),
            f.robot.gripper.clone(),
            (f.robot.control.clone(), f.robot.collision_meshes),
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
        )?;
        if f.robot.home.len() != robot.arm_dofs() {
            return Err(WorldError::Config {
                key: "robot.home".into(),
                message: format!(
                    "{} values for {} arm joints {:?}",
                    f.robot.home.len(),
                    robot.arm_dofs(),
                    robot.arm_joint_names()
                ),
            });
        }
        let cell = insert_furniture(&mut physics, &f.cell);
        let mut world = Self {
            physics,
            robot,
            cell,
            part_model: None,
            time: 0.0,
            dt: f.cell.dt.get(),
            gravity: Vector3::from(f.cell.gravity),
            tray_center: f.cell.tray.center_xy,
        };
        if let Some(p) = part {
            world.insert_part(p)?;
        }
        let home = f.robot.home.clone();
        let open = f.robot.gripper.as_ref().map(|g| g.open_position.get());
        world.set_joint_positions(&home, open);
        world.hold_position();
        Ok(world)
    }

    fn insert_part(&mut self, mut part: PartModel) -> Result<(), WorldError> {
        self.resolve_grasps(&mut part)?;
        let props = part
            .mesh
            .mass_properties(part.density)
            .ok_or_else(|| WorldError::Config {
                key: "part.model".into(),
                message: format!("{}: mesh is not closed", part.mesh_path.display()),
            })?;
        let mut builders = part
            .collision
            .iter()
            .map(|c| collider(c, &part.mesh_path))
            .collect::<Result<Vec<_>, _>>()?;
        if builders.is_empty() {
            // No primitives: convex parts of the mesh (VHACD), so holes, slots and concave
            // profiles stay open; one hull would fill them.
            builders.push(ColliderBuilder::new(convex_decomposition(&part.mesh)));
        }
        let i = props.inertia;
        let mprops = MassProperties::with_inertia_matrix(
            v32(&props.com.coords),
            props.mass as Real,
            rapier3d::na::Matrix3::new(
                i[(0, 0)] as Real,
                i[(0, 1)] as Real,
                i[(0, 2)] as Real,
                i[(1, 0)] as Real,
                i[(1, 1)] as Real,
                i[(1, 2)] as Real,
                i[(2, 0)] as Real,
                i[(2, 1)] as Real,
                i[(2, 2)] as Real,
            )
            .into(),
        );
        // The part may sleep while it rests in the tray (rapier wakes it when a finger touches it).
        let body = self
            .physics
            .bodies
            .insert(RigidBodyBuilder::dynamic().additional_mass_properties(mprops));
        for b in builders {
            let col = b.density(0.0).friction(part.friction as Real).build();
            self.physics
                .colliders
                .insert_with_parent(col, body, &mut self.physics.bodies);
        }
        self.cell.part = Some(body);
        self.part_model = Some(part);
        Ok(())
    }

    /// Puts the part upright on the tray floor at an offset from the tray centre, at rest.
    pub fn place_part(&mut self, offset_xy: [f64; 2], yaw: f64) {
        let (x, y) = (
            self.tray_center[0] + offset_xy[0],
            self.tray_center[1] + offset_xy[1],
        );
        let pose = Isometry3::from_parts(
            Translation3::new(x, y, self.cell.tray_floor_z + 1e-4),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        self.set_part_pose(&pose);
    }

    /// Puts the part at a pose, at rest.
    pub fn set_part_pose(&mut self, world_from_part: &Isometry3<f64>) {
        let Some(h) = self.cell.part else { return };
        if let Some(rb) = self.physics.bodies.get_mut(h) {
            rb.set_position(pose_from_iso(world_from_part), true);
            rb.set_linvel(Vector::ZERO, true);
            rb.set_angvel(Vector::ZERO, true);
        }
    }

    /// Height of the tray floor's top face (where a part in the tray rests).
    pub fn cell_floor_z(&self) -> f64 {
        self.cell.tray_floor_z
    }

    /// `world_from_part`, if there is a part.
    pub fn part_pose(&self) -> Option<Isometry3<f64>> {
        self.cell
            .part
            .and_then(|h| self.physics.bodies.get(h))
            .map(|rb| iso_from_pose(rb.position()))
    }

    /// Teleports the arm (and optionally the fingers) to joint positions, at rest.
    pub fn set_joint_positions(&mut self, arm_q: &[f64], gripper_q: Option<f64>) {
        self.robot.set_positions(
            arm_q,
            gripper_q,
            &mut self.physics.bodies,
            &mut self.physics.multibody_joints,
        );
    }

    /// Puts every arm joint in compliant mode (teaching).
    pub fn set_compliant(&mut self) {
        self.robot.modes.fill(ControlMode::Compliant);
    }

    /// Puts every arm joint in position mode, holding where it is now.
    pub fn hold_position(&mut self) {
        let q = self.arm_positions();
        self.set_position_targets(&q, None);
    }

    /// Position-mode targets for every arm joint (velocity feed-forward optional).
    pub fn set_position_targets(&mut self, q: &[f64], qd: Option<&[f64]>) {
        for (i, m) in self.robot.modes.iter_mut().enumerate() {
            *m = ControlMode::Position {
                target: q[i],
                velocity: qd.map(|v| v[i]).unwrap_or(0.0),
            };
        }
    }

    /// The current control mode of each arm joint.
    pub fn modes(&self) -> &[ControlMode] {
        &self.robot.modes
    }

    /// Commands the gripper.
    pub fn set_gripper(&mut self, cmd: GripperCommand) {
        self.robot.gripper_cmd = cmd;
    }

    /// Arm joint positions.
    pub fn arm_positions(&self) -> Vec<f64> {
        self.robot
            .dof_positions(&self.robot.arm, &self.physics.multibody_joints)
    }

    /// Arm joint velocities.
    pub fn arm_velocities(&self) -> Vec<f64> {
        self.robot
            .dof_velocities(&self.robot.arm, &self.physics.multibody_joints)
    }

    /// Finger positions (opening of each finger from the centre, m).
    pub fn gripper_positions(&self) -> Vec<f64> {
        self.robot
            .dof_positions(&self.robot.gripper, &self.physics.multibody_joints)
    }

    /// Finger velocities (m/s).
    pub fn gripper_velocities(&self) -> Vec<f64> {
        self.robot
            .dof_velocities(&self.robot.gripper, &self.physics.multibody_joints)
    }

    /// Arm and gripper joint state.
    pub fn joint_state(&self) -> JointState {
        let mb = &self.physics.multibody_joints;
        let mut names = self.robot.arm_joint_names();
        names.extend(self.robot.gripper_joint_names());
        let mut position = self.robot.dof_positions(&self.robot.arm, mb);
        position.extend(self.robot.dof_positions(&self.robot.gripper, mb));
        let mut velocity = self.robot.dof_velocities(&self.robot.arm, mb);
        velocity.extend(self.robot.dof_velocities(&self.robot.gripper, mb));
        JointState {
            names,
            position,
            velocity,
            effort: self.robot.efforts.clone(),
        }
    }

    /// `world_from_ee`.
    pub fn ee_pose(&self) -> Isometry3<f64> {
        self.robot.ee_pose(&self.physics.bodies)
    }

    /// Where a person guiding the arm by hand holds it: the origin of the body that carries the
    /// tool (the hand or the wrist behind the fingers), or [`HOLD_ABOVE_TOOL_M`] up the tool's
    /// approach axis when that body's origin is the tool point itself (for drawing the human).
    pub fn hand_hold_point(&self) -> Vector3<f64> {
        let ee = self.ee_pose();
        let body = (self.physics.bodies.get(self.robot.ee_body))
            .map(|rb| iso_from_pose(rb.position()).translation.vector)
            .unwrap_or(ee.translation.vector);
        if (body - ee.translation.vector).norm() > 0.5 * HOLD_ABOVE_TOOL_M {
            body
        } else {
            ee.translation.vector - ee.rotation * Vector3::z() * HOLD_ABOVE_TOOL_M
        }
    }

    /// End-effector linear and angular velocity.
    pub fn ee_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.robot.ee_velocity(&self.physics.bodies)
    }

    /// `world_from_link` of every URDF link rapier simulates (merged frames are omitted).
    pub fn link_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        self.robot
            .link_bodies
            .iter()
            .enumerate()
            .filter_map(|(i, h)| {
                let rb = self.physics.bodies.get((*h)?)?;
                Some((
                    self.robot.model.links[i].clone(),
                    iso_from_pose(rb.position()),
                ))
            })
            .collect()
    }

    /// What a collider belongs to: a robot link name, `table`, `tray`, `part` or `other`.
    pub fn collider_label(&self, c: ColliderHandle) -> String {
        let Some(body) = self.physics.colliders.get(c).and_then(|c| c.parent()) else {
            return "other".into();
        };
        if body == self.cell.table {
            return "table".into();
        }
        if body == self.cell.tray {
            return "tray".into();
        }
        if Some(body) == self.cell.part {
            return "part".into();
        }
        self.robot
            .link_bodies
            .iter()
            .position(|h| *h == Some(body))
            .map(|i| self.robot.model.links[i].clone())
            .unwrap_or_else(|| "other".into())
    }

    /// Active contacts after the last step: (label, label, normal impulse magnitude in N·s).
    pub fn contacts(&self) -> Vec<(String, String, f64)> {
        self.physics
            .narrow_phase
            .contact_pairs()
            .filter(|p| p.has_any_active_contact())
            .map(|p| {
                (
                    self.collider_label(p.collider1),
                    self.collider_label(p.collider2),
                    p.total_impulse_magnitude() as f64,
                )
            })
            .collect()
    }

    /// Applies a wrench (force at the end-effector point, and a torque) to the tool for the next
    /// step only. Call after [`World::prepare_step`].
    pub fn apply_ee_wrench(&mut self, force: Vector3<f64>, torque: Vector3<f64>) {
        let p = self.ee_pose().translation.vector;
        if let Some(rb) = self.physics.bodies.get_mut(self.robot.ee_body) {
            super::robot::add_force_at_point(rb, force, p);
            rb.add_torque(v32(&torque), true);
        }
    }

    /// Clears last step's forces and applies the control modes; external wrenches may be added
    /// after this and before [`World::step_prepared`].
    pub fn prepare_step(&mut self) {
        self.robot.apply_control(
            self.gravity,
            &mut self.physics.bodies,
            &mut self.physics.multibody_joints,
        );
    }

    /// Steps the physics once (after [`World::prepare_step`]) and checks for a blow-up.
    pub fn step_prepared(&mut self) -> Result<(), WorldError> {
        self.physics.step();
        self.time += self.dt;
        self.check_sane()
    }

    /// Applies control and steps once.
    pub fn step(&mut self) -> Result<(), WorldError> {
        self.prepare_step();
        self.step_prepared()
    }

    /// Steps for a duration.
    pub fn run_for(&mut self, seconds: f64) -> Result<(), WorldError> {
        let n = (seconds / self.dt).round() as usize;
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    fn check_sane(&self) -> Result<(), WorldError> {
        let blow = |message: String| {
            Err(WorldError::BlowUp {
                time: self.time,
                message,
            })
        };
        let mb = &self.physics.multibody_joints;
        let q = self.robot.dof_positions(&self.robot.arm, mb);
        let qd = self.robot.dof_velocities(&self.robot.arm, mb);
        for (i, d) in self.robot.arm.iter().enumerate() {
            let joint = &self.robot.model.joints[d.model_joint];
            let (name, lim) = (&joint.name, joint.limits);
            if !q[i].is_finite() || !qd[i].is_finite() {
                return blow(format!("joint {name:?} state is not finite"));
            }
            // The solver lets limits soften slightly; 0.1 rad past a limit is a torn joint.
            if q[i] < lim[0] - 0.1 || q[i] > lim[1] + 0.1 {
                return blow(format!(
                    "joint {name:?} at {:.3} rad, torn past its limits [{:.3}, {:.3}]",
                    q[i], lim[0], lim[1]
                ));
            }
            if qd[i].abs() > 50.0 {
                return blow(format!("joint {name:?} spins at {:.1} rad/s", qd[i]));
            }
        }
        if let Some(p) = self.part_pose() {
            if !p.translation.vector.iter().all(|v| v.is_finite()) {
                return blow("the part's pose is not finite".into());
            }
            if let Some(rb) = self.cell.part.and_then(|h| self.physics.bodies.get(h)) {
                // Written so that NaN fails too.
                if !(v64(rb.linvel()).norm() <= 100.0) {
                    return blow("the part's velocity is not finite or above 100 m/s".into());
                }
            }
        }
        Ok(())
    }
}

/// The scenario's part (`part.model`); an error names the scenario and the key.
pub fn scenario_part(scenario: &Scenario) -> Result<PartModel, WorldError> {
    PartModel::load(&scenario.resolve(&scenario.file.part.model)).map_err(|e| WorldError::Asset {
        scenario: scenario.path.clone(),
        key: "part.model".into(),
        error: Box::new(e.into()),
    })
}

/// The physics pipeline with the cell's gravity, step, solver and contact settings.
fn physics_world(cell: &CellConfig) -> PhysicsWorld {
    let mut physics = PhysicsWorld::new();
    physics.narrow_phase = super::contact::narrow_phase();
    physics.gravity = v32(&Vector3::from(cell.gravity));
    let p = &mut physics.integration_parameters;
    p.dt = cell.dt.get() as Real;
    p.num_solver_iterations = cell.solver_iterations as usize;
    p.length_unit = cell.length_unit.get() as Real;
    p.contact_softness.natural_frequency = cell.contact_frequency_hz.get() as Real;
    // rapier's default speculative margin is 2 cm (sized for 60 Hz steps); at 1 kHz a body
    // moves ~1 mm per step, and a 2 cm margin lets soft speculative contacts stop the
    // fingers on a 22 mm part before they touch it.
    p.normalized_prediction_distance = PREDICTION_DISTANCE_M / cell.length_unit.get() as Real;
    p.normalized_contact_recycle_distance = CONTACT_RECYCLE_M / cell.length_unit.get() as Real;
    // rapier merges the manifolds a pair shares a normal with into one "cluster" of at most four
    // points. A part decomposed into convex pieces (the nut: eight) then stands on four of its
    // forty floor contacts: squeezed by the fingers it tilted and sank 0.2-2 mm into the tray
    // floor, and slid in the jaws (10 of 50 nut trials misplaced). Every piece keeps its own.
    p.contact_clustering = false;
    physics
}

/// A cuboid collider of half extents `half` (m).
fn cuboid(half: [f64; 3]) -> ColliderBuilder {
    ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
}

fn vector(v: [f64; 3]) -> Vector {
    Vector::new(v[0] as Real, v[1] as Real, v[2] as Real)
}

/// The table (a box whose top face is at `top_z`) and the tray (floor and four walls, standing
/// on the table), both fixed.
fn insert_furniture(physics: &mut PhysicsWorld, cell: &CellConfig) -> CellBodies {
    let (center, half) = table_box(cell);
    let table = physics
        .bodies
        .insert(RigidBodyBuilder::fixed().translation(vector(center)));
    let table_col = cuboid(half)
        .friction(cell.table.friction.get() as f32)
        .build();
    physics
        .colliders
        .insert_with_parent(table_col, table, &mut physics.bodies);
    let tray = physics.bodies.insert(RigidBodyBuilder::fixed());
    for (center, half) in tray_boxes(cell) {
        let c = cuboid(half)
            .translation(vector(center))
            .friction(cell.tray.friction.get() as f32)
            .build();
        physics
            .colliders
            .insert_with_parent(c, tray, &mut physics.bodies);
    }
    CellBodies {
        table,
        tray,
        part: None,
        tray_floor_z: cell.table.top_z + cell.tray.thickness.get(),
    }
}

/// The collider of one of the part's collision primitives (a cylinder with `segments` > 0 is
/// that prism, as the part's mesh is).
fn collider(c: &CollisionShape, mesh_path: &Path) -> Result<ColliderBuilder, WorldError> {
    Ok(match *c {
        CollisionShape::Cylinder {
            radius,
            height,
            center,
            segments: 0,
        } => ColliderBuilder::cylinder((height / 2.0) as Real, radius as Real)
            .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
            .translation(vector(center)),
        CollisionShape::Cylinder {
            radius,
            height,
            center,
            segments,
        } => {
            let mut pts = Vec::new();
            for k in 0..segments {
                let a = k as f64 * std::f64::consts::TAU / segments as f64;
                for z in [center[2] - height / 2.0, center[2] + height / 2.0] {
                    pts.push(Vector::new(
                        (center[0] + radius * a.cos()) as Real,
                        (center[1] + radius * a.sin()) as Real,
                        z as Real,
                    ));
                }
            }
            ColliderBuilder::convex_hull(&pts).ok_or_else(|| WorldError::Config {
                key: "part.model".into(),
                message: format!(
                    "{}: cannot build the {segments}-gon prism of a collision cylinder",
                    mesh_path.display()
                ),
            })?
        }
        CollisionShape::Box { size, center } => {
            cuboid([size[0] / 2.0, size[1] / 2.0, size[2] / 2.0]).translation(vector(center))
        }
    })
}

/// The convex decomposition (VHACD) of a part mesh, computed once per mesh in a process (every
/// trial builds a new world with the same part).
pub fn convex_decomposition(mesh: &crate::assets::TriMeshData) -> rapier3d::geometry::SharedShape {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static CACHE: OnceLock<Mutex<HashMap<String, rapier3d::geometry::SharedShape>>> =
        OnceLock::new();
    let key = mesh.content_hash();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(shape) = cache
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .get(&key)
    {
        return shape.clone();
    }
    let pts: Vec<Vector> = mesh.vertices.iter().map(|p| v32(&p.coords)).collect();
    let shape = rapier3d::geometry::SharedShape::convex_decomposition(&pts, &mesh.triangles);
    cache
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .insert(key, shape.clone());
    shape
}
