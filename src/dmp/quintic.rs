//! The moving goal of a DMP with final velocity (Mülling et al. 2013): a quintic that leaves the
//! start with its position and velocity (and no acceleration) and meets the goal with the
//! demonstration's final velocity and acceleration at t = τ; the goal itself after τ.

/// One DoF's boundary conditions, with velocities and accelerations in units of τ (τẏ, τ²ÿ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    /// Start position y₀.
    pub y0: f64,
    /// τ·ẏ₀.
    pub v0: f64,
    /// Goal g.
    pub g: f64,
    /// τ·ġ (final velocity).
    pub vg: f64,
    /// τ²·g̈ (final acceleration).
    pub ag: f64,
}

impl Quintic {
    /// (p, τṗ, τ²p̈) at normalised time s = t/τ; for s ≥ 1 the goal at rest.
    pub fn eval(&self, s: f64) -> (f64, f64, f64) {
        if s >= 1.0 {
            return (self.g, 0.0, 0.0);
        }
        let s = s.max(0.0);
        let (s2, s3) = (s * s, s * s * s);
        let (s4, s5) = (s3 * s, s3 * s2);
        // Quintic Hermite basis: position, first and second derivative in s.
        let h00 = [
            1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5,
            -30.0 * s2 + 60.0 * s3 - 30.0 * s4,
            -60.0 * s + 180.0 * s2 - 120.0 * s3,
        ];
        let h10 = [
            s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5,
            1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
            -36.0 * s + 96.0 * s2 - 60.0 * s3,
        ];
        let h11 = [
            -4.0 * s3 + 7.0 * s4 - 3.0 * s5,
            -12.0 * s2 + 28.0 * s3 - 15.0 * s4,
            -24.0 * s + 84.0 * s2 - 60.0 * s3,
        ];
        let h21 = [
            0.5 * (s3 - 2.0 * s4 + s5),
            0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4),
            0.5 * (6.0 * s - 24.0 * s2 + 20.0 * s3),
        ];
        // h01 = 1 − h00 in position; its derivatives are the negated h00 derivatives.
        let d = self.g - self.y0;
        let at = |k: usize| {
            let h01 = if k == 0 { 1.0 - h00[0] } else { -h00[k] };
            let base = if k == 0 { self.y0 } else { 0.0 };
            base + h01 * d + h10[k] * self.v0 + h11[k] * self.vg + h21[k] * self.ag
        };
        (at(0), at(1), at(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meets_its_boundary_conditions_and_its_own_derivatives() {
        let q = Quintic {
            y0: 0.3,
            v0: -0.8,
            g: 1.1,
            vg: 0.5,
            ag: -2.0,
        };
        let (p, v, a) = q.eval(0.0);
        assert!((p - 0.3).abs() < 1e-12 && (v + 0.8).abs() < 1e-12 && a.abs() < 1e-12);
        let (p, v, a) = q.eval(1.0 - 1e-12);
        assert!((p - 1.1).abs() < 1e-9 && (v - 0.5).abs() < 1e-9 && (a + 2.0).abs() < 1e-8);
        // Central differences in s agree with the analytic derivatives.
        let h = 1e-5;
        for s in [0.1, 0.37, 0.8] {
            let (p0, v0, _) = q.eval(s - h);
            let (_, v, a) = q.eval(s);
            let (p1, v1, _) = q.eval(s + h);
            assert!(((p1 - p0) / (2.0 * h) - v).abs() < 1e-7, "s {s}");
            assert!(((v1 - v0) / (2.0 * h) - a).abs() < 1e-6, "s {s}");
        }
        assert_eq!(q.eval(1.5), (1.1, 0.0, 0.0));
    }
}
