//! Keypoints on the part model: farthest point sampling of surface points plus the centre of
//! the bounding box (clean-pvnet's `fps_keypoints` + `center`), in the part frame.

use crate::assets::TriMeshData;
use nalgebra::Point3;
use rand::Rng;

/// Points sampled on the mesh surface, uniformly by area, deterministic for a given RNG.
pub fn surface_points<R: Rng>(mesh: &TriMeshData, count: usize, rng: &mut R) -> Vec<Point3<f64>> {
    let tri: Vec<[Point3<f64>; 3]> = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| mesh.vertices[i as usize]))
        .collect();
    let mut cdf = Vec::with_capacity(tri.len());
    let mut acc = 0.0;
    for t in &tri {
        acc += (t[1] - t[0]).cross(&(t[2] - t[0])).norm() * 0.5;
        cdf.push(acc);
    }
    if tri.is_empty() || acc <= 0.0 {
        return mesh.vertices.iter().take(count).copied().collect();
    }
    (0..count)
        .map(|_| {
            let r = rng.random::<f64>() * acc;
            let i = cdf.partition_point(|c| *c < r).min(tri.len() - 1);
            let (mut a, mut b): (f64, f64) = (rng.random(), rng.random());
            if a + b > 1.0 {
                a = 1.0 - a;
                b = 1.0 - b;
            }
            let t = &tri[i];
            t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b
        })
        .collect()
}

/// The centre of the axis-aligned bounding box.
pub fn bbox_center(points: &[Point3<f64>]) -> Point3<f64> {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    nalgebra::center(&lo, &hi)
}

/// Farthest point sampling: starting from the point farthest from the centre, repeatedly the
/// point farthest from all chosen so far.
pub fn farthest_points(points: &[Point3<f64>], count: usize) -> Vec<Point3<f64>> {
    if points.is_empty() || count == 0 {
        return Vec::new();
    }
    let c = bbox_center(points);
    let first = points
        .iter()
        .enumerate()
        .max_by(|a, b| {
            (a.1 - c)
                .norm_squared()
                .total_cmp(&(b.1 - c).norm_squared())
        })
        .map(|(i, _)| i)
        .unwrap_or(0);
    let mut chosen = vec![points[first]];
    let mut dist: Vec<f64> = points
        .iter()
        .map(|p| (p - points[first]).norm_squared())
        .collect();
    while chosen.len() < count.min(points.len()) {
        let (i, _) = dist
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        let p = points[i];
        chosen.push(p);
        for (d, q) in dist.iter_mut().zip(points) {
            *d = d.min((q - p).norm_squared());
        }
    }
    chosen
}

/// The PVNet keypoints of a mesh: `count` farthest surface points, then the bbox centre.
pub fn pvnet_keypoints(mesh: &TriMeshData, count: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = crate::math::stage_rng(seed, "keypoints", 0);
    let pts = surface_points(mesh, 4000, &mut rng);
    let mut k = farthest_points(&pts, count);
    k.push(bbox_center(&mesh.vertices));
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn farthest_points_spread_out() {
        // Four far points around a cluster near the centre: FPS picks the far ones first.
        let far = [
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(-1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, -1.0, 0.0),
        ];
        let pts: Vec<Point3<f64>> = far
            .iter()
            .copied()
            .chain((0..50).map(|i| Point3::new(0.002 * i as f64 - 0.05, 0.01, 0.0)))
            .collect();
        let k = farthest_points(&pts, 4);
        for p in &far {
            assert!(k.contains(p), "{p:?} not chosen: {k:?}");
        }
        let k5 = farthest_points(&pts, 5);
        assert!(k5[4].coords.norm() < 0.1, "the fifth is from the cluster");
    }
}
