//! Silhouette refinement: a monocular keypoint pose is least certain along the viewing ray
//! (and in tilt) while the segmentation is sharp, so the pose is slid along its ray to the
//! segmented area and then searched locally for the best overlap of the model's silhouette
//! with the segmented part.

use super::data::Crop;
use crate::camera::Intrinsics;
use crate::dataset::geometry::BitMask;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};

/// The mean of the model's vertices (the point the silhouette search turns the part about).
pub(super) fn centroid(mesh: &crate::assets::TriMeshData) -> Point3<f64> {
    Point3::from(
        mesh.vertices
            .iter()
            .fold(Vector3::zeros(), |a, v| a + v.coords)
            / mesh.vertices.len().max(1) as f64,
    )
}

/// The part model whose silhouette refines a pose, prepared once: whether it is closed and
/// outward-facing (then only front faces count), and its outline model when it is (the fast
/// fill the search uses).
pub(super) struct SilhouetteModel {
    pub mesh: crate::assets::TriMeshData,
    /// The mesh's [`centroid`], which the search turns the part about.
    pub centre: Point3<f64>,
    closed: bool,
    outline: Option<crate::dataset::geometry::OutlineModel>,
}

impl SilhouetteModel {
    pub fn new(mesh: crate::assets::TriMeshData) -> Self {
        let closed = mesh.is_closed_outward();
        let outline = if closed {
            crate::dataset::geometry::OutlineModel::new(&mesh)
        } else {
            None
        };
        Self {
            centre: centroid(&mesh),
            mesh,
            closed,
            outline,
        }
    }

    /// The model's silhouette in crop pixels (a pixel is set when its centre is inside).
    /// `crossings` is the outline fill's scratch.
    pub fn draw(
        &self,
        pose: &Isometry3<f64>,
        k: &Intrinsics,
        crop: &Crop,
        out: &mut BitMask,
        crossings: &mut Vec<(i64, f64, i32)>,
    ) {
        let to_crop = |u, v| {
            let p = crop.to_crop(Vector2::new(u, v));
            (p.x, p.y)
        };
        if let Some(outline) = &self.outline
            && outline
                .rasterize(pose, k, to_crop, out, crossings)
                .is_some()
        {
            return;
        }
        crate::dataset::geometry::rasterize_silhouette_bits(
            &self.mesh,
            pose,
            k,
            to_crop,
            self.closed,
            out,
        );
    }
}

/// `f(0)`, …, `f(n − 1)` in that order, the second half on another thread when the machine has
/// more than one core: the results do not depend on how the work was shared.
pub(super) fn on_two_cores<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n < 2 || !std::thread::available_parallelism().is_ok_and(|c| c.get() > 1) {
        return (0..n).map(f).collect();
    }
    let split = n / 2;
    std::thread::scope(|scope| {
        let second = scope.spawn(|| (split..n).map(&f).collect::<Vec<_>>());
        let mut first: Vec<T> = (0..split).map(&f).collect();
        // A panic on the other thread is a bug; it surfaces here.
        first.extend(
            second
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e)),
        );
        first
    })
}

/// The silhouette fit: a local search from `start`, and when its score stays below
/// [`RESTART_BELOW`] — the search may have started in the wrong basin, usually the tilt —
/// four more from the result tilted ±12° about the camera's x and y axes (two of them on a
/// second core); the best of all. `hidden_weight` as in [`overlap_score`].
pub(super) fn fit_silhouette(
    model: &SilhouetteModel,
    start: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    hidden_weight: f64,
) -> (Isometry3<f64>, f64) {
    let (pose, score) = search_silhouette(model, start, k, crop, seg, 150, hidden_weight);
    if score >= RESTART_BELOW {
        return (pose, score);
    }
    let c = pose * model.centre;
    let restart = |axis: Vector3<f64>| {
        let r = UnitQuaternion::from_scaled_axis(axis * 12f64.to_radians());
        let t = r * (pose.translation.vector - c.coords) + c.coords;
        let from = Isometry3::from_parts(Translation3::from(t), r * pose.rotation);
        search_silhouette(model, &from, k, crop, seg, 60, hidden_weight)
    };
    let axes = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()];
    let candidates = on_two_cores(axes.len(), |i| restart(axes[i]));
    candidates.into_iter().fold(
        (pose, score),
        |best, cand| if cand.1 > best.1 { cand } else { best },
    )
}

