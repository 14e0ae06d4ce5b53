//! `simrig gap`: the synthetic-to-real gap of the scenario's pose net. The net is scored on
//! every image of other datasets in the clean-pvnet layout — another renderer's, a path
//! tracer's, or real photos labelled elsewhere — beside its own held-out split, overall and per
//! camera elevation above the part (where a renderer's shading differs most), and each figure's
//! gap to the held-out one. `gap.json`, `gap.md` and `gap.png` in the scenario's recordings,
//! and for a path tracer's dataset that carries its scenes, `side_by_side_<name>.png`.

use super::error::StageError;
use super::eval::{EvalItem, EvalSummary, score_image, summarise};
use super::progress::progress_bar;
use crate::artefact::Artefacts;
use crate::pose::PvNetEstimator;
use crate::pose::metrics::model_points;
use crate::record::AtomicFile;
use crate::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Options of the gap check.
#[derive(Debug, Clone, Default)]
pub struct GapOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// Model folder (default: the scenario's).
    pub model: Option<PathBuf>,
    /// The datasets to score the net on (clean-pvnet layout), each in full.
    pub datasets: Vec<PathBuf>,
    /// At most this many images of each (the held-out split is always scored in full).
    pub limit: Option<usize>,
    /// Progress bars.
    pub progress: bool,
}

/// Camera elevation bins (degrees above the part's base plane).
pub const ELEVATION_BINS: [(f64, f64); 4] =
    [(-90.0, 30.0), (30.0, 50.0), (50.0, 70.0), (70.0, 90.1)];

/// One row of the gap table: a dataset's images in one elevation bin (or all of them).
#[derive(Debug, Clone, Serialize)]
pub struct GapRow {
    /// `held out` (the net's own split) or the dataset's folder name.
    pub dataset: String,
    /// `all` or `elevation 30–50°`.
    pub group: String,
    /// The metrics.
    pub summary: EvalSummary,
    /// ADD-S accuracy minus the held-out split's in the same group (percentage points;
    /// none for the held-out rows or where the held-out split has no image in the group).
    pub add_s_gap_pp: Option<f64>,
    /// The 95 % interval of that gap (Newcombe's hybrid score interval of the difference of
    /// two rates, [`crate::report::newcombe_difference`]), in percentage points: a gap whose
    /// interval holds 0 is within what these counts of images can tell.
    pub add_s_gap_ci95_pp: Option<[f64; 2]>,
}

/// What the gap check wrote.
#[derive(Debug, Clone)]
pub struct GapOutcome {
    /// The rows: the held-out split's, then each dataset's.
    pub rows: Vec<GapRow>,
    /// `gap.json`, `gap.md`, `gap.png`, and the side-by-side pictures.
    pub files: Vec<PathBuf>,
}

fn group_name(bin: Option<(f64, f64)>) -> String {
    match bin {
        None => "all".into(),
        Some((lo, hi)) => format!("elevation {:.0}–{:.0}°", lo.max(0.0), hi.min(90.0)),
    }
}

/// The rows of one set of scored images: all, then each elevation bin with images.
fn rows_of(name: &str, items: &[EvalItem], diameter: f64) -> Vec<GapRow> {
    let bins = std::iter::once(None).chain(ELEVATION_BINS.iter().copied().map(Some));
    bins.filter_map(|bin| {
        let chosen: Vec<EvalItem> = (items.iter())
            .filter(|i| bin.is_none_or(|(lo, hi)| i.elevation_deg >= lo && i.elevation_deg < hi))
            .cloned()
            .collect();
        (!chosen.is_empty()).then(|| GapRow {
            dataset: name.to_string(),
            group: group_name(bin),
            summary: summarise(&chosen, &[], diameter),
            add_s_gap_pp: None,
            add_s_gap_ci95_pp: None,
        })
    })
    .collect()
}

