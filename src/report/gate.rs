//! The CI gate: every criterion of the scenario's `pass_criteria` must hold. A rate is compared
//! as measured or on its one-sided confidence bound: exact (Clopper–Pearson) by default,
//! Wilson on request.

use super::Summary;
use crate::scenario::{BoundMethod, PassCriteria};
use serde::{Deserialize, Serialize};

/// One criterion's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    /// The summary metric: `success_rate`, `grasp_success_rate`, `place_success_rate`,
    /// `mean_cycle_time_s` or `collision_rate`.
    pub metric: String,
    /// `>=` for a minimum, `<=` for a maximum.
    pub comparison: String,
    /// The required value.
    pub threshold: f64,
    /// The bound compared (`clopper_pearson_lower`, `wilson_upper`, ...), or None: the
    /// measured value.
    pub bound: Option<String>,
    /// The measured rate or value.
    pub measured: f64,
    /// What was compared with the threshold (the bound, or the measured value).
    pub value: f64,
    /// Held.
    pub passed: bool,
}

/// The gate of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gate {
    /// Every criterion held (and there were trials).
    pub passed: bool,
    /// Each criterion's verdict.
    pub criteria: Vec<Criterion>,
    /// The scenario's criteria (merge recomputes the gate from them).
    pub spec: PassCriteria,
    /// A sequential run: when its verdict was decided, which is the gate's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sequential: Option<super::SequentialStop>,
}

/// The binomial upper tail P(X ≥ k) for X ~ B(n, p), summed in log space.
pub(super) fn upper_tail(k: usize, n: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    // log C(n, k), then the recurrence C(n, i + 1) = C(n, i) (n - i) / (i + 1).
    let mut log_c: f64 = (0..k).map(|i| ((n - i) as f64 / (i + 1) as f64).ln()).sum();
    let mut terms = Vec::with_capacity(n - k + 1);
    for i in k..=n {
        terms.push(log_c + i as f64 * lp + (n - i) as f64 * lq);
        if i < n {
            log_c += ((n - i) as f64 / (i + 1) as f64).ln();
        }
    }
    let max = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln())
        .exp()
        .min(1.0)
}

/// The two-sided interval of the difference p₁ − p₂ of two rates, k₁ of n₁ and k₂ of n₂, from
/// their Wilson intervals at normal quantile z (Newcombe 1998, method 10, the hybrid score
/// interval): unlike the normal approximation it stays inside [−1, 1] and keeps its coverage
/// for rates near 1 and a few dozen images. A gap whose interval holds 0 is not told apart from
/// chance at these counts.
pub fn newcombe_difference(k1: usize, n1: usize, k2: usize, n2: usize, z: f64) -> [f64; 2] {
    let rate = |k: usize, n: usize| if n == 0 { 0.5 } else { k as f64 / n as f64 };
    let (p1, p2) = (rate(k1, n1), rate(k2, n2));
    let ([l1, u1], [l2, u2]) = (super::wilson(k1, n1, z), super::wilson(k2, n2, z));
    let d = p1 - p2;
    [
        d - ((p1 - l1).powi(2) + (u2 - p2).powi(2)).sqrt(),
        d + ((u1 - p1).powi(2) + (p2 - l2).powi(2)).sqrt(),
    ]
}

