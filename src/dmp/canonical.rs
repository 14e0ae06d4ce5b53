//! The canonical system τẋ = −α_x x (Ijspeert 2013 eq. 2), with phase stopping (§3.2):
//! τẋ = −α_x x / (1 + α_e·e²) where e is the tracking error.

use serde::{Deserialize, Serialize};

/// The shared phase of a multi-DoF DMP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CanonicalSystem {
    /// Decay rate α_x.
    pub alpha_x: f64,
}

impl CanonicalSystem {
    /// A canonical system that decays to `x_end` at t = τ: α_x = −ln(x_end).
    pub fn reaching(x_end: f64) -> Self {
        Self {
            alpha_x: -x_end.clamp(1e-12, 0.999_999).ln(),
        }
    }

    /// Closed form x(t) = exp(−α_x t / τ).
    pub fn phase_at(&self, t: f64, tau: f64) -> f64 {
        (-self.alpha_x * t / tau).exp()
    }

    /// Time at which the phase reaches x (inverse of [`Self::phase_at`]).
    pub fn time_of(&self, x: f64, tau: f64) -> f64 {
        -x.max(1e-300).ln() * tau / self.alpha_x
    }

    /// One step of length dt with the phase-stopping factor 1/(1 + α_e e²); exact for a
    /// constant factor over the step.
    pub fn step(&self, x: f64, dt: f64, tau: f64, slowdown: f64) -> f64 {
        x * (-self.alpha_x * dt / (tau * slowdown)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stepping_matches_the_closed_form() {
        let cs = CanonicalSystem::reaching(0.01);
        assert!((cs.phase_at(2.0, 2.0) - 0.01).abs() < 1e-12);
        let mut x = 1.0;
        for _ in 0..1000 {
            x = cs.step(x, 0.001, 1.3, 1.0);
        }
        assert!((x - cs.phase_at(1.0, 1.3)).abs() < 1e-12);
        assert!((cs.time_of(cs.phase_at(0.7, 1.3), 1.3) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn slowdown_stretches_time() {
        let cs = CanonicalSystem::reaching(0.01);
        let fast = cs.step(1.0, 0.1, 1.0, 1.0);
        let slow = cs.step(1.0, 0.1, 1.0, 100.0);
        assert!(slow > fast && (1.0 - slow) < (1.0 - fast) / 50.0);
    }
}