/// Scores the net on images `idx` of the dataset at `dir` (the part's `symmetry` from the
/// scenario).
fn score(
    est: &mut PvNetEstimator,
    symmetry: &crate::assets::Symmetry,
    dir: &Path,
    idx: Option<Vec<usize>>,
    limit: Option<usize>,
    opts: &GapOptions,
) -> Result<(Vec<EvalItem>, f64), StageError> {
    let ds = super::progress::load_dataset(dir, None, opts.progress)?;
    let idx: Vec<usize> = idx.unwrap_or_else(|| (0..ds.samples.len()).collect());
    if let Some(&bad) = idx.iter().find(|&&i| i >= ds.samples.len()) {
        return Err(StageError::Input(format!(
            "{}: the model's held-out split names image {bad}, the dataset has {}: is this the dataset it was trained on?",
            dir.display(),
            ds.samples.len()
        )));
    }
    let idx: Vec<usize> = idx.into_iter().take(limit.unwrap_or(usize::MAX)).collect();
    let (idx, _) = super::eval::in_view(&ds, idx, dir);
    let pts = model_points(&ds.model, 500);
    let bar = progress_bar(idx.len() as u64, "scoring", opts.progress);
    let mut items = Vec::with_capacity(idx.len());
    for &i in &idx {
        items.push(score_image(est, &ds, i, &pts, symmetry)?.0);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok((items, ds.model.diameter()))
}

/// Runs the gap check.
pub fn gap(scenario: &Scenario, opts: &GapOptions) -> Result<GapOutcome, StageError> {
    if opts.datasets.is_empty() {
        return Err(StageError::Input(
            "no dataset to score: give one or more with --dataset DIR".into(),
        ));
    }
    let artefacts = Artefacts::new(scenario, &opts.recordings_root);
    let mdir = opts
        .model
        .clone()
        .unwrap_or_else(|| artefacts.model().to_path_buf());
    let device = crate::pose::infer::pick_device();
    let mut est = PvNetEstimator::load_for_inference(&mdir, device)?;
    est.hypotheses = scenario.pose_hypotheses();
    let own = match est.info.dataset.dir.is_dir() {
        true => est.info.dataset.dir.clone(),
        false => artefacts.dataset().to_path_buf(),
    };
    let held_out = est.info.val_indices.clone();
    // The held-out split in full: the reference every gap is measured against.
    let part = crate::world::scenario_part(scenario)?;
    let symmetry = part.symmetry;
    let (items, diameter) = score(&mut est, &symmetry, &own, Some(held_out), None, opts)?;
    let mut rows = rows_of("held out", &items, diameter);
    let reference = rows.clone();
    for dir in &opts.datasets {
        let (items, diameter) = score(&mut est, &symmetry, dir, None, opts.limit, opts)?;
        let mut name = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        if super::eval::mixed_into_training(&est, dir) {
            name.push_str(" (trained on)");
        }
        for mut row in rows_of(&name, &items, diameter) {
            if let Some(r) = reference.iter().find(|r| r.group == row.group) {
                let (a, b) = (&row.summary, &r.summary);
                row.add_s_gap_pp = Some(100.0 * (a.add_s_accuracy - b.add_s_accuracy));
                row.add_s_gap_ci95_pp = Some(gap_interval_pp(a, b));
            }
            rows.push(row);
        }
    }
    // The side-by-side pictures first: a scene simrig cannot draw fails the check before its
    // table is written.
    let out = artefacts.dir().join("gap");
    let mut sides = Vec::new();
    for dir in &opts.datasets {
        let name = dir
            .file_name()
            .map_or("dataset".into(), |n| n.to_string_lossy());
        let png = out.join(format!("side_by_side_{name}.png"));
        sides.extend(super::gap_side::side_by_side(&part, dir, &png)?);
    }
    let mut files = write(&out, &mdir, &rows)?;
    files.extend(sides);
    Ok(GapOutcome { rows, files })
}

/// The 95 % interval of `a`'s ADD-S accuracy minus `b`'s, in percentage points.
fn gap_interval_pp(a: &EvalSummary, b: &EvalSummary) -> [f64; 2] {
    let k = |m: &EvalSummary| (m.add_s_accuracy * m.images as f64).round() as usize;
    let z = crate::report::normal_quantile(0.975);
    let [lo, hi] = crate::report::newcombe_difference(k(a), a.images, k(b), b.images, z);
    [100.0 * lo, 100.0 * hi]
}

/// The table as Markdown.
pub fn markdown(rows: &[GapRow]) -> String {
    let mut s = String::from(
        "| images | group | n | ADD-S (95 % interval) | ADD | 2D < 5 px | mask IoU | not found | ADD-S gap (95 % interval) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let m = &r.summary;
        let gap = match (r.add_s_gap_pp, r.add_s_gap_ci95_pp) {
            (Some(g), Some([lo, hi])) => format!("{g:+.1} pp ({lo:+.1} to {hi:+.1})"),
            _ => String::new(),
        };
        let [lo, hi] = m.add_s_ci95;
        s.push_str(&format!(
            "| {} | {} | {} | {:.1} % ({:.1}–{:.1}) | {:.1} % | {:.1} % | {:.2} | {} | {gap} |\n",
            r.dataset,
            r.group,
            m.images,
            100.0 * m.add_s_accuracy,
            100.0 * lo,
            100.0 * hi,
            100.0 * m.add_accuracy,
            100.0 * m.proj_2d_accuracy,
            m.mean_mask_iou,
            m.not_found
        ));
    }
    s.push_str(
        "\nIntervals: Wilson's for a rate, Newcombe's hybrid score interval for a gap; a gap whose \
         interval holds 0 is within what these numbers of images can tell.\n",
    );
    s
}

/// `gap.json`, `gap.md` and `gap.png` in `dir`.
fn write(dir: &Path, model: &Path, rows: &[GapRow]) -> Result<Vec<PathBuf>, StageError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |cause| StageError::Io { path, cause }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let json = serde_json::json!({ "model": model, "rows": rows });
    let groups: Vec<String> = std::iter::once("all".to_string())
        .chain(ELEVATION_BINS.iter().map(|&b| group_name(Some(b))))
        .collect();
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        if !names.contains(&r.dataset) {
            names.push(r.dataset.clone());
        }
    }
    let series: Vec<(String, Vec<Option<crate::report::plots::Bar>>)> = (names.iter())
        .map(|n| {
            let values = (groups.iter())
                .map(|g| {
                    rows.iter()
                        .find(|r| &r.dataset == n && &r.group == g)
                        .map(|r| {
                            let [lo, hi] = r.summary.add_s_ci95;
                            (100.0 * r.summary.add_s_accuracy, [100.0 * lo, 100.0 * hi])
                        })
                })
                .collect();
            (n.clone(), values)
        })
        .collect();
    let png = crate::report::plots::grouped_bars_png(
        "ADD-S < 10 % of the diameter, by camera elevation (bars: 95 % intervals)",
        &groups,
        &series,
        "ADD-S accuracy (%)",
    )
    .map_err(|e| StageError::Io {
        path: dir.join("gap.png"),
        cause: std::io::Error::other(e.to_string()),
    })?;
    let text = serde_json::to_string_pretty(&json).unwrap_or_default() + "\n";
    let mut out = Vec::new();
    for (name, bytes) in [
        ("gap.json", text.into_bytes()),
        ("gap.md", markdown(rows).into_bytes()),
        ("gap.png", png),
    ] {
        let path = dir.join(name);
        out.push(AtomicFile::write_all(&path, &bytes).map_err(io(&path))?);
    }
    Ok(out)
}
