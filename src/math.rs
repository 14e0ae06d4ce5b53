//! Shared maths helpers: conversions between rapier's f32 glam types and f64 nalgebra, the
//! minimum-jerk timing law, and content hashing for manifests.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Vector};
use sha2::{Digest, Sha256};

/// rapier pose (f32) to an f64 isometry.
pub fn iso_from_pose(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// f64 isometry to a rapier pose (f32).
pub fn pose_from_iso(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        rapier3d::math::Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32)
            .normalize(),
    )
}

/// rapier vector to f64.
pub fn v64(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// f64 vector to rapier.
pub fn v32(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// URDF fixed-axis roll-pitch-yaw: `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rot_from_rpy(rpy: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// The minimum-jerk profile s(t/T) ∈ [0, 1] (Flash & Hogan 1985): 10τ³ − 15τ⁴ + 6τ⁵, and its
/// time derivative scaled by 1/T.
pub fn minimum_jerk(t: f64, duration: f64) -> (f64, f64) {
    if duration <= 0.0 {
        return (1.0, 0.0);
    }
    let tau = (t / duration).clamp(0.0, 1.0);
    let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / duration;
    (s, ds)
}

/// Hex SHA-256 of a byte string (artefact manifests).
pub fn sha256_hex(bytes: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(bytes);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A deterministic RNG for a stage, derived from (seed, stage name, index) as DESIGN.md asks.
pub fn stage_rng(seed: u64, stage: &str, index: u64) -> rand_chacha::ChaCha8Rng {
    use rand::SeedableRng;
    let mut h = Sha256::new();
    h.update(seed.to_le_bytes());
    h.update(stage.as_bytes());
    h.update(index.to_le_bytes());
    let digest = h.finalize();
    let mut key = [0u8; 32];
    key.copy_from_slice(&digest);
    rand_chacha::ChaCha8Rng::from_seed(key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_has_zero_end_velocities_and_is_monotone() {
        let (s0, v0) = minimum_jerk(0.0, 2.0);
        let (s1, v1) = minimum_jerk(2.0, 2.0);
        assert_eq!((s0, v0), (0.0, 0.0));
        assert!((s1 - 1.0).abs() < 1e-12 && v1.abs() < 1e-12);
        let mut last = -1.0;
        for k in 0..=100 {
            let (s, v) = minimum_jerk(k as f64 * 0.02, 2.0);
            assert!(s >= last && v >= 0.0);
            last = s;
        }
        // Peak velocity of the min-jerk law is 1.875 / T at mid time.
        assert!((minimum_jerk(1.0, 2.0).1 - 1.875 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn pose_round_trip() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            rot_from_rpy([0.3, -0.2, 1.1]),
        );
        let back = iso_from_pose(&pose_from_iso(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
    }
}
