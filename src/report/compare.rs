//! `simrig compare BASE NEW`: is the new build worse than the base? Trials with the same
//! scenario and seed start from the same part placement, so two runs are paired trial by trial:
//! the success outcomes are tested with McNemar's exact test on the discordant pairs (one-sided:
//! more trials broken than fixed), and each rate's change gets an exact interval conditional on
//! the discordant pairs. Runs of different seeds are compared unpaired (Fisher's exact test,
//! Newcombe's interval from two Wilson intervals).

use super::{Report, normal_quantile, wilson};
use crate::trial::{Outcome, TrialResult};
use std::collections::BTreeMap;

/// One metric of the comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricChange {
    /// `success_rate`, `grasp_success_rate`, …
    pub metric: String,
    /// Base and new values.
    pub base: f64,
    /// The new value.
    pub new: f64,
    /// New − base, and its interval at the comparison's confidence.
    pub change: f64,
    /// The interval of the change.
    pub interval: [f64; 2],
}

/// The comparison of two runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Paired trial by trial (same seed) on this many trials; None: unpaired.
    pub paired: Option<usize>,
    /// Trials that passed in the base and fail in the new run (paired).
    pub broken: usize,
    /// Trials that failed in the base and pass in the new run (paired).
    pub fixed: usize,
    /// The one-sided p-value of "the new run succeeds less often".
    pub p_value: f64,
    /// The confidence the verdict is stated at.
    pub confidence: f64,
    /// A significant regression: p < 1 − confidence.
    pub regression: bool,
    /// The rates.
    pub metrics: Vec<MetricChange>,
}

/// Compares `new` with `base`; Err names the field that makes them different runs.
pub fn compare(base: &Report, new: &Report, confidence: f64) -> Result<Comparison, String> {
    for (field, a, b) in [
        ("scenario", &base.scenario, &new.scenario),
        ("scenario_hash", &base.scenario_hash, &new.scenario_hash),
        ("perception", &base.perception, &new.perception),
    ] {
        if a != b {
            return Err(format!(
                "the reports are of different runs: {field} is {a:?} in the base and {b:?} in the new one"
            ));
        }
    }
    if base.trials.is_empty() || new.trials.is_empty() {
        return Err("a report without trials: nothing to compare".into());
    }
    Ok(if base.seed == new.seed {
        paired(base, new, confidence)
    } else {
        unpaired(base, new, confidence)
    })
}

/// Whether a trial counts towards a rate.
type Counts = fn(&TrialResult) -> bool;

/// What is compared of a trial.
const RATES: [(&str, Counts); 3] = [
    ("success_rate", |t| t.outcome == Outcome::Pass),
    ("grasp_success_rate", |t| t.grasp_success),
    ("place_success_rate", |t| t.place_success),
];

fn paired(base: &Report, new: &Report, confidence: f64) -> Comparison {
    let by_index: BTreeMap<usize, &TrialResult> =
        base.trials.iter().map(|t| (t.index, t)).collect();
    let pairs: Vec<(&TrialResult, &TrialResult)> = new
        .trials
        .iter()
        .filter_map(|t| by_index.get(&t.index).map(|b| (*b, t)))
        .collect();
    let n = pairs.len();
    let metrics = RATES
        .iter()
        .map(|(metric, ok)| {
            let (b, c) = discordant(&pairs, *ok);
            let base_k = pairs.iter().filter(|(a, _)| ok(a)).count();
            let new_k = pairs.iter().filter(|(_, z)| ok(z)).count();
            MetricChange {
                metric: metric.to_string(),
                base: base_k as f64 / n.max(1) as f64,
                new: new_k as f64 / n.max(1) as f64,
                change: (c as f64 - b as f64) / n.max(1) as f64,
                interval: paired_interval(b, c, n, confidence),
            }
        })
        .collect();
    let (broken, fixed) = discordant(&pairs, RATES[0].1);
    // McNemar's exact test: under no change each discordant pair is broken with probability ½.
    let p_value = super::gate::upper_tail(broken, broken + fixed, 0.5);
    Comparison {
        paired: Some(n),
        broken,
        fixed,
        p_value,
        confidence,
        regression: p_value < 1.0 - confidence,
        metrics,
    }
}

