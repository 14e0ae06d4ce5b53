//! `simrig teach`: the scripted human demonstrates the task on the compliant arm; the run is
//! recorded to `demo.mcap` (and `demo.rrd`).

use super::error::StageError;
use super::progress::progress_bar;
use crate::human::{HumanAction, ResolvedWaypoint, ScriptedHuman, resolve_waypoints};
use crate::math::stage_rng;
use crate::record::*;
use crate::scenario::{GripperAction, Scenario};
use crate::world::{GripperCommand, World};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Options of the teach stage.
#[derive(Debug, Clone)]
pub struct TeachOptions {
    /// Recordings root (`recordings/`); output goes to `<root>/<scenario name>/`.
    pub recordings_root: PathBuf,
    /// Write `demo.rrd` too.
    pub write_rrd: bool,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Set by a Ctrl-C handler: the stage stops and keeps no partial output.
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl Default for TeachOptions {
    fn default() -> Self {
        Self {
            recordings_root: PathBuf::from("recordings"),
            write_rrd: true,
            progress: true,
            interrupt: None,
        }
    }
}

/// What a demonstration produced.
#[derive(Debug, Clone)]
pub struct TeachOutcome {
    /// `demo.mcap`.
    pub demo: PathBuf,
    /// `demo.rrd`, if written.
    pub rrd: Option<PathBuf>,
    /// Demonstration length (s).
    pub duration: f64,
    /// Tool-to-waypoint distance when each waypoint was reached (m).
    pub arrival_errors: Vec<f64>,
    /// Joint-state samples written.
    pub samples: usize,
    /// Largest force the human applied (N).
    pub peak_force: f64,
    /// Highest the part's origin got above its starting height (m): the demo carried it.
    pub part_peak_lift: f64,
    /// `world_from_part` at the end of the demonstration.
    pub part_final: Option<Isometry3<f64>>,
}

/// Longest a demonstration may take beyond its scripted durations (s).
const SLACK: f64 = 30.0;

/// Runs the demonstration.
pub fn teach(scenario: &Scenario, opts: &TeachOptions) -> Result<TeachOutcome, StageError> {
    let (mut world, waypoints, part) = start(scenario)?;
    let f = &scenario.file;
    let mut human = ScriptedHuman::new(
        f.teaching.clone(),
        waypoints.clone(),
        world.ee_pose(),
        world.dt,
        stage_rng(f.seed, "teach", 0),
    );
    let artefacts = crate::artefact::Artefacts::new(scenario, &opts.recordings_root);
    let mut mcap = open_demo_mcap(&artefacts.demo(), scenario, &world)?;
    let rrd = match opts.write_rrd {
        true => Some(open_demo_rrd(
            &artefacts.demo_rrd(),
            scenario,
            &world,
            &waypoints,
        )?),
        false => None,
    };
    let mut rec = Recording {
        mcap: &mut mcap,
        rrd: rrd.as_ref(),
        samples: 0,
        ee_path: Vec::new(),
    };
    let (peak_force, part_peak_lift) = demonstrate(
        scenario,
        opts,
        &mut world,
        &mut human,
        waypoints.len(),
        part.translation.vector.z,
        &mut rec,
    )?;
    let (samples, ee_path) = (rec.samples, rec.ee_path);
    let demo = mcap.finish()?;
    let rrd = match rrd {
        Some(r) => Some(finish_demo_rrd(r, ee_path, &world)?),
        None => None,
    };
    // Written with the demonstration, so an interrupted one leaves none.
    write_grasps(&artefacts.grasps(), &world)?;
    Ok(TeachOutcome {
        demo,
        rrd,
        duration: world.time,
        arrival_errors: human.arrival_errors().to_vec(),
        samples,
        peak_force,
        part_peak_lift,
        part_final: world.part_pose(),
    })
}

/// `grasps.json`: the part's grasps as the cell uses them.
fn write_grasps(path: &std::path::Path, world: &World) -> Result<(), StageError> {
    let Some(part) = &world.part_model else {
        return Ok(());
    };
    let doc = crate::world::grasps_document(part, world.gripper_geometry().ok().as_ref());
    let text = serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n";
    AtomicFile::write_all(path, text.as_bytes()).map_err(|cause| StageError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    Ok(())
}

/// The cell with the part settled in the tray and the arm compliant with the gripper open,
/// the waypoints resolved where the part lies, and the part's pose.
fn start(
    scenario: &Scenario,
) -> Result<(World, Vec<ResolvedWaypoint>, Isometry3<f64>), StageError> {
    let f = &scenario.file;
    let mut world = World::from_scenario(scenario)?;
    // Let the part settle in the tray with the arm held at home, then start the clock.
    world.run_for(0.3)?;
    world.time = 0.0;
    world.set_compliant();
    world.set_gripper(GripperCommand::Open);
    let part = world.part_pose().unwrap_or_else(Isometry3::identity);
    let part_frame = Isometry3::from_parts(
        Translation3::from(part.translation.vector),
        UnitQuaternion::from_euler_angles(0.0, 0.0, part.rotation.euler_angles().2),
    );
    let place_frame = crate::world::place_frame(&f.cell);
    // The world holds the part it loaded.
    let part_from_grasp = world
        .part_model
        .as_ref()
        .map(|p| p.part_from_grasp())
        .unwrap_or_else(Isometry3::identity);
    let waypoints = resolve_waypoints(
        &f.teaching.waypoints,
        &part_frame,
        &place_frame,
        &part_from_grasp,
    );
    Ok((world, waypoints, part))
}

/// `demo.mcap` with its channels and the scenario's metadata.
pub(super) fn open_demo_mcap(
    path: &std::path::Path,
    scenario: &Scenario,
    world: &World,
) -> Result<McapRecorder, StageError> {
    let f = &scenario.file;
    let mut mcap = McapRecorder::create(path)?;
    for (topic, schema) in [
        (topics::JOINT_STATES, "simrig.JointState"),
        (topics::EE_POSE, "foxglove.PoseInFrame"),
        (topics::GRIPPER, "simrig.GripperState"),
        (topics::HUMAN_WRENCH, "simrig.Wrench"),
        (topics::SUBTASK, "simrig.SubtaskMarker"),
        (topics::TF, "foxglove.FrameTransforms"),
    ] {
        mcap.add_channel(topic, schema)?;
    }
    let mut meta = BTreeMap::new();
    meta.insert("scenario".into(), f.name.clone());
    meta.insert("scenario_hash".into(), scenario.hash.clone());
    meta.insert("seed".into(), f.seed.to_string());
    meta.insert("simrig_version".into(), crate::VERSION.into());
    meta.insert("urdf".into(), world.robot.model.path.display().to_string());
    meta.insert("dt".into(), world.dt.to_string());
    mcap.metadata("simrig", meta)?;
    Ok(mcap)
}

/// `demo.rrd` with the robot, the cell and the waypoints.
fn open_demo_rrd(
    path: &std::path::Path,
    scenario: &Scenario,
    world: &World,
    waypoints: &[ResolvedWaypoint],
) -> Result<RrdRecorder, StageError> {
    let r = RrdRecorder::create(path, "simrig_teach")?;
    r.send_blueprint(crate::record::blueprints::demo())?;
    r.log_robot_visuals(&world.robot.model)?;
    r.log_cell(&scenario.file.cell)?;
    let pts: Vec<[f32; 3]> = waypoints
        .iter()
        .map(|w| to3(&w.pose.translation.vector))
        .collect();
    let names: Vec<&str> = waypoints.iter().map(|w| w.spec.subtask.as_str()).collect();
    let labels = waypoint_labels(&pts, &names);
    let points = rerun::Points3D::new(pts.clone())
        .with_labels(labels)
        .with_radii([0.006]);
    r.rec()
        .log_static("world/waypoints/order", &rerun::LineStrips3D::new([pts]))
        .map_err(|e| r.err(e))?;
    r.rec()
        .log_static("world/waypoints/points", &points)
        .map_err(|e| r.err(e))?;
    Ok(r)
}

/// Waypoints closer than this share one label (m): approach and lift above a part are 2 cm apart,
/// and their labels would be drawn over each other.
const LABEL_MERGE_M: f32 = 0.03;

/// One label per place: waypoints within [`LABEL_MERGE_M`] of one another are labelled once, at
/// the highest of them, with each one's number and sub-task in teaching order
/// ("1 approach · 3 lift"); the others get an empty label.
fn waypoint_labels(points: &[[f32; 3]], names: &[&str]) -> Vec<String> {
    let near = |a: &[f32; 3], b: &[f32; 3]| {
        let d: f32 = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum();
        d.sqrt() < LABEL_MERGE_M
    };
    // The place each waypoint belongs to: that of the first earlier waypoint near it.
    let mut place: Vec<usize> = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let first = (0..i).find(|&j| near(&points[j], p)).map(|j| place[j]);
        place.push(first.unwrap_or(i));
    }
    let mut labels = vec![String::new(); points.len()];
    for c in 0..points.len() {
        let members: Vec<usize> = (0..points.len()).filter(|&i| place[i] == c).collect();
        // The highest; of equally high ones, the first.
        let higher =
            |&&a: &&usize, &&b: &&usize| points[a][2].total_cmp(&points[b][2]).then(b.cmp(&a));
        let Some(&top) = members.iter().max_by(higher) else {
            continue;
        };
        let text: Vec<String> = members
            .iter()
            .map(|&i| format!("{} {}", i + 1, names[i]))
            .collect();
        labels[top] = text.join(" · ");
    }
    labels
}

/// The tool's path and the part, then the recording is closed.
fn finish_demo_rrd(
    r: RrdRecorder,
    ee_path: Vec<[f32; 3]>,
    world: &World,
) -> Result<PathBuf, StageError> {
    r.rec()
        .log_static("world/ee_path", &rerun::LineStrips3D::new([ee_path]))
        .map_err(|e| r.err(e))?;
    if let Some(pm) = &world.part_model {
        r.log_part_mesh(pm)?;
    }
    Ok(r.finish()?)
}

/// Where the demonstration is written while it runs.
struct Recording<'a> {
    mcap: &'a mut McapRecorder,
    rrd: Option<&'a RrdRecorder>,
    samples: usize,
    ee_path: Vec<[f32; 3]>,
}

