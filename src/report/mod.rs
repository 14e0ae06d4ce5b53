//! Run reports: `report.json` (every trial, every metric, seeds, versions, artefact hashes; the
//! wall-clock figures in one `timing` section), `junit.xml`, the terminal table, the gate, and
//! merging shard reports into the report a single run gives, and comparing two runs.

mod compare;
mod gate;
mod markdown;
pub mod plots;
mod sequential;
mod tracking;

pub use compare::{Comparison, MetricChange, compare};
pub use gate::{Criterion, Gate, clopper_pearson, gate, newcombe_difference};
pub use markdown::summary_markdown;
pub use sequential::{SequentialGate, SequentialStop};
pub use tracking::TrackingSummary;

use crate::trial::{Outcome, TrialResult, TrialTiming};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors reading or merging reports.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read or written.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A report is malformed.
    #[error("{}: not a simrig report: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// Shards that do not belong together.
    #[error("{}: {message}", path.display())]
    Mismatch {
        /// The file that differs from the first.
        path: PathBuf,
        /// What differs.
        message: String,
    },
}

/// Aggregates over trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Trials.
    pub trials: usize,
    /// Trials that passed (grasped, carried and placed, nothing failed).
    pub successes: usize,
    /// Success rate.
    pub success_rate: f64,
    /// Two-sided 95 % Clopper–Pearson interval of the success rate (each end at 97.5 %).
    pub success_rate_clopper_pearson_95: [f64; 2],
    /// Grasp successes.
    pub grasps: usize,
    /// Grasp success rate.
    pub grasp_success_rate: f64,
    /// Wilson score interval of the grasp rate at 95 %.
    pub grasp_rate_wilson_95: [f64; 2],
    /// Two-sided 95 % Clopper–Pearson interval of the grasp rate.
    pub grasp_rate_clopper_pearson_95: [f64; 2],
    /// Place successes.
    pub places: usize,
    /// Place success rate.
    pub place_success_rate: f64,
    /// Failures by reason.
    pub failures: BTreeMap<String, usize>,
    /// Median position error of the estimates (mm).
    pub median_pose_error_mm: Option<f64>,
    /// Mean simulated cycle time of passing trials (s).
    pub mean_cycle_time_s: Option<f64>,
    /// Trials in which the arm touched the table or tray.
    pub trials_with_collisions: usize,
    /// Per sub-task, in execution order: how closely the arm followed its plan over the trials.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tracking: Vec<TrackingSummary>,
}

/// The flakiness check of a run: each trial rerun with the part a fraction of a millimetre away.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flakiness {
    /// Perturbed reruns per trial.
    pub reruns: u32,
    /// Trials whose outcome differed in a rerun: (trial, reruns with the other outcome).
    pub flaky: Vec<(usize, u32)>,
}

/// Wall-clock figures: the only part of a report that differs between identical runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the trials (s; after building artefacts; summed over shards when merged).
    pub wall_s: f64,
    /// Trials per minute.
    pub trials_per_minute: f64,
    /// Share of trial time in physics, rendering, inference and recording.
    pub share: BTreeMap<String, f64>,
    /// The adapter that rendered.
    pub adapter: String,
    /// The device the net ran on.
    pub device: String,
    /// When the run started (RFC 3339, UTC).
    pub started: String,
    /// Per trial.
    pub trials: Vec<TrialTiming>,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Format tag.
    pub format: String,
    /// simrig version.
    pub simrig_version: String,
    /// Scenario name.
    pub scenario: String,
    /// SHA-256 of the scenario file.
    pub scenario_hash: String,
    /// Seed.
    pub seed: u64,
    /// Trials in the whole run (all shards).
    pub trial_count: usize,
    /// `i/n` when this report is one shard, None for a whole run (or a merge).
    pub shard: Option<String>,
    /// `pvnet` or `oracle`.
    pub perception: String,
    /// Hashes of the artefacts used (dataset manifest, model inputs, demo, skill).
    pub artefacts: BTreeMap<String, String>,
    /// Every trial, by index.
    pub trials: Vec<TrialResult>,
    /// Aggregates.
    pub summary: Summary,
    /// The gate (None: the scenario has no pass criteria).
    pub gate: Option<Gate>,
    /// With `--perturb R`: the trials whose outcome changed in one of their R perturbed reruns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flakiness: Option<Flakiness>,
    /// How long the demonstration took (s), beside the trials' mean cycle time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demo_duration_s: Option<f64>,
    /// The tray's centre, x and y (m): the trials' part offsets are from it (the plots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tray_center_xy: Option<[f64; 2]>,
    /// Wall-clock figures (differ between identical runs).
    pub timing: Timing,
}

