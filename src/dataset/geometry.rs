//! Pure geometry for datasets: projecting a model and rasterising its silhouette on the CPU,
//! to check the renderer's masks against K·[R|t].

use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use nalgebra::{Isometry3, Point3};

/// Pixel coordinates of every model vertex under `camera_from_part` (None behind the camera).
pub fn project_vertices(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
) -> Vec<Option<(f64, f64)>> {
    mesh.vertices
        .iter()
        .map(|v| k.project(&(camera_from_part * v)))
        .collect()
}

/// The silhouette of the mesh: a pixel is set when its centre lies inside a projected triangle.
pub fn silhouette(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
) -> Vec<bool> {
    let (w, h) = (k.width as usize, k.height as usize);
    let mut out = vec![false; w * h];
    rasterize_silhouette(mesh, camera_from_part, k, |u, v| (u, v), w, h, &mut out);
    out
}

/// Rasterises the mesh's silhouette into `out` (`width`×`height`, row-major, cleared first):
/// a pixel is set when its centre (integer coordinates) lies inside a projected triangle.
/// `to_px` maps image pixels to the target's (the identity, or into a crop). Scanline fill:
/// per triangle and pixel row, the span between its edges.
pub fn rasterize_silhouette(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
    to_px: impl Fn(f64, f64) -> (f64, f64),
    width: usize,
    height: usize,
    out: &mut [bool],
) {
    rasterize(mesh, camera_from_part, k, to_px, width, height, false, out);
}

/// As [`rasterize_silhouette`] for a closed, outward-facing mesh
/// ([`TriMeshData::is_closed_outward`]): only the triangles facing the camera are filled —
/// the same silhouette (every line of sight through it meets a front face) for half the work.
pub fn rasterize_silhouette_closed(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
    to_px: impl Fn(f64, f64) -> (f64, f64),
    width: usize,
    height: usize,
    out: &mut [bool],
) {
    rasterize(mesh, camera_from_part, k, to_px, width, height, true, out);
}

#[allow(clippy::too_many_arguments)]
fn rasterize(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
    to_px: impl Fn(f64, f64) -> (f64, f64),
    width: usize,
    height: usize,
    front_only: bool,
    out: &mut [bool],
) {
    out.fill(false);
    rasterize_spans(
        mesh,
        camera_from_part,
        k,
        to_px,
        width,
        height,
        front_only,
        |y, x0, x1| out[y * width + x0..=y * width + x1].fill(true),
    );
}

/// As [`rasterize_silhouette`] / [`rasterize_silhouette_closed`] into a bit mask (the same
/// pixels): what a search that rasterises the model hundreds of times per image wants.
#[allow(clippy::too_many_arguments)]
pub fn rasterize_silhouette_bits(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
    to_px: impl Fn(f64, f64) -> (f64, f64),
    front_only: bool,
    out: &mut BitMask,
) {
    out.clear();
    let (w, h) = (out.width, out.height);
    rasterize_spans(
        mesh,
        camera_from_part,
        k,
        to_px,
        w,
        h,
        front_only,
        |y, x0, x1| out.set_span(y, x0, x1),
    );
}

