//! A demonstration recorded on a robot (a rosbag2 bag, [`crate::import`]) as the scenario's
//! `demo.mcap`: `simrig fit --demo BAG` writes the bag's joint states as they are (the tool's
//! pose and the tf tree from the model's kinematics); `simrig teach --replay BAG` drives the
//! simulated arm along them in position mode, with the gripper's events, and records what the
//! simulation did, as teaching does. Either way `fit` and `run` then use it unchanged, and a
//! later change of the scenario imports the same bag again.

use super::error::StageError;
use super::teach::{open_demo_mcap, record_robot};
use crate::import::{ImportReport, Imported, import_bag};
use crate::record::*;
use crate::world::{GripperCommand, World};
use nalgebra::Isometry3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The metadata record of an imported demonstration.
pub const IMPORT_METADATA: &str = "simrig.import";

/// Options of an import.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// The bag (folder or `.mcap`).
    pub bag: PathBuf,
    /// Replay it in the simulated cell (`teach --replay`) instead of writing it as it is.
    pub replay: bool,
    /// Set by a Ctrl-C handler.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What replaying the demonstration in the cell showed.
#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    /// Per sub-task: its name, the largest arm tracking error (rad or m) and that joint.
    pub tracking: Vec<(String, f64, String)>,
    /// Robot links that touched something: (link, what, first contact s, seconds in contact).
    pub contacts: Vec<(String, String, f64, f64)>,
    /// Highest the part got above where it lay (m).
    pub part_peak_lift: f64,
    /// The part lifted by the gripper: at least the trials' lift threshold.
    pub picked: bool,
    /// The part's final distance from the place target in the table plane (m).
    pub place_error: Option<f64>,
    /// Standing within the trials' place tolerance.
    pub placed: bool,
}

/// What an import wrote.
#[derive(Debug, Clone)]
pub struct ImportOutcome {
    /// `demo.mcap`.
    pub demo: PathBuf,
    /// How the bag was read and cut.
    pub report: ImportReport,
    /// The sub-tasks found: (name, start s, end s).
    pub subtasks: Vec<(String, f64, f64)>,
    /// With `replay`: what the cell did.
    pub replay: Option<ReplayReport>,
}

/// Imports the bag as the scenario's demonstration.
pub fn import_demo(
    scenario: &crate::scenario::Scenario,
    opts: &ImportOptions,
) -> Result<ImportOutcome, StageError> {
    let mut world = World::from_scenario(scenario)?;
    let imported = import_bag(scenario, &world, &opts.bag)?;
    let artefacts = crate::artefact::Artefacts::new(scenario, &opts.recordings_root);
    let mut mcap = open_demo_mcap(&artefacts.demo(), scenario, &world)?;
    let bag = std::fs::canonicalize(&opts.bag).unwrap_or_else(|_| opts.bag.clone());
    let meta = BTreeMap::from([
        ("bag".to_string(), bag.display().to_string()),
        ("bag_hash".to_string(), imported.demo.hash.clone()),
        (
            "mode".to_string(),
            if opts.replay { "replay" } else { "as_recorded" }.to_string(),
        ),
    ]);
    mcap.metadata(IMPORT_METADATA, meta)?;
    let replay = match opts.replay {
        true => Some(replay(scenario, &mut world, &imported, &mut mcap, opts)?),
        false => {
            write_as_recorded(&world, &imported, &mut mcap)?;
            None
        }
    };
    let demo = mcap.finish()?;
    // A demo.rrd of an earlier scripted demonstration no longer shows this one.
    let stale = artefacts.demo_rrd();
    if stale.exists() {
        std::fs::remove_file(&stale).map_err(|cause| StageError::Io { path: stale, cause })?;
    }
    Ok(ImportOutcome {
        demo,
        subtasks: (imported.demo.subtasks.iter())
            .map(|s| (s.name.clone(), s.start, s.end))
            .collect(),
        report: imported.report,
        replay,
    })
}

