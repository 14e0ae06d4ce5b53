//! clean-pvnet's custom layout: `camera.txt` (K), `pose/pose{i}.npy` (3×4 float64
//! camera_from_part), `model.ply` (ASCII or binary little-endian PLY, metres), `diameter.txt`,
//! `rgb/{i}.jpg`, `mask/{i}.png`. The writers the dataset stage uses and the readers the pose
//! net trains from, side by side; every read error names the file and what was expected.

use super::LayoutError;
use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use std::path::{Path, PathBuf};

fn bad(path: &Path, message: impl Into<String>) -> LayoutError {
    LayoutError::BadFile {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, LayoutError> {
    crate::input::read_bounded(path, crate::input::cap::DATA).map_err(|e| LayoutError::Io {
        path: path.to_path_buf(),
        cause: e,
    })
}

/// Reads `camera.txt`: three rows of three numbers (K); the image size comes from the images.
pub fn read_camera_txt(path: &Path, width: u32, height: u32) -> Result<Intrinsics, LayoutError> {
    let text = String::from_utf8(read(path)?).map_err(|_| bad(path, "not UTF-8 text"))?;
    let mut v = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        for tok in line.split_whitespace() {
            v.push(
                tok.parse::<f64>()
                    .map_err(|_| bad(path, format!("line {}: `{tok}` is not a number", n + 1)))?,
            );
        }
    }
    if v.len() != 9 {
        return Err(bad(
            path,
            format!(
                "expected a 3×3 camera matrix (9 numbers), found {}",
                v.len()
            ),
        ));
    }
    Intrinsics::new(v[0], v[4], v[2], v[5], width, height).map_err(|m| bad(path, m))
}

/// Reads a `(3, 4)` little-endian float64 (or float32) `.npy` as `camera_from_part`.
pub fn read_pose_npy(path: &Path) -> Result<Isometry3<f64>, LayoutError> {
    let bytes = read(path)?;
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad(path, "not a .npy file (missing the \\x93NUMPY magic)"));
    }
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(path, format!("unsupported .npy version {v}"))),
    };
    let header = bytes
        .get(start..start + hlen)
        .ok_or_else(|| bad(path, "truncated .npy header"))?;
    let header = String::from_utf8_lossy(header);
    let descr = if header.contains("'<f8'") {
        8
    } else if header.contains("'<f4'") {
        4
    } else {
        return Err(bad(
            path,
            format!(
                "expected float64 or float32 little-endian data, header is {}",
                header.trim()
            ),
        ));
    };
    if header.contains("'fortran_order': True") {
        return Err(bad(
            path,
            "Fortran-ordered arrays are not supported (save with numpy's default C order)",
        ));
    }
    let shape = header
        .split("'shape':")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .map(|s| s.trim().trim_start_matches('(').replace(' ', ""))
        .unwrap_or_default();
    if shape != "3,4" {
        return Err(bad(
            path,
            format!("expected a 3×4 pose [R|t], the array's shape is ({shape})"),
        ));
    }
    let data = &bytes[start + hlen..];
    if data.len() < 12 * descr {
        return Err(bad(path, "truncated .npy data"));
    }
    let v: Vec<f64> = (0..12)
        .map(|i| {
            let b = &data[i * descr..(i + 1) * descr];
            if descr == 8 {
                f64::from_le_bytes(b.try_into().unwrap_or([0; 8]))
            } else {
                f32::from_le_bytes(b.try_into().unwrap_or([0; 4])) as f64
            }
        })
        .collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(bad(path, "the pose has non-finite entries"));
    }
    let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    if (r.transpose() * r - Matrix3::identity()).norm() > 1e-4 || r.determinant() < 0.0 {
        return Err(bad(path, "the 3×3 block is not a rotation matrix"));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Ok(Isometry3::from_parts(
        Translation3::new(v[3], v[7], v[11]),
        rot,
    ))
}

/// Reads the vertices and triangles of a PLY (ASCII or binary little-endian): see
/// [`crate::assets::ply`].
pub fn read_ply(path: &Path) -> Result<TriMeshData, LayoutError> {
    let bytes = read(path)?;
    crate::assets::ply::parse_ply(&bytes).map_err(|m| bad(path, m))
}

/// The files of sample `i` in a clean-pvnet dataset: `rgb/{i}.jpg`, `mask/{i}.png`,
/// `pose/pose{i}.npy`.
pub fn sample_paths(dir: &Path, i: usize) -> (PathBuf, PathBuf, PathBuf) {
    (
        dir.join("rgb").join(format!("{i}.jpg")),
        dir.join("mask").join(format!("{i}.png")),
        dir.join("pose").join(format!("pose{i}.npy")),
    )
}