/// The scanline fill behind every silhouette: per triangle and pixel row, the span (inclusive)
/// of pixel centres between its edges, clipped to the target.
#[allow(clippy::too_many_arguments)]
fn rasterize_spans(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
    to_px: impl Fn(f64, f64) -> (f64, f64),
    width: usize,
    height: usize,
    front_only: bool,
    mut span: impl FnMut(usize, usize, usize),
) {
    let (w, h) = (width as i64, height as i64);
    let cam: Vec<nalgebra::Point3<f64>> =
        mesh.vertices.iter().map(|v| camera_from_part * v).collect();
    let proj: Vec<Option<(f64, f64)>> = cam
        .iter()
        .map(|p| k.project(p).map(|(u, v)| to_px(u, v)))
        .collect();
    for t in &mesh.triangles {
        if front_only {
            // Facing the camera (at the origin): the outward normal points back towards it.
            let [p, q, r] = t.map(|i| cam[i as usize]);
            if (q - p).cross(&(r - p)).dot(&p.coords) >= 0.0 {
                continue;
            }
        }
        let [Some(a), Some(b), Some(c)] = t.map(|i| proj[i as usize]) else {
            continue;
        };
        let ymin = a.1.min(b.1).min(c.1).ceil().max(0.0) as i64;
        let ymax = (a.1.max(b.1).max(c.1).floor() as i64).min(h - 1);
        for y in ymin..=ymax {
            let yf = y as f64;
            let (mut xl, mut xr) = (f64::INFINITY, f64::NEG_INFINITY);
            for (p, q) in [(a, b), (b, c), (c, a)] {
                if (p.1 <= yf && q.1 >= yf) || (q.1 <= yf && p.1 >= yf) {
                    let (x, x2) = if (q.1 - p.1).abs() < 1e-12 {
                        (p.0.min(q.0), p.0.max(q.0))
                    } else {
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
                span(y as usize, x0 as usize, x1 as usize);
            }
        }
    }
}

/// A closed, outward-facing mesh prepared for fast silhouettes: its welded vertices, each
/// triangle's plane, and each edge with the two triangles that use it (one in each direction).
/// The silhouette of a closed surface is the region inside the loops of its outline edges —
/// edges between a triangle facing the camera and one facing away — oriented as the facing
/// triangle uses them: the non-zero winding of those loops counts the facing triangles over a
/// pixel. Filling it scanline by scanline touches the outline's few hundred crossings instead
/// of every facing triangle's every row (the same pixels, up to centres exactly on an edge).
#[derive(Debug, Clone)]
pub struct OutlineModel {
    vertices: Vec<Point3<f64>>,
    /// Per triangle: its (unnormalised) normal and the normal's dot with its first vertex.
    planes: Vec<(nalgebra::Vector3<f64>, f64)>,
    /// Per edge: its ends `a`, `b`, the triangle using it as a → b, the one using b → a.
    edges: Vec<[u32; 4]>,
}

impl OutlineModel {
    /// `None` unless the mesh is closed and consistently wound (every welded edge used once in
    /// each direction); the winding's sign does not matter here.
    pub fn new(mesh: &TriMeshData) -> Option<Self> {
        let mut index: std::collections::HashMap<(i64, i64, i64), u32> =
            std::collections::HashMap::new();
        let mut vertices = Vec::new();
        let welded: Vec<u32> = mesh
            .vertices
            .iter()
            .map(|v| {
                *index.entry(crate::assets::weld_key(v)).or_insert_with(|| {
                    vertices.push(*v);
                    vertices.len() as u32 - 1
                })
            })
            .collect();
        let mut planes = Vec::new();
        let mut uses: std::collections::HashMap<(u32, u32), [Option<u32>; 2]> =
            std::collections::HashMap::new();
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| welded.get(i as usize).copied());
            let (Some(a), Some(b), Some(c)) = (a, b, c) else {
                return None;
            };
            if a == b || b == c || c == a {
                continue;
            }
            let (p, q, r) = (
                vertices[a as usize],
                vertices[b as usize],
                vertices[c as usize],
            );
            let n = (q - p).cross(&(r - p));
            let ti = planes.len() as u32;
            planes.push((n, n.dot(&p.coords)));
            for (u, v) in [(a, b), (b, c), (c, a)] {
                let (key, dir) = if u < v { ((u, v), 0) } else { ((v, u), 1) };
                let slot = &mut uses.entry(key).or_default()[dir];
                if slot.is_some() {
                    return None;
                }
                *slot = Some(ti);
            }
        }
        let mut edges = Vec::with_capacity(uses.len());
        for ((a, b), [ab, ba]) in uses {
            edges.push([a, b, ab?, ba?]);
        }
        // A fixed order: the fill's crossings are then sorted the same way on every run.
        edges.sort_unstable();
        (!edges.is_empty()).then_some(Self {
            vertices,
            planes,
            edges,
        })
    }

    /// Rasterises the silhouette into `out` (cleared first): as [`rasterize_silhouette`], a
    /// pixel is set when its centre is inside. `None` (and `out` untouched) when part of the
    /// outline is behind the camera: use the triangle rasteriser then.
    pub fn rasterize(
        &self,
        camera_from_part: &Isometry3<f64>,
        k: &Intrinsics,
        to_px: impl Fn(f64, f64) -> (f64, f64),
        out: &mut BitMask,
        crossings: &mut Vec<(i64, f64, i32)>,
    ) -> Option<()> {
        // The camera centre in the part frame: a triangle faces it when it lies on the
        // triangle's outer side.
        let eye = camera_from_part.inverse_transform_point(&Point3::origin());
        let facing = |t: u32| {
            let (n, d) = &self.planes[t as usize];
            n.dot(&eye.coords) > *d
        };
        let mut projected: Vec<Option<(f64, f64)>> = vec![None; self.vertices.len()];
        let mut project = |i: u32| -> Option<(f64, f64)> {
            if let Some(p) = projected[i as usize] {
                return Some(p);
            }
            let p = k
                .project(&(camera_from_part * self.vertices[i as usize]))
                .map(|(u, v)| to_px(u, v))?;
            projected[i as usize] = Some(p);
            Some(p)
        };
        crossings.clear();
        let h = out.height as i64;
        for &[a, b, ab, ba] in &self.edges {
            let (fa, fb) = (facing(ab), facing(ba));
            if fa == fb {
                continue;
            }
            // Oriented as the facing triangle uses it.
            let (from, to) = if fa { (a, b) } else { (b, a) };
            let (p, q) = (project(from)?, project(to)?);
            let dir = if q.1 > p.1 { 1 } else { -1 };
            let (lo, hi) = if p.1 < q.1 { (p, q) } else { (q, p) };
            // Rows whose centre line lies in [lo.y, hi.y): each crossing counted once.
            let y0 = (lo.1.ceil() as i64).max(0);
            let y1 = ((hi.1.ceil() as i64) - 1).min(h - 1);
            for y in y0..=y1 {
                let x = lo.0 + (y as f64 - lo.1) * (hi.0 - lo.0) / (hi.1 - lo.1);
                crossings.push((y, x, dir));
            }
        }
        out.clear();
        crossings.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let w = out.width as i64;
        let mut i = 0;
        while i < crossings.len() {
            let y = crossings[i].0;
            let mut winding = 0;
            let mut start = 0.0;
            while i < crossings.len() && crossings[i].0 == y {
                let (_, x, d) = crossings[i];
                if winding == 0 {
                    start = x;
                }
                winding += d;
                if winding == 0 {
                    let x0 = (start.ceil() as i64).max(0);
                    let x1 = (x.floor() as i64).min(w - 1);
                    if x0 <= x1 {
                        out.set_span(y as usize, x0 as usize, x1 as usize);
                    }
                }
                i += 1;
            }
        }
        Some(())
    }
}

