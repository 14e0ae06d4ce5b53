//! The discrete DMP: fitting from demonstrations and integrating rollouts.

use super::basis::Basis;
use super::canonical::CanonicalSystem;
use super::error::DmpError;
use super::smooth::smooth_derivatives;
use serde::{Deserialize, Serialize};

/// How the forcing term scales with a new start and goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scaling {
    /// Ijspeert 2013: s = g − y0, so a new goal scales the demonstrated shape by
    /// (g − y0)/(g_demo − y0_demo). Blows up when the demonstration's goal is near its start.
    GoalDistance,
    /// Robust: as `GoalDistance` on DoFs whose demonstration travels at least a quarter of its
    /// range from start to goal; on the others (excursions that come back near their start) the
    /// forcing keeps the demonstration's amplitude (its range), so g ≈ y0 neither blows up nor
    /// mirrors the motion.
    #[default]
    DemoAmplitude,
}

/// Regression for the forcing-term weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Regression {
    /// Locally weighted regression (one weighted least-squares problem per basis function).
    Lwr,
    /// Ridge regression over the normalised basis with regulariser λ.
    Ridge {
        /// λ.
        lambda: f64,
    },
}

/// DMP hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DmpParams {
    /// Number of basis functions.
    pub n_basis: usize,
    /// α_z (β_z = α_z / 4 for critical damping).
    pub alpha_z: f64,
    /// β_z.
    pub beta_z: f64,
    /// The canonical system.
    pub canonical: CanonicalSystem,
    /// Forcing-term scaling.
    pub scaling: Scaling,
    /// Regression used by [`Dmp::fit`].
    pub regression: Regression,
    /// Half window of the smoothing differentiator in seconds.
    pub smoothing_half_window: f64,
    /// Phase-stopping gain α_e in 1/(1 + α_e·e²), e in rad (0 disables).
    pub phase_stop_gain: f64,
    /// Coupling α_c of the DMP's position to the robot's measured position in closed loop
    /// (Ijspeert 2013 §3.2: τẏ = z + α_c(y_actual − y)); default 0 (off): pulling the plan back
    /// to a held robot also hides the error that stops the phase.
    #[serde(default = "default_coupling")]
    pub tracking_coupling: f64,
}

fn default_coupling() -> f64 {
    0.0
}

impl Default for DmpParams {
    fn default() -> Self {
        Self {
            n_basis: 30,
            alpha_z: 25.0,
            beta_z: 25.0 / 4.0,
            canonical: CanonicalSystem::reaching(0.01),
            scaling: Scaling::DemoAmplitude,
            regression: Regression::Lwr,
            smoothing_half_window: 0.025,
            phase_stop_gain: 10_000.0,
            tracking_coupling: default_coupling(),
        }
    }
}

/// A sampled multi-DoF trajectory: `y[sample][dof]` at times `t` (and derivatives for rollouts).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Trajectory {
    /// Times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Positions.
    pub y: Vec<Vec<f64>>,
    /// Velocities (empty for a demonstration).
    #[serde(default)]
    pub yd: Vec<Vec<f64>>,
    /// Accelerations (empty for a demonstration).
    #[serde(default)]
    pub ydd: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Number of DoFs.
    pub fn dofs(&self) -> usize {
        self.y.first().map(|r| r.len()).unwrap_or(0)
    }

    /// Duration.
    pub fn duration(&self) -> f64 {
        match (self.t.first(), self.t.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Checks sample count, time monotonicity and finiteness.
    pub fn check(&self, min_samples: usize) -> Result<(), DmpError> {
        if self.t.len() < min_samples || self.y.len() != self.t.len() {
            return Err(DmpError::TooFewSamples {
                got: self.t.len().min(self.y.len()),
                min: min_samples,
            });
        }
        let d = self.dofs();
        for (i, row) in self.y.iter().enumerate() {
            if row.len() != d {
                return Err(DmpError::Dimension(format!(
                    "sample {i} has {} DoFs, sample 0 has {d}",
                    row.len()
                )));
            }
            if let Some(dof) = row.iter().position(|v| !v.is_finite()) {
                return Err(DmpError::NonFinite { index: i, dof });
            }
            if !self.t[i].is_finite() {
                return Err(DmpError::NonFinite { index: i, dof: 0 });
            }
            if i > 0 && !(self.t[i] > self.t[i - 1]) {
                return Err(DmpError::NonMonotoneTime {
                    index: i,
                    t0: self.t[i - 1],
                    t1: self.t[i],
                });
            }
        }
        Ok(())
    }
}

/// A fitted multi-DoF DMP (one transformation system per DoF, one shared canonical system).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dmp {
    /// Hyper-parameters.
    pub params: DmpParams,
    /// Basis functions.
    pub basis: Basis,
    /// Weights, `weights[dof][i]`.
    pub weights: Vec<Vec<f64>>,
    /// Demonstrated start (of the first demonstration).
    pub y0_demo: Vec<f64>,
    /// Demonstrated goal.
    pub g_demo: Vec<f64>,
    /// Demonstrated range per DoF (max − min).
    pub amplitude_demo: Vec<f64>,
    /// Per DoF: the forcing term scales with (g − y0) (else with the demo amplitude).
    pub goal_scaled: Vec<bool>,
    /// Demonstrated duration (the default τ).
    pub tau_demo: f64,
}