/// The Wilson score interval of k successes in n trials at normal quantile z.
pub fn wilson(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

/// The standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    let p = p.clamp(1e-12, 1.0 - 1e-12);
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// Aggregates trials.
pub fn summarise(trials: &[TrialResult]) -> Summary {
    let n = trials.len();
    let grasps = trials.iter().filter(|t| t.grasp_success).count();
    let places = trials.iter().filter(|t| t.place_success).count();
    let mut failures = BTreeMap::new();
    for t in trials {
        if let Some(r) = t.failure {
            *failures.entry(r.as_str().to_string()).or_insert(0) += 1;
        }
    }
    let mut errs: Vec<f64> = trials
        .iter()
        .filter_map(|t| t.pose_error.map(|p| p.translation_m * 1e3))
        .collect();
    errs.sort_by(f64::total_cmp);
    let passing: Vec<f64> = trials
        .iter()
        .filter(|t| t.outcome == Outcome::Pass)
        .map(|t| t.cycle_time_s)
        .collect();
    let successes = trials.iter().filter(|t| t.outcome == Outcome::Pass).count();
    // The one-sided bounds at 97.5 % are the ends of the two-sided 95 % interval.
    let two_sided = |k: usize| clopper_pearson(k, n, 0.975);
    Summary {
        trials: n,
        successes,
        success_rate: if n > 0 {
            successes as f64 / n as f64
        } else {
            0.0
        },
        success_rate_clopper_pearson_95: two_sided(successes),
        grasp_rate_clopper_pearson_95: two_sided(grasps),
        grasps,
        grasp_success_rate: if n > 0 { grasps as f64 / n as f64 } else { 0.0 },
        grasp_rate_wilson_95: wilson(grasps, n, 1.959963984540054),
        places,
        place_success_rate: if n > 0 { places as f64 / n as f64 } else { 0.0 },
        failures,
        median_pose_error_mm: (!errs.is_empty()).then(|| errs[errs.len() / 2]),
        mean_cycle_time_s: (!passing.is_empty())
            .then(|| passing.iter().sum::<f64>() / passing.len() as f64),
        trials_with_collisions: trials.iter().filter(|t| !t.collisions.is_empty()).count(),
        tracking: tracking::tracking_summary(trials),
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// "13.81 s mean over passing trials (the demonstration took 13.31 s)", when a trial passed.
pub fn cycle_time_line(report: &Report) -> Option<String> {
    let c = report.summary.mean_cycle_time_s?;
    let demo = report
        .demo_duration_s
        .map(|d| format!(" (the demonstration took {d:.2} s)"))
        .unwrap_or_default();
    Some(format!("{c:.2} s mean over passing trials{demo}"))
}

/// `junit.xml`: one test case per trial, failures with their reason; the gate as its own case.
pub fn junit(report: &Report) -> String {
    let failures = report
        .trials
        .iter()
        .filter(|t| t.outcome != Outcome::Pass)
        .count()
        + report
            .gate
            .iter()
            .flat_map(|g| &g.criteria)
            .filter(|c| !c.passed)
            .count();
    let cases = report.trials.len() + report.gate.iter().map(|g| g.criteria.len()).sum::<usize>();
    let time = |i: usize| {
        report
            .timing
            .trials
            .iter()
            .find(|t| t.index == i)
            .map(|t| t.total_s)
            .unwrap_or(0.0)
    };
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"simrig\" tests=\"{cases}\" failures=\"{failures}\">\n"
    ));
    s.push_str(&format!("  <testsuite name=\"{}\" tests=\"{cases}\" failures=\"{failures}\" errors=\"0\" time=\"{:.3}\">\n", xml_escape(&report.scenario), report.timing.wall_s));
    for t in &report.trials {
        s.push_str(&format!(
            "    <testcase classname=\"simrig.{}\" name=\"trial_{}\" time=\"{:.3}\"",
            xml_escape(&report.scenario),
            t.index,
            time(t.index)
        ));
        if t.outcome == Outcome::Pass {
            s.push_str("/>\n");
        } else {
            let reason = t.failure.map(|r| r.as_str()).unwrap_or("fail");
            let replay = t
                .replay
                .as_deref()
                .map(|r| format!("; replay: {}", xml_escape(r)))
                .unwrap_or_default();
            s.push_str(&format!(">\n      <failure type=\"{reason}\" message=\"{}\">part start {:?}; pose error {:?}; grasp {}; place {}{replay}</failure>\n    </testcase>\n", xml_escape(t.message.as_deref().unwrap_or(reason)), t.part_start, t.pose_error.map(|p| p.translation_m), t.grasp_success, t.place_success));
        }
    }
    for c in report.gate.iter().flat_map(|g| &g.criteria) {
        s.push_str(&format!(
            "    <testcase classname=\"simrig.{}\" name=\"gate.{}\"",
            xml_escape(&report.scenario),
            c.metric
        ));
        if c.passed {
            s.push_str("/>\n");
        } else {
            s.push_str(&format!(
                ">\n      <failure type=\"gate\" message=\"{}\"/>\n    </testcase>\n",
                xml_escape(&criterion_line(c))
            ));
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

/// The terminal table of a report.
pub fn table(report: &Report) -> String {
    let mut s = format!(
        "{:>5}  {:<6} {:<14} {:>8} {:>8} {:>7} {:>7} {:>8}\n",
        "trial", "result", "failure", "pose mm", "lift mm", "grasp", "place", "cycle s"
    );
    for t in &report.trials {
        s.push_str(&format!(
            "{:>5}  {:<6} {:<14} {:>8} {:>8.1} {:>7} {:>7} {:>8.2}\n",
            t.index,
            t.outcome,
            t.failure.map(|r| r.as_str()).unwrap_or("-"),
            t.pose_error
                .map(|p| format!("{:.1}", p.translation_m * 1e3))
                .unwrap_or_else(|| "-".into()),
            t.max_lift_m * 1e3,
            if t.grasp_success { "yes" } else { "no" },
            if t.place_success { "yes" } else { "no" },
            t.cycle_time_s
        ));
    }
    for t in &report.trials {
        if let Some(r) = &t.replay {
            s.push_str(&format!("replay trial {}: {r}\n", t.index));
        }
    }
    let m = &report.summary;
    let pct = |v: [f64; 2]| format!("[{:.1}, {:.1}] %", 100.0 * v[0], 100.0 * v[1]);
    s.push_str(&format!(
        "success {}/{} = {:.1} % (Clopper-Pearson 95 % {}), grasp {}/{} = {:.1} % \
         (Clopper-Pearson {}, Wilson {}), place {}/{} = {:.1} %, perception {}\n",
        m.successes,
        m.trials,
        100.0 * m.success_rate,
        pct(m.success_rate_clopper_pearson_95),
        m.grasps,
        m.trials,
        100.0 * m.grasp_success_rate,
        pct(m.grasp_rate_clopper_pearson_95),
        pct(m.grasp_rate_wilson_95),
        m.places,
        m.trials,
        100.0 * m.place_success_rate,
        report.perception
    ));
    if let Some(c) = cycle_time_line(report) {
        s.push_str(&format!("cycle time {c}\n"));
    }
    if let Some(g) = &report.gate {
        for c in &g.criteria {
            s.push_str(&format!("gate: {}\n", criterion_line(c)));
        }
        if let Some(q) = &g.sequential {
            s.push_str(&format!(
                "gate: decided after {} of {} trials by the sequential test ({})\n",
                q.decided_after, report.trial_count, q.reason
            ));
        }
        if let Some(f) = &report.flakiness {
            s.push_str(&flaky_line(f, report.trials.len()));
        }
        s.push_str(if g.passed {
            "gate: PASS\n"
        } else {
            "gate: FAIL\n"
        });
    }
    s
}

/// `flaky: 3 of 50 trials changed their outcome in 2 perturbed reruns each (18, 39, 49)`
fn flaky_line(f: &Flakiness, trials: usize) -> String {
    let which: Vec<String> = f.flaky.iter().map(|(t, _)| t.to_string()).collect();
    let which = match which.is_empty() {
        true => String::new(),
        false => format!(" ({})", which.join(", ")),
    };
    format!(
        "flaky: {} of {trials} trials changed their outcome in {} perturbed reruns each{which}\n",
        f.flaky.len(),
        f.reruns
    )
}

/// `success_rate 0.940 (clopper_pearson_lower 0.853) >= 0.850: pass`
fn criterion_line(c: &Criterion) -> String {
    let value = match &c.bound {
        Some(b) => format!("{:.3} ({b} {:.3})", c.measured, c.value),
        None => format!("{:.3}", c.value),
    };
    format!(
        "{} {value} {} {:.3}: {}",
        c.metric,
        c.comparison,
        c.threshold,
        if c.passed { "pass" } else { "FAIL" }
    )
}

/// Reads a report.
pub fn read_report(path: &Path) -> Result<Report, ReportError> {
    let text = crate::input::read_text_bounded(path, crate::input::cap::REPORT).map_err(|e| {
        ReportError::Io {
            path: path.to_path_buf(),
            cause: e,
        }
    })?;
    serde_json::from_str(&text).map_err(|e| ReportError::Parse {
        path: path.to_path_buf(),
        message: format!("line {} column {}: {e}", e.line(), e.column()),
    })
}

/// The `format` tag of the reports this version writes and merges.
pub const REPORT_FORMAT: &str = "simrig-report-2";

/// The shard of a report: `(i, n)`, `(0, 1)` for a whole run.
fn shard_of(path: &Path, r: &Report) -> Result<(usize, usize), ReportError> {
    let mismatch = |message: String| ReportError::Mismatch {
        path: path.to_path_buf(),
        message,
    };
    let Some(s) = &r.shard else {
        return Ok((0, 1));
    };
    let parsed = s.split_once('/').and_then(|(i, n)| {
        Some((
            i.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((i, n)) if n > 0 && i < n => Ok((i, n)),
        _ => Err(mismatch(format!(
            "shard {s:?}: expected i/n with 0 <= i < n"
        ))),
    }
}

/// Checks one report on its own: a known format, trials within the run and in its shard, a
/// gate confidence that is a confidence.
fn check_report(path: &Path, r: &Report) -> Result<(usize, usize), ReportError> {
    let mismatch = |message: String| ReportError::Mismatch {
        path: path.to_path_buf(),
        message,
    };
    if r.format != REPORT_FORMAT {
        return Err(mismatch(format!(
            "report format {:?}: this simrig ({}) merges {REPORT_FORMAT:?}",
            r.format,
            crate::VERSION
        )));
    }
    let (i, n) = shard_of(path, r)?;
    if let Some(t) = r.trials.iter().find(|t| t.index >= r.trial_count) {
        return Err(mismatch(format!(
            "trial {} outside the run's {} trials",
            t.index, r.trial_count
        )));
    }
    if let Some(t) = r.trials.iter().find(|t| t.index % n != i) {
        return Err(mismatch(format!(
            "trial {} does not belong to shard {i}/{n}",
            t.index
        )));
    }
    Ok((i, n))
}

/// Whether report `r` (at `path`) is a shard of the same run as `first`.
fn same_run(path: &Path, r: &Report, first: &Report) -> Result<(), ReportError> {
    for (what, a, b) in [
        ("scenario", &r.scenario, &first.scenario),
        ("scenario hash", &r.scenario_hash, &first.scenario_hash),
        ("perception", &r.perception, &first.perception),
    ] {
        if a != b {
            return Err(ReportError::Mismatch {
                path: path.to_path_buf(),
                message: format!("{what} `{a}` differs from `{b}` in the first report"),
            });
        }
    }
    if r.seed != first.seed || r.trial_count != first.trial_count || r.artefacts != first.artefacts
    {
        return Err(ReportError::Mismatch {
            path: path.to_path_buf(),
            message:
                "seed, trial count or artefacts differ from the first report: not shards of one run"
                    .into(),
        });
    }
    Ok(())
}

/// Merges shard reports into the report the unsharded run gives (timing summed). The shards
/// must be the whole run: the same scenario, seed, artefacts and shard count, each shard once,
/// every trial of the run present once.
pub fn merge(reports: &[(PathBuf, Report)]) -> Result<Report, ReportError> {
    let Some((first_path, first)) = reports.first() else {
        return Err(ReportError::Parse {
            path: PathBuf::from("(no reports)"),
            message: "nothing to merge".into(),
        });
    };
    check_shard_set(reports)?;
    let mut trials: BTreeMap<usize, TrialResult> = BTreeMap::new();
    let mut timing = Timing {
        adapter: first.timing.adapter.clone(),
        device: first.timing.device.clone(),
        started: first.timing.started.clone(),
        ..Default::default()
    };
    for (path, r) in reports {
        same_run(path, r, first)?;
        for t in &r.trials {
            if trials.insert(t.index, t.clone()).is_some() {
                return Err(ReportError::Mismatch {
                    path: path.clone(),
                    message: format!("trial {} appears in two reports", t.index),
                });
            }
        }
        timing.wall_s += r.timing.wall_s;
        timing.trials.extend(r.timing.trials.iter().copied());
    }
    if let Some(missing) = (0..first.trial_count).find(|k| !trials.contains_key(k)) {
        return Err(ReportError::Mismatch {
            path: first_path.clone(),
            message: format!(
                "trial {missing} of {} is in no report: an interrupted or incomplete shard",
                first.trial_count
            ),
        });
    }
    let trials: Vec<TrialResult> = trials.into_values().collect();
    timing.trials.sort_by_key(|t| t.index);
    fill_timing(&mut timing, trials.len());
    let summary = summarise(&trials);
    let gate = first.gate.as_ref().map(|g| gate(&summary, &g.spec));
    // The shards' flakiness checks together, when every shard made one with the same reruns.
    let flakiness = reports
        .iter()
        .map(|(_, r)| r.flakiness.clone())
        .collect::<Option<Vec<_>>>()
        .filter(|f| f.iter().all(|x| x.reruns == f[0].reruns))
        .and_then(|f| {
            let reruns = f.first()?.reruns;
            let mut flaky: Vec<(usize, u32)> = f.into_iter().flat_map(|x| x.flaky).collect();
            flaky.sort_unstable();
            Some(Flakiness { reruns, flaky })
        });
    Ok(Report {
        shard: None,
        trials,
        summary,
        gate,
        timing,
        flakiness,
        ..first.clone()
    })
}

/// Every report well-formed, all shards of the same count, each shard exactly once.
fn check_shard_set(reports: &[(PathBuf, Report)]) -> Result<(), ReportError> {
    let shards = reports
        .iter()
        .map(|(path, r)| check_report(path, r))
        .collect::<Result<Vec<_>, _>>()?;
    let (Some((first_path, _)), Some(&(_, first_n))) = (reports.first(), shards.first()) else {
        return Ok(());
    };
    let mut seen = vec![None::<&Path>; first_n];
    for ((path, _), &(i, n)) in reports.iter().zip(&shards) {
        let mismatch = |message: String| ReportError::Mismatch {
            path: path.clone(),
            message,
        };
        if n != first_n {
            return Err(mismatch(format!(
                "a shard of {n} where the first report is one of {first_n}: not shards of one run"
            )));
        }
        if let Some(other) = seen[i].replace(path) {
            return Err(mismatch(format!(
                "shard {i}/{n} given twice (also {})",
                other.display()
            )));
        }
    }
    match seen.iter().position(Option::is_none) {
        Some(missing) => Err(ReportError::Mismatch {
            path: first_path.clone(),
            message: format!(
                "shard {missing}/{first_n} is missing: merge needs all {first_n} shards of the run"
            ),
        }),
        None => Ok(()),
    }
}

/// Derived timing figures: trials per minute and the share of each part.
pub fn fill_timing(timing: &mut Timing, trials: usize) {
    timing.trials_per_minute = if timing.wall_s > 0.0 {
        trials as f64 * 60.0 / timing.wall_s
    } else {
        0.0
    };
    let total: f64 = timing
        .trials
        .iter()
        .map(|t| t.total_s)
        .sum::<f64>()
        .max(1e-12);
    let mut share = BTreeMap::new();
    for (name, v) in [
        (
            "physics",
            timing.trials.iter().map(|t| t.physics_s).sum::<f64>(),
        ),
        (
            "rendering",
            timing.trials.iter().map(|t| t.render_s).sum::<f64>(),
        ),
        (
            "inference",
            timing.trials.iter().map(|t| t.inference_s).sum::<f64>(),
        ),
        (
            "recording",
            timing.trials.iter().map(|t| t.recording_s).sum::<f64>(),
        ),
    ] {
        share.insert(name.to_string(), v / total);
    }
    timing.share = share;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        // 45/50 at 95 %: [0.7864, 0.9565] (textbook value).
        let w = wilson(45, 50, 1.959963984540054);
        assert!(
            (w[0] - 0.7864).abs() < 1e-3 && (w[1] - 0.9565).abs() < 1e-3,
            "{w:?}"
        );
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
        assert!((normal_quantile(0.9) - 1.281552).abs() < 1e-5);
    }
}
