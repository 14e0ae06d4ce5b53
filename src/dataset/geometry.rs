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
    let proj = project_vertices(mesh, camera_from_part, k);
    for t in &mesh.triangles {
        let [Some(a), Some(b), Some(c)] = t.map(|i| proj[i as usize]) else { continue };
        let (x0, x1) = (a.0.min(b.0).min(c.0).floor().max(0.0) as usize, (a.0.max(b.0).max(c.0).ceil() as usize).min(w.saturating_sub(1)));
        let (y0, y1) = (a.1.min(b.1).min(c.1).floor().max(0.0) as usize, (a.1.max(b.1).max(c.1).ceil() as usize).min(h.saturating_sub(1)));
        let edge = |p: (f64, f64), q: (f64, f64), x: f64, y: f64| (q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0);
        let area = edge(a, b, c.0, c.1);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64, y as f64);
                let (e0, e1, e2) = (edge(a, b, px, py), edge(b, c, px, py), edge(c, a, px, py));
                if (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0) {
                    out[y * w + x] = true;
                }
            }
        }
    }
    out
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