/// A silhouette fit's result: the pose, whether the part was taken as partly hidden (the
/// weighted fit of [`occlusion_aware_fit`]), and its score: the plain IoU in full view, the
/// weighted overlap ([`HIDDEN_WEIGHT`]) when hidden.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fitted {
    pub pose: Isometry3<f64>,
    pub hidden: bool,
    pub score: f64,
}

/// The silhouette fit of a pose: on plain IoU, which is unbiased for a part in full view, and
/// when that fit's IoU stays below [`PLAIN_FIT_ACCEPT`] — the part is likely partly hidden,
/// and plain IoU shrinks its outline onto the visible remainder — the occlusion-aware fit
/// ([`HIDDEN_WEIGHT`]) instead: from `start`, and with `depth` also from `start` slid along
/// its ray to the keypoints' depth ([`KeypointDepth`]), the better weighted score of the two.
pub(super) fn occlusion_aware_fit(
    model: &SilhouetteModel,
    start: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    depth: Option<&KeypointDepth>,
) -> Fitted {
    let (plain, iou) = fit_silhouette(model, start, k, crop, seg, 1.0);
    if iou >= PLAIN_FIT_ACCEPT {
        return Fitted {
            pose: plain,
            hidden: false,
            score: iou,
        };
    }
    let fit = |from: &Isometry3<f64>| fit_silhouette(model, from, k, crop, seg, HIDDEN_WEIGHT);
    let (mut pose, mut score) = fit(start);
    if let Some(depth) = depth {
        let (p, s) = fit(&depth.slid_to(start));
        if s > score {
            (pose, score) = (p, s);
        }
    }
    Fitted {
        pose,
        hidden: true,
        score,
    }
}

/// Where the keypoints put the part along the viewing ray: a second start for the fit of a
/// partly hidden part. The start from a keypoint pose is slid along its ray until the
/// silhouette has the segmented area ([`super::hypotheses::Refinement`]), which for a hidden
/// part is the visible remainder's: too far (the nut's hidden views were placed 30 mm to 1 m
/// too far while their voted keypoints were within a few pixels), and the local search does
/// not come back from there. PnP on the keypoints, which the network votes for hidden ones
/// too, does not depend on what is seen. Tried as a penalty on the weighted score instead
/// (the depth error's square, by the hypotheses' spread or fixed): the bracket, whose flat
/// outline gives a better depth than its keypoints, lost 1–3 points (BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct KeypointDepth {
    /// The model point whose depth is kept: the model's centroid, on the axis of a symmetric
    /// part, so that a turn about the axis does not move it.
    pub centre: Point3<f64>,
    /// Its camera-frame depth per the keypoints (m).
    pub z: f64,
}

impl KeypointDepth {
    /// The median over the keypoint hypotheses `poses` of the depth of `model`'s centroid (a
    /// keypoint voted far off moves some of them, not the median); None without a pose in
    /// front of the camera.
    pub fn of(model: &SilhouetteModel, poses: &[Isometry3<f64>]) -> Option<Self> {
        let centre = model.centre;
        let mut z: Vec<f64> = poses.iter().map(|p| (p * centre).z).collect();
        z.sort_by(f64::total_cmp);
        let mid = *z.get(z.len() / 2)?;
        (mid > 0.0).then_some(Self { centre, z: mid })
    }

    /// `pose` slid along the viewing ray through its centre to the keypoints' depth.
    pub fn slid_to(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        let at = pose * self.centre;
        if at.z <= 0.0 {
            return *pose;
        }
        let moved = at.coords * (self.z / at.z);
        Isometry3::from_parts(
            Translation3::from(pose.translation.vector + moved - at.coords),
            pose.rotation,
        )
    }
}