/// The markers that fall in `(after, upto]`, each sub-task's begin and end.
fn markers_between(imported: &Imported, after: f64, upto: f64) -> Vec<(f64, SubtaskMsg)> {
    let mut out = Vec::new();
    for s in &imported.demo.subtasks {
        for (t, event) in [(s.start, "begin"), (s.end, "end")] {
            if t > after && t <= upto {
                out.push((
                    t,
                    SubtaskMsg {
                        timestamp: Time::from_secs(t),
                        subtask: s.name.clone(),
                        event: event.into(),
                    },
                ));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The gripper command in force at `t`.
fn command_at(imported: &Imported, t: f64) -> GripperCommand {
    (imported.demo.gripper_events.iter().rev())
        .find(|(at, _)| *at <= t + 1e-9)
        .and_then(|(_, c)| GripperCommand::from_name(c))
        .unwrap_or(GripperCommand::Open)
}

/// The bag's samples as they are: the robot's joint states, its tool pose and links from the
/// model, the gripper command from its events.
fn write_as_recorded(
    world: &World,
    imported: &Imported,
    mcap: &mut McapRecorder,
) -> Result<(), StageError> {
    let robot = &world.robot;
    let n_arm = robot.arm_dofs();
    let names = &imported.demo.joint_names;
    let strokes = robot.finger_strokes();
    let fingers: Vec<(Option<usize>, f64)> = (robot.gripper_joint_names().iter())
        .map(|g| {
            let open = (strokes.iter()).find(|s| s.0 == *g).map_or(0.0, |s| s.1);
            (names.iter().position(|n| n == g), open)
        })
        .collect();
    let mut previous = f64::NEG_INFINITY;
    for s in &imported.demo.samples {
        for (t, m) in markers_between(imported, previous, s.t) {
            mcap.write(topics::SUBTASK, t, &m)?;
        }
        previous = s.t;
        let gripper_q: Vec<f64> = (fingers.iter())
            .map(|&(c, open)| c.map_or(open, |c| s.q[c]))
            .collect();
        let ee = robot.model_ee_pose(&s.q[..n_arm]);
        let joints = JointStateMsg {
            timestamp: Time::from_secs(s.t),
            name: names.clone(),
            position: s.q.clone(),
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        mcap.write_robot_state(s.t, joints, n_arm, command_at(imported, s.t).as_str(), &ee)?;
        let links = robot.model_link_poses(&s.q[..n_arm], &gripper_q);
        mcap.write_frames(s.t, links.iter().map(|(n, p)| (n.as_str(), p)))?;
    }
    Ok(())
}

/// The arm's position target at `t`: the demonstration linearly interpolated, with its velocity.
fn target_at(imported: &Imported, n_arm: usize, t: f64) -> (Vec<f64>, Vec<f64>) {
    let s = &imported.demo.samples;
    let k = s.partition_point(|x| x.t <= t).clamp(1, s.len() - 1);
    let (a, b) = (&s[k - 1], &s[k]);
    let w = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
    let q = (0..n_arm).map(|j| a.q[j] + w * (b.q[j] - a.q[j])).collect();
    let moving = t < s[s.len() - 1].t;
    let qd = (0..n_arm)
        .map(|j| {
            if moving {
                (b.q[j] - a.q[j]) / (b.t - a.t)
            } else {
                0.0
            }
        })
        .collect();
    (q, qd)
}

/// Drives the simulated arm along the demonstration and records it.
fn replay(
    scenario: &crate::scenario::Scenario,
    world: &mut World,
    imported: &Imported,
    mcap: &mut McapRecorder,
    opts: &ImportOptions,
) -> Result<ReplayReport, StageError> {
    let n_arm = world.robot.arm_dofs();
    let (q0, _) = target_at(imported, n_arm, 0.0);
    world.set_joint_positions(&q0, None);
    world.set_position_targets(&q0, None);
    world.set_gripper(GripperCommand::Open);
    world.run_for(0.3)?;
    world.time = 0.0;
    let part_z0 = world.part_pose().map_or(0.0, |p| p.translation.vector.z);
    let end = imported.demo.samples.last().map_or(0.0, |s| s.t);
    let settle = scenario.file.teaching.settle_time.get();
    let record_every = ((1.0 / scenario.file.teaching.record_rate_hz.get()) / world.dt)
        .round()
        .max(1.0) as u64;
    let mut report = ReplayReport::default();
    let mut watch = Watch::new(imported, world);
    let (mut step, mut previous) = (0u64, f64::NEG_INFINITY);
    while world.time <= end + settle {
        if super::progress::interrupted(&opts.interrupt) {
            return Err(StageError::Interrupted);
        }
        let t = world.time;
        let (q, qd) = target_at(imported, n_arm, t);
        world.set_position_targets(&q, Some(&qd));
        let command = command_at(imported, t);
        if command != world.robot.gripper_command() {
            world.set_gripper(command);
        }
        world.prepare_step();
        if step.is_multiple_of(record_every) {
            for (tm, m) in markers_between(imported, previous, t) {
                mcap.write(topics::SUBTASK, tm, &m)?;
            }
            previous = t;
            record_robot(mcap, world, t, &world.ee_pose())?;
        }
        world.step_prepared()?;
        watch.after_step(world, t, &q, part_z0, &mut report);
        step += 1;
    }
    for (tm, m) in markers_between(imported, previous, f64::INFINITY) {
        mcap.write(topics::SUBTASK, tm, &m)?;
    }
    watch.finish(scenario, world, &mut report);
    Ok(report)
}

/// What the replay watches at each step.
struct Watch {
    names: Vec<String>,
    /// Sub-task spans: (name, end s).
    spans: Vec<(String, f64)>,
    dt: f64,
    contact_index: BTreeMap<(String, String), usize>,
}

impl Watch {
    fn new(imported: &Imported, world: &World) -> Self {
        Self {
            names: world.robot.arm_joint_names(),
            spans: (imported.demo.subtasks.iter())
                .map(|s| (s.name.clone(), s.end))
                .collect(),
            dt: world.dt,
            contact_index: BTreeMap::new(),
        }
    }

    /// Tracking error against the target `q` of the step that started at `t`, contacts, lift.
    fn after_step(&mut self, world: &World, t: f64, q: &[f64], part_z0: f64, r: &mut ReplayReport) {
        let sub = self
            .spans
            .iter()
            .position(|s| t <= s.1 + 1e-9)
            .unwrap_or(self.spans.len().saturating_sub(1));
        while r.tracking.len() <= sub {
            let name = self
                .spans
                .get(r.tracking.len())
                .map_or(String::new(), |s| s.0.clone());
            r.tracking.push((name, 0.0, String::new()));
        }
        for (j, (now, want)) in world.arm_positions().iter().zip(q).enumerate() {
            let e = (now - want).abs();
            if e > r.tracking[sub].1 {
                r.tracking[sub].1 = e;
                r.tracking[sub].2 = self.names[j].clone();
            }
        }
        let links: Vec<&String> = world.robot.model.links.iter().collect();
        for (a, b, _) in world.contacts() {
            let (link, other) = match (links.contains(&&a), links.contains(&&b)) {
                (true, false) => (a, b),
                (false, true) => (b, a),
                _ => continue,
            };
            let i = *self
                .contact_index
                .entry((link.clone(), other.clone()))
                .or_insert_with(|| {
                    r.contacts.push((link, other, t, 0.0));
                    r.contacts.len() - 1
                });
            r.contacts[i].3 += self.dt;
        }
        if let Some(p) = world.part_pose() {
            r.part_peak_lift = r.part_peak_lift.max(p.translation.vector.z - part_z0);
        }
    }

    /// Picked and placed, by the trials' thresholds.
    fn finish(&self, scenario: &crate::scenario::Scenario, world: &World, r: &mut ReplayReport) {
        let f = &scenario.file;
        let (lift, tolerance) = match &f.trials {
            Some(t) => (t.lift_threshold.get(), t.place_tolerance.position.get()),
            None => (
                0.05,
                crate::scenario::PlaceTolerance::default().position.get(),
            ),
        };
        r.picked = r.part_peak_lift >= lift;
        if let Some(p) = world.part_pose() {
            let v: Isometry3<f64> = p;
            let (x, y) = (v.translation.vector.x, v.translation.vector.y);
            let err = ((x - f.cell.place_target.xy[0]).powi(2)
                + (y - f.cell.place_target.xy[1]).powi(2))
            .sqrt();
            r.place_error = Some(err);
            r.placed =
                r.picked && err <= tolerance && v.translation.vector.z < f.cell.table.top_z + 0.02;
        }
    }
}

/// Whether `demo` was imported from a bag, and which: (bag, replayed).
pub fn imported_from(demo: &Path) -> Option<(PathBuf, bool)> {
    let d = read_demo(demo).ok()?;
    let m = d.metadata.get(IMPORT_METADATA)?;
    Some((
        PathBuf::from(m.get("bag")?),
        m.get("mode").is_some_and(|m| m == "replay"),
    ))
}
