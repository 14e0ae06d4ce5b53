//! Pose metrics (Hinterstoisser et al. 2012; BOP): ADD, ADD-S, 2D projection, 5 cm 5°, with
//! rotation errors modulo the part's symmetry, and mask IoU.

use crate::assets::Symmetry;
use crate::camera::Intrinsics;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// A pose is correct when its ADD (or ADD-S) is below this fraction of the model's diameter.
pub const ADD_THRESHOLD: f64 = 0.1;

/// Mean distance between model points under the two poses (ADD).
pub fn add(points: &[Point3<f64>], est: &Isometry3<f64>, gt: &Isometry3<f64>) -> f64 {
    points
        .iter()
        .map(|p| (est * p - gt * p).norm())
        .sum::<f64>()
        / points.len().max(1) as f64
}

/// Mean distance from each ground-truth model point to the nearest estimated one (ADD-S).
pub fn add_s(points: &[Point3<f64>], est: &Isometry3<f64>, gt: &Isometry3<f64>) -> f64 {
    let e: Vec<Point3<f64>> = points.iter().map(|p| est * p).collect();
    points
        .iter()
        .map(|p| {
            let g = gt * p;
            e.iter()
                .map(|q| (q - g).norm_squared())
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .sum::<f64>()
        / points.len().max(1) as f64
}

/// Mean 2D distance in pixels between the model points projected with the two poses.
pub fn proj_2d(
    points: &[Point3<f64>],
    est: &Isometry3<f64>,
    gt: &Isometry3<f64>,
    k: &Intrinsics,
) -> f64 {
    let proj = |pose: &Isometry3<f64>, p: &Point3<f64>| {
        let c = pose * p;
        nalgebra::Vector2::new(k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy)
    };
    points
        .iter()
        .map(|p| (proj(est, p) - proj(gt, p)).norm())
        .sum::<f64>()
        / points.len().max(1) as f64
}

/// The rotation error in rad modulo the symmetry: for a turned part the angle between the two
/// estimates of its axis; for an n-fold one the smallest over the n equivalent rotations.
pub fn rotation_error(
    est: &UnitQuaternion<f64>,
    gt: &UnitQuaternion<f64>,
    symmetry: &Symmetry,
) -> f64 {
    match symmetry {
        Symmetry::None => est.angle_to(gt),
        Symmetry::Continuous { axis } => {
            let a: Vector3<f64> = est * axis.into_inner();
            let b: Vector3<f64> = gt * axis.into_inner();
            a.dot(&b).clamp(-1.0, 1.0).acos()
        }
        Symmetry::Discrete { axis, order } => (0..*order)
            .map(|k| {
                let s = UnitQuaternion::from_axis_angle(
                    axis,
                    std::f64::consts::TAU * k as f64 / *order as f64,
                );
                (est * s).angle_to(gt)
            })
            .fold(f64::INFINITY, f64::min),
    }
}

/// Intersection over union of two masks (1.0 when both are empty).
pub fn mask_iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// Up to `n` model points (vertices, evenly strided) for the metrics.
pub fn model_points(mesh: &crate::assets::TriMeshData, n: usize) -> Vec<Point3<f64>> {
    let step = mesh.vertices.len().div_ceil(n.max(1)).max(1);
    mesh.vertices.iter().step_by(step).copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, Unit};

    fn ring() -> Vec<Point3<f64>> {
        (0..36)
            .map(|i| {
                let a = i as f64 * 10f64.to_radians();
                Point3::new(
                    0.01 * a.cos(),
                    0.01 * a.sin(),
                    if i % 2 == 0 { 0.0 } else { 0.02 },
                )
            })
            .collect()
    }

    #[test]
    fn add_s_ignores_a_symmetric_spin_that_add_sees() {
        let pts = ring();
        let gt =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.3), UnitQuaternion::identity());
        // A spin by 20° about z maps the ring onto itself (every other point has the same z).
        let est = gt * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 20f64.to_radians());
        assert!(add(&pts, &est, &gt) > 0.003);
        assert!(add_s(&pts, &est, &gt) < 1e-9);
        let sym = Symmetry::Continuous {
            axis: Unit::new_normalize(Vector3::z()),
        };
        assert!(rotation_error(&est.rotation, &gt.rotation, &sym) < 1e-9);
        assert!(rotation_error(&est.rotation, &gt.rotation, &Symmetry::None) > 0.3);
        let shifted = Isometry3::from_parts(Translation3::new(0.002, 0.0, 0.3), gt.rotation);
        assert!((add_s(&pts, &shifted, &gt) - 0.002).abs() < 0.0006);
    }

    #[test]
    fn iou_of_overlapping_masks() {
        let a = [true, true, false, false];
        let b = [false, true, true, false];
        assert!((mask_iou(&a, &b) - 1.0 / 3.0).abs() < 1e-12);
    }
}
