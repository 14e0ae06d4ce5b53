//! `simrig fit`: segment `demo.mcap` into sub-tasks, fit one DMP per sub-task, write
//! `skill.json`, and log demonstration vs reproduction to rerun (one plot per joint).

use super::error::StageError;
use crate::artefact::Artefacts;
pub use crate::artefact::SkillFile;
use crate::artefact::{Reproduction, SKILL_FORMAT, SubtaskReproduction};
use crate::dmp::CanonicalSystem;
use crate::dmp::{DmpParams, Scaling, Skill, Trajectory};
use crate::record::{AtomicFile, Demo, RrdRecorder, read_demo};
use crate::scenario::{AmplitudeScaling, Regression, Scenario};
use nalgebra::Isometry3;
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
            AmplitudeScaling::Travel => Scaling::Travel,
            AmplitudeScaling::GoalDistance => Scaling::GoalDistance,
            AmplitudeScaling::None => Scaling::None,
        },
        min_travel: s.min_travel.get(),
        regression: match s.regression {
            Regression::Trajectory => crate::dmp::Regression::Trajectory {
                lambda: s.ridge_lambda.get(),
            },
            Regression::Lwr => crate::dmp::Regression::Lwr,
            Regression::Ridge => crate::dmp::Regression::Ridge {
                lambda: s.ridge_lambda.get(),
            },
        },
        smoothing_half_window: s.smoothing_window.get() / 2.0,
        ..DmpParams::default()
    }
}

