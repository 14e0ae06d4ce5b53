//! Gaussian basis functions in phase, centred evenly in time.

use super::canonical::CanonicalSystem;
use serde::{Deserialize, Serialize};

/// ψᵢ(x) = exp(−hᵢ(x − cᵢ)²), centres cᵢ = exp(−α_x·i/(n−1)) (evenly spaced in time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    /// Centres in phase.
    pub centers: Vec<f64>,
    /// Inverse widths.
    pub widths: Vec<f64>,
}

impl Basis {
    /// `n` basis functions for a canonical system; neighbours overlap at about half height.
    pub fn new(n: usize, cs: &CanonicalSystem) -> Self {
        let n = n.max(2);
        let centers: Vec<f64> = (0..n)
            .map(|i| (-cs.alpha_x * i as f64 / (n - 1) as f64).exp())
            .collect();
        let widths = (0..n)
            .map(|i| {
                let d = if i + 1 < n {
                    centers[i] - centers[i + 1]
                } else {
                    centers[i - 1] - centers[i]
                };
                // exp(−h (d/2)²) = 0.5 at the midpoint between neighbours.
                4.0 * std::f64::consts::LN_2 / (d * d)
            })
            .collect();
        Self { centers, widths }
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.centers.len()
    }

    /// Always false: a basis has at least two functions.
    pub fn is_empty(&self) -> bool {
        self.centers.is_empty()
    }

    /// Fills `out` with ψᵢ(x) and returns (Σψᵢ, first, end): only `out[first..end]` is
    /// non-negligible (the centres decrease with i, so that set is contiguous) and set.
    /// Scanning starts at `from`: a rollout's phase only decreases, so the window of the last
    /// evaluation is a valid start for the next.
    pub fn eval_window(&self, x: f64, out: &mut [f64], from: usize) -> (f64, usize, usize) {
        let (mut first, mut end) = (usize::MAX, 0);
        let mut sum = 0.0;
        let from = from.min(self.centers.len());
        for (i, (c, h)) in self.centers.iter().zip(&self.widths).enumerate().skip(from) {
            let d = x - c;
            let e = h * d * d;
            if e <= 40.0 {
                let v = (-e).exp();
                out[i] = v;
                sum += v;
                first = first.min(i);
                end = i + 1;
            } else if end > 0 {
                break; // past the window: the rest are further away still
            }
        }
        if first == usize::MAX {
            first = from;
            end = from;
        }
        (sum, first, end)
    }

    /// Fills `out` with ψᵢ(x) and returns Σψᵢ.
    pub fn eval(&self, x: f64, out: &mut [f64]) -> f64 {
        let mut sum = 0.0;
        for ((o, c), h) in out.iter_mut().zip(&self.centers).zip(&self.widths) {
            let d = x - c;
            let e = h * d * d;
            // Beyond 40 the Gaussian is < 5e-18: skip the exp.
            *o = if e > 40.0 { 0.0 } else { (-e).exp() };
            sum += *o;
        }
        sum
    }
}
