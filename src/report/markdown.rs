//! `summary.md`: a run for a CI page — the gate, the rates with their intervals, the failures by
//! reason, the slowest trials and the worst estimates, and the command that replays each failed
//! trial. `simrig run` writes it beside `report.json` and appends it to `$GITHUB_STEP_SUMMARY`
//! when that is set.

use super::Report;
use crate::trial::{Outcome, TrialResult};

/// The run as Markdown.
pub fn summary_markdown(report: &Report) -> String {
    let m = &report.summary;
    let verdict = match &report.gate {
        Some(g) if g.passed => "PASS",
        Some(_) => "FAIL",
        None => "no gate",
    };
    let shard = report
        .shard
        .as_deref()
        .map(|s| format!(", shard {s}"))
        .unwrap_or_default();
    let mut s = format!(
        "## simrig: {} (seed {}, {} perception{shard}): **{verdict}**\n\n",
        report.scenario, report.seed, report.perception
    );
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    let interval = |v: [f64; 2]| format!("[{}, {}]", pct(v[0]), pct(v[1]));
    s.push_str("| rate | trials | value | 95 % interval (Clopper–Pearson) |\n|---|---|---|---|\n");
    s.push_str(&format!(
        "| success (grasped and placed) | {}/{} | {} | {} |\n",
        m.successes,
        m.trials,
        pct(m.success_rate),
        interval(m.success_rate_clopper_pearson_95)
    ));
    s.push_str(&format!(
        "| grasp | {}/{} | {} | {} |\n",
        m.grasps,
        m.trials,
        pct(m.grasp_success_rate),
        interval(m.grasp_rate_clopper_pearson_95)
    ));
    s.push_str(&format!(
        "| place | {}/{} | {} | |\n\n",
        m.places,
        m.trials,
        pct(m.place_success_rate)
    ));
    if let Some(g) = &report.gate {
        s.push_str("| criterion | threshold | compared | measured | |\n|---|---|---|---|---|\n");
        for c in &g.criteria {
            s.push_str(&format!(
                "| {} | {} {} | {:.3} ({}) | {:.3} | {} |\n",
                c.metric,
                c.comparison,
                c.threshold,
                c.value,
                c.bound.as_deref().unwrap_or("the rate"),
                c.measured,
                if c.passed { "pass" } else { "**fail**" }
            ));
        }
        if let Some(q) = &g.sequential {
            s.push_str(&format!(
                "\nDecided after {} of {} trials by the sequential test ({}).\n",
                q.decided_after, report.trial_count, q.reason
            ));
        }
        s.push('\n');
    }
    failures_and_extremes(report, &mut s);
    tracking_table(&report.summary.tracking, &mut s);
    if let Some(f) = &report.flakiness {
        flakiness(f, &mut s);
    }
    s.push_str(&format!(
        "\nPlots beside this file: `{}` (outcome over the part's offset and yaw in the tray), \
         `{}` (pose error against the outcome), `{}` (cycle-time histogram); a run's \
         `run.rrd` has the same under `plots/`.\n",
        super::plots::OUTCOME_PNG,
        super::plots::POSE_ERROR_PNG,
        super::plots::CYCLE_TIME_PNG
    ));
    s
}

/// How closely the arm followed the plan, per sub-task (joint errors in mrad, or mm for a
/// prismatic joint).
fn tracking_table(tracking: &[super::TrackingSummary], s: &mut String) {
    if tracking.is_empty() {
        return;
    }
    s.push_str(
        "\n| sub-task | trials | tracking error, median of each trial's largest | largest (joint, trial) |\n|---|---|---|---|\n",
    );
    for t in tracking {
        s.push_str(&format!(
            "| {} | {} | {:.1} mrad | {:.1} mrad ({}, trial {}) |\n",
            t.subtask,
            t.trials,
            1e3 * t.median_max_error,
            1e3 * t.worst_max_error,
            t.worst_joint,
            t.worst_trial
        ));
    }
}

/// The failures by reason with their replay commands, the slowest passing trials and the
/// worst estimates.
fn failures_and_extremes(report: &Report, s: &mut String) {
    let failed: Vec<&TrialResult> = report
        .trials
        .iter()
        .filter(|t| t.outcome == Outcome::Fail)
        .collect();
    if failed.is_empty() {
        s.push_str("No trial failed.\n\n");
    } else {
        let by_reason: Vec<String> = report
            .summary
            .failures
            .iter()
            .map(|(r, n)| format!("{r} {n}"))
            .collect();
        s.push_str(&format!(
            "Failures: {}.\n\n| trial | reason | message | replay |\n|---|---|---|---|\n",
            by_reason.join(", ")
        ));
        for t in &failed {
            s.push_str(&format!(
                "| {} | {} | {} | `{}` |\n",
                t.index,
                t.failure.map(|f| f.as_str()).unwrap_or("fail"),
                t.message.as_deref().unwrap_or("").replace('|', "\\|"),
                t.replay.as_deref().unwrap_or("")
            ));
        }
        s.push_str(
            "\nIn `run.rrd` a failed trial is at its index on the `trial` timeline; the \
             `outcomes` log lists it at WARN.\n\n",
        );
    }
    let mut slowest: Vec<&TrialResult> = report
        .trials
        .iter()
        .filter(|t| t.outcome == Outcome::Pass)
        .collect();
    slowest.sort_by(|a, b| b.cycle_time_s.total_cmp(&a.cycle_time_s));
    let list = |v: Vec<String>| v.join(", ");
    if let Some(c) = super::cycle_time_line(report) {
        s.push_str(&format!("Cycle time: {c}.\n"));
    }
    if !slowest.is_empty() {
        s.push_str(&format!(
            "Slowest passing trials (cycle s): {}.\n",
            list(
                slowest
                    .iter()
                    .take(3)
                    .map(|t| format!("{} ({:.2})", t.index, t.cycle_time_s))
                    .collect()
            )
        ));
    }
    let mut worst: Vec<(&TrialResult, f64)> = report
        .trials
        .iter()
        .filter_map(|t| t.pose_error.map(|p| (t, p.translation_m)))
        .collect();
    worst.sort_by(|a, b| b.1.total_cmp(&a.1));
    if !worst.is_empty() {
        s.push_str(&format!(
            "Largest pose errors (mm): {}.\n",
            list(
                worst
                    .iter()
                    .take(3)
                    .map(|(t, e)| format!("{} ({:.1})", t.index, e * 1e3))
                    .collect()
            )
        ));
    }
}

/// The trials whose outcome changed in their perturbed reruns.
fn flakiness(f: &super::Flakiness, s: &mut String) {
    let list: Vec<String> = f
        .flaky
        .iter()
        .map(|(t, n)| format!("{t} ({n} of {})", f.reruns))
        .collect();
    s.push_str(&match list.is_empty() {
        true => format!(
            "Flakiness: no trial changed its outcome in {} perturbed reruns each.\n",
            f.reruns
        ),
        false => format!(
            "Flaky trials (outcome changed in perturbed reruns): {}.\n",
            list.join(", ")
        ),
    });
}
