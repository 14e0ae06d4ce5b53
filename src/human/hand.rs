//! The spring-damper between the human's hand and the tool.

use crate::scenario::HandConfig;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// A wrench the hand applies at the tool centre point (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandWrench {
    /// Force in N.
    pub force: Vector3<f64>,
    /// Torque in N·m.
    pub torque: Vector3<f64>,
}

/// Wrench of a hand at `hand` (moving with `hand_vel`) on a tool at `tool` (moving with
/// `tool_vel`, `tool_angvel`): F = K(x_h − x) + D(v_h − v), τ = K_r·log(R_h Rᵀ) − D_r ω, each
/// clipped to what a person can push.
pub fn hand_wrench(
    cfg: &HandConfig,
    hand: &Isometry3<f64>,
    hand_vel: &Vector3<f64>,
    tool: &Isometry3<f64>,
    tool_vel: &Vector3<f64>,
    tool_angvel: &Vector3<f64>,
) -> HandWrench {
    let dx = hand.translation.vector - tool.translation.vector;
    let mut force = cfg.stiffness.get() * dx + cfg.damping.get() * (hand_vel - tool_vel);
    let fmax = cfg.max_force.get();
    if force.norm() > fmax {
        force *= fmax / force.norm();
    }
    let rot_err: UnitQuaternion<f64> = hand.rotation * tool.rotation.inverse();
    let mut torque =
        cfg.rot_stiffness.get() * rot_err.scaled_axis() - cfg.rot_damping.get() * tool_angvel;
    let tmax = cfg.max_torque.get();
    if torque.norm() > tmax {
        torque *= tmax / torque.norm();
    }
    HandWrench { force, torque }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    #[test]
    fn force_points_to_the_hand_and_is_clipped() {
        let cfg = HandConfig::default();
        let tool = Isometry3::identity();
        let hand = Isometry3::from_parts(
            Translation3::new(0.01, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        let z = Vector3::zeros();
        let w = hand_wrench(&cfg, &hand, &z, &tool, &z, &z);
        assert!((w.force - Vector3::new(cfg.stiffness.get() * 0.01, 0.0, 0.0)).norm() < 1e-9);
        let far = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -10.0),
            UnitQuaternion::identity(),
        );
        let w = hand_wrench(&cfg, &far, &z, &tool, &z, &z);
        assert!((w.force.norm() - cfg.max_force.get()).abs() < 1e-9);
        assert!(w.force.z < 0.0);
    }

    #[test]
    fn torque_turns_the_tool_towards_the_hand() {
        let cfg = HandConfig::default();
        let tool = Isometry3::identity();
        let hand = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.05),
        );
        let z = Vector3::zeros();
        let w = hand_wrench(&cfg, &hand, &z, &tool, &z, &z);
        assert!(w.torque.z > 0.0 && w.torque.x.abs() < 1e-12 && w.torque.y.abs() < 1e-12);
    }
}