/// (base passed and new failed, base failed and new passed).
fn discordant(
    pairs: &[(&TrialResult, &TrialResult)],
    ok: fn(&TrialResult) -> bool,
) -> (usize, usize) {
    let b = pairs.iter().filter(|(a, z)| ok(a) && !ok(z)).count();
    let c = pairs.iter().filter(|(a, z)| !ok(a) && ok(z)).count();
    (b, c)
}

/// The interval of the paired change (c − b)/n, exact conditional on the b + c discordant
/// pairs: b is binomial in them, and a two-sided Clopper–Pearson interval of its share maps to
/// the change.
fn paired_interval(b: usize, c: usize, n: usize, confidence: f64) -> [f64; 2] {
    let nd = b + c;
    if nd == 0 || n == 0 {
        return [0.0, 0.0];
    }
    let two_sided = 1.0 - (1.0 - confidence) / 2.0;
    let [lo, hi] = super::clopper_pearson(b, nd, two_sided);
    let share = nd as f64 / n as f64;
    [share * (1.0 - 2.0 * hi), share * (1.0 - 2.0 * lo)]
}

fn unpaired(base: &Report, new: &Report, confidence: f64) -> Comparison {
    let z = normal_quantile(1.0 - (1.0 - confidence) / 2.0);
    let (n1, n2) = (base.trials.len(), new.trials.len());
    let metrics = RATES
        .iter()
        .map(|(metric, ok)| {
            let k1 = base.trials.iter().filter(|t| ok(t)).count();
            let k2 = new.trials.iter().filter(|t| ok(t)).count();
            let (p1, p2) = (k1 as f64 / n1 as f64, k2 as f64 / n2 as f64);
            let ([l1, u1], [l2, u2]) = (wilson(k1, n1, z), wilson(k2, n2, z));
            // Newcombe's hybrid score interval of p2 − p1.
            let lower = p2 - p1 - ((p2 - l2).powi(2) + (u1 - p1).powi(2)).sqrt();
            let upper = p2 - p1 + ((u2 - p2).powi(2) + (p1 - l1).powi(2)).sqrt();
            MetricChange {
                metric: metric.to_string(),
                base: p1,
                new: p2,
                change: p2 - p1,
                interval: [lower, upper],
            }
        })
        .collect();
    let k1 = base
        .trials
        .iter()
        .filter(|t| t.outcome == Outcome::Pass)
        .count();
    let k2 = new
        .trials
        .iter()
        .filter(|t| t.outcome == Outcome::Pass)
        .count();
    let p_value = fisher_lower(k1, n1, k2, n2);
    Comparison {
        paired: None,
        broken: 0,
        fixed: 0,
        p_value,
        confidence,
        regression: p_value < 1.0 - confidence,
        metrics,
    }
}

/// Fisher's exact test, one-sided: P(the new run has ≤ k2 successes | the margins), the
/// hypergeometric lower tail.
fn fisher_lower(k1: usize, n1: usize, k2: usize, n2: usize) -> f64 {
    let ln_choose = |n: usize, k: usize| -> f64 {
        (0..k).map(|i| ((n - i) as f64 / (i + 1) as f64).ln()).sum()
    };
    let k = k1 + k2;
    let total = ln_choose(n1 + n2, k);
    let lo = k.saturating_sub(n1);
    (lo..=k2.min(k))
        .map(|x| (ln_choose(n2, x) + ln_choose(n1, k - x) - total).exp())
        .sum::<f64>()
        .min(1.0)
}

