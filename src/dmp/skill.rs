//! A taught task as a sequence of sub-task DMPs, replanned from the robot's actual state with a
//! goal per segment; each segment runs for its demonstrated duration and the next starts where
//! (and as fast as) it ended, so sub-tasks join without a stop where the demonstration did not
//! stop.

use super::error::DmpError;
use super::system::{Dmp, DmpParams, Trajectory};
use serde::{Deserialize, Serialize};

/// One sub-task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillSegment {
    /// Sub-task name (approach, grasp, lift …).
    pub name: String,
    /// The fitted DMP.
    pub dmp: Dmp,
}

/// A skill: the sub-task DMPs in order, over named joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skill {
    /// Joint names, in DoF order.
    pub joint_names: Vec<String>,
    /// Segments in execution order.
    pub segments: Vec<SkillSegment>,
}

/// A planned multi-segment trajectory.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SkillPlan {
    /// Times from the start of the plan.
    pub t: Vec<f64>,
    /// Positions.
    pub y: Vec<Vec<f64>>,
    /// Velocities.
    pub yd: Vec<Vec<f64>>,
    /// Segment index of each sample.
    pub segment: Vec<usize>,
}

impl Skill {
    /// Fits one DMP per segment (`segments[i]` = (name, demonstrations of that sub-task)); a
    /// DoF's travel in a sub-task is judged against its range over all the segments.
    pub fn fit(
        joint_names: Vec<String>,
        segments: &[(String, Vec<Trajectory>)],
        params: DmpParams,
    ) -> Result<Self, DmpError> {
        if segments.is_empty() {
            return Err(DmpError::Parameter(
                "a skill needs at least one segment".into(),
            ));
        }
        let ranges = whole_ranges(segments, joint_names.len());
        let segments = segments
            .iter()
            .map(|(name, demos)| {
                Ok(SkillSegment {
                    name: name.clone(),
                    dmp: Dmp::fit_within(demos, params, &ranges)?,
                })
            })
            .collect::<Result<Vec<_>, DmpError>>()?;
        for s in &segments {
            if s.dmp.dofs() != joint_names.len() {
                return Err(DmpError::Dimension(format!(
                    "segment {:?} has {} DoFs for {} joint names",
                    s.name,
                    s.dmp.dofs(),
                    joint_names.len()
                )));
            }
        }
        Ok(Self {
            joint_names,
            segments,
        })
    }

    /// The demonstrated goal of each segment (to replan the demonstration itself).
    pub fn demo_goals(&self) -> Vec<Vec<f64>> {
        self.segments.iter().map(|s| s.dmp.g_demo.clone()).collect()
    }

    /// Plans the whole sequence from (q0, q̇0) through one goal per segment, sampled every `dt`:
    /// each segment runs for its demonstrated duration (times `time_scale`), the last until it
    /// has converged to within `tol` of its goal.
    pub fn plan(
        &self,
        q0: &[f64],
        qd0: &[f64],
        goals: &[Vec<f64>],
        time_scale: f64,
        dt: f64,
        tol: f64,
    ) -> Result<SkillPlan, DmpError> {
        self.check_goals(goals)?;
        let mut out = SkillPlan::default();
        let (mut y, mut yd, mut t0) = (q0.to_vec(), qd0.to_vec(), 0.0);
        for (i, (seg, g)) in self.segments.iter().zip(goals).enumerate() {
            let tau = seg.dmp.tau_demo * time_scale;
            let r = if i + 1 == self.segments.len() {
                seg.dmp.rollout(&y, &yd, g, tau, dt, tol)?
            } else {
                // Every `dt` up to τ, then τ itself: `ceil(τ / dt)` steps would repeat τ when
                // τ / dt rounds up past a whole number (2.3000000000000003 s at 0.02 s).
                let mut times: Vec<f64> = (0..)
                    .map(|k| k as f64 * dt)
                    .take_while(|&t| t < tau * (1.0 - 1e-9))
                    .collect();
                times.push(tau);
                seg.dmp.rollout_at(&y, &yd, g, tau, &times)?
            };
            // The first sample repeats the previous segment's last one: skip it after segment 0.
            let skip = usize::from(i > 0);
            for k in skip..r.t.len() {
                out.t.push(t0 + r.t[k]);
                out.y.push(r.y[k].clone());
                out.yd.push(r.yd[k].clone());
                out.segment.push(i);
            }
            t0 += r.t.last().copied().unwrap_or(0.0);
            y = r.y.last().cloned().unwrap_or(y);
            yd = r.yd.last().cloned().unwrap_or(yd);
        }
        Ok(out)
    }

    /// Replays the demonstration: each segment's DMP towards its demonstrated goal, sampled at
    /// the times of `demos[i]` (the demonstration of segment i, whose first sample is the last
    /// of segment i − 1), the first from the demonstrated start and start velocity, each next
    /// one from where the previous ended. Compare with `demos` sample by sample.
    pub fn reproduce(&self, demos: &[Trajectory]) -> Result<Vec<Trajectory>, DmpError> {
        if demos.len() != self.segments.len() {
            return Err(DmpError::Dimension(format!(
                "{} demonstrations for {} segments",
                demos.len(),
                self.segments.len()
            )));
        }
        let first = &self.segments[0].dmp;
        let (mut y, mut yd) = (first.y0_demo.clone(), first.yd0_demo.clone());
        let mut out = Vec::with_capacity(demos.len());
        for (seg, demo) in self.segments.iter().zip(demos) {
            let d = &seg.dmp;
            let r = d.rollout_at(&y, &yd, &d.g_demo, d.tau_demo, &demo.t)?;
            y = r.y.last().cloned().unwrap_or(y);
            yd = r.yd.last().cloned().unwrap_or(yd);
            out.push(r);
        }
        Ok(out)
    }

    fn check_goals(&self, goals: &[Vec<f64>]) -> Result<(), DmpError> {
        if goals.len() != self.segments.len() {
            return Err(DmpError::Dimension(format!(
                "{} goals for {} segments",
                goals.len(),
                self.segments.len()
            )));
        }
        Ok(())
    }
}

/// Each DoF's range over every demonstration of every segment.
fn whole_ranges(segments: &[(String, Vec<Trajectory>)], dofs: usize) -> Vec<f64> {
    (0..dofs)
        .map(|j| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for d in segments.iter().flat_map(|(_, ds)| ds) {
                for r in d.y.iter().filter(|r| r.len() > j) {
                    lo = lo.min(r[j]);
                    hi = hi.max(r[j]);
                }
            }
            if lo.is_finite() {
                (hi - lo).max(1e-9)
            } else {
                1e-9
            }
        })
        .collect()
}