/// The one-sided Clopper–Pearson bounds of k successes in n trials at `confidence`: the
/// lower bound p with P(X ≥ k | p) = 1 − confidence, the upper bound p with
/// P(X ≤ k | p) = 1 − confidence (each by bisection to 1e-12).
pub fn clopper_pearson(k: usize, n: usize, confidence: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let alpha = 1.0 - confidence;
    // The p at which an upper tail (increasing in p) reaches `target`.
    let solve = |tail_from: usize, target: f64| {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if upper_tail(tail_from, n, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let lower = if k == 0 { 0.0 } else { solve(k, alpha) };
    // P(X ≤ k | p) = α where P(X ≥ k + 1 | p) = 1 − α.
    let upper = if k == n {
        1.0
    } else {
        solve(k + 1, 1.0 - alpha)
    };
    [lower, upper]
}

/// The bound compared for `k` successes of `n` under `spec` (the lower one for a minimum), or
/// None without a confidence: the measured rate itself.
fn bound_of(spec: &PassCriteria, k: usize, n: usize, lower: bool) -> Option<(String, f64)> {
    let c = spec.confidence?.get();
    let [lo, hi] = match spec.bound {
        BoundMethod::ClopperPearson => clopper_pearson(k, n, c),
        BoundMethod::Wilson => {
            // With z the one-sided normal quantile at c, each end of the Wilson interval is a
            // one-sided bound at c.
            super::wilson(k, n, super::normal_quantile(c))
        }
    };
    let method = match spec.bound {
        BoundMethod::ClopperPearson => "clopper_pearson",
        BoundMethod::Wilson => "wilson",
    };
    Some(if lower {
        (format!("{method}_lower"), lo)
    } else {
        (format!("{method}_upper"), hi)
    })
}

/// A criterion on a rate of `k` in `n` trials: at least (`minimum`) or at most `threshold`.
fn rate_criterion(
    spec: &PassCriteria,
    metric: &str,
    k: usize,
    n: usize,
    threshold: f64,
    minimum: bool,
) -> Criterion {
    let measured = if n > 0 { k as f64 / n as f64 } else { 0.0 };
    let (bound, value) = match bound_of(spec, k, n, minimum) {
        Some((name, v)) => (Some(name), v),
        None => (None, measured),
    };
    let passed = n > 0
        && if minimum {
            value >= threshold
        } else {
            value <= threshold
        };
    Criterion {
        metric: metric.into(),
        comparison: if minimum { ">=" } else { "<=" }.into(),
        threshold,
        bound,
        measured,
        value,
        passed,
    }
}

/// The gate of `summary` under `spec`.
pub fn gate(summary: &Summary, spec: &PassCriteria) -> Gate {
    let n = summary.trials;
    let get = |f: Option<crate::scenario::units::Fraction>| f.map(|v| v.get());
    let rates = [
        (
            "success_rate",
            summary.successes,
            get(spec.success_rate),
            true,
        ),
        (
            "grasp_success_rate",
            summary.grasps,
            get(spec.grasp_success_rate),
            true,
        ),
        (
            "place_success_rate",
            summary.places,
            get(spec.place_success_rate),
            true,
        ),
        (
            "collision_rate",
            summary.trials_with_collisions,
            get(spec.max_collision_rate),
            false,
        ),
    ];
    let mut criteria: Vec<Criterion> = rates
        .into_iter()
        .filter_map(|(metric, k, threshold, minimum)| {
            threshold.map(|t| rate_criterion(spec, metric, k, n, t, minimum))
        })
        .collect();
    if let Some(t) = spec.max_mean_cycle_time_s {
        // No passing trial has no cycle time: that fails a maximum cycle time too.
        let value = summary.mean_cycle_time_s.unwrap_or(f64::INFINITY);
        criteria.push(Criterion {
            metric: "mean_cycle_time_s".into(),
            comparison: "<=".into(),
            threshold: t.get(),
            bound: None,
            measured: value,
            value,
            passed: value <= t.get(),
        });
    }
    Gate {
        passed: n > 0 && !criteria.is_empty() && criteria.iter().all(|c| c.passed),
        criteria,
        spec: spec.clone(),
        sequential: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_its_closed_forms_and_brackets_the_rate() {
        // k = n: the lower bound is α^(1/n); k = 0: the upper bound is 1 − α^(1/n).
        for (n, c) in [(10usize, 0.9), (50, 0.95), (200, 0.99)] {
            let alpha: f64 = 1.0 - c;
            let [lo, hi] = clopper_pearson(n, n, c);
            assert!(
                (lo - alpha.powf(1.0 / n as f64)).abs() < 1e-9,
                "{n} {c}: {lo}"
            );
            assert_eq!(hi, 1.0);
            let [lo, hi] = clopper_pearson(0, n, c);
            assert_eq!(lo, 0.0);
            assert!(
                (hi - (1.0 - alpha.powf(1.0 / n as f64))).abs() < 1e-9,
                "{n} {c}: {hi}"
            );
        }
        // n = 1, k = 1 at 0.9: the lower bound solves p = 0.1.
        assert!((clopper_pearson(1, 1, 0.9)[0] - 0.1).abs() < 1e-9);
        // The bounds bracket k/n, tighten with n, and are at least as wide as Wilson's
        // one-sided bounds for a rate near 1.
        for (k, n) in [(45usize, 50usize), (90, 100), (3, 4)] {
            let [lo, hi] = clopper_pearson(k, n, 0.95);
            let rate = k as f64 / n as f64;
            assert!(lo < rate && rate < hi, "{k}/{n}: [{lo}, {hi}]");
            let w = super::super::wilson(k, n, super::super::normal_quantile(0.95));
            assert!(lo <= w[0] + 1e-9, "{k}/{n}: CP {lo} above Wilson {}", w[0]);
        }
        // R's binom.test(47, 50): 95 percent confidence interval 0.8345181 0.9874514.
        let lo = clopper_pearson(47, 50, 0.975)[0];
        let hi = clopper_pearson(47, 50, 0.975)[1];
        assert!(
            (lo - 0.834_518_1).abs() < 1e-6 && (hi - 0.987_451_4).abs() < 1e-6,
            "{lo} {hi}"
        );
        let [lo50, _] = clopper_pearson(45, 50, 0.95);
        let [lo500, _] = clopper_pearson(450, 500, 0.95);
        assert!(lo500 > lo50);
    }

    #[test]
    fn newcombes_difference_interval_matches_the_paper_and_brackets_the_difference() {
        let z = super::super::normal_quantile(0.975);
        // Newcombe (1998), Table II, example (a): 56/70 − 48/80 = 0.2000, method 10:
        // 0.0524 to 0.3339.
        let [lo, hi] = newcombe_difference(56, 70, 48, 80, z);
        assert!(
            (lo - 0.0524).abs() < 5e-4 && (hi - 0.3339).abs() < 5e-4,
            "{lo} {hi}"
        );
        // At the boundary, 10/10 − 0/10: the interval ends at 1 and reaches below it by the
        // two Wilson intervals' inner halves (each 0.2775 wide) in quadrature.
        let [lo, hi] = newcombe_difference(10, 10, 0, 10, z);
        let w = 1.0 - super::super::wilson(10, 10, z)[0];
        assert!((lo - (1.0 - w * 2f64.sqrt())).abs() < 1e-12 && (hi - 1.0).abs() < 1e-12);
        assert!((w - 0.2775).abs() < 5e-4, "{w}");
        // One image of 40 against one of 100 is not a gap these counts can tell.
        let [lo, hi] = newcombe_difference(35, 40, 94, 100, z);
        assert!(lo < 0.0 && hi > 0.0, "{lo} {hi}");
        // The same rates at 100 times the counts are.
        let [lo, hi] = newcombe_difference(3500, 4000, 9400, 10000, z);
        assert!(lo < hi && hi < 0.0, "{lo} {hi}");
    }
}