/// Steps the world with the human's wrench on the tool until the script is done; the largest
/// force the human applied (N) and the part's highest lift (m).
fn demonstrate(
    scenario: &Scenario,
    opts: &TeachOptions,
    world: &mut World,
    human: &mut ScriptedHuman<rand_chacha::ChaCha8Rng>,
    n_waypoints: usize,
    part_z0: f64,
    rec: &mut Recording<'_>,
) -> Result<(f64, f64), StageError> {
    let teaching = &scenario.file.teaching;
    let scripted: f64 = teaching
        .waypoints
        .iter()
        .map(|w| w.duration.get() + w.dwell.get())
        .sum::<f64>()
        + 2.0 * teaching.settle_time.get();
    let max_time = scripted + SLACK;
    let every = |seconds: f64| (seconds / world.dt).round().max(1.0) as u64;
    let (record_every, rrd_every) = (
        every(1.0 / teaching.record_rate_hz.get()),
        every(1.0 / 30.0),
    );
    let pb = progress_bar((scripted / world.dt) as u64, "teaching", opts.progress);
    let (mut step, mut peak_force, mut part_peak_lift) = (0u64, 0.0f64, 0.0f64);
    loop {
        if super::progress::interrupted(&opts.interrupt) {
            return Err(StageError::Interrupted);
        }
        let t = world.time;
        if t > max_time {
            return Err(StageError::Teaching(format!(
                "the demonstration did not finish within {max_time:.1} s (stuck at waypoint {} of {})",
                human.arrival_errors().len() + 1,
                n_waypoints
            )));
        }
        world.prepare_step();
        let ee = world.ee_pose();
        let (v, w) = world.ee_velocity();
        let gripper_settled = world.gripper_velocities().iter().all(|v| v.abs() < 2e-3);
        let action = human.update(t, &ee, &v, &w, gripper_settled);
        if let Some(p) = action.press {
            world.set_gripper(match p {
                GripperAction::Open => GripperCommand::Open,
                GripperAction::Close => GripperCommand::Close,
            });
        }
        peak_force = peak_force.max(action.wrench.force.norm());
        if let Some(p) = world.part_pose() {
            part_peak_lift = part_peak_lift.max(p.translation.vector.z - part_z0);
        }
        let (record, draw) = (
            step.is_multiple_of(record_every) || action.done,
            step.is_multiple_of(rrd_every) || action.done,
        );
        record_step(rec, world, t, &ee, &action, record, draw)?;
        if action.done {
            break;
        }
        world.apply_ee_wrench(action.wrench.force, action.wrench.torque);
        world.step_prepared()?;
        step += 1;
        if step.is_multiple_of(100) {
            pb.set_position(step);
        }
        if step.is_multiple_of(250) {
            log_progress(world, t, &ee, action.waypoint);
        }
    }
    pb.finish_and_clear();
    Ok((peak_force, part_peak_lift))
}

