//! The forcing-term regression: targets from a demonstration against the moving goal, and the
//! locally weighted or ridge solution for the basis weights.

use super::basis::Basis;
use super::error::DmpError;
use super::quintic::Quintic;
use super::smooth::smooth_derivatives;
use super::system::{DmpParams, Regression, Trajectory};

/// A demonstration with its derivatives: the trajectory's own when it carries them (the fit
/// stage differentiates the whole demonstration once, so that a sub-task's boundary velocity is
/// the same at the end of one segment and the start of the next), else smoothed here.
pub(super) struct Differentiated<'a> {
    pub demo: &'a Trajectory,
    pub yd: Vec<Vec<f64>>,
    pub ydd: Vec<Vec<f64>>,
}

impl<'a> Differentiated<'a> {
    pub fn new(demo: &'a Trajectory, half_window: f64) -> Self {
        let n = demo.t.len();
        if demo.yd.len() == n && demo.ydd.len() == n {
            return Self {
                demo,
                yd: demo.yd.clone(),
                ydd: demo.ydd.clone(),
            };
        }
        let (_, yd, ydd) = smooth_derivatives(&demo.t, &demo.y, half_window);
        Self { demo, yd, ydd }
    }

    /// The moving goal of DoF `j`: from the first sample's state to the last's.
    pub fn quintic(&self, j: usize) -> Quintic {
        let (d, last) = (self.demo, self.demo.t.len() - 1);
        let tau = d.duration();
        Quintic {
            y0: d.y[0][j],
            v0: tau * self.yd[0][j],
            g: d.y[last][j],
            vg: tau * self.yd[last][j],
            ag: tau * tau * self.ydd[last][j],
        }
    }
}

/// The sums the forcing-term regression needs: LWR Σψxf and Σψx² per basis; ridge the normal
/// equations.
pub(super) struct Regressors {
    num: Vec<Vec<f64>>,
    den: Vec<f64>,
    ata: nalgebra::DMatrix<f64>,
    atb: Vec<nalgebra::DVector<f64>>,
    psi: Vec<f64>,
}

impl Regressors {
    pub fn new(nb: usize, dofs: usize) -> Self {
        Self {
            num: vec![vec![0.0; nb]; dofs],
            den: vec![0.0; nb],
            ata: nalgebra::DMatrix::<f64>::zeros(nb, nb),
            atb: vec![nalgebra::DVector::<f64>::zeros(nb); dofs],
            psi: vec![0.0; nb],
        }
    }

    /// Adds one demonstration's forcing-term targets: what the transformation system
    /// τ²ÿ = α_z(β_z(p − y) + τ(ṗ − ẏ)) + τ²p̈ + f needs beyond its moving goal p to follow the
    /// demonstration (the forcing is unscaled at the demonstration's own start and goal).
    pub fn add(&mut self, d: &Differentiated<'_>, params: &DmpParams, basis: &Basis) {
        let nb = self.den.len();
        let demo = d.demo;
        let dofs = demo.dofs();
        let (az, bz) = (params.alpha_z, params.beta_z);
        let tau = demo.duration();
        let t0 = demo.t[0];
        let quintics: Vec<Quintic> = (0..dofs).map(|j| d.quintic(j)).collect();
        let psi = &mut self.psi;
        for k in 0..demo.t.len() {
            let s = (demo.t[k] - t0) / tau;
            let x = params.canonical.phase_at(demo.t[k] - t0, tau);
            let sum = basis.eval(x, psi).max(1e-300);
            if matches!(params.regression, Regression::Ridge { .. }) {
                for a in 0..nb {
                    let pa = psi[a] / sum * x;
                    if pa == 0.0 {
                        continue;
                    }
                    for b in 0..nb {
                        self.ata[(a, b)] += pa * psi[b] / sum * x;
                    }
                }
            }
            for (j, q) in quintics.iter().enumerate() {
                let (p, vp, ap) = q.eval(s);
                let (y, v, a) = (demo.y[k][j], tau * d.yd[k][j], tau * tau * d.ydd[k][j]);
                let target = a - az * (bz * (p - y) + vp - v) - ap;
                match params.regression {
                    Regression::Lwr => {
                        let xt = x * target;
                        for (acc, p) in self.num[j].iter_mut().zip(psi.iter()) {
                            *acc += p * xt;
                        }
                    }
                    Regression::Ridge { .. } | Regression::Trajectory { .. } => {
                        for i in 0..nb {
                            self.atb[j][i] += psi[i] / sum * x * target;
                        }
                    }
                }
            }
            if params.regression == Regression::Lwr {
                for i in 0..nb {
                    self.den[i] += psi[i] * x * x;
                }
            }
        }
    }

    /// The basis weights of every DoF.
    pub fn solve(self, regression: Regression) -> Result<Vec<Vec<f64>>, DmpError> {
        let nb = self.den.len();
        Ok(match regression {
            Regression::Lwr => self
                .num
                .iter()
                .map(|n| {
                    n.iter()
                        .zip(&self.den)
                        .map(|(a, b)| if *b > 1e-300 { a / b } else { 0.0 })
                        .collect()
                })
                .collect(),
            Regression::Ridge { lambda } | Regression::Trajectory { lambda } => {
                let m = self.ata + nalgebra::DMatrix::<f64>::identity(nb, nb) * lambda.max(0.0);
                let chol = m.cholesky().ok_or_else(|| {
                    DmpError::Parameter(
                        "ridge normal equations are singular: increase ridge_lambda".into(),
                    )
                })?;
                self.atb
                    .iter()
                    .map(|b| chol.solve(b).iter().copied().collect())
                    .collect()
            }
        })
    }
}
