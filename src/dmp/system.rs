//! The discrete DMP: fitting from demonstrations and integrating rollouts.

use super::basis::Basis;
use super::canonical::CanonicalSystem;
use super::error::DmpError;
use super::regress::{Differentiated, Regressors};
use super::trajfit::TrajectoryFit;
use serde::{Deserialize, Serialize};

/// How the forcing term (the shape beyond the moving goal) scales with a new start and goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scaling {
    /// A DoF whose sub-task travels (|g − y₀| in the demonstration) at least
    /// [`DmpParams::min_travel`] of that DoF's range over the whole demonstration scales its
    /// shape by min(1, |g − y₀| / |g_demo − y₀_demo|): a shorter move shrinks the taught shape
    /// towards the direct motion, a longer one keeps it at its taught size, so the motion never
    /// leaves the taught excursion (shifted by the goal's move); the shape is never mirrored,
    /// also when the new goal lies on the other side of the start. Every other DoF (one that
    /// holds still or only wanders in this sub-task) keeps the demonstrated shape as it is, so its
    /// tremor is never amplified.
    #[default]
    Travel,
    /// Ijspeert 2013 on every DoF: the shape scales by (g − y₀)/(g_demo − y₀_demo), signed, so it
    /// mirrors when the goal crosses the start and blows up when the demonstration's goal is near
    /// its start.
    GoalDistance,
    /// The demonstrated shape, unscaled, on every DoF.
    None,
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
    /// Ridge least squares on the rollout itself: the weights whose rollout is closest to the
    /// demonstration at its samples, with its end state held to the goal's (λ relative to the
    /// mean diagonal of the normal equations).
    Trajectory {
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
    /// [`Scaling::Travel`]: the fraction of a DoF's range over the whole demonstration that a
    /// sub-task must travel for its shape to scale with the goal.
    #[serde(default = "default_min_travel")]
    pub min_travel: f64,
    /// Coupling α_c of the DMP's position to the robot's measured position in closed loop
    /// (Ijspeert 2013 §3.2: τẏ = z + α_c(y_actual − y)); default 0 (off): pulling the plan back
    /// to a held robot also hides the error that stops the phase.
    #[serde(default = "default_coupling")]
    pub tracking_coupling: f64,
}

fn default_coupling() -> f64 {
    0.0
}

fn default_min_travel() -> f64 {
    0.25
}

