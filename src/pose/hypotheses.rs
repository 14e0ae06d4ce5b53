//! Several keypoint poses, one segmentation. One keypoint voted a few pixels off tilts the pose
//! that PnP fits to all of them, and the silhouette search that follows is local: from a tilt
//! several degrees wrong it settles where depth makes up for the tilt (a flat bracket 5 % too
//! far at 5°). So the PnP poses of the keypoint subsets that leave one or two keypoints out
//! are ranked by how well their silhouettes overlap the segmentation, the best few are
//! refined beside the all-keypoint pose, and the refined pose that overlaps best wins: the
//! segmentation, sharper than any single keypoint, arbitrates between the keypoints.

use super::data::Crop;
use super::model::TurnedLabels;
use super::pnp::{Correspondence, solve_pnp};
use super::silhouette::{
    Fitted, KeypointDepth, SilhouetteModel, best_turn, occlusion_aware_fit, on_two_cores, plain_iou,
};
use crate::camera::Intrinsics;
use crate::dataset::geometry::BitMask;
use nalgebra::Isometry3;

/// How many voted keypoints a subset keeps at least: with fewer, PnP on the part's nine
/// keypoints of which one or two are dropped is no longer over-determined enough to be
/// trusted as a start.
const MIN_KEPT: usize = 6;

/// A hypothesis turned less than this from one already kept, and moved less than
/// [`SAME_TRANSLATION`], is the same start for the search and is refined once.
const SAME_ROTATION_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The translation part of [`SAME_ROTATION_RAD`]'s test, as a fraction of the depth.
const SAME_TRANSLATION: f64 = 0.0025;

/// How many of the other hypotheses, the best-ranked by their starts' overlap, are refined
/// beside the all-keypoint pose ([`super::infer::PvNetEstimator::hypotheses`]' default).
/// Measured on the 300 unseen views of each part (BENCHMARKS.md, "Keypoint subsets"): 8
/// place 79.7 % of the bracket's within ADD where the fit of the all-keypoint pose alone
/// places 70.3 % and all 45 others 81.7 %; the bushing 93.3 → 95.7 % (16: 96.3 %, all: 96.0 %),
/// for ~22 ms more per image on 2 cores (all: ~100 ms).
pub const REFINED_HYPOTHESES: usize = 8;

/// What refines a keypoint pose against one crop's segmentation.
pub(super) struct Refinement<'a> {
    /// The part model whose silhouette is fitted.
    pub model: &'a SilhouetteModel,
    /// The net's labels of a turned (n-fold) part: the turn is searched first.
    pub turned: Option<&'a TurnedLabels>,
    pub k: &'a Intrinsics,
    pub crop: &'a Crop,
    /// The segmentation in crop pixels.
    pub seg: BitMask,
    /// Search the silhouette's overlap after the area step (else the area step only).
    pub fit: bool,
    /// The keypoints' depth: a second start for a partly hidden part's fit.
    pub depth: Option<KeypointDepth>,
}

impl Refinement<'_> {
    /// Silhouette refinement of one pose: [`Refinement::start`], then (with `fit`) the overlap
    /// search ([`occlusion_aware_fit`]).
    pub fn refine(&self, pose: Isometry3<f64>) -> Isometry3<f64> {
        let pose = self.start(pose);
        if self.fit {
            self.fit_from(&pose).pose
        } else {
            pose
        }
    }

    fn fit_from(&self, start: &Isometry3<f64>) -> Fitted {
        let depth = self.depth.as_ref();
        occlusion_aware_fit(self.model, start, self.k, self.crop, &self.seg, depth)
    }

    /// Where the overlap search starts from a keypoint pose. A monocular keypoint pose is least
    /// certain along the viewing ray (and in tilt), while the segmentation is sharp: the pose
    /// slid along its ray until the model's silhouette has the segmented area (the area scales
    /// as 1/z²), and for a turned part turned to the best overlap ([`best_turn`]).
    fn start(&self, mut pose: Isometry3<f64>) -> Isometry3<f64> {
        let seg_px = self.seg.count() as f64;
        let (mut sil, mut crossings) = (BitMask::new(self.seg.width, self.seg.height), Vec::new());
        for _ in 0..4 {
            self.model
                .draw(&pose, self.k, self.crop, &mut sil, &mut crossings);
            let a = sil.count() as f64;
            if a < 16.0 || seg_px < 16.0 {
                break;
            }
            let s = (a / seg_px).sqrt().clamp(0.7, 1.4);
            pose.translation.vector *= s;
            if (s - 1.0).abs() < 1e-3 {
                break;
            }
        }
        if let Some(turned) = self.turned {
            pose = best_turn(self.model, &pose, self.k, self.crop, &self.seg, turned);
        }
        pose
    }

    fn iou(&self, pose: &Isometry3<f64>) -> f64 {
        plain_iou(self.model, pose, self.k, self.crop, &self.seg)
    }

    /// The refined pose of the hypotheses `hyps` (the all-keypoint PnP pose first) whose
    /// silhouette overlaps the segmentation best ([`pick`]): the first is refined, the others
    /// are ranked by the overlap of their starts ([`Refinement::start`], a drawing or two
    /// each) and the `refined` best of them are refined too. Without the
    /// overlap search only the first is refined: the area step alone cannot rank them. Gating
    /// on the first fit's overlap does not pay: a fit several degrees off overlaps nearly as
    /// well as the right one (at 0.95 the bracket placed 75.7 % instead of 81.7 %).
    pub fn best_of(&self, hyps: &[Isometry3<f64>], refined: usize) -> Option<Isometry3<f64>> {
        if !self.fit || hyps.len() == 1 || refined == 0 {
            return Some(self.refine(*hyps.first()?));
        }
        let first = self.fit_from(&self.start(hyps[0]));
        let mut ranked: Vec<(Isometry3<f64>, f64)> = hyps[1..]
            .iter()
            .map(|p| {
                let s = self.start(*p);
                (s, self.iou(&s))
            })
            .collect();
        // Stable: equal overlaps keep the hypotheses' order.
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
        ranked.truncate(refined);
        let fitted = on_two_cores(ranked.len(), |i| self.fit_from(&ranked[i].0));
        Some(pick(first, fitted).pose)
    }
}