/// A binary image as bits, 64 pixels a word, rows padded to whole words: overlap counts are
/// a few hundred popcounts instead of a pass over every pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BitMask {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    words_per_row: usize,
    words: Vec<u64>,
}

impl BitMask {
    /// An empty mask.
    pub fn new(width: usize, height: usize) -> Self {
        let words_per_row = width.div_ceil(64);
        Self {
            width,
            height,
            words_per_row,
            words: vec![0; words_per_row * height],
        }
    }

    /// From a row-major `bool` image.
    pub fn from_bools(px: &[bool], width: usize, height: usize) -> Self {
        let mut m = Self::new(width, height);
        for (i, _) in px.iter().enumerate().filter(|(_, b)| **b) {
            m.set(i % width, i / width);
        }
        m
    }

    /// Clears every pixel.
    pub fn clear(&mut self) {
        self.words.fill(0);
    }

    /// Sets pixel (x, y).
    pub fn set(&mut self, x: usize, y: usize) {
        self.words[y * self.words_per_row + x / 64] |= 1 << (x % 64);
    }

    /// Whether pixel (x, y) is set.
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.words[y * self.words_per_row + x / 64] >> (x % 64) & 1 == 1
    }

    /// Sets pixels x0..=x1 of row y.
    pub fn set_span(&mut self, y: usize, x0: usize, x1: usize) {
        let row = &mut self.words[y * self.words_per_row..(y + 1) * self.words_per_row];
        let (w0, w1) = (x0 / 64, x1 / 64);
        for (w, word) in row.iter_mut().enumerate().take(w1 + 1).skip(w0) {
            let lo = if w == w0 { x0 % 64 } else { 0 };
            let hi = if w == w1 { x1 % 64 } else { 63 };
            // Bits lo..=hi.
            *word |= (u64::MAX >> (63 - hi)) & (u64::MAX << lo);
        }
    }

    /// The number of set pixels.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Set pixels in both, in either (masks of one size).
    pub fn overlap(&self, other: &BitMask) -> (usize, usize) {
        debug_assert_eq!((self.width, self.height), (other.width, other.height));
        self.words
            .iter()
            .zip(&other.words)
            .fold((0, 0), |(i, u), (a, b)| {
                (
                    i + (a & b).count_ones() as usize,
                    u + (a | b).count_ones() as usize,
                )
            })
    }

    /// Intersection over union (1 when both are empty).
    pub fn iou(&self, other: &BitMask) -> f64 {
        let (i, u) = self.overlap(other);
        if u == 0 { 1.0 } else { i as f64 / u as f64 }
    }
}