impl Comparison {
    /// The comparison as a table and a verdict line.
    pub fn table(&self) -> String {
        let pct = 100.0 * self.confidence;
        let mut s = format!(
            "{:<20} {:>8} {:>8} {:>9}  interval ({pct:.0} %)\n",
            "metric", "base", "new", "change"
        );
        for m in &self.metrics {
            s.push_str(&format!(
                "{:<20} {:>7.1}% {:>7.1}% {:>+8.1}pp  [{:+.1}, {:+.1}] pp\n",
                m.metric,
                100.0 * m.base,
                100.0 * m.new,
                100.0 * m.change,
                100.0 * m.interval[0],
                100.0 * m.interval[1]
            ));
        }
        let test = match self.paired {
            Some(n) => format!(
                "McNemar exact, paired on {n} trials: {} broken, {} fixed",
                self.broken, self.fixed
            ),
            None => "Fisher exact, unpaired (the seeds differ)".to_string(),
        };
        let verdict = if self.regression {
            format!("REGRESSION at {pct:.0} %")
        } else {
            format!("no significant regression at {pct:.0} %")
        };
        s.push_str(&format!(
            "{test}; one-sided p = {:.4}: {verdict}\n",
            self.p_value
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(seed: u64, outcomes: &[bool]) -> Report {
        let trials: Vec<TrialResult> = outcomes
            .iter()
            .enumerate()
            .map(|(i, &ok)| {
                let mut t: TrialResult =
                    serde_json::from_value(serde_json::json!({"index": i, "outcome": if ok { "pass" } else { "fail" }, "failure": if ok { None } else { Some("misplaced") }, "message": null, "part_start": [0.0, 0.0, 0.0, 0.0], "estimated_position": null, "pose_error": null, "grasp_pose_error_m": null, "grasp_success": true, "place_success": ok, "max_lift_m": 0.1, "place_error_m": null, "place_tilt_rad": null, "collisions": [], "peak_contact_force_n": 0.0, "cycle_time_s": 15.0, "max_slowdown": 1.0}))
                        .expect("trial");
                t.index = i;
                t
            })
            .collect();
        Report {
            format: crate::report::REPORT_FORMAT.into(),
            simrig_version: crate::VERSION.into(),
            scenario: "s".into(),
            scenario_hash: "h".into(),
            seed,
            trial_count: outcomes.len(),
            shard: None,
            perception: "oracle".into(),
            artefacts: BTreeMap::new(),
            summary: crate::report::summarise(&trials),
            trials,
            gate: None,
            flakiness: None,
            demo_duration_s: None,
            tray_center_xy: None,
            timing: crate::report::Timing::default(),
        }
    }

    #[test]
    fn a_build_that_breaks_five_of_fifty_paired_trials_is_flagged_and_a_reshuffle_is_not() {
        let base = report(7, &[true; 50]);
        let mut broken = [true; 50];
        broken[10..15].fill(false);
        let c = compare(&base, &report(7, &broken), 0.95).expect("comparable");
        assert_eq!((c.broken, c.fixed), (5, 0));
        assert!((c.p_value - 0.5f64.powi(5)).abs() < 1e-12, "{}", c.p_value);
        assert!(c.regression);
        assert!((c.metrics[0].change + 0.1).abs() < 1e-12);
        // The two-sided 95 % interval reaches just past zero (the one-sided test is at 95 %).
        let [lo, hi] = c.metrics[0].interval;
        assert!(
            (lo + 0.1).abs() < 1e-9 && hi > 0.0 && hi < 0.01,
            "{lo} {hi}"
        );
        // The same five failures, only on other trials than the base's five.
        let mut base_failing = [true; 50];
        base_failing[0..5].fill(false);
        let mut shuffled = [true; 50];
        shuffled[20..25].fill(false);
        let c = compare(&report(7, &base_failing), &report(7, &shuffled), 0.95).expect("ok");
        assert_eq!((c.broken, c.fixed), (5, 5));
        assert!(!c.regression, "p = {}", c.p_value);
        assert!(c.metrics[0].change.abs() < 1e-12);
        assert!(c.metrics[0].interval[0] < 0.0 && c.metrics[0].interval[1] > 0.0);
    }

    #[test]
    fn other_seeds_are_compared_unpaired_and_other_scenarios_are_refused() {
        let mut worse = [true; 50];
        worse[..10].fill(false);
        let c = compare(&report(7, &[true; 50]), &report(8, &worse), 0.95).expect("ok");
        assert_eq!(c.paired, None);
        // Fisher: P(≤ 40 of the 90 successes fall in the new run's 50) is small.
        assert!(c.regression && c.p_value < 0.01, "{}", c.p_value);
        let c = compare(&report(7, &worse), &report(8, &worse), 0.95).expect("ok");
        assert!(!c.regression);
        let mut other = report(7, &[true; 5]);
        other.scenario_hash = "other".into();
        let e = compare(&report(7, &[true; 5]), &other, 0.95).unwrap_err();
        assert!(e.contains("scenario_hash"), "{e}");
    }
}