impl Default for DmpParams {
    fn default() -> Self {
        Self {
            n_basis: 30,
            alpha_z: 25.0,
            beta_z: 25.0 / 4.0,
            canonical: CanonicalSystem::reaching(0.01),
            scaling: Scaling::Travel,
            min_travel: default_min_travel(),
            regression: Regression::Trajectory { lambda: 1e-6 },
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
    /// Velocities (for a demonstration: empty, or its derivatives to fit with).
    #[serde(default)]
    pub yd: Vec<Vec<f64>>,
    /// Accelerations (for a demonstration: empty, or its derivatives to fit with).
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

/// A fitted multi-DoF DMP with final velocity (one transformation system per DoF, one shared
/// canonical system): τ²ÿ = α_z(β_z(p − y) + τ(ṗ − ẏ)) + τ²p̈ + s·f(x), where the moving goal p
/// is a quintic from the start's position and velocity to the goal's position with the
/// demonstration's final velocity and acceleration at t = τ (the goal itself after τ), and the
/// forcing term f(x) = x·Σψᵢwᵢ/Σψᵢ is the demonstrated shape beyond it, switched off at τ. The
/// goal is reached at τ for any weights; after τ the goal attractor alone holds it.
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
    /// Demonstrated start velocity (of the first demonstration).
    pub yd0_demo: Vec<f64>,
    /// Demonstrated goal.
    pub g_demo: Vec<f64>,
    /// Demonstrated final velocity (mean over the demonstrations).
    pub gd_demo: Vec<f64>,
    /// Demonstrated final acceleration (mean over the demonstrations).
    pub gdd_demo: Vec<f64>,
    /// Per DoF: the shape scales with the goal (see [`Scaling`]).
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

impl Dmp {
    /// Fits a DMP to one or more demonstrations of the same motion (same DoFs); the travel that
    /// decides [`Scaling::Travel`] is measured against the demonstrations' own ranges.
    pub fn fit(demos: &[Trajectory], params: DmpParams) -> Result<Self, DmpError> {
        let dofs = demos.first().map(Trajectory::dofs).unwrap_or(0);
        let ranges: Vec<f64> = (0..dofs)
            .map(|j| demos.iter().map(|d| demo_range(d, j)).fold(0.0, f64::max))
            .collect();
        Self::fit_within(demos, params, &ranges)
    }

    /// As [`Dmp::fit`], with each DoF's travel measured against `ranges` (the DoF's range over
    /// the whole demonstration this motion is one sub-task of).
    pub fn fit_within(
        demos: &[Trajectory],
        params: DmpParams,
        ranges: &[f64],
    ) -> Result<Self, DmpError> {
        let first = check_demos(demos, &params)?;
        let dofs = first.dofs();
        if ranges.len() != dofs {
            return Err(DmpError::Dimension(format!(
                "{} ranges for {dofs} DoFs",
                ranges.len()
            )));
        }
        let basis = Basis::new(params.n_basis, &params.canonical);
        let diffs: Vec<Differentiated<'_>> = demos
            .iter()
            .map(|d| Differentiated::new(d, params.smoothing_half_window))
            .collect();
        let last = first.t.len() - 1;
        let mean_end = |f: &dyn Fn(&Differentiated<'_>) -> f64| {
            diffs.iter().map(f).sum::<f64>() / diffs.len() as f64
        };
        let gd_demo = (0..dofs)
            .map(|j| mean_end(&|d| d.yd[d.demo.t.len() - 1][j]))
            .collect();
        let gdd_demo = (0..dofs)
            .map(|j| mean_end(&|d| d.ydd[d.demo.t.len() - 1][j]))
            .collect();
        let y0_demo = first.y[0].clone();
        let g_demo = first.y[last].clone();
        let goal_scaled: Vec<bool> = (0..dofs)
            .map(|j| match params.scaling {
                Scaling::GoalDistance => true,
                Scaling::None => false,
                Scaling::Travel => {
                    (g_demo[j] - y0_demo[j]).abs() >= params.min_travel * ranges[j].max(1e-9)
                }
            })
            .collect();
        let weights = match params.regression {
            Regression::Trajectory { lambda } => {
                let mut acc = TrajectoryFit::new(basis.len(), dofs);
                for d in &diffs {
                    acc.add(d, &params, &basis);
                }
                acc.solve(lambda)?
            }
            regression => {
                let mut acc = Regressors::new(basis.len(), dofs);
                for d in &diffs {
                    acc.add(d, &params, &basis);
                }
                acc.solve(regression)?
            }
        };
        Ok(Self {
            params,
            basis,
            weights,
            yd0_demo: diffs[0].yd[0].clone(),
            y0_demo,
            g_demo,
            gd_demo,
            gdd_demo,
            goal_scaled,
            tau_demo: first.duration(),
        })
    }

    /// Number of DoFs.
    pub fn dofs(&self) -> usize {
        self.weights.len()
    }

    /// The forcing-term scale of DoF `j` for a start and goal (1 at the demonstration's own).
    pub fn scale_of(&self, j: usize, y0: f64, g: f64) -> f64 {
        if !self.goal_scaled[j] {
            return 1.0;
        }
        let demo = self.g_demo[j] - self.y0_demo[j];
        match self.params.scaling {
            Scaling::GoalDistance => (g - y0) / nonzero(demo),
            _ => ((g - y0).abs() / demo.abs().max(1e-12)).min(1.0),
        }
    }

    /// The forcing-term scale for a start and goal (per DoF).
    pub fn scale(&self, y0: &[f64], g: &[f64]) -> Vec<f64> {
        (0..self.dofs())
            .map(|j| self.scale_of(j, y0[j], g[j]))
            .collect()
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
        let mut out = Trajectory::default();
        push_state(&mut out, &r);
        while r.t < 3.0 * tau {
            r.step(dt, None);
            push_state(&mut out, &r);
            if r.t >= tau && r.converged(tol) {
                break;
            }
        }
        Ok(out)
    }

    /// Offline rollout sampled at `times` (from 0, increasing): the demonstration's own sample
    /// times, to compare like with like.
    pub fn rollout_at(
        &self,
        y0: &[f64],
        yd0: &[f64],
        g: &[f64],
        tau: f64,
        times: &[f64],
    ) -> Result<Trajectory, DmpError> {
        let mut r = self.start(y0, yd0, g, tau)?;
        let mut out = Trajectory::default();
        let t0 = times.first().copied().unwrap_or(0.0);
        push_state(&mut out, &r);
        for w in times.windows(2) {
            // A repeated time is the same state again (a zero step would divide by zero).
            if w[1] > w[0] {
                r.step(w[1] - w[0], None);
            }
            push_state(&mut out, &r);
        }
        out.t.iter_mut().zip(times).for_each(|(o, t)| *o = t - t0);
        Ok(out)
    }
}

/// Appends a rollout's state.
fn push_state(out: &mut Trajectory, r: &super::rollout::DmpRollout<'_>) {
    out.t.push(r.t);
    out.y.push(r.y.clone());
    out.yd.push(r.velocity());
    out.ydd.push(r.acceleration());
}

/// Checks the hyper-parameters and the demonstrations; returns the first.
fn check_demos<'a>(
    demos: &'a [Trajectory],
    params: &DmpParams,
) -> Result<&'a Trajectory, DmpError> {
    let first = demos.first().ok_or(DmpError::TooFewSamples {
        got: 0,
        min: MIN_FIT_SAMPLES,
    })?;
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
        if d.dofs() != first.dofs() {
            return Err(DmpError::Dimension(format!(
                "demonstrations have {} and {} DoFs",
                first.dofs(),
                d.dofs()
            )));
        }
    }
    Ok(first)
}

pub(super) fn nonzero(v: f64) -> f64 {
    if v.abs() < 1e-12 {
        1e-12_f64.copysign(v)
    } else {
        v
    }
}