/// Splits a demonstration into per-sub-task trajectories of the given joints, each with the
/// demonstration's smoothed velocities and accelerations (differentiated once over the whole
/// demonstration, so a boundary has one velocity). Segment i runs from the last sample at or
/// before its start marker to the last sample at or before its end marker, times from its first
/// sample (the fit's time origin): consecutive segments share their boundary sample, and the
/// segments' durations add up to the demonstration's.
pub fn segment_demo(demo: &Demo, joints: &[usize], half_window: f64) -> Vec<(String, Trajectory)> {
    let t: Vec<f64> = demo.samples.iter().map(|s| s.t).collect();
    let y: Vec<Vec<f64>> = demo
        .samples
        .iter()
        .map(|s| joints.iter().map(|&j| s.q[j]).collect())
        .collect();
    let (_, yd, ydd) = crate::dmp::smooth_derivatives(&t, &y, half_window);
    demo.subtasks
        .iter()
        .map(|span| {
            let (a, b) = (
                last_at_or_before(&t, span.start),
                last_at_or_before(&t, span.end),
            );
            let tr = Trajectory {
                t: t[a..=b].iter().map(|s| s - t[a]).collect(),
                y: y[a..=b].to_vec(),
                yd: yd[a..=b].to_vec(),
                ydd: ydd[a..=b].to_vec(),
            };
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
    let params = dmp_params(scenario);
    let segments = segment_demo(&demo, &joints, params.smoothing_half_window);
    let grouped: Vec<(String, Vec<Trajectory>)> = segments
        .iter()
        .map(|(n, t)| (n.clone(), vec![t.clone()]))
        .collect();
    let skill = Skill::fit(names.clone(), &grouped, params).map_err(dmp_err)?;
    let joint_ranges: Vec<f64> = (0..names.len())
        .map(|j| {
            let it = demo.samples.iter().map(|s| s.q[joints[j]]);
            it.clone().fold(f64::NEG_INFINITY, f64::max) - it.fold(f64::INFINITY, f64::min)
        })
        .collect();
    let (reproduction, reproduced) =
        reproduce(&skill, &segments, &joint_ranges).map_err(dmp_err)?;
    let (gripper_after, gripper_at_s) = gripper_actions(&demo);
    let file = SkillFile {
        format: SKILL_FORMAT.into(),
        simrig_version: crate::VERSION.into(),
        demo_hash: demo.hash.clone(),
        scenario_hash: scenario.hash.clone(),
        gripper_after,
        gripper_at_s,
        demo_duration_s: match (demo.samples.first(), demo.samples.last()) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        },
        skill,
        reproduction_rms: reproduction.rms.clone(),
        reproduction,
    };
    let skill_path = artefacts.skill();
    let io = |cause| StageError::Io {
        path: skill_path.clone(),
        cause,
    };
    let json = serde_json::to_vec_pretty(&file).map_err(|e| io(std::io::Error::other(e)))?;
    let skill_path = AtomicFile::write_all(&skill_path, &json).map_err(io)?;
    let rrd = match opts.write_rrd {
        true => Some(log_reproduction(
            &artefacts.fit_rrd(),
            scenario,
            &names,
            &reproduced,
        )?),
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

/// Replays the skill along the demonstrated goals at the demonstration's own sample times
/// ([`Skill::reproduce`]): the RMS error per joint over the whole demonstration (each sample
/// once) and per sub-task, the distance to each sub-task's goal at its τ, and the paired samples.
fn reproduce(
    skill: &Skill,
    segments: &[(String, Trajectory)],
    joint_ranges: &[f64],
) -> Result<(Reproduction, Vec<Reproduced>), crate::dmp::DmpError> {
    let n = skill.joint_names.len();
    let demos: Vec<Trajectory> = segments.iter().map(|(_, t)| t.clone()).collect();
    let rolled = skill.reproduce(&demos)?;
    let (mut sq, mut count, mut t0) = (vec![0.0; n], 0usize, 0.0);
    let mut reproduced = Vec::new();
    let mut subtasks = Vec::new();
    for (i, ((name, demo), r)) in segments.iter().zip(&rolled).enumerate() {
        let mut seg_sq = vec![0.0; n];
        for k in 0..demo.t.len() {
            let err: Vec<f64> = (0..n).map(|j| r.y[k][j] - demo.y[k][j]).collect();
            for j in 0..n {
                seg_sq[j] += err[j] * err[j];
            }
            // The boundary sample belongs to the previous sub-task too: count it once.
            if i == 0 || k > 0 {
                for j in 0..n {
                    sq[j] += err[j] * err[j];
                }
                count += 1;
                reproduced.push((t0 + demo.t[k], demo.y[k].clone(), r.y[k].clone()));
            }
        }
        let (end, goal) = (r.y.last(), demo.y.last());
        subtasks.push(SubtaskReproduction {
            name: name.clone(),
            duration_s: demo.duration(),
            rms: seg_sq
                .iter()
                .map(|s| (s / demo.t.len().max(1) as f64).sqrt())
                .collect(),
            goal_error: (0..n)
                .map(|j| match (end, goal) {
                    (Some(e), Some(g)) => (e[j] - g[j]).abs(),
                    _ => 0.0,
                })
                .collect(),
        });
        t0 += demo.duration();
    }
    let rms = sq
        .iter()
        .map(|s| (s / count.max(1) as f64).sqrt())
        .collect();
    let reproduction = Reproduction {
        rms,
        joint_ranges: joint_ranges.to_vec(),
        subtasks,
    };
    Ok((reproduction, reproduced))
}

/// The index of the last sample at or before `time` (0 if none is).
fn last_at_or_before(times: &[f64], time: f64) -> usize {
    times
        .partition_point(|&s| s <= time + 1e-9)
        .saturating_sub(1)
}

/// Per sub-task of the demonstration: the gripper command in force at its end, and when within
/// the sub-task (s from its first sample) the demonstration gave that command, if it did after
/// the sub-task's start marker.
fn gripper_actions(demo: &Demo) -> (Vec<String>, Vec<Option<f64>>) {
    let times: Vec<f64> = demo.samples.iter().map(|s| s.t).collect();
    demo.subtasks
        .iter()
        .map(|span| {
            let event = demo
                .gripper_events
                .iter()
                .rev()
                .find(|(t, _)| *t <= span.end + 1e-6);
            let command = event
                .map(|(_, c)| c.clone())
                .unwrap_or_else(|| "open".into());
            let first = times[last_at_or_before(&times, span.start)];
            let last = times[last_at_or_before(&times, span.end)];
            let at = event
                .filter(|(t, _)| *t > span.start + 1e-6)
                .map(|(t, _)| (t - first).clamp(0.0, last - first));
            (command, at)
        })
        .unzip()
}

/// `fit.rrd`: each joint's demonstration and reproduction as two plots, and the tool paths
/// of both in the cell (the arm's forward kinematics, when the skill's joints are its arm's).
fn log_reproduction(
    path: &std::path::Path,
    scenario: &Scenario,
    names: &[String],
    reproduced: &[Reproduced],
) -> Result<PathBuf, StageError> {
    let r = RrdRecorder::create(path, "simrig_fit")?;
    r.send_blueprint(crate::record::blueprints::fit(names))?;
    let world = crate::world::World::from_scenario(scenario)?;
    if world.robot.arm_joint_names() == names {
        r.log_cell(&scenario.file.cell)?;
        let to3 = |p: Isometry3<f64>| p.translation.vector.map(|x| x as f32).into();
        let path_of = |dmp: bool| -> Vec<[f32; 3]> {
            reproduced
                .iter()
                .map(|(_, d, m)| to3(world.robot.model_ee_pose(if dmp { m } else { d })))
                .collect()
        };
        for (which, c, path) in [
            ("demo", [90u8, 90, 90], path_of(false)),
            ("dmp", [255, 140, 0], path_of(true)),
        ] {
            let strip = rerun::LineStrips3D::new([path])
                .with_colors([rerun::Color::from_rgb(c[0], c[1], c[2])]);
            r.rec()
                .log_static(format!("world/tool_path/{which}"), &strip)
                .map_err(|e| r.err(e))?;
        }
    }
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
