//! `simrig eval`: pose metrics of the trained net on the held-out split of its dataset: ADD
//! (< 10 % of the diameter), ADD-S, 2D projection (< 5 px), 5 cm 5°, mask IoU, and the time
//! per stage. A table on the terminal and `eval.json` beside the model (`eval/<dataset>.json`
//! for another dataset).

use super::error::StageError;
use super::progress::progress_bar;
use crate::artefact::Artefacts;
use crate::assets::Symmetry;
use crate::pose::data::PoseDataset;
use crate::pose::metrics::{
    ADD_THRESHOLD, add, add_s, mask_iou, model_points, proj_2d, rotation_error,
};
use crate::pose::{PoseEstimator, PvNetEstimator};
use crate::record::AtomicFile;
use crate::scenario::Scenario;
use serde::Serialize;
use std::path::PathBuf;

/// Options of the eval stage.
#[derive(Debug, Clone, Default)]
pub struct EvalOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// Model folder (overrides the scenario).
    pub model: Option<PathBuf>,
    /// Dataset folder (default: the one the model was trained on).
    pub dataset: Option<PathBuf>,
    /// Evaluate at most this many held-out images.
    pub limit: Option<usize>,
    /// Every image of the dataset, not only the model's held-out split (for a dataset the
    /// model was not trained on).
    pub all_images: bool,
    /// Progress bar.
    pub progress: bool,
}

/// Aggregated metrics.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EvalSummary {
    /// Images evaluated.
    pub images: usize,
    /// Images where the part was not found.
    pub not_found: usize,
    /// ADD < 10 % of the diameter.
    pub add_accuracy: f64,
    /// ADD-S < 10 % of the diameter.
    pub add_s_accuracy: f64,
    /// ADD(-S) < 10 % of the diameter, the convention of PVNet's and BOP's tables: ADD-S for
    /// a part with a symmetry, ADD for one without.
    pub add_or_add_s_accuracy: f64,
    /// The two-sided 95 % Wilson interval of `add_or_add_s_accuracy` over this many images:
    /// what the rate could be, so that a point or two is not read as a change.
    pub add_or_add_s_ci95: [f64; 2],
    /// The same interval for `add_s_accuracy`.
    pub add_s_ci95: [f64; 2],
    /// Mean 2D projection error < 5 px.
    pub proj_2d_accuracy: f64,
    /// Translation < 5 cm and rotation (modulo symmetry) < 5°.
    pub cm5_deg5_accuracy: f64,
    /// Mean mask IoU.
    pub mean_mask_iou: f64,
    /// Median translation error (mm).
    pub median_translation_mm: f64,
    /// Median rotation error modulo symmetry (deg).
    pub median_rotation_deg: f64,
    /// Median 2D projection error (px).
    pub median_proj_2d_px: f64,
    /// Median signed depth error (mm; positive: too far).
    pub median_depth_error_mm: f64,
    /// Median over the images of their voted keypoints' median distance from where the net
    /// was taught to vote them (px): the vector field's quality before PnP and the
    /// silhouette fit.
    pub median_keypoint_px: f64,
    /// The model's diameter (m).
    pub diameter: f64,
    /// Mean time per image (ms): network, voting, PnP.
    pub mean_network_ms: f64,
    /// Voting.
    pub mean_voting_ms: f64,
    /// PnP.
    pub mean_pnp_ms: f64,
}

/// One image's metrics.
#[derive(Debug, Clone, Serialize)]
pub struct EvalItem {
    /// Sample index.
    pub index: usize,
    /// Found.
    pub found: bool,
    /// ADD (m).
    pub add: f64,
    /// ADD-S (m).
    pub add_s: f64,
    /// 2D projection error (px).
    pub proj_2d: f64,
    /// Translation error (m).
    pub translation: f64,
    /// Rotation error modulo symmetry (rad).
    pub rotation: f64,
    /// Mask IoU.
    pub mask_iou: f64,
    /// Signed error along the camera's optical axis (m; positive: estimated too far).
    pub depth_error: f64,
    /// The camera's elevation above the part's base plane, from the label (degrees; 90: looking
    /// down the part's axis).
    pub elevation_deg: f64,
    /// The median distance of the voted keypoints from the label's (px; infinite when the part
    /// was not found or no keypoint was voted).
    pub keypoint_px: f64,
    /// The part has a symmetry: its ADD(-S) is ADD-S, else ADD.
    pub symmetric: bool,
}

