//! Cartesian DMP: position (three transformation systems) and orientation as a unit quaternion
//! (Ude, Nemec, Petrič, Morimoto 2014): τη̇ = α_z(β_z·2log(g ∗ q̄) − η) + f(x), τq̇ = ½ η ∗ q.

use super::basis::Basis;
use super::error::DmpError;
use super::smooth::smooth_derivatives;
use super::system::{Dmp, DmpParams, Trajectory};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A pose sample of a Cartesian rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianState {
    /// Position.
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

/// A fitted Cartesian DMP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartesianDmp {
    /// Position part.
    pub position: Dmp,
    /// Orientation forcing weights, `[axis][i]`.
    pub orientation_weights: Vec<Vec<f64>>,
    /// Basis (shared with the position part).
    pub basis: Basis,
    /// Demonstrated start orientation.
    pub q0_demo: UnitQuaternion<f64>,
    /// Demonstrated goal orientation.
    pub g_demo: UnitQuaternion<f64>,
}

fn log3(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // Shortest rotation: 2 log(q) = scaled axis.
    q.scaled_axis()
}

impl CartesianDmp {
    /// Fits from a pose demonstration sampled at times `t`.
    pub fn fit(
        t: &[f64],
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        params: DmpParams,
    ) -> Result<Self, DmpError> {
        if positions.len() != t.len() || orientations.len() != t.len() {
            return Err(DmpError::Dimension(
                "times, positions and orientations differ in length".into(),
            ));
        }
        let demo = Trajectory {
            t: t.to_vec(),
            y: positions.iter().map(|p| vec![p.x, p.y, p.z]).collect(),
            ..Default::default()
        };
        let position = Dmp::fit(std::slice::from_ref(&demo), params)?;
        let q0 = orientations[0];
        let g = orientations[orientations.len() - 1];
        // Smooth the rotation vectors relative to the start, then differentiate the smoothed
        // quaternions for ω and ω̇.
        let rv: Vec<Vec<f64>> = orientations
            .iter()
            .map(|q| log3(&(q * q0.inverse())).as_slice().to_vec())
            .collect();
        let (rs, _, _) = smooth_derivatives(t, &rv, params.smoothing_half_window);
        let qs: Vec<UnitQuaternion<f64>> = rs
            .iter()
            .map(|r| UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2])) * q0)
            .collect();
        let n = t.len();
        let mut omega = vec![Vector3::zeros(); n];
        for k in 0..n {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            omega[k] = log3(&(qs[b] * qs[a].inverse())) / (t[b] - t[a]);
        }
        let mut omegad = vec![Vector3::zeros(); n];
        for k in 0..n {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            omegad[k] = (omega[b] - omega[a]) / (t[b] - t[a]);
        }
        let tau = t[n - 1] - t[0];
        let basis = position.basis.clone();
        let nb = basis.len();
        let mut psi = vec![0.0; nb];
        let mut num = vec![vec![0.0; nb]; 3];
        let mut den = vec![0.0; nb];
        for k in 0..n {
            let x = params.canonical.phase_at(t[k] - t[0], tau);
            basis.eval(x, &mut psi);
            let e = log3(&(g * qs[k].inverse()));
            let f = tau * tau * omegad[k] - params.alpha_z * (params.beta_z * e - tau * omega[k]);
            for a in 0..3 {
                for i in 0..nb {
                    num[a][i] += psi[i] * x * f[a];
                }
            }
            for i in 0..nb {
                den[i] += psi[i] * x * x;
            }
        }
        let orientation_weights = num
            .iter()
            .map(|nu| {
                nu.iter()
                    .zip(&den)
                    .map(|(a, b)| if *b > 1e-300 { a / b } else { 0.0 })
                    .collect()
            })
            .collect();
        Ok(Self {
            position,
            orientation_weights,
            basis,
            q0_demo: q0,
            g_demo: g,
        })
    }

    /// Rolls out from a start pose to a goal pose (at rest), sampled every `dt`, for `duration`.
    pub fn rollout(
        &self,
        start: &CartesianState,
        goal: &CartesianState,
        tau: f64,
        dt: f64,
        duration: f64,
    ) -> Result<Vec<CartesianState>, DmpError> {
        let p0 = [start.position.x, start.position.y, start.position.z];
        let pg = [goal.position.x, goal.position.y, goal.position.z];
        let mut pos = self.position.start(&p0, &[0.0; 3], &pg, tau)?;
        let params = self.position.params;
        let mut q = start.orientation;
        let mut eta = Vector3::zeros();
        let mut x = 1.0;
        let mut psi = vec![0.0; self.basis.len()];
        let mut out = vec![*start];
        let steps = (duration / dt).round() as usize;
        let sub = (dt / 0.001).ceil().max(1.0) as usize;
        let h = dt / sub as f64;
        for _ in 0..steps {
            pos.step(dt, None);
            for _ in 0..sub {
                let sum = self.basis.eval(x, &mut psi).max(1e-300);
                let mut f = Vector3::zeros();
                for a in 0..3 {
                    f[a] = psi
                        .iter()
                        .zip(&self.orientation_weights[a])
                        .map(|(p, w)| p * w)
                        .sum::<f64>()
                        / sum
                        * x;
                }
                let e = log3(&(goal.orientation * q.inverse()));
                let eta_dot = (params.alpha_z * (params.beta_z * e - eta) + f) / tau;
                eta += h * eta_dot;
                q = UnitQuaternion::from_scaled_axis(h / tau * eta) * q;
                x = params.canonical.step(x, h, tau, 1.0);
            }
            out.push(CartesianState {
                position: Vector3::new(pos.y[0], pos.y[1], pos.y[2]),
                orientation: q,
            });
        }
        Ok(out)
    }
}