/// Writes this step's sub-task markers, and the sample (`record`) and rerun frame (`draw`).
fn record_step(
    rec: &mut Recording<'_>,
    world: &World,
    t: f64,
    ee: &Isometry3<f64>,
    action: &HumanAction,
    record: bool,
    draw: bool,
) -> Result<(), StageError> {
    for m in &action.markers {
        let marker = SubtaskMsg {
            timestamp: Time::from_secs(t),
            subtask: m.subtask.clone(),
            event: if m.begin { "begin" } else { "end" }.into(),
        };
        rec.mcap.write(topics::SUBTASK, t, &marker)?;
    }
    if record {
        record_sample(rec.mcap, world, t, ee, action)?;
        rec.samples += 1;
    }
    if let Some(r) = rec.rrd
        && draw
    {
        log_rrd_step(r, world, t, action)?;
        rec.ee_path.push(to3(&ee.translation.vector));
    }
    Ok(())
}

/// The tool, the part and the fingers, for the debug log.
fn log_progress(world: &World, t: f64, ee: &Isometry3<f64>, waypoint: usize) {
    let pp = world
        .part_pose()
        .map(|p| p.translation.vector)
        .unwrap_or_default();
    let e = ee.translation.vector;
    tracing::debug!(
        "t {t:6.2} s  waypoint {waypoint}  ee ({:.3}, {:.3}, {:.3})  part ({:.3}, {:.3}, {:.3})  fingers {:?}",
        e.x,
        e.y,
        e.z,
        pp.x,
        pp.y,
        pp.z,
        world.gripper_positions()
    );
    tracing::trace!("contacts {:?}", world.contacts());
}

fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn to3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// One recorded sample of the demonstration: the robot ([`record_robot`]) and the human's
/// wrench.
fn record_sample(
    mcap: &mut McapRecorder,
    world: &World,
    t: f64,
    ee: &Isometry3<f64>,
    action: &crate::human::HumanAction,
) -> Result<(), StageError> {
    record_robot(mcap, world, t, ee)?;
    let p = ee.translation.vector;
    mcap.write(
        topics::HUMAN_WRENCH,
        t,
        &WrenchMsg {
            timestamp: Time::from_secs(t),
            frame_id: "world".into(),
            point: Vec3 {
                x: p.x,
                y: p.y,
                z: p.z,
            },
            force: vec3(&action.wrench.force),
            torque: vec3(&action.wrench.torque),
            hand: PoseMsg::from_iso(&action.hand),
        },
    )?;
    Ok(())
}

/// The robot in a demonstration's sample: joint states, tool pose, gripper and the tf tree.
pub(super) fn record_robot(
    mcap: &mut McapRecorder,
    world: &World,
    t: f64,
    ee: &Isometry3<f64>,
) -> Result<(), StageError> {
    Ok(crate::trial::recording::write_robot(
        mcap, world, t, ee, false,
    )?)
}

/// The demonstration's rerun frame: the arm, the human's hand, force and target, the part.
fn log_rrd_step(
    r: &RrdRecorder,
    world: &World,
    t: f64,
    action: &crate::human::HumanAction,
) -> Result<(), StageError> {
    r.set_time(t);
    r.log_link_poses(&world.link_poses())?;
    // The hand where a person holds the arm (not at the tool point, which is inside a grasped
    // part), its push as an arrow from it, and the point it is taking the tool to.
    let hand = to3(&world.hand_hold_point());
    let fv = action.wrench.force * 0.02; // 2 cm per N: the 1–5 N of a guiding hand show
    let skin = rerun::Color::from_rgb(230, 180, 140);
    r.rec()
        .log(
            "world/human/force",
            &rerun::Arrows3D::from_vectors([[fv.x as f32, fv.y as f32, fv.z as f32]])
                .with_origins([hand])
                .with_colors([rerun::Color::from_rgb(255, 90, 40)]),
        )
        .map_err(|e| r.err(e))?;
    r.rec()
        .log(
            "world/human/hand",
            &rerun::Ellipsoids3D::from_centers_and_half_sizes([hand], [[0.02, 0.02, 0.03]])
                .with_colors([skin])
                .with_fill_mode(rerun::FillMode::Solid),
        )
        .map_err(|e| r.err(e))?;
    r.rec()
        .log(
            "world/human/target",
            &rerun::Points3D::new([to3(&action.hand.translation.vector)])
                .with_radii([0.003])
                .with_colors([skin]),
        )
        .map_err(|e| r.err(e))?;
    if let Some(pp) = world.part_pose() {
        r.rec()
            .log("world/part", &crate::record::rerun_transform(&pp))
            .map_err(|e| r.err(e))?;
    }
    r.rec()
        .log(
            "plots/human_force_N",
            &rerun::Scalars::new([action.wrench.force.norm()]),
        )
        .map_err(|e| r.err(e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::waypoint_labels;

    #[test]
    fn waypoints_at_one_place_share_a_label() {
        // The default task: approach and lift 2 cm apart above the part, transfer and retreat at
        // the same point above the place.
        let pts = [
            [0.5, 0.0, 0.10],
            [0.5, 0.0, 0.024],
            [0.5, 0.0, 0.12],
            [0.3, 0.2, 0.12],
            [0.3, 0.2, 0.0255],
            [0.3, 0.2, 0.12],
        ];
        let names = ["approach", "grasp", "lift", "transfer", "place", "retreat"];
        let labels = waypoint_labels(&pts, &names);
        assert_eq!(
            labels,
            [
                "",
                "2 grasp",
                "1 approach · 3 lift",
                "4 transfer · 6 retreat",
                "5 place",
                ""
            ]
        );
        // No two labels are drawn within the merging distance of each other.
        for i in 0..pts.len() {
            for j in 0..i {
                let d: f32 = (0..3).map(|k| (pts[i][k] - pts[j][k]).powi(2)).sum();
                let both = !labels[i].is_empty() && !labels[j].is_empty();
                assert!(!both || d.sqrt() >= super::LABEL_MERGE_M);
            }
        }
    }
}