/// Minimum samples for a fit.
pub const MIN_FIT_SAMPLES: usize = 10;

/// The range a demonstration covers in DoF `j` (at least 1e-9).
fn demo_range(d: &Trajectory, j: usize) -> f64 {
    let (lo, hi) =
        d.y.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r[j]), hi.max(r[j]))
            });
    (hi - lo).max(1e-9)
}

/// The sums the forcing-term regression needs: LWR Σψξf and Σψξ² per basis; ridge the
/// normal equations.
struct Regressors {
    num: Vec<Vec<f64>>,
    den: Vec<f64>,
    ata: nalgebra::DMatrix<f64>,
    atb: Vec<nalgebra::DVector<f64>>,
    psi: Vec<f64>,
}

impl Regressors {
    fn new(nb: usize, dofs: usize) -> Self {
        Self {
            num: vec![vec![0.0; nb]; dofs],
            den: vec![0.0; nb],
            ata: nalgebra::DMatrix::<f64>::zeros(nb, nb),
            atb: vec![nalgebra::DVector::<f64>::zeros(nb); dofs],
            psi: vec![0.0; nb],
        }
    }

    /// Adds one demonstration's forcing-term targets.
    fn add(&mut self, d: &Trajectory, params: &DmpParams, basis: &Basis, goal_scaled: &[bool]) {
        let (nb, dofs) = (self.den.len(), goal_scaled.len());
        let (az, bz) = (params.alpha_z, params.beta_z);
        let tau = d.duration();
        let t0 = d.t[0];
        let (_, yd, ydd) = smooth_derivatives(&d.t, &d.y, params.smoothing_half_window);
        let y0 = &d.y[0];
        let g = &d.y[d.y.len() - 1];
        let s: Vec<f64> = (0..dofs)
            .map(|j| {
                if goal_scaled[j] {
                    nonzero(g[j] - y0[j])
                } else {
                    demo_range(d, j)
                }
            })
            .collect();
        let psi = &mut self.psi;
        for k in 0..d.t.len() {
            let x = params.canonical.phase_at(d.t[k] - t0, tau);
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
            for j in 0..dofs {
                let f = tau * tau * ydd[k][j] - az * (bz * (g[j] - d.y[k][j]) - tau * yd[k][j]);
                let target = f / s[j];
                match params.regression {
                    Regression::Lwr => {
                        let xt = x * target;
                        for (acc, p) in self.num[j].iter_mut().zip(psi.iter()) {
                            *acc += p * xt;
                        }
                    }
                    Regression::Ridge { .. } => {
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
    fn solve(self, regression: Regression) -> Result<Vec<Vec<f64>>, DmpError> {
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
            Regression::Ridge { lambda } => {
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

impl Dmp {
    /// Fits a DMP to one or more demonstrations of the same motion (same DoFs).
    pub fn fit(demos: &[Trajectory], params: DmpParams) -> Result<Self, DmpError> {
        let first = demos.first().ok_or(DmpError::TooFewSamples {
            got: 0,
            min: MIN_FIT_SAMPLES,
        })?;
        let dofs = first.dofs();
        if params.n_basis < 2
            || !(params.alpha_z > 0.0)
            || !(params.beta_z > 0.0)
            || !(params.canonical.alpha_x > 0.0)
        {
            return Err(DmpError::Parameter(
                "need n_basis >= 2 and alpha_z, beta_z, alpha_x > 0".into(),
            ));
        }
        for d in demos {
            d.check(MIN_FIT_SAMPLES)?;
            if d.dofs() != dofs {
                return Err(DmpError::Dimension(format!(
                    "demonstrations have {} and {} DoFs",
                    dofs,
                    d.dofs()
                )));
            }
        }
        let basis = Basis::new(params.n_basis, &params.canonical);
        let y0_demo = first.y[0].clone();
        let g_demo = first.y[first.y.len() - 1].clone();
        let amplitude_demo: Vec<f64> = (0..dofs)
            .map(|j| demos.iter().map(|d| demo_range(d, j)).sum::<f64>() / demos.len() as f64)
            .collect();
        let goal_scaled: Vec<bool> = (0..dofs)
            .map(|j| match params.scaling {
                Scaling::GoalDistance => true,
                Scaling::DemoAmplitude => {
                    (g_demo[j] - y0_demo[j]).abs() >= 0.25 * amplitude_demo[j]
                }
            })
            .collect();
        let mut acc = Regressors::new(basis.len(), dofs);
        for d in demos {
            acc.add(d, &params, &basis, &goal_scaled);
        }
        let weights = acc.solve(params.regression)?;
        Ok(Self {
            params,
            basis,
            weights,
            y0_demo,
            g_demo,
            amplitude_demo,
            goal_scaled,
            tau_demo: first.duration(),
        })
    }

    /// Number of DoFs.
    pub fn dofs(&self) -> usize {
        self.weights.len()
    }

    /// The forcing-term scale for a start and goal (per DoF).
    pub fn scale(&self, y0: &[f64], g: &[f64]) -> Vec<f64> {
        (0..self.dofs())
            .map(|j| {
                if self.goal_scaled[j] {
                    g[j] - y0[j]
                } else {
                    self.amplitude_demo[j]
                }
            })
            .collect()
    }

    /// Starts a rollout from (y0, ẏ0) to g with time constant τ.
    pub fn start(
        &self,
        y0: &[f64],
        yd0: &[f64],
        g: &[f64],
        tau: f64,
    ) -> Result<DmpRollout<'_>, DmpError> {
        let n = self.dofs();
        if y0.len() != n || yd0.len() != n || g.len() != n {
            return Err(DmpError::Dimension(format!(
                "start/velocity/goal have {}/{}/{} values for {n} DoFs",
                y0.len(),
                yd0.len(),
                g.len()
            )));
        }
        if !(tau > 0.0 && tau.is_finite()) {
            return Err(DmpError::Parameter(format!("tau = {tau}: expected > 0")));
        }
        if let Some(j) = y0.iter().chain(yd0).chain(g).position(|v| !v.is_finite()) {
            return Err(DmpError::NonFinite {
                index: 0,
                dof: j % n,
            });
        }
        Ok(DmpRollout {
            dmp: self,
            y: y0.to_vec(),
            z: yd0.iter().map(|v| v * tau).collect(),
            x: 1.0,
            g: g.to_vec(),
            g_target: g.to_vec(),
            y0: y0.to_vec(),
            s: self.scale(y0, g),
            tau,
            t: 0.0,
            psi: vec![0.0; self.basis.len()],
            last_slowdown: 1.0,
            f0: vec![0.0; n],
            f1: vec![0.0; n],
            f_at: None,
            step_cache: StepCache {
                h: f64::NAN,
                slowdown: f64::NAN,
                phase_factor: 1.0,
                goal_gain: 0.0,
                transition: [[0.0; 4]; 2],
            },
            window_start: 0,
        })
    }

    /// Offline rollout sampled every `dt` until t ≥ τ and the state has converged to within
    /// `tol` of the goal (at most 3τ).
    pub fn rollout(
        &self,
        y0: &[f64],
        yd0: &[f64],
        g: &[f64],
        tau: f64,
        dt: f64,
        tol: f64,
    ) -> Result<Trajectory, DmpError> {
        let mut r = self.start(y0, yd0, g, tau)?;
        let mut out = Trajectory {
            t: vec![0.0],
            y: vec![r.y.clone()],
            yd: vec![r.velocity()],
            ydd: vec![r.acceleration()],
        };
        while r.t < 3.0 * tau {
            r.step(dt, None);
            out.t.push(r.t);
            out.y.push(r.y.clone());
            out.yd.push(r.velocity());
            out.ydd.push(r.acceleration());
            if r.t >= tau && r.converged(tol) {
                break;
            }
        }
        Ok(out)
    }
}

fn nonzero(v: f64) -> f64 {
    if v.abs() < 1e-12 {
        1e-12_f64.copysign(v)
    } else {
        v
    }
}

/// Every DoF's forcing term at phase `x` before the scale s (Σψᵢwᵢ/Σψᵢ · x) into `out`, with the
/// basis evaluated once over its non-zero window (scanned from `from`); returns the window's
/// first index.
fn unscaled_forcing(dmp: &Dmp, x: f64, psi: &mut [f64], from: usize, out: &mut [f64]) -> usize {
    let (sum, a, b) = dmp.basis.eval_window(x, psi, from);
    let sum = sum.max(1e-300);
    let psi = &psi[a..b];
    for (o, w) in out.iter_mut().zip(&dmp.weights) {
        let mut acc = 0.0;
        for (p, wi) in psi.iter().zip(&w[a..b]) {
            acc += p * wi;
        }
        *o = acc / sum * x;
    }
    a
}

/// Constants of one sub-step length and slowdown.
#[derive(Debug, Clone, Copy)]
struct StepCache {
    h: f64,
    slowdown: f64,
    /// x(t + h) / x(t).
    phase_factor: f64,
    /// Goal-filter gain 1 − e^{−α_g h/τ}.
    goal_gain: f64,
    /// First two rows of e^{Mh} (u and z from u, z, f, ḟ).
    transition: [[f64; 4]; 2],
}

impl StepCache {
    /// The exact transition of the linear part over a sub-step `h` at time constant `tau`
    /// (`slowdown` and `h` key the cache), the phase decay and the goal filter's gain.
    fn new(p: &DmpParams, h: f64, slowdown: f64, tau: f64) -> Self {
        let it = 1.0 / tau;
        let alpha_g = p.alpha_z / 2.0;
        #[rustfmt::skip]
        let m = nalgebra::Matrix4::new(
            0.0, it, 0.0, 0.0,
            -p.alpha_z * p.beta_z * it, -p.alpha_z * it, it, 0.0,
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, 0.0, 0.0,
        );
        let e = (m * h).exp();
        Self {
            h,
            slowdown,
            phase_factor: (-p.canonical.alpha_x * h / tau).exp(),
            goal_gain: 1.0 - (-alpha_g * h / tau).exp(),
            transition: [
                [e[(0, 0)], e[(0, 1)], e[(0, 2)], e[(0, 3)]],
                [e[(1, 0)], e[(1, 1)], e[(1, 2)], e[(1, 3)]],
            ],
        }
    }
}

/// A DMP being executed: integrates the transformation systems exactly for a forcing term that
/// is linear over each sub-step (sub-steps of at most 2 ms), the phase in closed form, a
/// first-order goal filter for online goal changes, and phase stopping on tracking error.
#[derive(Debug, Clone)]
pub struct DmpRollout<'a> {
    dmp: &'a Dmp,
    /// Positions.
    pub y: Vec<f64>,
    /// Scaled velocities z = τẏ.
    pub z: Vec<f64>,
    /// Phase.
    pub x: f64,
    /// Current (filtered) goal.
    pub g: Vec<f64>,
    g_target: Vec<f64>,
    y0: Vec<f64>,
    s: Vec<f64>,
    /// Time constant.
    pub tau: f64,
    /// Elapsed time.
    pub t: f64,
    psi: Vec<f64>,
    last_slowdown: f64,
    /// Forcing terms (before the scale) at the start and end of a sub-step, per DoF.
    f0: Vec<f64>,
    f1: Vec<f64>,
    /// The phase `f1` was computed at.
    f_at: Option<f64>,
    /// First basis index of the last forcing window.
    window_start: usize,
    /// Constants of the last sub-step length and slowdown.
    step_cache: StepCache,
}

impl DmpRollout<'_> {
    /// Changes the goal during execution; the goal moves there smoothly (τġ = α_g(g* − g)),
    /// so position, velocity and acceleration stay continuous.
    pub fn set_goal(&mut self, g: &[f64]) {
        self.g_target.copy_from_slice(g);
    }

    /// Velocities ẏ.
    pub fn velocity(&self) -> Vec<f64> {
        let tau = self.tau * self.last_slowdown;
        self.z.iter().map(|z| z / tau).collect()
    }

    /// Accelerations ÿ at the current state.
    pub fn acceleration(&self) -> Vec<f64> {
        let mut psi = self.psi.clone();
        let mut f = vec![0.0; self.y.len()];
        unscaled_forcing(self.dmp, self.x, &mut psi, 0, &mut f);
        let tau = self.tau * self.last_slowdown;
        let p = &self.dmp.params;
        (0..self.y.len())
            .map(|j| {
                (p.alpha_z * (p.beta_z * (self.g[j] - self.y[j]) - self.z[j]) + f[j] * self.s[j])
                    / (tau * tau)
            })
            .collect()
    }

    /// The last phase-stopping factor 1 + α_e e² (1 when the robot tracks).
    pub fn slowdown(&self) -> f64 {
        self.last_slowdown
    }

    /// Whether every DoF is within `tol` of the goal and nearly at rest.
    pub fn converged(&self, tol: f64) -> bool {
        self.y
            .iter()
            .zip(&self.g_target)
            .all(|(y, g)| (y - g).abs() < tol)
            && self.velocity().iter().all(|v| v.abs() < 10.0 * tol)
    }

    /// Fills `f0` or `f1` with every DoF's forcing term at phase `x`, before the scale s
    /// (Σψᵢwᵢ/Σψᵢ · x): the basis is evaluated once for all DoFs, over its non-zero window.
    fn forcing_all(&mut self, x: f64, which: u8) {
        let out = match which {
            0 => &mut self.f0,
            _ => &mut self.f1,
        };
        // The phase only decreases (x > 0), so the window only moves to higher indices.
        self.window_start = unscaled_forcing(self.dmp, x, &mut self.psi, self.window_start, out);
    }

    /// Advances by `dt`. With `actual` (the robot's measured positions) the phase and the
    /// transformation systems slow down by 1 + α_e‖y − y_actual‖² (phase stopping).
    ///
    /// The transformation system is linear with the forcing as its input, so each sub-step is
    /// integrated exactly for a forcing that varies linearly across it (first-order hold):
    /// [u, z, f, ḟ] ← e^{Mh}·[u, z, f, ḟ] with u = y − g. One forcing evaluation per sub-step.
    pub fn step(&mut self, dt: f64, actual: Option<&[f64]>) {
        let slowdown = match actual {
            Some(a) => {
                let e2: f64 = self.y.iter().zip(a).map(|(y, a)| (y - a) * (y - a)).sum();
                1.0 + self.dmp.params.phase_stop_gain * e2
            }
            None => 1.0,
        };
        self.last_slowdown = slowdown;
        let tau = self.tau * slowdown;
        let n_sub = (dt / 0.002).ceil().max(1.0) as usize;
        let h = dt / n_sub as f64;
        let p = self.dmp.params;
        let n = self.y.len();
        // Per-step constants, recomputed only when h or the slowdown change.
        if self.step_cache.h != h || self.step_cache.slowdown != slowdown {
            self.step_cache = StepCache::new(&p, h, slowdown, tau);
        }
        let c = self.step_cache;
        let [e0, e1] = c.transition;
        for _ in 0..n_sub {
            let x0 = self.x;
            let x1 = x0 * c.phase_factor;
            // The end of one sub-step is the start of the next: reuse its forcing.
            if self.f_at == Some(x0) {
                std::mem::swap(&mut self.f0, &mut self.f1);
            } else {
                self.forcing_all(x0, 0);
            }
            self.forcing_all(x1, 2);
            self.f_at = Some(x1);
            for j in 0..n {
                // Goal filter (exact for the step) and the forcing scale that follows the goal.
                self.g[j] += c.goal_gain * (self.g_target[j] - self.g[j]);
                let sj = if self.dmp.goal_scaled[j] {
                    self.g[j] - self.y0[j]
                } else {
                    self.dmp.amplitude_demo[j]
                };
                self.s[j] = sj;
                let (f0, f1) = (self.f0[j] * sj, self.f1[j] * sj);
                let (u, z, r) = (self.y[j] - self.g[j], self.z[j], (f1 - f0) / h);
                self.y[j] = self.g[j] + e0[0] * u + e0[1] * z + e0[2] * f0 + e0[3] * r;
                self.z[j] = e1[0] * u + e1[1] * z + e1[2] * f0 + e1[3] * r;
            }
            self.x = x1;
            if let Some(a) = actual
                && p.tracking_coupling > 0.0
            {
                let k = 1.0 - (-p.tracking_coupling * h / tau).exp();
                for j in 0..n {
                    self.y[j] += k * (a[j] - self.y[j]);
                }
            }
        }
        // Elapsed *phase* time: what the DMP has progressed, in the demonstration's time units.
        self.t += dt / slowdown;
    }
}
