//! A taught task as a sequence of sub-task DMPs, replanned from the robot's actual state with a
//! goal per segment; each segment starts where (and as fast as) the previous one ended.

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
    /// Fits one DMP per segment (`segments[i]` = (name, demonstrations of that sub-task)).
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
        let segments = segments
            .iter()
            .map(|(name, demos)| {
                Ok(SkillSegment {
                    name: name.clone(),
                    dmp: Dmp::fit(demos, params)?,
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

    /// Plans the whole sequence from (q0, q̇0) through one goal per segment, sampled every `dt`,
    /// each segment running for its demonstrated duration (times `time_scale`) until converged.
    pub fn plan(
        &self,
        q0: &[f64],
        qd0: &[f64],
        goals: &[Vec<f64>],
        time_scale: f64,
        dt: f64,
        tol: f64,
    ) -> Result<SkillPlan, DmpError> {
        if goals.len() != self.segments.len() {
            return Err(DmpError::Dimension(format!(
                "{} goals for {} segments",
                goals.len(),
                self.segments.len()
            )));
        }
        let mut out = SkillPlan::default();
        let mut y = q0.to_vec();
        let mut yd = qd0.to_vec();
        let mut t0 = 0.0;
        for (i, (seg, g)) in self.segments.iter().zip(goals).enumerate() {
            let r = seg
                .dmp
                .rollout(&y, &yd, g, seg.dmp.tau_demo * time_scale, dt, tol)?;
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
}
