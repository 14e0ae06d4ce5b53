//! Pure geometry for datasets: projecting a model and rasterising its silhouette on the CPU,
//! to check the renderer's masks against K·[R|t].

use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use nalgebra::{Isometry3, Point3};

/// Pixel coordinates of every model vertex under `camera_from_part` (None behind the camera).
pub fn project_vertices(mesh: &TriMeshData, camera_from_part: &Isometry3<f64>, k: &Intrinsics) -> Vec<Option<(f64, f64)>> {
    mesh.vertices.iter().map(|v| k.project(&(camera_from_part * v))).collect()
}

/// The silhouette of the mesh: a pixel is set when its centre lies inside a projected triangle.
pub fn silhouette(mesh: &TriMeshData, camera_from_part: &Isometry3<f64>, k: &Intrinsics) -> Vec<bool> {
    let (w, h) = (k.width as usize, k.height as usize);
    let mut out = vec![false; w * h];
    rasterize_silhouette(mesh, camera_from_part, k, |u, v| (u, v), w, h, &mut out);
    out
}

/// Rasterises the mesh's silhouette into `out` (`width`×`height`, row-major, cleared first):
/// a pixel is set when its centre (integer coordinates) lies inside a projected triangle.
/// `to_px` maps image pixels to the target's (the identity, or into a crop). Scanline fill:
/// per triangle and pixel row, the span between its edges.
pub fn rasterize_silhouette(mesh: &TriMeshData, camera_from_part: &Isometry3<f64>, k: &Intrinsics, to_px: impl Fn(f64, f64) -> (f64, f64), width: usize, height: usize, out: &mut [bool]) {
    rasterize(mesh, camera_from_part, k, to_px, width, height, false, out);
}

/// As [`rasterize_silhouette`] for a closed, outward-facing mesh
/// ([`TriMeshData::is_closed_outward`]): only the triangles facing the camera are filled —
/// the same silhouette (every line of sight through it meets a front face) for half the work.
pub fn rasterize_silhouette_closed(mesh: &TriMeshData, camera_from_part: &Isometry3<f64>, k: &Intrinsics, to_px: impl Fn(f64, f64) -> (f64, f64), width: usize, height: usize, out: &mut [bool]) {
    rasterize(mesh, camera_from_part, k, to_px, width, height, true, out);
}

#[allow(clippy::too_many_arguments)]
fn rasterize(mesh: &TriMeshData, camera_from_part: &Isometry3<f64>, k: &Intrinsics, to_px: impl Fn(f64, f64) -> (f64, f64), width: usize, height: usize, front_only: bool, out: &mut [bool]) {
    out.fill(false);
    let (w, h) = (width as i64, height as i64);
    let cam: Vec<nalgebra::Point3<f64>> = mesh.vertices.iter().map(|v| camera_from_part * v).collect();
    let proj: Vec<Option<(f64, f64)>> = cam.iter().map(|p| k.project(p).map(|(u, v)| to_px(u, v))).collect();
    for t in &mesh.triangles {
        if front_only {
            // Facing the camera (at the origin): the outward normal points back towards it.
            let [p, q, r] = t.map(|i| cam[i as usize]);
            if (q - p).cross(&(r - p)).dot(&p.coords) >= 0.0 {
                continue;
            }
        }
        let [Some(a), Some(b), Some(c)] = t.map(|i| proj[i as usize]) else { continue };
        let ymin = a.1.min(b.1).min(c.1).ceil().max(0.0) as i64;
        let ymax = (a.1.max(b.1).max(c.1).floor() as i64).min(h - 1);
        for y in ymin..=ymax {
            let yf = y as f64;
            let (mut xl, mut xr) = (f64::INFINITY, f64::NEG_INFINITY);
            for (p, q) in [(a, b), (b, c), (c, a)] {
                if (p.1 <= yf && q.1 >= yf) || (q.1 <= yf && p.1 >= yf) {
                    let (x, x2) = if (q.1 - p.1).abs() < 1e-12 { (p.0.min(q.0), p.0.max(q.0)) } else {
                        let x = p.0 + (yf - p.1) * (q.0 - p.0) / (q.1 - p.1);
                        (x, x)
                    };
                    xl = xl.min(x);
                    xr = xr.max(x2);
                }
            }
            let x0 = (xl.ceil() as i64).max(0);
            let x1 = (xr.floor() as i64).min(w - 1);
            if xl <= xr && x0 <= x1 {
                let row = (y * w) as usize;
                out[row + x0 as usize..=row + x1 as usize].fill(true);
            }
        }
    }
}

/// Intersection over union of two masks.
pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 { 1.0 } else { inter as f64 / union as f64 }
}

/// Whether pixel (u, v) is within `tol` px of a set mask pixel.
pub fn near_mask(mask: &[bool], width: usize, height: usize, u: f64, v: f64, tol: f64) -> bool {
    let r = tol.ceil() as i64;
    let (cu, cv) = (u.round() as i64, v.round() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (cu + dx, cv + dy);
            if x < 0 || y < 0 || x >= width as i64 || y >= height as i64 {
                continue;
            }
            if ((x as f64 - u).powi(2) + (y as f64 - v).powi(2)).sqrt() <= tol + 0.5 && mask[y as usize * width + x as usize] {
                return true;
            }
        }
    }
    false
}

/// A point in front of the camera looking at `target` from `eye`, OpenCV frame (z forward,
/// y down), rolled by `roll` about the view axis; `up` is the world up.
pub fn look_at(eye: &Point3<f64>, target: &Point3<f64>, up: &nalgebra::Vector3<f64>, roll: f64) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x0 = z.cross(up);
    let x = if x0.norm() < 1e-9 { z.cross(&nalgebra::Vector3::x()).normalize() } else { x0.normalize() };
    let y = z.cross(&x);
    let (c, s) = (roll.cos(), roll.sin());
    let (xr, yr) = (x * c + y * s, -x * s + y * c);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[xr, yr, z]));
    Isometry3::from_parts(nalgebra::Translation3::from(eye.coords), nalgebra::UnitQuaternion::from_rotation_matrix(&rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn front_faces_of_a_closed_part_give_its_whole_silhouette() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let part = crate::assets::PartModel::load(&root.join("sim/parts/brass_bushing/part.yaml")).expect("part");
        assert!(part.mesh.is_closed_outward());
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let (mut all, mut front) = (vec![false; 640 * 480], vec![false; 640 * 480]);
        for (i, rpy) in [(0.3, 0.2, 0.1), (2.2, -0.4, 1.0), (-1.2, 0.9, 2.5), (3.0, 0.0, -0.7)].into_iter().enumerate() {
            let pose = Isometry3::from_parts(Translation3::new(0.01 * i as f64, -0.005, 0.2), UnitQuaternion::from_euler_angles(rpy.0, rpy.1, rpy.2));
            rasterize_silhouette(&part.mesh, &pose, &k, |u, v| (u, v), 640, 480, &mut all);
            rasterize_silhouette_closed(&part.mesh, &pose, &k, |u, v| (u, v), 640, 480, &mut front);
            let set = all.iter().filter(|&&b| b).count();
            let differ = all.iter().zip(&front).filter(|(a, b)| a != b).count();
            assert!(set > 2000, "view {i}: part in view");
            // Pixel centres exactly on a shared edge may fall to either side: a few at most.
            assert!(differ <= set / 500, "view {i}: {differ} of {set} pixels differ");
        }
    }
}