/// The turn about the axis of an n-fold symmetric part, within one sector of 2π/n, whose
/// silhouette overlaps the segmentation best (plain IoU), for a pose from keypoints labelled
/// as a turned part's (`turned`): `pose` turned by it. [`TURN_STEPS`] turns, spaced evenly;
/// the local search that follows refines between them. `pose` itself when `turned`'s axis is
/// not a direction (model.json is checked for that when loaded).
pub(super) fn best_turn(
    model: &SilhouetteModel,
    pose: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    turned: &super::model::TurnedLabels,
) -> Isometry3<f64> {
    let Some(axis) = turned.unit_axis() else {
        return *pose;
    };
    let sector = std::f64::consts::TAU / turned.order.max(1) as f64;
    let mut scorer = Scorer::new(model, k, crop, seg);
    let (mut best, mut best_score) = (*pose, f64::NEG_INFINITY);
    for j in 0..TURN_STEPS {
        let turn = sector * (j as f64 / TURN_STEPS as f64 - 0.5);
        let cand = pose * UnitQuaternion::from_axis_angle(&axis, turn);
        let s = scorer.score(&cand, 1.0);
        if s > best_score {
            (best, best_score) = (cand, s);
        }
    }
    best
}

/// The plain IoU of the model's silhouette at `pose` with the segmentation `seg` (crop
/// pixels): what ranks refined poses against each other.
pub(super) fn plain_iou(
    model: &SilhouetteModel,
    pose: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
) -> f64 {
    Scorer::new(model, k, crop, seg).score(pose, 1.0)
}

/// Turns tried across one sector by [`best_turn`] (2.5° apart for a 6-fold part).
const TURN_STEPS: usize = 24;

/// The IoU above which the plain fit is kept (see [`occlusion_aware_fit`]). On the three
/// reference parts' held-out splits (BENCHMARKS.md) plain-then-weighted placed 95 / 78 / 66 %
/// within ADD-S where the weighted fit alone placed 92 / 65 / 53 % (bushing, bracket, nut);
/// 0.85 and 0.95 placed within three images of 0.9.
const PLAIN_FIT_ACCEPT: f64 = 0.9;

/// How much a model-silhouette pixel outside the segmentation counts against a pose,
/// relative to a segmented pixel outside the silhouette. Less than one: the part may be partly
/// hidden (by a box beside it, the tray's wall), and a hidden part's model rightly covers pixels
/// the network did not segment, while segmented pixels the model misses are errors whatever
/// hides what. With 1 (plain IoU) the search shrinks an occluded part's silhouette onto its
/// visible remainder, placing it centimetres too far; 0.5 fixed most of those on a dataset
/// rendered only for choosing it (BENCHMARKS.md).
pub(super) const HIDDEN_WEIGHT: f64 = 0.5;

/// Below this overlap score the silhouette search restarts from tilted poses.
const RESTART_BELOW: f64 = 0.95;

/// The silhouette search's objective: the overlap `inter` of the model silhouette (`sil`
/// pixels) with the segmentation (`seg` pixels), over their union with the silhouette's excess
/// weighted by `hidden_weight` ([`HIDDEN_WEIGHT`]; 1 is plain IoU). 1 for a perfect fit.
fn overlap_score(inter: f64, sil: f64, seg: f64, hidden_weight: f64) -> f64 {
    let den = inter + hidden_weight * (sil - inter) + (seg - inter);
    if den <= 0.0 { 0.0 } else { inter / den }
}

/// The [`overlap_score`] of the model's silhouette at any pose with one segmentation, in crop
/// pixels, with the buffers the drawing reuses.
struct Scorer<'a> {
    model: &'a SilhouetteModel,
    k: &'a Intrinsics,
    crop: &'a Crop,
    seg: &'a BitMask,
    seg_count: f64,
    buf: BitMask,
    crossings: Vec<(i64, f64, i32)>,
}