/// Intersection over union of two masks.
pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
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
            if ((x as f64 - u).powi(2) + (y as f64 - v).powi(2)).sqrt() <= tol + 0.5
                && mask[y as usize * width + x as usize]
            {
                return true;
            }
        }
    }
    false
}

/// A point in front of the camera looking at `target` from `eye`, OpenCV frame (z forward,
/// y down), rolled by `roll` about the view axis; `up` is the world up.
pub fn look_at(
    eye: &Point3<f64>,
    target: &Point3<f64>,
    up: &nalgebra::Vector3<f64>,
    roll: f64,
) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x0 = z.cross(up);
    let x = if x0.norm() < 1e-9 {
        z.cross(&nalgebra::Vector3::x()).normalize()
    } else {
        x0.normalize()
    };
    let y = z.cross(&x);
    let (c, s) = (roll.cos(), roll.sin());
    let (xr, yr) = (x * c + y * s, -x * s + y * c);
    let rot =
        nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[xr, yr, z]));
    Isometry3::from_parts(
        nalgebra::Translation3::from(eye.coords),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn front_faces_of_a_closed_part_give_its_whole_silhouette() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let part = crate::assets::PartModel::load(&root.join("sim/parts/brass_bushing/part.yaml"))
            .expect("part");
        assert!(part.mesh.is_closed_outward());
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let (mut all, mut front) = (vec![false; 640 * 480], vec![false; 640 * 480]);
        for (i, rpy) in [
            (0.3, 0.2, 0.1),
            (2.2, -0.4, 1.0),
            (-1.2, 0.9, 2.5),
            (3.0, 0.0, -0.7),
        ]
        .into_iter()
        .enumerate()
        {
            let pose = Isometry3::from_parts(
                Translation3::new(0.01 * i as f64, -0.005, 0.2),
                UnitQuaternion::from_euler_angles(rpy.0, rpy.1, rpy.2),
            );
            rasterize_silhouette(&part.mesh, &pose, &k, |u, v| (u, v), 640, 480, &mut all);
            rasterize_silhouette_closed(&part.mesh, &pose, &k, |u, v| (u, v), 640, 480, &mut front);
            let set = all.iter().filter(|&&b| b).count();
            let differ = all.iter().zip(&front).filter(|(a, b)| a != b).count();
            assert!(set > 2000, "view {i}: part in view");
            // Pixel centres exactly on a shared edge may fall to either side: a few at most.
            assert!(
                differ <= set / 500,
                "view {i}: {differ} of {set} pixels differ"
            );
        }
    }

    #[test]
    fn the_bit_mask_silhouette_is_the_same_pixels_as_the_bool_one() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let part = crate::assets::PartModel::load(&root.join("sim/parts/brass_bushing/part.yaml"))
            .expect("part");
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        // A 130-pixel-wide target (three words a row, the last partly used) shifted so that
        // the silhouette runs off its edges.
        let (w, h) = (130, 97);
        let (mut bools, mut bits) = (vec![false; w * h], BitMask::new(w, h));
        for (i, rpy) in [(0.3, 0.2, 0.1), (2.2, -0.4, 1.0), (-1.2, 0.9, 2.5)]
            .into_iter()
            .enumerate()
        {
            let pose = Isometry3::from_parts(
                Translation3::new(0.004 * i as f64, -0.003, 0.15),
                UnitQuaternion::from_euler_angles(rpy.0, rpy.1, rpy.2),
            );
            let to_px = |u: f64, v: f64| ((u - 320.0) * 0.8 + 60.0, (v - 240.0) * 0.8 + 40.0);
            for front_only in [false, true] {
                if front_only {
                    rasterize_silhouette_closed(&part.mesh, &pose, &k, to_px, w, h, &mut bools);
                } else {
                    rasterize_silhouette(&part.mesh, &pose, &k, to_px, w, h, &mut bools);
                }
                rasterize_silhouette_bits(&part.mesh, &pose, &k, to_px, front_only, &mut bits);
                let set = bools.iter().filter(|&&b| b).count();
                assert!(
                    set > 500 && set < w * h,
                    "view {i}: the part is partly in the target ({set} px)"
                );
                assert_eq!(bits.count(), set, "view {i}");
                assert!(
                    (0..h).all(|y| (0..w).all(|x| bits.get(x, y) == bools[y * w + x])),
                    "view {i}: same pixels"
                );
                assert_eq!(BitMask::from_bools(&bools, w, h), bits);
            }
        }
        // IoU agrees with the bool images' and is 1 for a mask with itself.
        let other: Vec<bool> = (0..w * h).map(|i| (i % w) < 70).collect();
        let ob = BitMask::from_bools(&other, w, h);
        assert!((bits.iou(&ob) - iou(&bools, &other)).abs() < 1e-12);
        assert_eq!(bits.iou(&bits), 1.0);
    }

    #[test]
    fn the_outline_fill_is_the_silhouette_of_the_front_faces() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let part = crate::assets::PartModel::load(&root.join("sim/parts/brass_bushing/part.yaml"))
            .expect("part");
        let outline = OutlineModel::new(&part.mesh).expect("the part is closed");
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let (w, h) = (128, 128);
        let (mut bools, mut bits, mut crossings) =
            (vec![false; w * h], BitMask::new(w, h), Vec::new());
        let mut rng = crate::math::stage_rng(3, "outline test", 0);
        use rand::Rng;
        for i in 0..40 {
            let rot = UnitQuaternion::from_euler_angles(
                rng.random_range(-3.1..3.1),
                rng.random_range(-1.5..1.5),
                rng.random_range(-3.1..3.1),
            );
            let pose = Isometry3::from_parts(
                Translation3::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    rng.random_range(0.12..0.3),
                ),
                rot,
            );
            // A crop around the part, sometimes cutting it.
            let c = k
                .project(&(pose * Point3::new(0.0, 0.0, 0.012)))
                .expect("in front");
            let (ox, oy, s) = (
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(0.6..1.6),
            );
            let to_px = |u: f64, v: f64| ((u - c.0) * s + 64.0 + ox, (v - c.1) * s + 64.0 + oy);
            rasterize_silhouette_closed(&part.mesh, &pose, &k, to_px, w, h, &mut bools);
            outline
                .rasterize(&pose, &k, to_px, &mut bits, &mut crossings)
                .expect("the part is in front of the camera");
            let set = bools.iter().filter(|&&b| b).count();
            let differ = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .filter(|&(x, y)| bits.get(x, y) != bools[y * w + x])
                .count();
            assert!(set > 300, "view {i}: part in the crop ({set} px)");
            // Pixel centres exactly on an edge or a vertex row may fall either way: a few at most.
            assert!(
                differ <= 2 + set / 1000,
                "view {i}: {differ} of {set} pixels differ"
            );
        }
        // An open mesh has no outline model.
        let mut open = part.mesh.clone();
        open.triangles.pop();
        assert!(OutlineModel::new(&open).is_none());
    }
}
