//! Inverse kinematics on the URDF model: damped least squares with joint limits (the arm's
//! chain only; other joints stay where they are).

use super::robot::RobotModel;
use nalgebra::{DMatrix, DVector, Isometry3, Vector6};

/// Why IK failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No joint configuration within the limits reaches the pose.
    #[error(
        "pose unreachable: {position_error_m:.4} m / {rotation_error_rad:.4} rad left after {iterations} iterations"
    )]
    Unreachable {
        /// Position error left.
        position_error_m: f64,
        /// Rotation error left.
        rotation_error_rad: f64,
        /// Iterations run.
        iterations: usize,
    },
}

/// The pose error `target ⊖ current` as (translation, rotation vector), world frame.
fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

impl RobotModel {
    /// `root_from_link` of `link` with the arm joints `joints` (indices into `self.joints`) at `q`.
    pub fn link_pose(&self, link: usize, joints: &[usize], q: &[f64]) -> Isometry3<f64> {
        let mut q_by_joint = vec![0.0; self.joints.len()];
        for (&j, &v) in joints.iter().zip(q) {
            q_by_joint[j] = v;
        }
        self.apply_mimics(&mut q_by_joint);
        let mut pose = Isometry3::identity();
        for j in self.chain_to(link) {
            pose *= self.joint_transform(j, q_by_joint[j]);
        }
        pose
    }

    /// Solves for arm joint positions that put `link` at `target` (root frame), starting from
    /// `q0`, by damped least squares with a numerical Jacobian, clamped to the joint limits.
    /// Restarts from deterministic perturbations of `q0` when a run ends in a local minimum.
    /// A redundant arm (more than 6 joints) also moves in the task's null space towards `q0`,
    /// so the solution is the one nearest `q0` (the elbow stays where the seed had it).
    pub fn inverse_kinematics(
        &self,
        link: usize,
        joints: &[usize],
        target: &Isometry3<f64>,
        q0: &[f64],
        tol: f64,
    ) -> Result<Vec<f64>, IkError> {
        let mut best = None;
        let mut seed = q0.to_vec();
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        for attempt in 0..12 {
            match self.ik_from(link, joints, target, &seed, q0, tol) {
                Ok(q) => return Ok(q),
                Err(e) => {
                    let IkError::Unreachable {
                        position_error_m, ..
                    } = e;
                    if best.as_ref().is_none_or(|b: &IkError| matches!(b, IkError::Unreachable { position_error_m: p, .. } if position_error_m < *p)) {
                        best = Some(e);
                    }
                }
            }
            // xorshift: the same restarts for the same input, every time.
            for (k, s) in seed.iter_mut().enumerate() {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let l = self.joints[joints[k]].limits;
                let span = if l[1].is_finite() && l[0].is_finite() {
                    l[1] - l[0]
                } else {
                    std::f64::consts::TAU
                };
                *s = (q0[k] + u * span * 0.5 * (1.0 + attempt as f64 / 4.0)).clamp(l[0], l[1]);
            }
        }
        Err(best.unwrap_or(IkError::Unreachable {
            position_error_m: f64::INFINITY,
            rotation_error_rad: f64::INFINITY,
            iterations: 0,
        }))
    }

    fn ik_from(
        &self,
        link: usize,
        joints: &[usize],
        target: &Isometry3<f64>,
        q0: &[f64],
        reference: &[f64],
        tol: f64,
    ) -> Result<Vec<f64>, IkError> {
        let n = joints.len();
        let mut settled = 0;
        let limits: Vec<[f64; 2]> = joints.iter().map(|&j| self.joints[j].limits).collect();
        let mut q: Vec<f64> = q0
            .iter()
            .zip(&limits)
            .map(|(v, l)| v.clamp(l[0], l[1]))
            .collect();
        let lambda = 0.05;
        let max_iter = 300;
        for it in 0..max_iter {
            let current = self.link_pose(link, joints, &q);
            let e = pose_error(target, &current);
            let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            let converged = ep < tol && er < tol * 10.0;
            if converged && n <= 6 {
                return Ok(q);
            }
            let mut jac = DMatrix::<f64>::zeros(6, n);
            let h = 1e-6;
            for k in 0..n {
                let mut qk = q.clone();
                qk[k] += h;
                let d = pose_error(&self.link_pose(link, joints, &qk), &current) / h;
                jac.set_column(k, &d);
            }
            let jt = jac.transpose();
            // Damping fades near the solution, where the step is Gauss-Newton and converges fast.
            let damping = lambda * lambda * (e.norm() / 0.01).min(1.0) + 1e-9;
            let a = &jac * &jt + DMatrix::<f64>::identity(6, 6) * damping;
            let Some(chol) = a.cholesky() else { break };
            let mut dq: DVector<f64> = &jt * chol.solve(&DVector::from_column_slice(e.as_slice()));
            if n > 6 {
                // Null-space step (I − J⁺J)·k·(q_ref − q), J⁺ the damped pseudo-inverse.
                let projector = DMatrix::<f64>::identity(n, n) - &jt * chol.solve(&jac);
                let pull = DVector::from_iterator(n, (0..n).map(|k| 0.5 * (reference[k] - q[k])));
                let null = projector * pull;
                if converged {
                    settled += 1;
                    if null.amax() < 1e-5 || settled >= 100 {
                        return Ok(q);
                    }
                }
                dq += null;
            }
            let step = dq.amax().max(1e-12);
            let scale = if step > 0.3 { 0.3 / step } else { 1.0 };
            for k in 0..n {
                q[k] = (q[k] + scale * dq[k]).clamp(limits[k][0], limits[k][1]);
            }
            if it + 1 == max_iter {
                break;
            }
        }
        let e = pose_error(target, &self.link_pose(link, joints, &q));
        Err(IkError::Unreachable {
            position_error_m: e.fixed_rows::<3>(0).norm(),
            rotation_error_rad: e.fixed_rows::<3>(3).norm(),
            iterations: max_iter,
        })
    }
}