impl<'a> Scorer<'a> {
    fn new(
        model: &'a SilhouetteModel,
        k: &'a Intrinsics,
        crop: &'a Crop,
        seg: &'a BitMask,
    ) -> Self {
        Self {
            model,
            k,
            crop,
            seg,
            seg_count: seg.count() as f64,
            buf: BitMask::new(seg.width, seg.height),
            crossings: Vec::new(),
        }
    }

    /// The score of the silhouette at `pose`; `hidden_weight` as in [`overlap_score`].
    fn score(&mut self, pose: &Isometry3<f64>, hidden_weight: f64) -> f64 {
        self.model
            .draw(pose, self.k, self.crop, &mut self.buf, &mut self.crossings);
        let (inter, _) = self.buf.overlap(self.seg);
        overlap_score(
            inter as f64,
            self.buf.count() as f64,
            self.seg_count,
            hidden_weight,
        )
    }
}

/// Local search (coordinate descent with shrinking steps) of the pose's 6 parameters — the
/// translation in the camera frame and small rotations about the camera axes through the part —
/// for the best [`overlap_score`] of the model's silhouette with the segmentation `seg`, in crop
/// pixels, from `start`, for at most `max_evals` evaluations; `hidden_weight` as in
/// [`overlap_score`].
#[allow(clippy::too_many_arguments)]
fn search_silhouette(
    model: &SilhouetteModel,
    start: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    max_evals: usize,
    hidden_weight: f64,
) -> (Isometry3<f64>, f64) {
    let mut scorer = Scorer::new(model, k, crop, seg);
    let mut score = |p: &Isometry3<f64>| scorer.score(p, hidden_weight);
    let centre = model.centre.coords;
    let apply = |p: &Isometry3<f64>, d: &[f64; 6]| -> Isometry3<f64> {
        let c = p * Point3::from(centre);
        let r = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]));
        let rot = r * p.rotation;
        // Rotate about the part's centre, then translate.
        let t = r * (p.translation.vector - c.coords) + c.coords + Vector3::new(d[0], d[1], d[2]);
        Isometry3::from_parts(Translation3::from(t), rot)
    };
    let z = start.translation.vector.z.max(1e-3);
    let px = z * crop.sx / k.fx; // one crop pixel at the part's depth, in metres
    let mut steps = [px, px, 0.01 * z, 0.03, 0.03, 0.03];
    let mut best = *start;
    let mut best_score = score(&best);
    let mut evals = 0;
    for _round in 0..5 {
        let mut improved = true;
        while improved && evals < max_evals {
            improved = false;
            for i in 0..6 {
                for sign in [1.0, -1.0] {
                    let mut d = [0.0; 6];
                    d[i] = sign * steps[i];
                    let cand = apply(&best, &d);
                    let s = score(&cand);
                    evals += 1;
                    if s > best_score + 1e-9 {
                        best = cand;
                        best_score = s;
                        improved = true;
                        break;
                    }
                }
            }
        }
        steps.iter_mut().for_each(|s| *s *= 0.5);
    }
    (best, best_score)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box mesh (half extents), the part frame at its bottom centre.
    fn part_box() -> crate::assets::TriMeshData {
        let h = [0.011, 0.008, 0.017];
        let mut mesh = crate::assets::TriMeshData::cuboid(h);
        for v in &mut mesh.vertices {
            v.z += h[2];
        }
        mesh
    }

    /// The model's own silhouette at `truth` in a 128 px crop `side` px wide around the
    /// projection of the part-frame point (0, 0, `centre_z`): the crop and the mask.
    fn true_view(
        model: &SilhouetteModel,
        truth: &Isometry3<f64>,
        k: &Intrinsics,
        centre_z: f64,
        side: f64,
    ) -> (Crop, BitMask) {
        let (u, v) = k
            .project(&(truth * Point3::new(0.0, 0.0, centre_z)))
            .expect("in view");
        let crop = Crop::square(u, v, side, 128);
        let mut seg = BitMask::new(128, 128);
        model.draw(truth, k, &crop, &mut seg, &mut Vec::new());
        (crop, seg)
    }

    fn start_score(
        mesh: &crate::assets::TriMeshData,
        p: &Isometry3<f64>,
        k: &Intrinsics,
        crop: &Crop,
        seg: &BitMask,
    ) -> f64 {
        Scorer::new(&SilhouetteModel::new(mesh.clone()), k, crop, seg).score(p, HIDDEN_WEIGHT)
    }

    #[test]
    fn silhouette_refinement_recovers_depth_from_a_mask_and_improves_tilt() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = part_box();
        assert!(mesh.is_closed_outward());
        let truth = Isometry3::from_parts(
            Translation3::new(0.01, -0.005, 0.22),
            UnitQuaternion::from_euler_angles(2.2, 0.3, 0.4),
        );
        let centre = truth * Point3::new(0.0, 0.0, 0.017);
        let (u, v) = k.project(&centre).expect("in view");
        let crop = Crop::square(u, v, 160.0, 128);
        let mut seg = BitMask::new(128, 128);
        // The target drawn with every triangle; the search fills the outline.
        let to_crop = |u, v| {
            let p = crop.to_crop(Vector2::new(u, v));
            (p.x, p.y)
        };
        crate::dataset::geometry::rasterize_silhouette_bits(
            &mesh, &truth, &k, to_crop, false, &mut seg,
        );
        assert!(seg.count() > 1000, "the part covers the crop");
        // 8 % too far and tilted by 4°.
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(4f64.to_radians(), 0.0, 0.0));
        let start = Isometry3::from_parts(
            Translation3::from(truth.translation.vector * 1.08),
            tilt * truth.rotation,
        );
        let model = SilhouetteModel::new(mesh.clone());
        assert!(model.outline.is_some(), "the search uses the outline fill");
        let (refined, score) =
            search_silhouette(&model, &start, &k, &crop, &seg, 300, HIDDEN_WEIGHT);
        let err = |p: &Isometry3<f64>| (p.translation.vector - truth.translation.vector).norm();
        assert!(score > 0.97, "final score {score}");
        assert!(
            err(&refined) < 0.25 * err(&start),
            "translation error {} → {}",
            err(&start),
            err(&refined)
        );
        // The outline constrains depth and position sharply, tilt less so: no worse than the start.
        assert!(
            refined.rotation.angle_to(&truth.rotation) < start.rotation.angle_to(&truth.rotation),
            "rotation error {}°",
            refined.rotation.angle_to(&truth.rotation).to_degrees()
        );
        assert!(score > super::tests::start_score(&mesh, &start, &k, &crop, &seg));
    }

    #[test]
    fn a_partly_hidden_part_is_not_pushed_away_to_fit_its_visible_remainder() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = part_box();
        let truth = Isometry3::from_parts(
            Translation3::new(0.004, 0.002, 0.2),
            UnitQuaternion::from_euler_angles(2.0, 0.4, 0.6),
        );
        let model = SilhouetteModel::new(mesh.clone());
        let (crop, full) = true_view(&model, &truth, &k, 0.017, 150.0);
        // A box in front hides the bottom quarter of the part's rows.
        let rows: Vec<usize> = (0..128)
            .filter(|&y| (0..128).any(|x| full.get(x, y)))
            .collect();
        let cut = rows[0] + (rows.len() as f64 * 0.75) as usize;
        let mut seen = BitMask::new(128, 128);
        for y in rows[0]..cut {
            for x in 0..128 {
                if full.get(x, y) {
                    seen.set(x, y);
                }
            }
        }
        assert!(seen.count() < full.count() * 17 / 20, "a real occlusion");
        // Started 5 % too far (a PnP depth error), the search comes back towards the truth.
        let start = Isometry3::from_parts(
            Translation3::from(truth.translation.vector * 1.05),
            truth.rotation,
        );
        let (found, _) = search_silhouette(&model, &start, &k, &crop, &seen, 300, HIDDEN_WEIGHT);
        let depth_err =
            |p: &Isometry3<f64>| (p.translation.vector.z - truth.translation.vector.z).abs();
        assert!(
            depth_err(&found) < 0.5 * depth_err(&start),
            "depth error {:.1} mm → {:.1} mm",
            depth_err(&start) * 1e3,
            depth_err(&found) * 1e3
        );
        // The same search on plain IoU, which a smaller outline over the visible remainder
        // suits, hardly corrects the depth.
        let (plain, _) = search_silhouette(&model, &start, &k, &crop, &seen, 300, 1.0);
        assert!(
            depth_err(&plain) > 0.8 * depth_err(&start),
            "plain IoU: depth error {:.1} mm → {:.1} mm",
            depth_err(&start) * 1e3,
            depth_err(&plain) * 1e3
        );
        // The fit the estimator uses sees the poor plain fit (IoU 0.85) and falls back to the
        // weighted one, which brings the part back.
        let used = occlusion_aware_fit(&model, &start, &k, &crop, &seen, None);
        let weighted = fit_silhouette(&model, &start, &k, &crop, &seen, HIDDEN_WEIGHT).0;
        assert!(used.hidden);
        let used = used.pose;
        assert_eq!(used, weighted);
        assert!(
            depth_err(&used) < 0.75 * depth_err(&start),
            "occlusion-aware fit: depth error {:.1} mm → {:.1} mm",
            depth_err(&start) * 1e3,
            depth_err(&used) * 1e3
        );
    }

    #[test]
    fn a_hidden_part_started_too_far_is_brought_back_by_the_keypoints_depth() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let model = SilhouetteModel::new(part_box());
        let truth = Isometry3::from_parts(
            Translation3::new(-0.003, 0.004, 0.24),
            UnitQuaternion::from_euler_angles(1.9, -0.3, 0.8),
        );
        let (crop, full) = true_view(&model, &truth, &k, 0.017, 150.0);
        // A post in front, 15 crop pixels wide, hides a band of the part's columns.
        let cols: Vec<usize> = (0..128)
            .filter(|&x| (0..128).any(|y| full.get(x, y)))
            .collect();
        let post = cols[0] + cols.len() * 35 / 100..cols[0] + cols.len() * 35 / 100 + 15;
        let mut seen = BitMask::new(128, 128);
        for y in 0..128 {
            for x in cols[0]..=cols[cols.len() - 1] {
                if full.get(x, y) && !post.contains(&x) {
                    seen.set(x, y);
                }
            }
        }
        // Where an area step to the visible remainder's area would put it: 30 % too far.
        let start = Isometry3::from_parts(
            Translation3::from(truth.translation.vector * 1.3),
            truth.rotation,
        );
        let centre = model.centre;
        let dz = |p: &Isometry3<f64>| ((p * centre).z - (truth * centre).z).abs();
        let alone = occlusion_aware_fit(&model, &start, &k, &crop, &seen, None);
        assert!(alone.hidden, "the plain fit is poor: taken as hidden");
        // The keypoints' depth, 1 % off.
        let depth = KeypointDepth {
            centre,
            z: (truth * centre).z * 1.01,
        };
        assert!(((depth.slid_to(&start) * centre).z - depth.z).abs() < 1e-12);
        let held = occlusion_aware_fit(&model, &start, &k, &crop, &seen, Some(&depth));
        assert!(held.hidden && held.score > alone.score);
        assert!(
            dz(&held.pose) < 4e-3 && dz(&held.pose) < 0.5 * dz(&alone.pose),
            "depth error {:.1} mm alone, {:.1} mm from the keypoints' depth",
            dz(&alone.pose) * 1e3,
            dz(&held.pose) * 1e3
        );
    }

    /// A hexagonal prism (an M12 nut without its bore): 10.4 mm to the corners, 10.8 mm high.
    fn hex_prism() -> crate::assets::TriMeshData {
        let (r, h) = (0.0104, 0.0108);
        let mut vertices = Vec::new();
        for z in [0.0, h] {
            for i in 0..6 {
                let a = std::f64::consts::TAU * i as f64 / 6.0;
                vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
        vertices.push(Point3::new(0.0, 0.0, 0.0));
        vertices.push(Point3::new(0.0, 0.0, h));
        let mut triangles = Vec::new();
        for i in 0..6u32 {
            let j = (i + 1) % 6;
            triangles.extend([
                [13, 6 + i, 6 + j],
                [12, j, i],
                [i, j, 6 + j],
                [i, 6 + j, 6 + i],
            ]);
        }
        crate::assets::TriMeshData {
            vertices,
            triangles,
        }
    }

    #[test]
    fn the_turn_of_a_hex_prism_is_found_from_its_silhouette_within_a_step() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = hex_prism();
        assert!(mesh.is_closed_outward());
        let model = SilhouetteModel::new(mesh);
        let axis = nalgebra::Unit::new_normalize(Vector3::z());
        let sym = crate::assets::Symmetry::Discrete { axis, order: 6 };
        // Seen from 30° to 70° above the part, a keypoint pose that has the turn wrong by up to
        // ±28° (it knows the part only as turned about its axis).
        for (i, (elev, off)) in [(0.55, 17.0), (0.8, -25.0), (1.2, 8.0), (0.7, 28.0)]
            .into_iter()
            .enumerate()
        {
            let truth = Isometry3::from_parts(
                Translation3::new(0.003, -0.002, 0.22),
                UnitQuaternion::from_euler_angles(
                    -std::f64::consts::FRAC_PI_2 - elev,
                    0.0,
                    0.3 * i as f64,
                ),
            );
            let (crop, seg) = true_view(&model, &truth, &k, 0.005, 140.0);
            let start = truth * UnitQuaternion::from_axis_angle(&axis, f64::to_radians(off));
            let six = crate::pose::model::TurnedLabels {
                axis: [0.0, 0.0, 1.0],
                order: 6,
            };
            let found = best_turn(&model, &start, &k, &crop, &seg, &six);
            let err = crate::pose::metrics::rotation_error(&found.rotation, &truth.rotation, &sym);
            assert!(
                err.to_degrees() <= 1.3,
                "elevation {elev} rad, off {off}°: {:.1}°",
                err.to_degrees()
            );
        }
    }

    #[test]
    fn a_part_in_full_view_is_fitted_without_the_occlusion_weights_bias_towards_the_camera() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = part_box();
        let model = SilhouetteModel::new(mesh.clone());
        let (mut used_err, mut weighted_err) = (0.0, 0.0);
        for i in 0..6 {
            let truth = Isometry3::from_parts(
                Translation3::new(0.004, 0.002, 0.2),
                UnitQuaternion::from_euler_angles(2.0 + 0.1 * i as f64, 0.4, 0.6 * i as f64),
            );
            let (crop, seg) = true_view(&model, &truth, &k, 0.017, 150.0);
            // A segmentation one pixel fat all round, as a network's runs at the part's edges.
            let mut fat = seg.clone();
            for y in 1..127 {
                for x in 1..127 {
                    if [(0, 1), (2, 1), (1, 0), (1, 2)]
                        .iter()
                        .any(|&(dx, dy)| seg.get(x + dx - 1, y + dy - 1))
                    {
                        fat.set(x, y);
                    }
                }
            }
            let start = Isometry3::from_parts(
                Translation3::from(truth.translation.vector * 1.03),
                truth.rotation,
            );
            let dz =
                |p: &Isometry3<f64>| (p.translation.vector.z - truth.translation.vector.z).abs();
            used_err += dz(&occlusion_aware_fit(&model, &start, &k, &crop, &fat, None).pose);
            weighted_err += dz(&fit_silhouette(&model, &start, &k, &crop, &fat, HIDDEN_WEIGHT).0);
        }
        assert!(
            used_err < 0.9 * weighted_err,
            "mean depth error {:.2} mm, weighted fit alone {:.2} mm",
            used_err / 6.0 * 1e3,
            weighted_err / 6.0 * 1e3
        );
    }
}
