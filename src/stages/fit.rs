//! `simrig fit`: segment `demo.mcap` into sub-tasks, fit one DMP per sub-task, write
//! `skill.json`, and log demonstration vs reproduction to rerun (one plot per joint).

use super::error::StageError;
use crate::artefact::Artefacts;
pub use crate::artefact::SkillFile;
use crate::dmp::CanonicalSystem;
use crate::dmp::{DmpParams, Scaling, Skill, Trajectory};
use crate::record::{AtomicFile, Demo, RrdRecorder, read_demo};
use crate::scenario::{AmplitudeScaling, Regression, Scenario};
use std::path::PathBuf;

/// Options of the fit stage.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// Write `fit.rrd`.
    pub write_rrd: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            recordings_root: PathBuf::from("recordings"),
            write_rrd: true,
        }
    }
}

/// What fitting produced.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// `skill.json`.
    pub skill_path: PathBuf,
    /// `fit.rrd`, if written.
    pub rrd: Option<PathBuf>,
    /// The skill file content.
    pub skill: SkillFile,
    /// Per-joint demonstrated range (rad).
    pub joint_ranges: Vec<f64>,
}

/// DMP parameters from the scenario's `skill` section.
pub fn dmp_params(scenario: &Scenario) -> DmpParams {
    let s = &scenario.file.skill;
    DmpParams {
        n_basis: s.basis_functions,
        alpha_z: s.alpha_z.get(),
        beta_z: s.alpha_z.get() / 4.0,
        canonical: CanonicalSystem::reaching(0.01),
        scaling: match s.scaling {
            AmplitudeScaling::DemoAmplitude => Scaling::DemoAmplitude,
            AmplitudeScaling::GoalDistance => Scaling::GoalDistance,
        },
        regression: match s.regression {
            Regression::Lwr => crate::dmp::Regression::Lwr,
            Regression::Ridge => crate::dmp::Regression::Ridge {
                lambda: s.ridge_lambda.get(),
            },
        },
        smoothing_half_window: s.smoothing_window.get() / 2.0,
        ..DmpParams::default()
    }
}

/// Splits a demonstration into per-sub-task trajectories of the given joints.
pub fn segment_demo(demo: &Demo, joints: &[usize]) -> Vec<(String, Trajectory)> {
    demo.subtasks
        .iter()
        .map(|span| {
            let mut tr = Trajectory::default();
            for s in demo
                .samples
                .iter()
                .filter(|s| s.t >= span.start - 1e-9 && s.t <= span.end + 1e-9)
            {
                tr.t.push(s.t - span.start);
                tr.y.push(joints.iter().map(|&j| s.q[j]).collect());
            }
            (span.name.clone(), tr)
        })
        .collect()
}

/// Runs the fit stage.
pub fn fit(scenario: &Scenario, opts: &FitOptions) -> Result<FitOutcome, StageError> {
    let artefacts = Artefacts::new(scenario, &opts.recordings_root);
    let demo_path = artefacts.demo();
    let demo = read_demo(&demo_path)?;
    let dmp_err = |cause| StageError::Dmp {
        path: demo_path.clone(),
        cause,
    };
    let gripper: Vec<String> = scenario
        .file
        .robot
        .gripper
        .as_ref()
        .map(|g| g.joints.clone())
        .unwrap_or_default();
    let joints: Vec<usize> = (0..demo.joint_names.len())
        .filter(|&j| !gripper.contains(&demo.joint_names[j]))
        .collect();
    let names: Vec<String> = joints
        .iter()
        .map(|&j| demo.joint_names[j].clone())
        .collect();
    let segments = segment_demo(&demo, &joints);
    let grouped: Vec<(String, Vec<Trajectory>)> = segments
        .iter()
        .map(|(n, t)| (n.clone(), vec![t.clone()]))
        .collect();
    let skill = Skill::fit(names.clone(), &grouped, dmp_params(scenario)).map_err(dmp_err)?;
    let (reproduction_rms, reproduced) = reproduce(&skill, &segments).map_err(dmp_err)?;
    let joint_ranges: Vec<f64> = (0..names.len())
        .map(|j| {
            let it = demo.samples.iter().map(|s| s.q[joints[j]]);
            it.clone().fold(f64::NEG_INFINITY, f64::max) - it.fold(f64::INFINITY, f64::min)
        })
        .collect();
    let file = SkillFile {
        format: "simrig.skill/1".into(),
        simrig_version: crate::VERSION.into(),
        demo_hash: demo.hash.clone(),
        scenario_hash: scenario.hash.clone(),
        gripper_after: gripper_after(&demo),
        skill,
        reproduction_rms,
    };
    let skill_path = artefacts.skill();
    let io = |cause| StageError::Io {
        path: skill_path.clone(),
        cause,
    };
    let json = serde_json::to_vec_pretty(&file).map_err(|e| io(std::io::Error::other(e)))?;
    let skill_path = AtomicFile::write_all(&skill_path, &json).map_err(io)?;
    let rrd = match opts.write_rrd {
        true => Some(log_reproduction(&artefacts.fit_rrd(), &names, &reproduced)?),
        false => None,
    };
    Ok(FitOutcome {
        skill_path,
        rrd,
        skill: file,
        joint_ranges,
    })
}