/// The folders of the layout, made before the samples are written.
pub const FOLDERS: [&str; 3] = ["rgb", "mask", "pose"];

/// Writes the dataset-wide files: `camera.txt`, `model.ply` and `diameter.txt`.
pub fn write_meta(dir: &Path, k: &Intrinsics, mesh: &TriMeshData) -> std::io::Result<()> {
    std::fs::write(dir.join("camera.txt"), camera_txt(k))?;
    std::fs::write(dir.join("model.ply"), model_ply(mesh))?;
    std::fs::write(
        dir.join("diameter.txt"),
        format!("{:.9}\n", mesh.diameter()),
    )
}

/// The number of samples: the count of `rgb/{i}.jpg` files with consecutive indices from 0.
pub fn sample_count(dir: &Path) -> Result<usize, LayoutError> {
    let rgb = dir.join("rgb");
    if !rgb.is_dir() {
        return Err(bad(dir, "not a clean-pvnet dataset: no rgb/ folder"));
    }
    let mut n = 0;
    while rgb.join(format!("{n}.jpg")).exists() {
        n += 1;
    }
    if n == 0 {
        return Err(bad(&rgb, "no images (expected rgb/0.jpg, rgb/1.jpg, …)"));
    }
    Ok(n)
}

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
    fn a_written_sample_reads_back_as_written() {
        let dir = tempfile::tempdir().expect("tempdir");
        let k = Intrinsics::new(900.0, 880.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = TriMeshData::cuboid([0.01, 0.02, 0.005]);
        write_meta(dir.path(), &k, &mesh).expect("meta");
        for f in FOLDERS {
            std::fs::create_dir_all(dir.path().join(f)).expect("folder");
        }
        let pose = Isometry3::new(
            nalgebra::Vector3::new(0.01, -0.02, 0.25),
            nalgebra::Vector3::new(0.3, -0.2, 1.1),
        );
        let (rgb, _, pose_path) = sample_paths(dir.path(), 0);
        std::fs::write(&pose_path, npy_f64(&[3, 4], &pose_3x4(&pose))).expect("pose");
        std::fs::write(&rgb, b"jpeg").expect("rgb");
        let back = read_pose_npy(&pose_path).expect("read pose");
        assert!((back.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
        let kb = read_camera_txt(&dir.path().join("camera.txt"), 640, 480).expect("camera");
        assert_eq!((kb.fx, kb.fy, kb.cx, kb.cy), (k.fx, k.fy, k.cx, k.cy));
        let mb = read_ply(&dir.path().join("model.ply")).expect("model");
        assert_eq!(mb.triangles.len(), mesh.triangles.len());
        assert!((mb.diameter() - mesh.diameter()).abs() < 1e-6);
        assert_eq!(sample_count(dir.path()).expect("count"), 1);
    }

    #[test]
    fn ascii_and_binary_ply_read_the_same_mesh() {
        let dir = tempfile::tempdir().expect("tempdir");
        let verts = [
            [0.0f32, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.0, 0.02, 0.0],
            [0.0, 0.0, 0.03],
        ];
        let faces = [[0u32, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
        let header = |fmt: &str| {
            format!(
                "ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n"
            )
        };
        let mut ascii = header("ascii");
        let mut bin = header("binary_little_endian").into_bytes();
        for v in &verts {
            ascii.push_str(&format!("{} {} {} 200\n", v[0], v[1], v[2]));
            v.iter()
                .for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
            bin.push(200);
        }
        for f in &faces {
            ascii.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
            bin.push(3);
            f.iter()
                .for_each(|i| bin.extend_from_slice(&(*i as i32).to_le_bytes()));
        }
        std::fs::write(dir.path().join("a.ply"), ascii).expect("write");
        std::fs::write(dir.path().join("b.ply"), &bin).expect("write");
        let a = read_ply(&dir.path().join("a.ply")).expect("ascii");
        let b = read_ply(&dir.path().join("b.ply")).expect("binary");
        assert_eq!(a.triangles, faces.to_vec());
        assert_eq!(b.triangles, a.triangles);
        for (p, q) in a.vertices.iter().zip(&b.vertices) {
            assert!((p - q).norm() < 1e-7, "{p:?} vs {q:?}");
        }
        assert!((b.vertices[3].z - 0.03).abs() < 1e-7);
        // A body cut short is a clear error.
        std::fs::write(dir.path().join("c.ply"), &bin[..bin.len() - 3]).expect("write");
        let e = read_ply(&dir.path().join("c.ply")).unwrap_err().to_string();
        assert!(e.contains("c.ply") && e.contains("ends early"), "{e}");
    }
}