/// The camera's elevation above the part's xy plane for the true pose `camera_from_part`
/// (degrees).
pub fn elevation_deg(camera_from_part: &nalgebra::Isometry3<f64>) -> f64 {
    let eye = camera_from_part.inverse().translation.vector;
    eye.z.atan2(eye.x.hypot(eye.y)).to_degrees()
}

/// What evaluation produced.
#[derive(Debug, Clone)]
pub struct EvalOutcome {
    /// `eval.json`.
    pub path: PathBuf,
    /// Summary.
    pub summary: EvalSummary,
    /// Per image.
    pub items: Vec<EvalItem>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the eval stage.
pub fn eval(scenario: &Scenario, opts: &EvalOptions) -> Result<EvalOutcome, StageError> {
    let artefacts = Artefacts::new(scenario, &opts.recordings_root);
    let mdir = opts
        .model
        .clone()
        .unwrap_or_else(|| artefacts.model().to_path_buf());
    let device = crate::pose::infer::pick_device();
    let mut est = PvNetEstimator::load_for_inference(&mdir, device)?;
    est.hypotheses = scenario.pose_hypotheses();
    tracing::info!(
        "evaluating on {}, {} inference",
        crate::pose::infer::device_name(device),
        est.precision().name()
    );
    let ds_dir = opts.dataset.clone().unwrap_or_else(|| {
        if est.info.dataset.dir.is_dir() {
            est.info.dataset.dir.clone()
        } else {
            artefacts.dataset().to_path_buf()
        }
    });
    let ds = super::progress::load_dataset(&ds_dir, None, opts.progress)?;
    let part = crate::world::scenario_part(scenario)?;
    let (idx, unseen) = in_view(&ds, eval_indices(opts, &est, &ds, &mdir, &ds_dir)?, &ds_dir);
    let pts = model_points(&ds.model, 500);
    let bar = progress_bar(idx.len() as u64, "evaluating", opts.progress);
    let mut items = Vec::new();
    let mut times = Vec::new();
    for &i in &idx {
        let (item, t) = score_image(&mut est, &ds, i, &pts, &part.symmetry)?;
        items.push(item);
        times.extend(t);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = summarise(&items, &times, ds.model.diameter());
    let json = serde_json::json!({
        "model": mdir, "dataset": ds_dir, "device": crate::pose::infer::device_name(device), "precision": est.precision().name(), "symmetry": match part.symmetry { Symmetry::None => "none", Symmetry::Continuous { .. } => "continuous", Symmetry::Discrete { .. } => "discrete" },
        "summary": summary, "not_in_view": unseen, "mixed_into_training": mixed_into_training(&est, &ds_dir), "images": items.iter().map(|i| serde_json::json!({"index": i.index, "found": i.found, "add_m": finite(i.add), "add_s_m": finite(i.add_s), "proj_2d_px": finite(i.proj_2d), "translation_m": finite(i.translation), "rotation_rad": i.rotation, "mask_iou": i.mask_iou, "depth_error_m": finite(i.depth_error), "elevation_deg": i.elevation_deg, "keypoint_px": finite(i.keypoint_px)})).collect::<Vec<_>>(),
    });
    // The model's own dataset (its held-out split, or all of it): eval.json; another one:
    // eval/<name>.json, which leaves the held-out figures in place.
    let own = est.info.dataset.dir.canonicalize().ok();
    let path = match &opts.dataset {
        Some(d) if d.canonicalize().ok() != own => Artefacts::eval_on(&mdir, d),
        _ => Artefacts::eval_of(&mdir),
    };
    let io = |cause| StageError::Io {
        path: path.clone(),
        cause,
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| io(std::io::Error::other(e)))?;
    AtomicFile::write_all(&path, text.as_bytes()).map_err(io)?;
    Ok(EvalOutcome {
        path,
        summary,
        items,
    })
}

/// Of the images `idx` of `ds` (at `dir`), those whose mask shows the part, and those left out
/// because it shows none of it: a target must be seen to be scored (BOP scores only targets
/// with at least a tenth of their outline visible). A distractor box can hide the part from a
/// low view (one of the nut's 300 unseen views), a path tracer's scene put a box around the
/// camera.
pub(super) fn in_view(
    ds: &PoseDataset,
    idx: Vec<usize>,
    dir: &std::path::Path,
) -> (Vec<usize>, Vec<usize>) {
    let (seen, unseen): (Vec<usize>, Vec<usize>) = idx
        .into_iter()
        .partition(|&i| ds.samples.get(i).is_none_or(|s| s.bbox.is_some()));
    if !unseen.is_empty() {
        tracing::warn!(
            "{}: {} image(s) left out, their masks show none of the part: {unseen:?}",
            dir.display(),
            unseen.len()
        );
    }
    (seen, unseen)
}

/// Whether the dataset at `dir` is one the model's training mixed in (the same folder, or the
/// same content elsewhere): its figures are then not on images the net never saw, and a
/// warning line says so.
pub(super) fn mixed_into_training(est: &PvNetEstimator, dir: &std::path::Path) -> bool {
    let mixed = &est.info.mixed_in;
    if mixed.is_empty() {
        return false;
    }
    let here = dir.canonicalize().ok();
    let sha = crate::artefact::dataset_content_sha(dir);
    let hit = mixed.iter().any(|m| {
        (here.is_some() && m.dir.canonicalize().ok() == here)
            || (!sha.is_empty() && m.manifest_sha256 == sha)
    });
    if hit {
        tracing::warn!(
            "{}: this net was trained on these images (training.mix_in): its figures on them \
             are training figures, not a gap",
            dir.display()
        );
    }
    hit
}

/// The images to evaluate: the model's held-out split (or every image), at most `limit`.
fn eval_indices(
    opts: &EvalOptions,
    est: &PvNetEstimator,
    ds: &PoseDataset,
    mdir: &std::path::Path,
    ds_dir: &std::path::Path,
) -> Result<Vec<usize>, StageError> {
    let candidates: Vec<usize> = if opts.all_images {
        (0..ds.samples.len()).collect()
    } else {
        est.info.val_indices.clone()
    };
    if let Some(&i) = candidates.iter().find(|&&i| i >= ds.samples.len()) {
        return Err(StageError::Pose(crate::pose::PoseError::BadFile {
            path: mdir.join(crate::pose::infer::MODEL_JSON),
            message: format!(
                "val_indices names image {i}, but the dataset {} has {} images: \
                 is this the dataset the model was trained on?",
                ds_dir.display(),
                ds.samples.len()
            ),
        }));
    }
    Ok(candidates
        .into_iter()
        .take(opts.limit.unwrap_or(usize::MAX))
        .collect())
}

/// The metrics of the estimate on image `i` (a part not found scores the worst), and the
/// estimate's stage times.
pub(super) fn score_image(
    est: &mut PvNetEstimator,
    ds: &PoseDataset,
    i: usize,
    pts: &[nalgebra::Point3<f64>],
    symmetry: &Symmetry,
) -> Result<(EvalItem, Option<crate::pose::StageTimes>), StageError> {
    let s = &ds.samples[i];
    let img = ds.image(i);
    let symmetric = !matches!(symmetry, Symmetry::None);
    match est.estimate(&img, &ds.k) {
        Ok(mut e) => {
            // Compared in the symmetry's canonical frame, the estimate's and the label's: a
            // turn about the axis of a turned part is not an error (ADD-S ignores it anyway).
            // simrig's labels are canonical already; another tool's (a path tracer's, a
            // labelling tool's) need not be.
            let canonical = |p: &nalgebra::Isometry3<f64>| {
                crate::dataset::sampling::canonical_label(p, symmetry)
            };
            let gt = canonical(&s.pose);
            // The net's keypoints are labelled at the canonical pose (then turned, for an
            // n-fold part): measured against the truth's, not another tool's turn of it.
            let keypoint_px = keypoint_error(&est.info, &e, &gt, &ds.k);
            e.pose = canonical(&e.pose);
            let item = EvalItem {
                index: i,
                found: true,
                add: add(pts, &e.pose, &gt),
                add_s: add_s(pts, &e.pose, &gt),
                proj_2d: proj_2d(pts, &e.pose, &gt, &ds.k),
                translation: (e.pose.translation.vector - gt.translation.vector).norm(),
                rotation: rotation_error(&e.pose.rotation, &gt.rotation, symmetry),
                mask_iou: mask_iou(&e.mask, &s.mask),
                depth_error: e.pose.translation.vector.z - gt.translation.vector.z,
                elevation_deg: elevation_deg(&gt),
                keypoint_px,
                symmetric,
            };
            Ok((item, Some(e.times)))
        }
        Err(crate::pose::PoseError::NotFound(_)) => {
            let item = EvalItem {
                index: i,
                found: false,
                add: f64::INFINITY,
                add_s: f64::INFINITY,
                proj_2d: f64::INFINITY,
                translation: f64::INFINITY,
                rotation: std::f64::consts::PI,
                mask_iou: 0.0,
                depth_error: f64::NAN,
                elevation_deg: elevation_deg(&s.pose),
                keypoint_px: f64::INFINITY,
                symmetric,
            };
            Ok((item, None))
        }
        Err(e) => Err(e.into()),
    }
}

/// The median distance (px) of the voted keypoints of `e` from where the net was taught to vote
/// them for the true pose `camera_from_part` (infinite when none was voted).
fn keypoint_error(
    info: &crate::pose::ModelInfo,
    e: &crate::pose::Estimate,
    camera_from_part: &nalgebra::Isometry3<f64>,
    k: &crate::camera::Intrinsics,
) -> f64 {
    let truth = crate::pose::data::project(
        k,
        &info.label_pose(camera_from_part),
        &info.keypoint_points(),
    );
    let errors: Vec<f64> = (e.keypoints_2d.iter().zip(&truth))
        .filter_map(|(v, t)| v.map(|v| (v - t).norm()))
        .collect();
    if errors.is_empty() {
        f64::INFINITY
    } else {
        median(errors)
    }
}

/// The accuracies, medians and mean stage times over the evaluated images.
pub(super) fn summarise(
    items: &[EvalItem],
    times: &[crate::pose::StageTimes],
    diameter: f64,
) -> EvalSummary {
    let n = items.len().max(1) as f64;
    let frac = |f: &dyn Fn(&EvalItem) -> bool| items.iter().filter(|i| f(i)).count() as f64 / n;
    let nt = times.len().max(1) as f64;
    let ci95 = |rate: f64| {
        let k = (rate * items.len() as f64).round() as usize;
        crate::report::wilson(k, items.len(), crate::report::normal_quantile(0.975))
    };
    let add_s_accuracy = frac(&|i| i.add_s < ADD_THRESHOLD * diameter);
    let add_or_add_s_accuracy =
        frac(&|i| (if i.symmetric { i.add_s } else { i.add }) < ADD_THRESHOLD * diameter);
    EvalSummary {
        images: items.len(),
        not_found: items.iter().filter(|i| !i.found).count(),
        add_accuracy: frac(&|i| i.add < ADD_THRESHOLD * diameter),
        add_s_accuracy,
        add_or_add_s_accuracy,
        add_or_add_s_ci95: ci95(add_or_add_s_accuracy),
        add_s_ci95: ci95(add_s_accuracy),
        proj_2d_accuracy: frac(&|i| i.proj_2d < 5.0),
        cm5_deg5_accuracy: frac(&|i| i.translation < 0.05 && i.rotation < 5f64.to_radians()),
        mean_mask_iou: items.iter().map(|i| i.mask_iou).sum::<f64>() / n,
        median_translation_mm: median(items.iter().map(|i| i.translation * 1e3).collect()),
        median_rotation_deg: median(items.iter().map(|i| i.rotation.to_degrees()).collect()),
        median_proj_2d_px: median(items.iter().map(|i| i.proj_2d).collect()),
        median_depth_error_mm: median(
            items
                .iter()
                .filter(|i| i.found)
                .map(|i| i.depth_error * 1e3)
                .collect(),
        ),
        median_keypoint_px: median(items.iter().map(|i| i.keypoint_px).collect()),
        diameter,
        mean_network_ms: times.iter().map(|t| t.network_ms).sum::<f64>() / nt,
        mean_voting_ms: times.iter().map(|t| t.voting_ms).sum::<f64>() / nt,
        mean_pnp_ms: times.iter().map(|t| t.pnp_ms).sum::<f64>() / nt,
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(add: f64, add_s: f64, symmetric: bool) -> EvalItem {
        EvalItem {
            index: 0,
            found: true,
            add,
            add_s,
            proj_2d: 1.0,
            translation: 0.001,
            rotation: 0.01,
            mask_iou: 0.9,
            depth_error: 0.0,
            elevation_deg: 45.0,
            keypoint_px: 2.0,
            symmetric,
        }
    }

    #[test]
    fn the_accuracy_carries_its_95_percent_interval_which_narrows_with_more_images() {
        let d = 0.022;
        let of = |placed: usize, n: usize| {
            let items: Vec<EvalItem> = (0..n)
                .map(|i| item(0.0, if i < placed { 0.001 } else { 0.01 }, true))
                .collect();
            summarise(&items, &[], d)
        };
        let (few, many) = (of(35, 40), of(3500, 4000));
        assert_eq!(few.add_or_add_s_accuracy, 0.875);
        for m in [&few, &many] {
            let [lo, hi] = m.add_or_add_s_ci95;
            assert!(lo < 0.875 && 0.875 < hi, "{m:?}");
            assert_eq!(m.add_s_ci95, m.add_or_add_s_ci95);
        }
        // 35 of 40 cannot tell 87.5 % from 90 %; 3500 of 4000 can.
        assert!(few.add_or_add_s_ci95[1] > 0.9 && many.add_or_add_s_ci95[1] < 0.9);
    }

    #[test]
    fn the_parts_metric_is_add_without_a_symmetry_and_add_s_with_one() {
        // A 20 mm part: within 2 mm counts. ADD 5 mm, ADD-S 1 mm (a flip that ADD-S forgives).
        let d = 0.02;
        let plain = summarise(&[item(0.005, 0.001, false)], &[], d);
        assert_eq!(plain.add_s_accuracy, 1.0);
        assert_eq!(plain.add_or_add_s_accuracy, 0.0, "no symmetry: ADD");
        let turned = summarise(&[item(0.005, 0.001, true)], &[], d);
        assert_eq!(turned.add_or_add_s_accuracy, 1.0, "a symmetry: ADD-S");
    }

    #[test]
    fn the_keypoint_error_is_measured_against_the_keypoints_the_net_was_taught() {
        let k = crate::camera::Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480)
            .expect("intrinsics");
        let info = crate::pose::ModelInfo::for_test(
            vec![[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.0]],
            PathBuf::new(),
        );
        let pose = nalgebra::Isometry3::translation(0.0, 0.0, 0.3);
        let truth = crate::pose::data::project(&k, &pose, &info.keypoint_points());
        let offsets = [3.0, 1.0, 10.0];
        let mut e = crate::pose::Estimate::exact(pose);
        e.keypoints_2d = (truth.iter().zip(offsets))
            .map(|(t, o)| Some(t + nalgebra::Vector2::new(o, 0.0)))
            .collect();
        assert!((keypoint_error(&info, &e, &pose, &k) - 3.0).abs() < 1e-9);
        // A keypoint the votes did not find is left out, not matched to the next one's label.
        e.keypoints_2d[0] = None;
        assert!((keypoint_error(&info, &e, &pose, &k) - 10.0).abs() < 1e-9);
        e.keypoints_2d = vec![None; 3];
        assert!(keypoint_error(&info, &e, &pose, &k).is_infinite());
    }
}
