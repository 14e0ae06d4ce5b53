//! A part's rotational symmetry, found from its mesh: points sampled on the surface (area
//! weighted, seeded) are turned about an axis through the centre of mass and their distance to
//! the surface measured; the mesh is symmetric under the turn when every turned point lies on it
//! (within 0.5 % of the part's size). Continuous when arbitrary turns map it onto itself, else
//! the largest order n ≤ 12 whose turn by 2π/n does.

use super::mesh::TriMeshData;
use super::part::Symmetry;
use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use rapier3d::parry::query::PointQuery;

/// The highest discrete order tested.
pub const MAX_ORDER: u32 = 12;

/// Surface points sampled per test.
const SAMPLES: usize = 400;

/// Whether the mesh maps onto itself when turned by `angle` about `axis` through `centre`.
fn invariant(
    surface: &rapier3d::parry::shape::TriMesh,
    points: &[Point3<f64>],
    centre: &Point3<f64>,
    axis: &Unit<Vector3<f64>>,
    angle: f64,
    tolerance: f64,
) -> bool {
    let turn = UnitQuaternion::from_axis_angle(axis, angle);
    points.iter().all(|p| {
        let q = centre + turn * (p - centre);
        let v = rapier3d::math::Vector::new(q.x as f32, q.y as f32, q.z as f32);
        (surface.distance_to_local_point(v, false) as f64) <= tolerance
    })
}

/// Area-weighted surface samples from a fixed seed (the same mesh, the same points).
fn sample_surface(mesh: &TriMeshData, n: usize) -> Vec<Point3<f64>> {
    let tri = |t: &[u32; 3]| t.map(|i| mesh.vertices[i as usize]);
    let areas: Vec<f64> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = tri(t);
            0.5 * (b - a).cross(&(c - a)).norm()
        })
        .collect();
    let total: f64 = areas.iter().sum();
    if total <= 0.0 {
        return Vec::new();
    }
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut cumulative = Vec::with_capacity(areas.len());
    let mut acc = 0.0;
    for a in &areas {
        acc += a / total;
        cumulative.push(acc);
    }
    (0..n)
        .map(|_| {
            let u = uniform();
            let k = cumulative
                .partition_point(|&c| c < u)
                .min(mesh.triangles.len() - 1);
            let [a, b, c] = tri(&mesh.triangles[k]);
            let (mut r1, mut r2) = (uniform(), uniform());
            if r1 + r2 > 1.0 {
                (r1, r2) = (1.0 - r1, 1.0 - r2);
            }
            a + (b - a) * r1 + (c - a) * r2
        })
        .collect()
}

/// The rotational symmetry of `mesh` about `axis` through `centre` (its centre of mass).
/// `None` when the mesh cannot be tested (no area, no surface).
pub fn detect_symmetry(
    mesh: &TriMeshData,
    centre: &Point3<f64>,
    axis: &Unit<Vector3<f64>>,
) -> Option<Symmetry> {
    let points = sample_surface(mesh, SAMPLES);
    if points.is_empty() {
        return None;
    }
    let vertices: Vec<rapier3d::math::Vector> = mesh
        .vertices
        .iter()
        .map(|v| rapier3d::math::Vector::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    let surface = rapier3d::parry::shape::TriMesh::new(vertices, mesh.triangles.clone()).ok()?;
    let size = mesh.diameter();
    let tolerance = 0.005 * size;
    let test = |angle: f64| invariant(&surface, &points, centre, axis, angle, tolerance);
    // Two turns that no finite order below 13 contains both of: continuous.
    if test(0.3711) && test(1.1093) {
        return Some(Symmetry::Continuous { axis: *axis });
    }
    (2..=MAX_ORDER)
        .rev()
        .find(|&n| test(std::f64::consts::TAU / n as f64))
        .map(|order| Symmetry::Discrete { axis: *axis, order })
        .or(Some(Symmetry::None))
}

/// Whether a declared symmetry agrees with what the mesh shows: the same kind, and for a
/// discrete one an order that divides the detected order.
pub fn agrees(declared: &Symmetry, detected: &Symmetry) -> bool {
    match (declared, detected) {
        (Symmetry::None, Symmetry::None) => true,
        (Symmetry::Continuous { .. }, Symmetry::Continuous { .. }) => true,
        (Symmetry::Discrete { order: d, .. }, Symmetry::Discrete { order: m, .. }) => m % d == 0,
        (Symmetry::Discrete { .. }, Symmetry::Continuous { .. }) => true,
        (Symmetry::None, _) => false,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed prism with `n` sides (a hexagonal nut's outline for n = 6), radius 10 mm.
    fn prism(n: usize, stretch_first: f64) -> TriMeshData {
        let mut vertices = Vec::new();
        for z in [0.0, 0.008] {
            for k in 0..n {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                let r = if k == 0 { 0.01 * stretch_first } else { 0.01 };
                vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
        vertices.push(Point3::new(0.0, 0.0, 0.0));
        vertices.push(Point3::new(0.0, 0.0, 0.008));
        let (b, t) = ((2 * n) as u32, (2 * n + 1) as u32);
        let mut triangles = Vec::new();
        for k in 0..n as u32 {
            let k1 = (k + 1) % n as u32;
            let n32 = n as u32;
            triangles.push([b, k1, k]);
            triangles.push([t, n32 + k, n32 + k1]);
            triangles.push([k, k1, n32 + k1]);
            triangles.push([k, n32 + k1, n32 + k]);
        }
        TriMeshData {
            vertices,
            triangles,
        }
    }

    #[test]
    fn a_hexagonal_prism_is_six_fold_and_a_dented_one_has_no_symmetry() {
        let z = Vector3::z_axis();
        let hex = prism(6, 1.0);
        let c = Point3::new(0.0, 0.0, 0.004);
        assert!(matches!(
            detect_symmetry(&hex, &c, &z),
            Some(Symmetry::Discrete { order: 6, .. })
        ));
        let dented = prism(6, 1.3);
        assert!(matches!(
            detect_symmetry(&dented, &c, &z),
            Some(Symmetry::None)
        ));
        // A 64-gon is round to 0.5 %: continuous.
        assert!(matches!(
            detect_symmetry(&prism(64, 1.0), &c, &z),
            Some(Symmetry::Continuous { .. })
        ));
        let six = Symmetry::Discrete { axis: z, order: 6 };
        assert!(agrees(&Symmetry::Discrete { axis: z, order: 3 }, &six));
        assert!(!agrees(&Symmetry::Discrete { axis: z, order: 4 }, &six));
        assert!(!agrees(&Symmetry::Continuous { axis: z }, &six));
    }
}
