//! The gripper in physics, as shipped: prismatic jaws (two joints, or one and a `<mimic>`), a
//! revolute jaw against a fixed finger, or a linkage of `<mimic>` joints. Every `<mimic>` joint
//! of the URDF is held to `multiplier · q_leader + offset` by a stiff implicit motor (rapier's
//! multibodies have no joint coupling; a real mimic is one actuator driving both).

use super::build::{JointDofs, cfg_err, make_dof};
use super::*;

/// Stiffness of the mimic motor (N/m or N·m/rad): 10 N of grip leaves 0.1 mm of slack.
const MIMIC_STIFFNESS: Real = 1e5;
/// Damping of the mimic motor (N·s/m or N·m·s/rad); implicit, so stable at any value.
const MIMIC_DAMPING: Real = 200.0;

/// A `<mimic>` joint in physics.
#[derive(Debug, Clone)]
pub(crate) struct MimicDof {
    /// The following joint's DoF.
    pub follower: Dof,
    /// The leader's DoF.
    pub leader: Dof,
    /// `q = multiplier · q_leader + offset`.
    pub multiplier: f64,
    /// See `multiplier`.
    pub offset: f64,
    /// Force limit of its motor: the follower's URDF effort (unlimited if 0).
    pub max_force: f64,
}

/// Every `<mimic>` joint of the model whose joint and leader were built as multibody joints.
pub(super) fn mimic_dofs(
    model: &RobotModel,
    dof_of_joint: &JointDofs,
    multibody: &mut Option<MultibodyIndex>,
) -> Result<Vec<MimicDof>, WorldError> {
    let mut out = Vec::new();
    for joint in &model.joints {
        let Some(m) = joint.mimic else { continue };
        let leader_name = &model.joints[m.leader].name;
        let key = "robot.urdf";
        let follower = make_dof(model, dof_of_joint, &joint.name, key, multibody)?;
        let leader = make_dof(model, dof_of_joint, leader_name, key, multibody)?;
        out.push(MimicDof {
            follower,
            leader,
            multiplier: m.multiplier,
            offset: m.offset,
            max_force: if joint.effort > 0.0 {
                joint.effort
            } else {
                1e9
            },
        });
    }
    Ok(out)
}

/// The gripper's geometry per listed joint: where it is open and which way it closes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FingerAxis {
    /// The open position (rad or m): where `Open` drives the finger (see
    /// `World::limit_opening`).
    pub open: f64,
    /// The scenario's open position (rad or m), the widest `open` may be.
    pub full_open: f64,
    /// The fully closed position (rad or m).
    pub closed: f64,
    /// Driven by its `<mimic>` motor, not by the gripper's own.
    pub mimic: bool,
}

impl FingerAxis {
    /// +1 when closing increases the joint position, −1 when it decreases it.
    pub fn closing(&self) -> f64 {
        if self.closed >= self.open { 1.0 } else { -1.0 }
    }
}

/// Checks the gripper's joints and positions against the URDF: each listed joint is prismatic
/// or revolute, and its open and closed positions are within its limits. The closed position
/// defaults to the limit nearer zero (descriptions put a gripper's zero at closed). A listed `<mimic>` follower is driven by its
/// leader (its open position is the leader's through the mimic).
pub(super) fn finger_axes(
    model: &RobotModel,
    names: &[String],
    g: &GripperConfig,
) -> Result<Vec<FingerAxis>, WorldError> {
    let key = "robot.gripper";
    let mut out = Vec::with_capacity(names.len());
    for n in names {
        let j = model.joint_index(n).ok_or_else(|| {
            cfg_err(
                &format!("{key}.joints"),
                format!("{n:?} is not a joint of the URDF"),
            )
        })?;
        let joint = &model.joints[j];
        if !matches!(joint.kind, JointKind::Prismatic | JointKind::Revolute) {
            return Err(cfg_err(
                &format!("{key}.joints"),
                format!(
                    "{n:?} is {:?}: expected prismatic or revolute (limited) finger joints",
                    joint.kind
                ),
            ));
        }
        let (open, closed) = match joint.mimic {
            Some(m) => {
                let lead = &model.joints[m.leader];
                if !names.contains(&lead.name) {
                    return Err(cfg_err(
                        &format!("{key}.joints"),
                        format!(
                            "{n:?} mimics {:?}: list the actuated joint {:?} (alone or with its mimics)",
                            lead.name, lead.name
                        ),
                    ));
                }
                let (o, c) = open_closed(lead, g)?;
                (m.multiplier * o + m.offset, m.multiplier * c + m.offset)
            }
            None => open_closed(joint, g)?,
        };
        out.push(FingerAxis {
            open,
            full_open: open,
            closed,
            mimic: joint.mimic.is_some(),
        });
    }
    Ok(out)
}

