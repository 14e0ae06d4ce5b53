//! Stepping a DMP: the moving goal in closed form, the rest (the deviation from it, driven by
//! the forcing term) integrated exactly for a forcing that is linear over each sub-step.

use super::error::DmpError;
use super::quintic::Quintic;
use super::system::{Dmp, DmpParams};

impl Dmp {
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
            e: vec![0.0; n],
            ze: vec![0.0; n],
            past_tau: false,
            x: 1.0,
            g: g.to_vec(),
            g_target: g.to_vec(),
            y0: y0.to_vec(),
            v0: yd0.iter().map(|v| v * tau).collect(),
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
                phase_factor: 1.0,
                goal_gain: 0.0,
                transition: [[0.0; 4]; 2],
            },
            window_start: 0,
        })
    }
}

/// Every DoF's forcing term at phase `x` before the scale s (Σψᵢwᵢ/Σψᵢ · x) into `out`, with the
/// basis evaluated once over its non-zero window (scanned from `from`); returns the window's
/// first index. (The rollout switches it off once the phase time has reached τ.)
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

/// Constants of one sub-step length (in phase time).
#[derive(Debug, Clone, Copy)]
pub(super) struct StepCache {
    pub h: f64,
    /// x(t + h) / x(t).
    pub phase_factor: f64,
    /// Goal-filter gain 1 − e^{−α_g h/τ}.
    goal_gain: f64,
    /// First two rows of e^{Mh} (e and τė from e, τė, f, ḟ).
    pub transition: [[f64; 4]; 2],
}

impl StepCache {
    /// The exact transition of the linear part over a phase-time sub-step `h` at time constant
    /// `tau`, the phase decay and the goal filter's gain.
    pub fn new(p: &DmpParams, h: f64, tau: f64) -> Self {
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
            phase_factor: (-p.canonical.alpha_x * h / tau).exp(),
            goal_gain: 1.0 - (-alpha_g * h / tau).exp(),
            transition: [
                [e[(0, 0)], e[(0, 1)], e[(0, 2)], e[(0, 3)]],
                [e[(1, 0)], e[(1, 1)], e[(1, 2)], e[(1, 3)]],
            ],
        }
    }
}

/// A DMP being executed: the moving goal p(t) in closed form, the deviation e = y − p (a
/// critically damped system driven by the forcing term) integrated exactly for a forcing that
/// is linear over each sub-step (sub-steps of at most 2 ms), the phase in closed form, a
/// first-order goal filter for online goal changes, and phase stopping on tracking error.
#[derive(Debug, Clone)]
pub struct DmpRollout<'a> {
    dmp: &'a Dmp,
    /// Positions.
    pub y: Vec<f64>,
    /// Scaled velocities τẏ (in phase time).
    z: Vec<f64>,
    /// Deviation from the moving goal, e = y − p, and τė.
    e: Vec<f64>,
    ze: Vec<f64>,
    /// Whether the phase time has reached τ (the moving goal rests at the goal).
    past_tau: bool,
    /// Phase.
    pub x: f64,
    /// Current (filtered) goal.
    pub g: Vec<f64>,
    g_target: Vec<f64>,
    y0: Vec<f64>,
    /// τ·ẏ₀.
    v0: Vec<f64>,
    s: Vec<f64>,
    /// Time constant.
    pub tau: f64,
    /// Elapsed phase time: what the DMP has progressed, in the demonstration's time units.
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
    /// Constants of the last sub-step length.
    step_cache: StepCache,
}

