//! Trajectory-space regression: the deviation of a rollout from its moving goal is linear in the
//! forcing-term weights (the transformation system is linear with the forcing as its input), so
//! the weights whose rollout comes closest to the demonstration at its own samples, with its goal
//! reached at rest relative to the moving goal at τ, solve one ridge least-squares problem.
//! The responses are integrated with the rollout's own scheme (exact transition, first-order
//! hold of the forcing, sub-steps of at most 2 ms), so the fit and the replay agree exactly.

use super::basis::Basis;
use super::error::DmpError;
use super::regress::Differentiated;
use super::rollout::StepCache;
use super::system::DmpParams;
use nalgebra::{DMatrix, DVector};

/// How much more the end state (position and velocity at τ) weighs than one sample.
const END_WEIGHT: f64 = 30.0;

/// The normal equations over every demonstration added.
pub(super) struct TrajectoryFit {
    ata: DMatrix<f64>,
    atb: Vec<DVector<f64>>,
}

impl TrajectoryFit {
    pub fn new(nb: usize, dofs: usize) -> Self {
        Self {
            ata: DMatrix::zeros(nb, nb),
            atb: vec![DVector::zeros(nb); dofs],
        }
    }

    /// Adds one demonstration: a row per sample (the deviation e = y − p the weights must
    /// produce there) and two for the end (e and τė at τ, both 0 by the moving goal's
    /// construction), weighted [`END_WEIGHT`].
    pub fn add(&mut self, d: &Differentiated<'_>, params: &DmpParams, basis: &Basis) {
        let demo = d.demo;
        let (tau, dofs, nb) = (demo.duration(), demo.dofs(), basis.len());
        let t0 = demo.t[0];
        let times: Vec<f64> = demo.t.iter().map(|t| t - t0).collect();
        let (e, ze_end) = responses(params, basis, &times, tau);
        let quintics: Vec<_> = (0..dofs).map(|j| d.quintic(j)).collect();
        let (n, last) = (times.len(), times.len() - 1);
        // One row per sample plus the end velocity; weighted rows W·a, W·target.
        let mut a = DMatrix::<f64>::zeros(n + 1, nb);
        let mut b = DMatrix::<f64>::zeros(n + 1, dofs);
        for (k, row) in e.iter().enumerate() {
            let w = if k == last { END_WEIGHT } else { 1.0 };
            let s = times[k] / tau;
            for (i, v) in row.iter().enumerate() {
                a[(k, i)] = w * v;
            }
            for (j, q) in quintics.iter().enumerate() {
                b[(k, j)] = w * (demo.y[k][j] - q.eval(s).0);
            }
        }
        for (i, v) in ze_end.iter().enumerate() {
            a[(n, i)] = END_WEIGHT * v;
        }
        for (j, q) in quintics.iter().enumerate() {
            b[(n, j)] = END_WEIGHT * (tau * d.yd[last][j] - q.vg);
        }
        self.ata += a.tr_mul(&a);
        let atb = a.tr_mul(&b);
        for (j, col) in self.atb.iter_mut().enumerate() {
            *col += atb.column(j);
        }
    }

    /// The weights of every DoF: ridge with λ relative to the mean diagonal of AᵀA.
    pub fn solve(self, lambda: f64) -> Result<Vec<Vec<f64>>, DmpError> {
        let nb = self.ata.nrows();
        let scale = (0..nb).map(|i| self.ata[(i, i)]).sum::<f64>() / nb as f64;
        let m =
            &self.ata + DMatrix::<f64>::identity(nb, nb) * (lambda.max(0.0) * scale.max(1e-300));
        let chol = m.cholesky().ok_or_else(|| {
            DmpError::Parameter("trajectory regression is singular: increase ridge_lambda".into())
        })?;
        Ok(self
            .atb
            .iter()
            .map(|b| chol.solve(b).iter().copied().collect())
            .collect())
    }
}

/// The deviation e at each of `times` (from 0, ending at τ) and τė at τ of the transformation
/// system driven by each basis function's forcing x·ψᵢ/Σψ alone (unit weight), from rest.
fn responses(
    params: &DmpParams,
    basis: &Basis,
    times: &[f64],
    tau: f64,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let nb = basis.len();
    let (mut e, mut ze) = (vec![0.0; nb], vec![0.0; nb]);
    let mut psi = vec![0.0; nb];
    let forcing = |x: f64, psi: &mut [f64], out: &mut [f64]| {
        let sum = basis.eval(x, psi).max(1e-300);
        for (o, p) in out.iter_mut().zip(psi.iter()) {
            *o = p / sum * x;
        }
    };
    let (mut f0, mut f1) = (vec![0.0; nb], vec![0.0; nb]);
    let mut out = vec![e.clone()];
    let mut x = 1.0;
    forcing(x, &mut psi, &mut f1);
    for w in times.windows(2) {
        let dt = w[1] - w[0];
        let n_sub = (dt / 0.002).ceil().max(1.0) as usize;
        let c = StepCache::new(params, dt / n_sub as f64, tau);
        let [r0, r1] = c.transition;
        for _ in 0..n_sub {
            std::mem::swap(&mut f0, &mut f1);
            x *= c.phase_factor;
            forcing(x, &mut psi, &mut f1);
            for i in 0..nb {
                let (u, z, r) = (e[i], ze[i], (f1[i] - f0[i]) / c.h);
                e[i] = r0[0] * u + r0[1] * z + r0[2] * f0[i] + r0[3] * r;
                ze[i] = r1[0] * u + r1[1] * z + r1[2] * f0[i] + r1[3] * r;
            }
        }
        out.push(e.clone());
    }
    (out, ze)
}