/// The fit to keep of `first` and `others`: of those in full view, the best plain overlap
/// (their score); when every one was taken as partly hidden, the best weighted score (where
/// plain IoU would prefer the outline shrunk onto the visible remainder). The first of equals.
fn pick(first: Fitted, others: Vec<Fitted>) -> Fitted {
    let all_hidden = first.hidden && others.iter().all(|f| f.hidden);
    std::iter::once(first)
        .chain(others)
        .filter(|f| all_hidden || !f.hidden)
        .fold(None, |best: Option<Fitted>, f| match best {
            Some(b) if b.score >= f.score => Some(b),
            _ => Some(f),
        })
        .unwrap_or(first)
}

/// The PnP poses to refine: `all` (the PnP pose of every voted keypoint) first, then those of
/// the subsets of `corr` that leave one keypoint out, then two, while at least [`MIN_KEPT`]
/// remain; a subset whose PnP fails, or whose pose is one already kept, is skipped. In a fixed
/// order: the estimate does not depend on how the work is shared.
pub(super) fn keypoint_hypotheses(
    all: Isometry3<f64>,
    corr: &[Correspondence],
    k: &Intrinsics,
) -> Vec<Isometry3<f64>> {
    let n = corr.len();
    let mut drops: Vec<Vec<usize>> = Vec::new();
    if n > MIN_KEPT {
        drops.extend((0..n).map(|a| vec![a]));
    }
    if n > MIN_KEPT + 1 {
        drops.extend((0..n).flat_map(|a| (a + 1..n).map(move |b| vec![a, b])));
    }
    let solved = on_two_cores(drops.len(), |i| {
        let subset: Vec<Correspondence> = corr
            .iter()
            .enumerate()
            .filter(|(j, _)| !drops[i].contains(j))
            .map(|(_, c)| *c)
            .collect();
        solve_pnp(&subset, k).ok().map(|s| s.pose)
    });
    let mut kept = vec![all];
    for pose in solved.into_iter().flatten() {
        let same = |p: &Isometry3<f64>| {
            p.rotation.angle_to(&pose.rotation) < SAME_ROTATION_RAD
                && (p.translation.vector - pose.translation.vector).norm()
                    < SAME_TRANSLATION * p.translation.vector.z.abs()
        };
        if !kept.iter().any(same) {
            kept.push(pose);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion, Vector2};

    /// A closed box (half extents 11 × 8 × 17 mm, the frame at its bottom centre), its nine
    /// keypoints (eight corners and the centre), the camera and a pose of it 0.22 m away.
    fn scene() -> (
        crate::assets::TriMeshData,
        Vec<Point3<f64>>,
        Intrinsics,
        Isometry3<f64>,
    ) {
        let h = [0.011, 0.008, 0.017];
        let mut mesh = crate::assets::TriMeshData::cuboid(h);
        for v in &mut mesh.vertices {
            v.z += h[2];
        }
        let mut kps: Vec<Point3<f64>> = (0..8)
            .map(|c| {
                let s = |bit: usize| if c >> bit & 1 == 1 { 1.0 } else { -1.0 };
                Point3::new(s(0) * h[0], s(1) * h[1], h[2] + s(2) * h[2])
            })
            .collect();
        kps.push(Point3::new(0.0, 0.0, h[2]));
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let truth = Isometry3::from_parts(
            Translation3::new(0.01, -0.005, 0.22),
            UnitQuaternion::from_euler_angles(2.2, 0.3, 0.4),
        );
        (mesh, kps, k, truth)
    }

    /// The keypoints' correspondences at `truth`, keypoint `moved` shifted by `shift` px.
    fn correspondences(
        kps: &[Point3<f64>],
        k: &Intrinsics,
        truth: &Isometry3<f64>,
        moved: usize,
        shift: Vector2<f64>,
    ) -> Vec<Correspondence> {
        kps.iter()
            .enumerate()
            .map(|(i, m)| {
                let (u, v) = k.project(&(truth * m)).expect("in view");
                let off = if i == moved { shift } else { Vector2::zeros() };
                Correspondence {
                    model: *m,
                    pixel: Vector2::new(u, v) + off,
                    covariance: None,
                }
            })
            .collect()
    }

    fn errors(p: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
        (
            (p.translation.vector - truth.translation.vector).norm(),
            p.rotation.angle_to(&truth.rotation).to_degrees(),
        )
    }

    #[test]
    fn a_fit_in_full_view_beats_hidden_ones_and_hidden_ones_are_ranked_by_their_own_score() {
        let at = |x: f64| Isometry3::translation(x, 0.0, 0.2);
        let fit = |x, hidden, score| Fitted {
            pose: at(x),
            hidden,
            score,
        };
        let full = fit(1.0, false, 0.91);
        let picked = pick(fit(0.0, true, 0.95), vec![full, fit(3.0, true, 0.97)]);
        assert_eq!(picked, full, "in full view first");
        let hidden = [
            fit(0.0, true, 0.6),
            fit(2.0, true, 0.88),
            fit(3.0, true, 0.7),
        ];
        let picked = pick(hidden[0], hidden[1..].to_vec());
        assert_eq!(picked, hidden[1], "the best weighted score");
        let tie = pick(hidden[1], vec![fit(4.0, true, 0.88)]);
        assert_eq!(tie, hidden[1], "the first of equals");
    }

    #[test]
    fn exact_keypoints_give_one_hypothesis_and_a_wrong_one_is_left_out_by_some() {
        let (_, kps, k, truth) = scene();
        let exact = correspondences(&kps, &k, &truth, 0, Vector2::zeros());
        let all = solve_pnp(&exact, &k).expect("pnp").pose;
        assert_eq!(
            keypoint_hypotheses(all, &exact, &k).len(),
            1,
            "all the same"
        );
        // A corner voted 25 px off: PnP on all nine is tilted; a subset without it is right.
        let off = correspondences(&kps, &k, &truth, 3, Vector2::new(25.0, -10.0));
        let all = solve_pnp(&off, &k).expect("pnp").pose;
        let hyps = keypoint_hypotheses(all, &off, &k);
        assert_eq!(hyps[0], all, "the all-keypoint pose comes first");
        assert!(hyps.len() > 1 && hyps.len() <= 1 + 9 + 36);
        let (t0, r0) = errors(&all, &truth);
        let (t, r) = hyps
            .iter()
            .map(|p| errors(p, &truth))
            .fold((f64::MAX, f64::MAX), |a, e| if e.0 < a.0 { e } else { a });
        assert!(
            t0 > 2e-3 || r0 > 2.0,
            "the off keypoint matters: {t0} m, {r0}°"
        );
        assert!(
            t < 1e-4 && r < 0.1,
            "a subset without it is exact: {t} m, {r}°"
        );
    }

    #[test]
    fn the_best_silhouette_among_the_hypotheses_beats_refining_the_all_keypoint_pose() {
        let (mesh, kps, k, truth) = scene();
        let model = SilhouetteModel::new(mesh);
        let (u, v) = k
            .project(&(truth * Point3::new(0.0, 0.0, 0.017)))
            .expect("in view");
        let crop = Crop::square(u, v, 160.0, 128);
        let mut seg = BitMask::new(128, 128);
        model.draw(&truth, &k, &crop, &mut seg, &mut Vec::new());
        let r = Refinement {
            model: &model,
            turned: None,
            k: &k,
            crop: &crop,
            seg,
            fit: true,
            depth: None,
        };
        let off = correspondences(&kps, &k, &truth, 3, Vector2::new(25.0, -10.0));
        let all = solve_pnp(&off, &k).expect("pnp").pose;
        let one = r.refine(all);
        let best = r
            .best_of(&keypoint_hypotheses(all, &off, &k), REFINED_HYPOTHESES)
            .expect("a pose");
        let iou = |p: &Isometry3<f64>| plain_iou(&model, p, &k, &crop, &r.seg);
        assert!(iou(&best) >= iou(&one), "{} < {}", iou(&best), iou(&one));
        let (t1, r1) = errors(&one, &truth);
        let (t, rot) = errors(&best, &truth);
        assert!(
            t < 1e-3 && rot < 1.5,
            "best of the hypotheses: {t} m, {rot}°"
        );
        assert!(
            t <= t1 && rot <= r1,
            "{t} m, {rot}° against one fit's {t1} m, {r1}°"
        );
        // Without the overlap search only the first is refined (the area step cannot rank).
        let area_only = Refinement { fit: false, ..r };
        assert_eq!(
            area_only.best_of(&[all, truth], REFINED_HYPOTHESES),
            Some(area_only.refine(all))
        );
    }
}
