//! The seams to pose nets: clean-pvnet's custom layout (`rgb/{i}.jpg`, `mask/{i}.png`,
//! `pose/pose{i}.npy`, `camera.txt`, `model.ply`, `diameter.txt`) encoded as bytes; the stage
//! writes them.

use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use nalgebra::Isometry3;

/// A `.npy` (format 1.0) of a little-endian float64 C-order array.
pub fn npy_f64(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_s = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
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
    (0..3)
        .map(|r| format!("{:.18e} {:.18e} {:.18e}\n", m[(r, 0)], m[(r, 1)], m[(r, 2)]))
        .collect()
}

/// An ASCII PLY of the mesh (metres), vertices welded by position.
pub fn model_ply(mesh: &TriMeshData) -> String {
    let mut index = std::collections::HashMap::new();
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for t in &mesh.triangles {
        let f = t.map(|i| {
            let p = mesh.vertices[i as usize];
            *index.entry(crate::assets::weld_key(&p)).or_insert_with(|| {
                verts.push(p);
                verts.len() - 1
            })
        });
        faces.push(f);
    }
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment simrig model, metres\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        verts.len(),
        faces.len()
    );
    for p in &verts {
        s.push_str(&format!("{:.7} {:.7} {:.7}\n", p.x, p.y, p.z));
    }
    for f in &faces {
        s.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
    }
    s
}

/// BOP `scene_gt.json` entry of one object: row-major `cam_R_m2c`, `cam_t_m2c` in millimetres.
pub fn bop_gt(camera_from_part: &Isometry3<f64>, obj_id: u32) -> serde_json::Value {
    let r = camera_from_part.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rot: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect();
    let t = camera_from_part.translation.vector * 1000.0;
    serde_json::json!({"cam_R_m2c": rot, "cam_t_m2c": [t.x, t.y, t.z], "obj_id": obj_id})
}

/// BOP `scene_camera.json` entry.
pub fn bop_camera(k: &Intrinsics) -> serde_json::Value {
    let m = k.k();
    let cam_k: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect();
    serde_json::json!({"cam_K": cam_k, "depth_scale": 1.0})
}

/// Bounding box `[x, y, w, h]` of the set pixels (`[-1, -1, 0, 0]` when empty, as BOP writes).
pub fn bbox(mask: &[bool], width: usize) -> [i64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, -1, -1);
    for (i, &m) in mask.iter().enumerate() {
        if m {
            let (x, y) = ((i % width) as i64, (i / width) as i64);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    if x1 < 0 {
        [-1, -1, 0, 0]
    } else {
        [x0, y0, x1 - x0 + 1, y1 - y0 + 1]
    }
}

/// BOP `scene_gt_info.json` entry from the object's full mask (unoccluded) and visible mask.
pub fn bop_gt_info(full: &[bool], visible: &[bool], width: usize) -> serde_json::Value {
    let all = full.iter().filter(|m| **m).count();
    let visib = visible.iter().filter(|m| **m).count();
    serde_json::json!({
        "bbox_obj": bbox(full, width),
        "bbox_visib": bbox(visible, width),
        "px_count_all": all,
        "px_count_valid": all,
        "px_count_visib": visib,
        "visib_fract": if all > 0 { visib as f64 / all as f64 } else { 0.0 },
    })
}

/// The mesh in millimetres (BOP models are in mm).
pub fn scaled(mesh: &TriMeshData, s: f64) -> TriMeshData {
    TriMeshData {
        vertices: mesh
            .vertices
            .iter()
            .map(|p| nalgebra::Point3::from(p.coords * s))
            .collect(),
        triangles: mesh.triangles.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_numpy_format_1() {
        let b = npy_f64(&[3, 4], &[0.5; 12]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0, "header padded to 64 bytes");
        let header = std::str::from_utf8(&b[10..10 + hl]).unwrap();
        assert!(
            header.contains("'descr': '<f8'")
                && header.contains("'shape': (3, 4)")
                && header.ends_with('\n')
        );
        assert_eq!(b.len(), 10 + hl + 96);
    }

    #[test]
    fn bbox_of_a_block() {
        let mut m = vec![false; 20];
        m[6] = true; // (1, 1) in a 5-wide image
        m[13] = true; // (3, 2)
        assert_eq!(bbox(&m, 5), [1, 1, 3, 2]);
        assert_eq!(bbox(&[false; 4], 2), [-1, -1, 0, 0]);
    }
}
