//! Stop when decided: each rate criterion of the gate as Wald's sequential probability ratio
//! test, updated trial by trial in index order. For a minimum rate p₀ the test is of p = p₀
//! against p = p₁ = 1 − (1 − p₀)/50 (for a maximum rate p₀, against p₀/50); the gate passes once
//! the likelihood ratio of every criterion reaches 1/α and fails once one falls to α, with
//! α = 1 − confidence. By Ville's inequality the chance that a cell whose rate is on the failing
//! side of p₀ is ever passed is at most α, whenever the run stops (and the chance that a cell at
//! p₁ or better is ever failed is at most α): the test is valid at every trial, not only at a
//! fixed count. A perfect cell at p₀ = 0.9, confidence 0.95 passes after 29 trials, the fewest a
//! fixed-count test needs; one failure among the first few trials fails it.

use crate::scenario::PassCriteria;
use crate::trial::{Outcome, TrialResult};
use serde::{Deserialize, Serialize};

/// Why and when a sequential run stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequentialStop {
    /// Trials run when the verdict was reached.
    pub decided_after: usize,
    /// The verdict.
    pub passed: bool,
    /// The criterion that decided (or "every criterion").
    pub reason: String,
}

/// Whether a trial counts as the event whose rate a criterion bounds.
type Event = fn(&TrialResult) -> bool;

/// One criterion's test.
#[derive(Debug, Clone)]
struct Sprt {
    metric: &'static str,
    /// Whether a trial counts as the event whose rate the criterion bounds.
    event: Event,
    /// Log-likelihood-ratio increments for an event and for its absence.
    ln_event: f64,
    ln_other: f64,
    llr: f64,
    decided: Option<bool>,
}

/// The gate's criteria as sequential tests.
#[derive(Debug, Clone)]
pub struct SequentialGate {
    tests: Vec<Sprt>,
    /// ln(1/α).
    bound: f64,
    /// A criterion no sequential test decides (the mean cycle time): the gate cannot pass
    /// before the last trial.
    undecidable: bool,
    trials: usize,
}

impl SequentialGate {
    /// The tests of `spec`; Err when it has no confidence level (the tests need α).
    pub fn new(spec: &PassCriteria) -> Result<Self, String> {
        let confidence = spec.confidence.ok_or_else(|| {
            "pass_criteria.confidence: a sequential gate needs a confidence level (e.g. 0.95)"
                .to_string()
        })?;
        let bound = (1.0 / (1.0 - confidence.get())).ln();
        let get = |f: Option<crate::scenario::units::Fraction>| f.map(|v| v.get());
        let minimums: [(&'static str, Option<f64>, Event); 3] = [
            ("success_rate", get(spec.success_rate), |t| {
                t.outcome == Outcome::Pass
            }),
            ("grasp_success_rate", get(spec.grasp_success_rate), |t| {
                t.grasp_success
            }),
            ("place_success_rate", get(spec.place_success_rate), |t| {
                t.place_success
            }),
        ];
        let mut tests = Vec::new();
        let mut undecidable = spec.max_mean_cycle_time_s.is_some();
        for (metric, p0, event) in minimums {
            let Some(p0) = p0 else { continue };
            let p1 = 1.0 - (1.0 - p0) / 50.0;
            match sprt(metric, event, p0, p1) {
                Some(t) => tests.push(t),
                None => undecidable = true,
            }
        }
        if let Some(max) = get(spec.max_collision_rate) {
            // A maximum rate of collisions is a minimum rate of trials without them.
            let event: Event = |t| t.collisions.is_empty();
            let p0 = 1.0 - max;
            match sprt("collision_rate", event, p0, 1.0 - max / 50.0) {
                Some(t) => tests.push(t),
                None => undecidable = true,
            }
        }
        Ok(Self {
            tests,
            bound,
            undecidable,
            trials: 0,
        })
    }

    /// Takes the next trial in index order; the verdict once it is decided.
    pub fn observe(&mut self, t: &TrialResult) -> Option<SequentialStop> {
        self.trials += 1;
        for s in &mut self.tests {
            if s.decided.is_some() {
                continue;
            }
            s.llr += if (s.event)(t) { s.ln_event } else { s.ln_other };
            if s.llr >= self.bound {
                s.decided = Some(true);
            } else if s.llr <= -self.bound {
                s.decided = Some(false);
            }
        }
        if let Some(s) = self.tests.iter().find(|s| s.decided == Some(false)) {
            return Some(SequentialStop {
                decided_after: self.trials,
                passed: false,
                reason: s.metric.to_string(),
            });
        }
        let all_passed = self.tests.iter().all(|s| s.decided == Some(true));
        (all_passed && !self.undecidable && !self.tests.is_empty()).then(|| SequentialStop {
            decided_after: self.trials,
            passed: true,
            reason: "every criterion".into(),
        })
    }
}

/// The test of p = p0 against p = p1 > p0 (None when p0 is 0 or 1: nothing to decide).
fn sprt(metric: &'static str, event: Event, p0: f64, p1: f64) -> Option<Sprt> {
    (p0 > 0.0 && p0 < 1.0 && p1 > p0 && p1 < 1.0).then(|| Sprt {
        metric,
        event,
        ln_event: (p1 / p0).ln(),
        ln_other: ((1.0 - p1) / (1.0 - p0)).ln(),
        llr: 0.0,
        decided: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(pass: bool) -> TrialResult {
        serde_json::from_value(serde_json::json!({"index": 0, "outcome": if pass { "pass" } else { "fail" }, "failure": null, "message": null, "part_start": [0.0, 0.0, 0.0, 0.0], "estimated_position": null, "pose_error": null, "grasp_pose_error_m": null, "grasp_success": pass, "place_success": pass, "max_lift_m": 0.1, "place_error_m": null, "place_tilt_rad": null, "collisions": [], "peak_contact_force_n": 0.0, "cycle_time_s": 15.0, "max_slowdown": 1.0}))
            .expect("trial")
    }

    fn spec(yaml: &str) -> PassCriteria {
        serde_saphyr::from_str(yaml).expect("criteria")
    }

    #[test]
    fn a_perfect_cell_passes_in_the_fixed_count_minimum_and_a_coin_fails_at_once() {
        let mut g =
            SequentialGate::new(&spec("success_rate: 0.9\nconfidence: 0.95\n")).expect("gate");
        let stop = (1..=50)
            .find_map(|_| g.observe(&trial(true)))
            .expect("decided");
        // 29 = ⌈ln 0.05 / ln 0.9⌉: the fewest trials any test needs to pass 0.9 at 95 %.
        assert_eq!((stop.decided_after, stop.passed), (29, true));
        let mut g =
            SequentialGate::new(&spec("success_rate: 0.9\nconfidence: 0.95\n")).expect("gate");
        let stop = (0..50)
            .find_map(|i| g.observe(&trial(i % 2 == 0)))
            .expect("decided");
        assert_eq!((stop.decided_after, stop.passed), (2, false));
        assert_eq!(stop.reason, "success_rate");
    }

    #[test]
    fn a_cycle_time_criterion_keeps_a_passing_run_going_and_confidence_is_required() {
        let mut g = SequentialGate::new(&spec(
            "success_rate: 0.9\nmax_mean_cycle_time_s: 20\nconfidence: 0.95\n",
        ))
        .expect("gate");
        assert!((0..50).all(|_| g.observe(&trial(true)).is_none()));
        let e = SequentialGate::new(&spec("success_rate: 0.9\n")).unwrap_err();
        assert!(e.contains("confidence"), "{e}");
    }
}
