//! The seams to pose nets: clean-pvnet's custom layout (`rgb/{i}.jpg`, `mask/{i}.png`,
//! `pose/pose{i}.npy`, `camera.txt`, `model.ply`, `diameter.txt`) encoded as bytes; the stage
//! writes them.

use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use nalgebra::Isometry3;

/// A `.npy` (format 1.0) of a little-endian float64 C-order array.
pub fn npy_f64(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_s = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_s}, }}");
    // magic (6) + version (2) + header length (2) + header, padded with spaces to 64 bytes, '\n'.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat(total.div_ceil(64) * 64 - total));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 8);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// `camera_from_part` as a row-major 3×4 [R|t] in metres.
pub fn pose_3x4(camera_from_part: &Isometry3<f64>) -> [f64; 12] {
    let m = camera_from_part.to_homogeneous();
    let mut out = [0.0; 12];
    for r in 0..3 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

/// K as `np.savetxt` writes it (readable by `np.loadtxt`).
pub fn camera_txt(k: &Intrinsics) -> String {
    let m = k.k();
    (0..3).map(|r| format!("{:.18e} {:.18e} {:.18e}\n", m[(r, 0)], m[(r, 1)], m[(r, 2)])).collect()
}

/// An ASCII PLY of the mesh (metres), vertices welded by position.
pub fn model_ply(mesh: &TriMeshData) -> String {
    let mut index = std::collections::HashMap::new();
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for t in &mesh.triangles {
        let f = t.map(|i| {
            let p = mesh.vertices[i as usize];
            let key = ((p.x * 1e7).round() as i64, (p.y * 1e7).round() as i64, (p.z * 1e7).round() as i64);
            *index.entry(key).or_insert_with(|| {
                verts.push(p);
                verts.len() - 1
            })
        });
        faces.push(f);
    }
    let mut s = format!("ply\nformat ascii 1.0\ncomment simrig model, metres\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n", verts.len(), faces.len());
    for p in &verts {
        s.push_str(&format!("{:.7} {:.7} {:.7}\n", p.x, p.y, p.z));
    }
    for f in &faces {
        s.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
    }
    s
}
