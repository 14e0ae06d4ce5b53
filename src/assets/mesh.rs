//! Triangle meshes (STL / OBJ / DAE through `mesh-loader`, the loader rapier uses) and the mass
//! properties of closed meshes.

use nalgebra::{Matrix3, Point3, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A mesh error names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file does not exist.
    #[error("{path}: mesh file not found")]
    Missing {
        /// The mesh path.
        path: PathBuf,
    },
    /// The loader rejected the file.
    #[error("{path}: cannot read mesh: {message}")]
    Parse {
        /// The mesh path.
        path: PathBuf,
        /// The loader's message.
        message: String,
    },
    /// The file parsed but holds no triangles, or non-finite vertices.
    #[error("{path}: {message}")]
    Invalid {
        /// The mesh path.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A triangle mesh in its file's units (metres for simrig assets).
#[derive(Debug, Clone)]
pub struct TriMeshData {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// A vertex position welded to the 0.1 µm grid of [`weld_key`].
type Welded = (i64, i64, i64);

/// A vertex position on a 0.1 µm grid: corners that an STL repeats per triangle compare equal.
pub fn weld_key(p: &Point3<f64>) -> Welded {
    (
        (p.x * 1e7).round() as i64,
        (p.y * 1e7).round() as i64,
        (p.z * 1e7).round() as i64,
    )
}

/// Loads every mesh of a file and merges them into one.
pub fn load_mesh(path: &Path) -> Result<TriMeshData, MeshError> {
    if !path.is_file() {
        return Err(MeshError::Missing {
            path: path.to_path_buf(),
        });
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !matches!(ext.as_str(), "stl" | "obj" | "dae" | "ply") {
        return Err(MeshError::Parse {
            path: path.to_path_buf(),
            message: format!(
                "unsupported mesh extension {ext:?}: expected .stl, .obj, .dae or .ply"
            ),
        });
    }
    let bytes = crate::input::read_bounded(path, crate::input::cap::MESH).map_err(|e| {
        MeshError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    if ext == "ply" {
        let mesh = super::ply::parse_ply(&bytes).map_err(|message| MeshError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        if mesh.triangles.is_empty() {
            return Err(MeshError::Invalid {
                path: path.to_path_buf(),
                message: "the mesh has no triangles".into(),
            });
        }
        return Ok(mesh);
    }
    if ext == "stl" {
        check_binary_stl_count(&bytes).map_err(|message| MeshError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
    }
    // mesh-loader panics on some malformed inputs; a bad file must be an error, not a crash.
    // Files it pulls in (an OBJ's material library) are read with the same bounds.
    let loaded = std::panic::catch_unwind(|| {
        mesh_loader::Loader::default().load_from_slice_with_reader(&bytes, path, |p| {
            crate::input::read_bounded(p, crate::input::cap::MESH)
        })
    });
    let scene = match loaded {
        Ok(Ok(scene)) => scene,
        Ok(Err(e)) => {
            return Err(MeshError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            });
        }
        Err(_) => {
            return Err(MeshError::Parse {
                path: path.to_path_buf(),
                message: "malformed mesh data".into(),
            });
        }
    };
    merge_scene(path, scene)
}

/// The meshes of a loaded scene as one, checked: finite vertices, faces within range, at least
/// one triangle.
fn merge_scene(path: &Path, scene: mesh_loader::Scene) -> Result<TriMeshData, MeshError> {
    let mut mesh = TriMeshData {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for m in scene.meshes {
        let base = mesh.vertices.len() as u32;
        for v in &m.vertices {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(MeshError::Invalid {
                    path: path.to_path_buf(),
                    message: "non-finite vertex coordinates".into(),
                });
            }
            mesh.vertices
                .push(Point3::new(v[0] as f64, v[1] as f64, v[2] as f64));
        }
        for f in &m.faces {
            if f.iter().any(|&i| (i as usize) >= m.vertices.len()) {
                return Err(MeshError::Invalid {
                    path: path.to_path_buf(),
                    message: "a face indexes a missing vertex".into(),
                });
            }
            mesh.triangles.push([base + f[0], base + f[1], base + f[2]]);
        }
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::Invalid {
            path: path.to_path_buf(),
            message: "the mesh has no triangles".into(),
        });
    }
    Ok(mesh)
}

/// A binary STL's declared triangle count must match the bytes that follow it (mesh-loader
/// trusts the file size instead, so a truncated or padded file would load as another mesh).
/// ASCII STL (`solid …` whose size does not fit the binary layout) is left to the parser.
fn check_binary_stl_count(bytes: &[u8]) -> Result<(), String> {
    const HEADER: usize = 84;
    const TRIANGLE: u64 = 50;
    if bytes.len() < HEADER {
        return if bytes.starts_with(b"solid") {
            Ok(())
        } else {
            Err(format!(
                "{} bytes: too short for a binary STL (84-byte header) and not ASCII STL",
                bytes.len()
            ))
        };
    }
    let declared = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    let body = (bytes.len() - HEADER) as u64;
    if declared * TRIANGLE == body {
        return Ok(());
    }
    if bytes.starts_with(b"solid") {
        return Ok(());
    }
    Err(format!(
        "binary STL declares {declared} triangles but its {} bytes hold {} (truncated or not an STL?)",
        bytes.len(),
        body / TRIANGLE
    ))
}

/// Mass properties of a solid body.
#[derive(Debug, Clone, Copy)]
pub struct MassProps {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the mesh frame.
    pub com: Point3<f64>,
    /// Inertia tensor about the centre of mass, in the mesh frame (kg·m²).
    pub inertia: Matrix3<f64>,
    /// Volume in m³.
    pub volume: f64,
}

impl TriMeshData {
    /// SHA-256 of the vertices and triangles (a key for what is computed once per mesh).
    pub fn content_hash(&self) -> String {
        let mut bytes = Vec::with_capacity(self.vertices.len() * 24 + self.triangles.len() * 12);
        for v in &self.vertices {
            for c in v.iter() {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in &self.triangles {
            for i in t {
                bytes.extend_from_slice(&i.to_le_bytes());
            }
        }
        crate::math::sha256_hex(&bytes)
    }

    /// A box centred on the origin with half-extents `half`, outward-facing (12 triangles).
    pub fn cuboid(half: [f64; 3]) -> Self {
        let vertices = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 4 != 0 { half[0] } else { -half[0] },
                    if i & 2 != 0 { half[1] } else { -half[1] },
                    if i & 1 != 0 { half[2] } else { -half[2] },
                )
            })
            .collect();
        let triangles = vec![
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ];
        Self {
            vertices,
            triangles,
        }
    }

    /// Mass properties of the closed, outward-oriented mesh at a uniform density, by signed
    /// tetrahedra (exact for polyhedra). Returns `None` when the volume is not positive (an open
    /// or inward-facing mesh).
    pub fn mass_properties(&self, density: f64) -> Option<MassProps> {
        let mut vol = 0.0;
        let mut first = Vector3::zeros();
        // Second moments ∫ x_i x_j dV.
        let mut second = Matrix3::zeros();
        for t in &self.triangles {
            let a = self.vertices[t[0] as usize].coords;
            let b = self.vertices[t[1] as usize].coords;
            let c = self.vertices[t[2] as usize].coords;
            let v = a.dot(&b.cross(&c)) / 6.0;
            vol += v;
            first += v * (a + b + c) / 4.0;
            // Covariance of a tetrahedron with one vertex at the origin (canonical form).
            let s = a + b + c;
            second += v / 20.0
                * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
        }
        if !(vol > 0.0) || !vol.is_finite() {
            return None;
        }
        let com = first / vol;
        let second_c = second - vol * com * com.transpose();
        let inertia = density * (Matrix3::identity() * second_c.trace() - second_c);
        Some(MassProps {
            mass: density * vol,
            com: Point3::from(com),
            inertia,
            volume: vol,
        })
    }

    /// Whether the mesh is a closed, consistently wound surface facing outward: every edge
    /// (between welded positions) is used once in each direction and the signed volume is
    /// positive. Then no back face is ever visible from outside, and a renderer may cull them.
    pub fn is_closed_outward(&self) -> bool {
        let edges = self.edge_uses();
        !edges.is_empty()
            && edges.values().all(|&uses| uses == [1, 1])
            && self.mass_properties(1.0).is_some()
    }

    /// The share of the mesh's edges (between welded positions) that are not used exactly once
    /// in each direction: 0 for a closed, consistently wound surface; near 0 for a CAD export
    /// with a few T-junctions or doubled faces; large for an open shell.
    pub fn defective_edge_fraction(&self) -> f64 {
        let edges = self.edge_uses();
        if edges.is_empty() {
            return 1.0;
        }
        edges.values().filter(|&&uses| uses != [1, 1]).count() as f64 / edges.len() as f64
    }

    /// Per undirected edge (its welded ends in sorted order): uses as a → b and as b → a.
    fn edge_uses(&self) -> HashMap<(Welded, Welded), [u32; 2]> {
        let key = |i: u32| weld_key(&self.vertices[i as usize]);
        // Per undirected edge (its ends in sorted order): uses as a → b and as b → a.
        let mut edges: HashMap<(Welded, Welded), [u32; 2]> = HashMap::new();
        for t in &self.triangles {
            let k = t.map(key);
            for (a, b) in [(k[0], k[1]), (k[1], k[2]), (k[2], k[0])] {
                if a != b {
                    let (e, dir) = if a < b { ((a, b), 0) } else { ((b, a), 1) };
                    edges.entry(e).or_default()[dir] += 1;
                }
            }
        }
        edges
    }

    /// The axis-aligned bounds of the vertices: (min, max) per axis.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        (lo, hi)
    }

    /// Largest distance between two vertices (the object diameter used by ADD metrics).
    pub fn diameter(&self) -> f64 {
        let mut d: f64 = 0.0;
        for (i, a) in self.vertices.iter().enumerate() {
            for b in &self.vertices[i + 1..] {
                d = d.max((a - b).norm());
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cube [0, 1]³, faces outward.
    fn unit_cube() -> TriMeshData {
        let mut cube = TriMeshData::cuboid([0.5; 3]);
        for v in &mut cube.vertices {
            v.coords.add_scalar_mut(0.5);
        }
        cube
    }

    #[test]
    fn closed_outward_needs_every_edge_once_each_way_and_a_positive_volume() {
        let cube = unit_cube();
        assert!(cube.is_closed_outward());
        let mut inward = cube.clone();
        for t in &mut inward.triangles {
            t.swap(1, 2);
        }
        assert!(!inward.is_closed_outward(), "inward-facing");
        let mut open = cube.clone();
        open.triangles.pop();
        assert!(!open.is_closed_outward(), "a missing triangle");
        let mut flipped = cube.clone();
        flipped.triangles[0].swap(1, 2);
        assert!(
            !flipped.is_closed_outward(),
            "one triangle wound the other way"
        );
        // Duplicated vertices (an STL's unwelded corners) are welded by position.
        let mut soup = TriMeshData {
            vertices: Vec::new(),
            triangles: Vec::new(),
        };
        for t in &cube.triangles {
            let n = soup.vertices.len() as u32;
            soup.vertices
                .extend(t.iter().map(|&i| cube.vertices[i as usize]));
            soup.triangles.push([n, n + 1, n + 2]);
        }
        assert!(soup.is_closed_outward());
    }

    #[test]
    fn cube_mass_properties_match_closed_form() {
        let m = unit_cube().mass_properties(2.0).unwrap();
        assert!((m.volume - 1.0).abs() < 1e-12);
        assert!((m.mass - 2.0).abs() < 1e-12);
        assert!((m.com - Point3::new(0.5, 0.5, 0.5)).norm() < 1e-12);
        // Solid cube about its centre: m (a² + a²) / 12 on the diagonal, zero off it.
        for i in 0..3 {
            assert!(
                (m.inertia[(i, i)] - 2.0 * 2.0 / 12.0).abs() < 1e-12,
                "{}",
                m.inertia
            );
            for j in 0..3 {
                if i != j {
                    assert!(m.inertia[(i, j)].abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn inward_mesh_has_no_mass() {
        let mut c = unit_cube();
        for t in &mut c.triangles {
            t.swap(1, 2);
        }
        assert!(c.mass_properties(1.0).is_none());
    }
}
