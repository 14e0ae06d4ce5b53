//! Smooth per-corner normals for the renderer's unindexed triangles.

use crate::assets::TriMeshData;
use nalgebra::Vector3;
use std::collections::HashMap;

/// Per-corner normals of a triangle mesh: face normals averaged over the faces that share a
/// position and lie within 40° (smooth turned surfaces, sharp edges kept).
pub fn smooth_normals(mesh: &TriMeshData) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let key = |p: &nalgebra::Point3<f64>| {
        (
            (p.x * 1e6).round() as i64,
            (p.y * 1e6).round() as i64,
            (p.z * 1e6).round() as i64,
        )
    };
    let face_normals: Vec<Vector3<f64>> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            (b - a)
                .cross(&(c - a))
                .try_normalize(1e-18)
                .unwrap_or_else(Vector3::z)
        })
        .collect();
    let mut by_pos: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &i in t {
            by_pos
                .entry(key(&mesh.vertices[i as usize]))
                .or_default()
                .push(f);
        }
    }
    let cos_limit = 40f64.to_radians().cos();
    let mut pos = Vec::with_capacity(mesh.triangles.len() * 3);
    let mut nrm = Vec::with_capacity(mesh.triangles.len() * 3);
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &i in t {
            let p = mesh.vertices[i as usize];
            let mut n = Vector3::zeros();
            for &g in &by_pos[&key(&p)] {
                if face_normals[g].dot(&face_normals[f]) >= cos_limit {
                    n += face_normals[g];
                }
            }
            let n = n.try_normalize(1e-18).unwrap_or(face_normals[f]);
            pos.push([p.x as f32, p.y as f32, p.z as f32]);
            nrm.push([n.x as f32, n.y as f32, n.z as f32]);
        }
    }
    (pos, nrm)
}
