//! Viewpoint sampling around the part (BlenderProc's `shell` / `part_sphere` and
//! `rotation_from_forward_vec`) and symmetry-aware labels: for a part with a continuous (or
//! discrete) symmetry axis, the label is rotated about that axis so that two images that look
//! the same always carry the same pose.

use super::geometry::look_at;
use crate::assets::Symmetry;
use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use rand::Rng;

/// How camera positions are drawn on the shell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShellMode {
    /// Elevation uniform in angle (BlenderProc `shell`).
    Shell,
    /// Uniform over the sphere's area within the elevation band (BlenderProc `part_sphere`).
    PartSphere,
}

/// A shell of viewpoints around a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShellSampler {
    /// Distance range from the target (m).
    pub radius: [f64; 2],
    /// Elevation range above the target's horizontal plane (rad).
    pub elevation: [f64; 2],
    /// Largest in-plane rotation of the camera about its view axis (rad).
    pub max_roll: f64,
    /// Look-at point jitter (m), so the part is not always centred.
    pub target_jitter: f64,
    /// Sampling mode.
    pub mode: ShellMode,
}

impl ShellSampler {
    /// Checks the ranges.
    pub fn new(
        radius: [f64; 2],
        elevation: [f64; 2],
        max_roll: f64,
        target_jitter: f64,
        mode: ShellMode,
    ) -> Result<Self, String> {
        if !(radius[0] > 0.0 && radius[0] <= radius[1]) {
            return Err(format!("radius {radius:?}: expected 0 < min <= max"));
        }
        if !(elevation[0] < elevation[1])
            || elevation[0] < -std::f64::consts::FRAC_PI_2
            || elevation[1] > std::f64::consts::FRAC_PI_2
        {
            return Err(format!(
                "elevation {elevation:?}: expected a non-empty range within [-pi/2, pi/2]"
            ));
        }
        Ok(Self {
            radius,
            elevation,
            max_roll,
            target_jitter,
            mode,
        })
    }

    /// `world_from_camera` looking at `target` (world z up).
    pub fn sample<R: Rng>(&self, rng: &mut R, target: &Point3<f64>) -> Isometry3<f64> {
        let r = rng.random_range(self.radius[0]..=self.radius[1]);
        let el = match self.mode {
            ShellMode::Shell => rng.random_range(self.elevation[0]..self.elevation[1]),
            ShellMode::PartSphere => rng
                .random_range(self.elevation[0].sin()..self.elevation[1].sin())
                .asin(),
        };
        let az = rng.random_range(0.0..std::f64::consts::TAU);
        let eye = target + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * r;
        let j = self.target_jitter;
        let look = target
            + Vector3::new(
                rng.random_range(-j..=j),
                rng.random_range(-j..=j),
                rng.random_range(-j..=j),
            );
        let roll = if self.max_roll > 0.0 {
            rng.random_range(-self.max_roll..=self.max_roll)
        } else {
            0.0
        };
        look_at(&eye, &look, &Vector3::z(), roll)
    }
}

/// The canonical label of a view: `camera_from_part` turned about the part's symmetry axis so
/// that the camera lies at azimuth 0 of the part frame (continuous symmetry), or within
/// [−π/n, π/n) of it (n-fold symmetry). Identical images then get identical labels.
pub fn canonical_label(camera_from_part: &Isometry3<f64>, symmetry: &Symmetry) -> Isometry3<f64> {
    let (axis, order) = match symmetry {
        Symmetry::None => return *camera_from_part,
        Symmetry::Continuous { axis } => (*axis, None),
        Symmetry::Discrete { axis, order } => (*axis, Some(*order)),
    };
    let a = axis.into_inner();
    // A reference direction perpendicular to the axis.
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (helper - a * a.dot(&helper)).normalize();
    let e2 = a.cross(&e1);
    let part_from_camera = camera_from_part.inverse();
    let c = part_from_camera.translation.vector;
    let mut c_perp = c - a * a.dot(&c);
    if c_perp.norm() < 1e-9 {
        // Camera on the axis: use where its x axis points instead.
        let x = part_from_camera.rotation * Vector3::x();
        c_perp = x - a * a.dot(&x);
    }
    let phi = c_perp.dot(&e2).atan2(c_perp.dot(&e1));
    let phi = match order {
        None => phi,
        Some(n) => {
            let step = std::f64::consts::TAU / n as f64;
            (phi / step).round() * step
        }
    };
    camera_from_part * UnitQuaternion::from_axis_angle(&Unit::new_unchecked(a), phi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn views_rotated_about_the_symmetry_axis_get_the_same_label() {
        let sym = Symmetry::Continuous {
            axis: Vector3::z_axis(),
        };
        let s = ShellSampler::new([0.1, 0.3], [0.1, 1.2], 0.5, 0.0, ShellMode::PartSphere).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let world_from_camera = s.sample(&mut rng, &Point3::origin());
            let camera_from_part = world_from_camera.inverse();
            // The same image: the part turned by any angle about its axis.
            let turn = UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
            let turned = camera_from_part * turn;
            let a = canonical_label(&camera_from_part, &sym);
            let b = canonical_label(&turned, &sym);
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
            assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
            // The label still places the part where it is.
            assert!((a.translation.vector - camera_from_part.translation.vector).norm() < 1e-12);
        }
    }

    #[test]
    fn discrete_symmetry_folds_onto_one_sector() {
        let sym = Symmetry::Discrete {
            axis: Vector3::z_axis(),
            order: 4,
        };
        let base = look_at(
            &Point3::new(0.2, 0.05, 0.1),
            &Point3::origin(),
            &Vector3::z(),
            0.0,
        )
        .inverse();
        let quarter =
            base * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let odd = base * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
        let (a, b, c) = (
            canonical_label(&base, &sym),
            canonical_label(&quarter, &sym),
            canonical_label(&odd, &sym),
        );
        assert!(
            a.rotation.angle_to(&b.rotation) < 1e-9,
            "a quarter turn looks the same"
        );
        assert!(
            a.rotation.angle_to(&c.rotation) > 0.1,
            "a 0.3 rad turn does not"
        );
    }

    #[test]
    fn empty_ranges_are_rejected() {
        assert!(ShellSampler::new([0.1, 0.3], [0.5, 0.5], 0.0, 0.0, ShellMode::Shell).is_err());
        assert!(ShellSampler::new([0.3, 0.1], [0.1, 0.5], 0.0, 0.0, ShellMode::Shell).is_err());
    }
}