impl DmpRollout<'_> {
    /// Changes the goal during execution; the goal moves there smoothly (τġ = α_g(g* − g)),
    /// so position, velocity and acceleration stay continuous.
    pub fn set_goal(&mut self, g: &[f64]) {
        self.g_target.copy_from_slice(g);
    }

    /// DoF `j`'s moving goal at the current goal and scale.
    fn quintic(&self, j: usize) -> Quintic {
        // The demonstrated end velocity and acceleration are part of the shape: in units of
        // the phase (τ_demo·ġ), so that a slower execution also arrives slower.
        let s = self.s[j];
        let (tau, d) = (self.dmp.tau_demo, self.dmp);
        Quintic {
            y0: self.y0[j],
            v0: self.v0[j],
            g: self.g[j],
            vg: tau * d.gd_demo[j] * s,
            ag: tau * tau * d.gdd_demo[j] * s,
        }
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
        if !self.past_tau {
            unscaled_forcing(self.dmp, self.x, &mut psi, 0, &mut f);
        }
        let tau = self.tau * self.last_slowdown;
        let p = &self.dmp.params;
        let s = self.t / self.tau;
        (0..self.y.len())
            .map(|j| {
                let (_, _, ap) = self.quintic(j).eval(s);
                let ae = p.alpha_z * (-p.beta_z * self.e[j] - self.ze[j]) + f[j] * self.s[j];
                (ap + ae) / (tau * tau)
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

    /// Fills `f0` or `f1` with every DoF's forcing term at phase `x`, before the scale s.
    fn forcing_all(&mut self, x: f64, which: u8) {
        let out = match which {
            0 => &mut self.f0,
            _ => &mut self.f1,
        };
        if self.past_tau {
            out.fill(0.0);
            return;
        }
        // The phase only decreases (x > 0), so the window only moves to higher indices.
        self.window_start = unscaled_forcing(self.dmp, x, &mut self.psi, self.window_start, out);
    }

    /// One sub-step of `c.h` in phase time: the forcing at its ends (linear between), the goal
    /// filter, the exact transition of the deviation, the phase.
    fn advance(&mut self, c: &StepCache) {
        let (x0, x1) = (self.x, self.x * c.phase_factor);
        // The end of one sub-step is the start of the next: reuse its forcing.
        if self.f_at == Some(x0) {
            std::mem::swap(&mut self.f0, &mut self.f1);
        } else {
            self.forcing_all(x0, 0);
        }
        self.forcing_all(x1, 1);
        self.f_at = Some(x1);
        let [e0, e1] = c.transition;
        for j in 0..self.y.len() {
            // Goal filter (exact for the step) and the forcing scale that follows the goal.
            self.g[j] += c.goal_gain * (self.g_target[j] - self.g[j]);
            let sj = self.dmp.scale_of(j, self.y0[j], self.g[j]);
            self.s[j] = sj;
            let (f0, f1) = (self.f0[j] * sj, self.f1[j] * sj);
            let (u, z, r) = (self.e[j], self.ze[j], (f1 - f0) / c.h);
            self.e[j] = e0[0] * u + e0[1] * z + e0[2] * f0 + e0[3] * r;
            self.ze[j] = e1[0] * u + e1[1] * z + e1[2] * f0 + e1[3] * r;
        }
        self.x = x1;
        self.t += c.h;
        self.compose();
    }

    /// A sub-step of `h` that reaches τ: up to τ, then the moving goal stops at the goal (its
    /// velocity passes to the deviation, so that y and ẏ stay continuous) and the forcing is off.
    fn cross_tau(&mut self, h: f64) {
        let p = self.dmp.params;
        let h1 = (self.tau - self.t).clamp(0.0, h);
        if h1 > 0.0 {
            self.advance(&StepCache::new(&p, h1, self.tau));
        }
        for j in 0..self.y.len() {
            self.ze[j] += self.quintic(j).vg;
        }
        self.past_tau = true;
        self.f_at = None;
        self.t = self.t.max(self.tau);
        self.compose();
        if h - h1 > 0.0 {
            self.advance(&StepCache::new(&p, h - h1, self.tau));
        }
    }

    /// Position and τẏ from the moving goal and the deviation at the current phase time.
    fn compose(&mut self) {
        let s = self.t / self.tau;
        for j in 0..self.y.len() {
            let (p, vp, _) = self.quintic(j).eval(s);
            self.y[j] = p + self.e[j];
            self.z[j] = vp + self.ze[j];
        }
    }

    /// Advances by `dt`. With `actual` (the robot's measured positions) the DMP slows down by
    /// 1 + α_e‖y − y_actual‖² (phase stopping): it progresses dt / (1 + α_e‖…‖²) in phase time.
    ///
    /// The deviation e = y − p is linear with the forcing as its input, so each sub-step is
    /// integrated exactly for a forcing that varies linearly across it (first-order hold):
    /// [e, τė, f, ḟ] ← e^{Mh}·[e, τė, f, ḟ]. One forcing evaluation per sub-step.
    pub fn step(&mut self, dt: f64, actual: Option<&[f64]>) {
        let slowdown = match actual {
            Some(a) => {
                let e2: f64 = self.y.iter().zip(a).map(|(y, a)| (y - a) * (y - a)).sum();
                1.0 + self.dmp.params.phase_stop_gain * e2
            }
            None => 1.0,
        };
        self.last_slowdown = slowdown;
        let n_sub = (dt / 0.002).ceil().max(1.0) as usize;
        let h = dt / n_sub as f64 / slowdown;
        let p = self.dmp.params;
        let n = self.y.len();
        if self.step_cache.h != h {
            self.step_cache = StepCache::new(&p, h, self.tau);
        }
        let c = self.step_cache;
        for _ in 0..n_sub {
            if !self.past_tau && self.t + h >= self.tau {
                self.cross_tau(h);
            } else {
                self.advance(&c);
            }
            if let Some(a) = actual
                && p.tracking_coupling > 0.0
            {
                let k = 1.0 - (-p.tracking_coupling * h / self.tau).exp();
                for j in 0..n {
                    self.e[j] += k * (a[j] - self.y[j]);
                }
                self.compose();
            }
        }
    }
}