/// (open, closed) of an actuated finger joint, checked against its limits.
fn open_closed(
    joint: &crate::assets::RobotJoint,
    g: &GripperConfig,
) -> Result<(f64, f64), WorldError> {
    let [lo, hi] = joint.limits;
    let open = g.open_position.get();
    let within = |v: f64| v >= lo - 1e-9 && v <= hi + 1e-9;
    if !within(open) {
        return Err(cfg_err(
            "robot.gripper.open_position",
            format!(
                "{open} is outside joint {:?}'s limits [{lo}, {hi}]",
                joint.name
            ),
        ));
    }
    let closed = match g.closed_position {
        Some(c) if !within(c.get()) => {
            return Err(cfg_err(
                "robot.gripper.closed_position",
                format!(
                    "{} is outside joint {:?}'s limits [{lo}, {hi}]",
                    c.get(),
                    joint.name
                ),
            ));
        }
        Some(c) => c.get(),
        // Descriptions put a gripper's zero at (or next to) closed: Panda, Robotiq, Z1, SO-101.
        None if lo.abs() <= hi.abs() => lo,
        None => hi,
    };
    if (closed - open).abs() < 1e-9 {
        return Err(cfg_err(
            "robot.gripper.closed_position",
            format!(
                "joint {:?} closes at its open position {open}: expected a closed position apart from it",
                joint.name
            ),
        ));
    }
    Ok((open, closed))
}

impl Robot {
    /// The finger motors: a velocity motor capped at the grip force to close (it squeezes with
    /// `max_force` once blocked); to open, the same at the gripper's speed until the finger is
    /// within [`OPEN_HOLD_WITHIN`] of its open position, then a position motor holds it there.
    /// (A position motor all the way slams the fingers open at full force, and the part they
    /// let go of is kicked sideways: 5 of 50 placements missed by about the part's radius.)
    /// `<mimic>` fingers are left to [`Robot::mimic_motors`].
    pub(super) fn gripper_motors(&mut self, mb: &mut Multibody, g: &GripperConfig, gq: &[f64]) {
        let f = g.max_force.get();
        let speed = g.speed.get();
        for (i, d) in self.gripper.iter().enumerate() {
            let axis = self.finger_axes[i];
            if axis.mimic {
                continue;
            }
            let Some(link) = mb.link_mut(d.link) else {
                continue;
            };
            let data = &mut link.joint.data;
            data.set_motor_model(d.axis, MotorModel::ForceBased);
            let to_open = (axis.open - gq[i]) * -axis.closing();
            let effort = &mut self.efforts[self.arm.len() + i];
            match self.gripper_cmd {
                GripperCommand::Close => {
                    data.set_motor_velocity(d.axis, (axis.closing() * speed) as Real, 2000.0);
                    *effort = axis.closing() * f;
                }
                GripperCommand::Open if to_open > OPEN_HOLD_WITHIN => {
                    data.set_motor_velocity(d.axis, (-axis.closing() * speed) as Real, 2000.0);
                    *effort = -axis.closing() * f;
                }
                GripperCommand::Open => {
                    data.set_motor(d.axis, axis.open as Real, 0.0, 4000.0, 80.0);
                    *effort = (4000.0 * (axis.open - gq[i])).clamp(-f, f);
                }
            }
            data.set_motor_max_force(d.axis, f as Real);
        }
    }

    /// Holds every `<mimic>` joint at `multiplier · q_leader + offset` (velocity likewise) with
    /// a stiff implicit position motor; a gripper's mimic is capped at the grip force.
    pub(super) fn mimic_motors(&mut self, mb: &mut Multibody) {
        let grip = self.gripper_cfg.as_ref().map(|g| g.max_force.get());
        for m in &self.mimics {
            let (q, v) = match mb.link(m.leader.link) {
                Some(l) => (
                    l.joint.coords()[m.leader.axis as usize] as f64,
                    mb.generalized_velocity()[m.leader.dof] as f64,
                ),
                None => continue,
            };
            let in_gripper = self
                .gripper
                .iter()
                .any(|d| d.model_joint == m.follower.model_joint);
            let cap = match (in_gripper, grip) {
                (true, Some(f)) => f.min(m.max_force),
                _ => m.max_force,
            };
            let Some(link) = mb.link_mut(m.follower.link) else {
                continue;
            };
            let data = &mut link.joint.data;
            data.set_motor_model(m.follower.axis, MotorModel::ForceBased);
            data.set_motor(
                m.follower.axis,
                (m.multiplier * q + m.offset) as Real,
                (m.multiplier * v) as Real,
                MIMIC_STIFFNESS,
                MIMIC_DAMPING,
            );
            data.set_motor_max_force(m.follower.axis, cap.min(1e9) as Real);
        }
    }
}

/// How close (m or rad) to its open position an opening finger switches from the speed-limited
/// motor to the position motor that holds it open.
const OPEN_HOLD_WITHIN: f64 = 1e-3;