/// One sample of the demonstration beside the skill's reproduction: (time, demo q, DMP q).
type Reproduced = (f64, Vec<f64>, Vec<f64>);

/// Replays the skill from the demonstration's start with its goals: the RMS error per joint
/// against the demonstration, and the paired samples.
fn reproduce(
    skill: &Skill,
    segments: &[(String, Trajectory)],
) -> Result<(Vec<f64>, Vec<Reproduced>), crate::dmp::DmpError> {
    let n = skill.joint_names.len();
    let dt = 0.01;
    let first = &segments[0].1;
    let plan = skill.plan(
        &first.y[0],
        &vec![0.0; n],
        &skill.demo_goals(),
        1.0,
        dt,
        1e-4,
    )?;
    let mut sq = vec![0.0; n];
    let mut count = 0usize;
    let mut t0 = 0.0;
    let mut reproduced = Vec::new();
    for (i, (_, seg)) in segments.iter().enumerate() {
        let idx: Vec<usize> = (0..plan.t.len())
            .filter(|&k| plan.segment[k] == i)
            .collect();
        let seg_t0 = idx.first().map(|&k| plan.t[k]).unwrap_or(t0);
        for (k, &tk) in seg.t.iter().enumerate() {
            // Nearest planned sample at the same time into the segment.
            let target = seg_t0 + tk;
            if let Some(&p) = idx.iter().min_by(|&&a, &&b| {
                (plan.t[a] - target)
                    .abs()
                    .total_cmp(&(plan.t[b] - target).abs())
            }) {
                for j in 0..n {
                    sq[j] += (plan.y[p][j] - seg.y[k][j]).powi(2);
                }
                count += 1;
                reproduced.push((t0 + tk, seg.y[k].clone(), plan.y[p].clone()));
            }
        }
        t0 += seg.duration();
    }
    let rms = sq
        .iter()
        .map(|s| (s / count.max(1) as f64).sqrt())
        .collect();
    Ok((rms, reproduced))
}

/// The gripper command in force at the end of each sub-task of the demonstration.
fn gripper_after(demo: &Demo) -> Vec<String> {
    demo.subtasks
        .iter()
        .map(|span| {
            demo.gripper_events
                .iter()
                .rev()
                .find(|(t, _)| *t <= span.end + 1e-6)
                .map(|(_, c)| c.clone())
                .unwrap_or_else(|| "open".into())
        })
        .collect()
}

/// `fit.rrd`: each joint's demonstration and reproduction as two plots.
fn log_reproduction(
    path: &std::path::Path,
    names: &[String],
    reproduced: &[Reproduced],
) -> Result<PathBuf, StageError> {
    let r = RrdRecorder::create(path, "simrig_fit")?;
    for (t, demo_q, dmp_q) in reproduced {
        r.set_time(*t);
        for (j, name) in names.iter().enumerate() {
            for (which, q) in [("demo", demo_q), ("dmp", dmp_q)] {
                r.rec()
                    .log(
                        format!("joints/{name}/{which}"),
                        &rerun::Scalars::new([q[j]]),
                    )
                    .map_err(|e| r.err(e))?;
            }
        }
    }
    Ok(r.finish()?)
}
