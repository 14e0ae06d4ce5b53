//! Closed-loop pick-and-place trials: place the part at a random pose in the tray and let it
//! settle; capture the camera image; estimate the part's pose; resolve the taught waypoints in
//! the estimated part frame (the grasp yaw chosen by the part's symmetry, closest to the one
//! demonstrated); solve IK for every sub-task goal; replan the skill's DMPs from the robot's
//! actual state and execute them with the joint controllers in closed loop (phase stopping on
//! tracking error; the gripper closes by force, friction holds the part); score.

pub mod scene;

use crate::assets::{PartModel, Symmetry};
use crate::camera::Intrinsics;
use crate::dmp::Skill;
use crate::human::resolve_waypoints;
use crate::math::stage_rng;
use crate::pose::data::Image;
use crate::pose::metrics::{add_s, rotation_error};
use crate::pose::{PoseError, PoseEstimator, StageTimes};
use crate::record::*;
use crate::scenario::{Scenario, TrialsConfig};
use crate::world::{GripperCommand, World};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use scene::{CellCamera, PART_ID};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// The estimator did not find the part, or its error made the grasp miss.
    Perception,
    /// No IK solution for a sub-task goal.
    Unreachable,
    /// The fingers closed but the part was not lifted.
    GraspSlipped,
    /// The part was lifted but lost before the release.
    Dropped,
    /// The part was carried and released but not within the place tolerance.
    Misplaced,
    /// A sub-task did not finish in time.
    Timeout,
    /// The physics blew up, or the trial panicked.
    PhysicsError,
}

impl FailureReason {
    /// The snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Perception => "perception",
            Self::Unreachable => "unreachable",
            Self::GraspSlipped => "grasp_slipped",
            Self::Dropped => "dropped",
            Self::Misplaced => "misplaced",
            Self::Timeout => "timeout",
            Self::PhysicsError => "physics_error",
        }
    }
}

/// The pose error of the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseErrorMetrics {
    /// Position error (m).
    pub translation_m: f64,
    /// Rotation error modulo the part's symmetry (rad).
    pub rotation_rad: f64,
    /// ADD-S (m).
    pub add_s_m: f64,
}

/// Everything measured in one trial (deterministic: no wall-clock figures).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Trial index.
    pub index: usize,
    /// `pass` or `fail` (pass: grasped and placed).
    pub outcome: String,
    /// Why it failed.
    pub failure: Option<FailureReason>,
    /// Details of the failure.
    pub message: Option<String>,
    /// Where the part rested before the pick: x, y, z (m), yaw (rad).
    pub part_start: [f64; 4],
    /// The estimate, world frame: x, y, z (m) (None: not found).
    pub estimated_position: Option<[f64; 3]>,
    /// The estimator's error (before the support-plane prior).
    pub pose_error: Option<PoseErrorMetrics>,
    /// Position error of the pose the grasp was planned from (after the support-plane prior), m.
    pub grasp_pose_error_m: Option<f64>,
    /// Lifted ≥ the threshold and still between the fingers at the release.
    pub grasp_success: bool,
    /// Released within the place tolerance.
    pub place_success: bool,
    /// Highest lift of the part above its rest height (m).
    pub max_lift_m: f64,
    /// Final horizontal distance from the place target (m).
    pub place_error_m: Option<f64>,
    /// Final tilt of the part from upright (rad).
    pub place_tilt_rad: Option<f64>,
    /// Arm or gripper links that touched the table or the tray.
    pub collisions: Vec<String>,
    /// Largest contact force on the arm (N, from impulses over dt).
    pub peak_contact_force_n: f64,
    /// Simulated time from the start of execution to the end (s).
    pub cycle_time_s: f64,
    /// Largest DMP slow-down factor (phase stopping; 1 = never slowed).
    pub max_slowdown: f64,
}

/// Wall-clock split of one trial (s): reported apart, in the report's `timing` section.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialTiming {
    /// Trial index.
    pub index: usize,
    /// Physics stepping and control.
    pub physics_s: f64,
    /// Rendering the camera image.
    pub render_s: f64,
    /// Pose estimation.
    pub inference_s: f64,
    /// Network / voting / PnP split (ms).
    pub inference_stages: StageTimes,
    /// Writing recordings.
    pub recording_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// What a trial needs that lives across trials.
pub struct TrialContext<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its trial settings.
    pub settings: TrialsConfig,
    /// The part model.
    pub part: &'a PartModel,
    /// The taught skill.
    pub skill: &'a Skill,
    /// The gripper command after each skill segment.
    pub gripper_after: &'a [String],
    /// The camera.
    pub camera: &'a CellCamera,
    /// Its intrinsics.
    pub k: Intrinsics,
    /// The pose estimator.
    pub estimator: &'a mut dyn PoseEstimator,
    /// Where `trial_{k}.mcap` goes (None: not written).
    pub mcap_dir: Option<PathBuf>,
    /// The run's rerun recording.
    pub rrd: Option<&'a RrdRecorder>,
    /// Where this trial starts on the recording's `run_time` timeline (s): trials play one
    /// after another.
    pub time_offset: f64,
}

/// One animation frame: sim time, link poses, part pose.
type Frame = (f64, Vec<(String, Isometry3<f64>)>, Option<Isometry3<f64>>);

/// What the rerun recording shows of a trial, collected while it runs.
#[derive(Default)]
struct Trace {
    ee_path: Vec<[f32; 3]>,
    planned_path: Vec<[f32; 3]>,
    image: Option<(u32, u32, Vec<u8>)>,
    est_px: Vec<[f32; 2]>,
    true_px: Vec<[f32; 2]>,
    /// (sim time, link poses, part pose) at 25 Hz, for the animated robot.
    frames: Vec<Frame>,
    /// The first error writing the trial's MCAP: an I/O failure of the run (a full disk), not
    /// something the robot did.
    record_error: Option<RecordError>,
}

impl Trace {
    fn record_failed(&mut self, e: RecordError) -> String {
        let msg = format!("recording: {e}");
        self.record_error.get_or_insert(e);
        msg
    }
}

struct Execution {
    world: World,
    physics_s: f64,
    recording_s: f64,
}

/// The yaw of the part frame used to resolve `part` waypoints: for a turned part the yaw that
/// was demonstrated (any is equivalent), for an n-fold part the equivalent yaw nearest to it,
/// else the estimate's own.
fn grasp_yaw(estimated_yaw: f64, demo_yaw: f64, symmetry: &Symmetry) -> f64 {
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    match symmetry {
        Symmetry::Continuous { .. } => demo_yaw,
        Symmetry::Discrete { order, .. } => {
            let step = std::f64::consts::TAU / *order as f64;
            let d = wrap(estimated_yaw - demo_yaw);
            let k = (d / step).round();
            demo_yaw + wrap(d - k * step)
        }
        Symmetry::None => estimated_yaw,
    }
}

fn to3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Runs trial `index`. Never panics outward: a panic or a physics blow-up is the trial's failure.
/// Err: the trial's recording could not be written (an I/O error of the run, such as a full
/// disk), which is not scored as the robot's failure.
pub fn run_trial(
    ctx: &mut TrialContext<'_>,
    index: usize,
) -> Result<(TrialResult, TrialTiming), RecordError> {
    let t0 = Instant::now();
    let mut timing = TrialTiming {
        index,
        ..Default::default()
    };
    let mut trace = Trace::default();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        trial_inner(ctx, index, &mut timing, &mut trace)
    }));
    let mut result = match r {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            failed(
                index,
                [0.0; 4],
                FailureReason::PhysicsError,
                format!("the trial panicked: {msg}"),
            )
        }
    };
    if let Some(rrd) = ctx.rrd {
        let t = Instant::now();
        if let Err(e) = log_trial_rrd(rrd, &result, &trace, ctx.time_offset) {
            result
                .message
                .get_or_insert_with(|| format!("rerun logging failed: {e}"));
        }
        timing.recording_s += t.elapsed().as_secs_f64();
    }
    timing.total_s = t0.elapsed().as_secs_f64();
    match trace.record_error {
        Some(e) => Err(e),
        None => Ok((result, timing)),
    }
}

fn failed(index: usize, start: [f64; 4], reason: FailureReason, message: String) -> TrialResult {
    TrialResult {
        failure: Some(reason),
        message: Some(message),
        ..TrialResult::new(index, start)
    }
}

impl TrialResult {
    /// A trial not scored yet: nothing measured, no failure, outcome `fail` until scored.
    fn new(index: usize, start: [f64; 4]) -> Self {
        Self {
            index,
            outcome: "fail".into(),
            failure: None,
            message: None,
            part_start: start,
            estimated_position: None,
            pose_error: None,
            grasp_pose_error_m: None,
            grasp_success: false,
            place_success: false,
            max_lift_m: 0.0,
            place_error_m: None,
            place_tilt_rad: None,
            collisions: Vec::new(),
            peak_contact_force_n: 0.0,
            cycle_time_s: 0.0,
            max_slowdown: 1.0,
        }
    }
}

fn trial_inner(
    ctx: &mut TrialContext<'_>,
    index: usize,
    timing: &mut TrialTiming,
    trace: &mut Trace,
) -> TrialResult {
    let f = &ctx.scenario.file;
    let st = &ctx.settings;
    let mut rng = stage_rng(f.seed, "trial", index as u64);
    let ox = rng.random_range(-1.0..=1.0) * st.offset_range[0].get() + st.part_offset[0];
    let oy = rng.random_range(-1.0..=1.0) * st.offset_range[1].get() + st.part_offset[1];
    let yaw = rng.random_range(-1.0..=1.0) * st.yaw_range.get();
    let noise_n: [f64; 6] = std::array::from_fn(|_| {
        Normal::new(0.0, 1.0)
            .map(|n| n.sample(&mut rng))
            .unwrap_or(0.0)
    });

    let tp = Instant::now();
    let mut world = match World::from_scenario(ctx.scenario) {
        Ok(w) => w,
        Err(e) => {
            return failed(
                index,
                [ox, oy, 0.0, yaw],
                FailureReason::PhysicsError,
                e.to_string(),
            );
        }
    };
    world.place_part([ox, oy], yaw);
    world.hold_position();
    world.set_gripper(GripperCommand::Open);
    if let Err(e) = world.run_for(0.3) {
        return failed(
            index,
            [ox, oy, 0.0, yaw],
            FailureReason::PhysicsError,
            e.to_string(),
        );
    }
    world.time = 0.0;
    let part_rest = world.part_pose().unwrap_or_else(Isometry3::identity);
    let start = [
        part_rest.translation.vector.x,
        part_rest.translation.vector.y,
        part_rest.translation.vector.z,
        part_rest.rotation.euler_angles().2,
    ];
    timing.physics_s += tp.elapsed().as_secs_f64();

    // Perception.
    let tr = Instant::now();
    let frame = match ctx.camera.capture(&part_rest) {
        Ok(fr) => fr,
        Err(e) => {
            return failed(
                index,
                start,
                FailureReason::Perception,
                format!("camera: {e}"),
            );
        }
    };
    timing.render_s = tr.elapsed().as_secs_f64();
    let cam = ctx.camera.world_from_camera;
    let camera_from_part_true = cam.inverse() * part_rest;
    let image = Image {
        width: frame.width,
        height: frame.height,
        rgb: frame.rgb,
    };
    let ti = Instant::now();
    let estimate = ctx
        .estimator
        .estimate(&image, &ctx.k, Some(&camera_from_part_true));
    timing.inference_s = ti.elapsed().as_secs_f64();
    let pts = crate::pose::train::model_points(&ctx.part.mesh, 300);
    let project = |pose: &Isometry3<f64>| -> Vec<[f32; 2]> {
        pts.iter()
            .step_by(3)
            .filter_map(|p| ctx.k.project(&(pose * p)))
            .map(|(u, v)| [u as f32, v as f32])
            .collect()
    };
    trace.true_px = project(&camera_from_part_true);
    if ctx.rrd.is_some() {
        trace.image = Some((image.width, image.height, image.rgb.clone()));
    }
    let visible = frame.ids.iter().filter(|&&i| i == PART_ID).count();
    let est = match estimate {
        Ok(e) => e,
        Err(PoseError::NotFound(m)) => {
            return failed(
                index,
                start,
                FailureReason::Perception,
                format!("{m} ({visible} part pixels visible)"),
            );
        }
        Err(e) => return failed(index, start, FailureReason::Perception, e.to_string()),
    };
    timing.inference_stages = est.times;
    // Ablation noise (world frame).
    let mut camera_from_part_est = est.pose;
    if st.perception_noise.position.get() > 0.0 || st.perception_noise.rotation.get() > 0.0 {
        let mut w = cam * camera_from_part_est;
        let dp =
            Vector3::new(noise_n[0], noise_n[1], noise_n[2]) * st.perception_noise.position.get();
        let axis = Vector3::new(noise_n[3], noise_n[4], noise_n[5]);
        let dr = if axis.norm() > 1e-9 {
            UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(axis),
                st.perception_noise.rotation.get() * axis.norm() / 3f64.sqrt(),
            )
        } else {
            UnitQuaternion::identity()
        };
        w = Isometry3::from_parts(
            Translation3::from(w.translation.vector + dp),
            dr * w.rotation,
        );
        camera_from_part_est = cam.inverse() * w;
    }
    trace.est_px = project(&camera_from_part_est);
    let world_from_part_est = cam * camera_from_part_est;
    let pose_error = PoseErrorMetrics {
        translation_m: (world_from_part_est.translation.vector - part_rest.translation.vector)
            .norm(),
        rotation_rad: rotation_error(
            &world_from_part_est.rotation,
            &part_rest.rotation,
            &ctx.part.symmetry,
        ),
        add_s_m: add_s(&pts, &world_from_part_est, &part_rest),
    };
    let raw_pos = world_from_part_est.translation.vector;
    let mut result = TrialResult::new(index, start);
    result.estimated_position = Some([raw_pos.x, raw_pos.y, raw_pos.z]);
    result.pose_error = Some(pose_error);
    // The support-plane prior: slide the estimate along its camera ray onto the tray floor.
    let mut est_pos = raw_pos;
    if st.rest_on_plane {
        let c = cam.translation.vector;
        let d = raw_pos - c;
        let floor = world.cell_floor_z();
        if d.z.abs() > 1e-6 {
            let t = (floor - c.z) / d.z;
            if t > 0.0 {
                est_pos = c + d * t;
            }
        }
    }
    result.grasp_pose_error_m = Some((est_pos - part_rest.translation.vector).norm());

    // Goals: the taught waypoints in the estimated part frame.
    let demo_yaw = f.part.teach_placement.yaw;
    let gy = grasp_yaw(
        world_from_part_est.rotation.euler_angles().2,
        demo_yaw,
        &ctx.part.symmetry,
    );
    let part_frame = Isometry3::from_parts(
        Translation3::from(est_pos),
        UnitQuaternion::from_euler_angles(0.0, 0.0, gy),
    );
    let place = &f.cell.place_target;
    let place_frame = crate::world::place_frame(&f.cell);
    let waypoints = resolve_waypoints(&f.teaching.waypoints, &part_frame, &place_frame);
    if waypoints.len() != ctx.skill.segments.len() {
        result.failure = Some(FailureReason::Unreachable);
        result.message = Some(format!(
            "the skill has {} segments but the scenario {} waypoints: refit the skill",
            ctx.skill.segments.len(),
            waypoints.len()
        ));
        return result;
    }
    let mut goals = Vec::with_capacity(waypoints.len());
    let mut q_prev = world.arm_positions();
    for w in &waypoints {
        match world.robot.solve_ik(&w.pose, &q_prev) {
            Ok(q) => {
                q_prev = q.clone();
                goals.push(q);
            }
            Err(e) => {
                result.failure = Some(FailureReason::Unreachable);
                let p = w.pose.translation.vector;
                result.message = Some(format!(
                    "no IK solution for `{}` at ({:.3}, {:.3}, {:.3}) m: {e}",
                    w.spec.subtask, p.x, p.y, p.z
                ));
                return result;
            }
        }
    }
    // The offline plan (for the recording: planned vs executed).
    let q0 = world.arm_positions();
    let qd0 = world.arm_velocities();
    let plan = ctx
        .skill
        .plan(&q0, &qd0, &goals, st.time_scale.get(), 0.02, 1e-3)
        .ok();
    if let Some(p) = &plan {
        trace.planned_path =
            p.y.iter()
                .map(|q| to3(&world.robot.model_ee_pose(q).translation.vector))
                .collect();
    }

    // Recording.
    let trec = Instant::now();
    let mut mcap = match &ctx.mcap_dir {
        Some(d) => match open_trial_mcap(&d.join(format!("trial_{index}.mcap")), ctx, index) {
            Ok(m) => Some(m),
            Err(e) => {
                result.failure = Some(FailureReason::PhysicsError);
                result.message = Some(trace.record_failed(e));
                return result;
            }
        },
        None => None,
    };
    if let Some(m) = mcap.as_mut()
        && let Err(e) = write_perception(
            m,
            ctx,
            &image,
            &cam,
            &part_rest,
            &world_from_part_est,
            plan.as_ref(),
            &world,
        )
    {
        trace.record_failed(e);
    }
    timing.recording_s += trec.elapsed().as_secs_f64();

    // Execution in closed loop.
    let mut exec = Execution {
        world,
        physics_s: 0.0,
        recording_s: 0.0,
    };
    let outcome = execute(
        ctx,
        &goals,
        &mut exec,
        mcap.as_mut(),
        &part_rest,
        trace,
        &mut result,
    );
    timing.physics_s += exec.physics_s;
    timing.recording_s += exec.recording_s;
    let world = exec.world;
    result.cycle_time_s = world.time;

    // Scoring.
    let final_pose = world.part_pose().unwrap_or(part_rest);
    let fp = final_pose.translation.vector;
    let place_err = ((fp.x - place.xy[0]).powi(2) + (fp.y - place.xy[1]).powi(2)).sqrt();
    let tilt = (final_pose.rotation * Vector3::z())
        .dot(&Vector3::z())
        .clamp(-1.0, 1.0)
        .acos();
    result.place_error_m = Some(place_err);
    result.place_tilt_rad = Some(tilt);
    result.place_success = result.grasp_success
        && place_err <= st.place_tolerance.position.get()
        && tilt <= st.place_tolerance.tilt.get()
        && fp.z < f.cell.table.top_z + 0.02;
    if let Err((reason, message)) = outcome {
        result.failure = Some(reason);
        result.message = Some(message);
    } else if !result.grasp_success {
        let reason = if result.max_lift_m >= st.lift_threshold.get() {
            FailureReason::Dropped
        } else {
            FailureReason::GraspSlipped
        };
        result.failure = Some(reason);
        result.message = Some(format!(
            "part lifted {:.1} mm at most",
            result.max_lift_m * 1e3
        ));
    } else if !result.place_success {
        result.failure = Some(FailureReason::Misplaced);
        result.message = Some(format!(
            "placed {:.1} mm from the target, tilted {:.1}°",
            place_err * 1e3,
            tilt.to_degrees()
        ));
    }
    // A miss that follows a poor estimate is perception's fault.
    let used_error = result
        .grasp_pose_error_m
        .unwrap_or(pose_error.translation_m);
    if matches!(
        result.failure,
        Some(
            FailureReason::GraspSlipped
                | FailureReason::Dropped
                | FailureReason::Misplaced
                | FailureReason::Timeout
        )
    ) && used_error > 0.005
    {
        result.message = Some(format!(
            "{} after a {:.1} mm error in the grasp pose: {}",
            result.failure.map(|r| r.as_str()).unwrap_or(""),
            used_error * 1e3,
            result.message.clone().unwrap_or_default()
        ));
        result.failure = Some(FailureReason::Perception);
    }
    result.outcome = if result.failure.is_none() {
        "pass"
    } else {
        "fail"
    }
    .into();
    if let Some(mut m) = mcap {
        let t = Instant::now();
        let score = serde_json::json!({
            "timestamp": Time::from_secs(world.time), "trial": index, "outcome": result.outcome, "failure": result.failure.map(|r| r.as_str()),
            "grasp_success": result.grasp_success, "place_success": result.place_success,
            "details": { "pose_error": result.pose_error, "max_lift_m": result.max_lift_m, "place_error_m": result.place_error_m, "cycle_time_s": result.cycle_time_s, "collisions": result.collisions, "peak_contact_force_n": result.peak_contact_force_n }
        });
        if let Err(e) = m
            .write(topics::SCORE, world.time, &score)
            .and_then(|()| m.finish())
        {
            trace.record_failed(e);
        }
        timing.recording_s += t.elapsed().as_secs_f64();
    }
    result
}

/// Executes the skill segment by segment. Err: the reason the execution stopped early.
fn execute(
    ctx: &TrialContext<'_>,
    goals: &[Vec<f64>],
    exec: &mut Execution,
    mut mcap: Option<&mut McapRecorder>,
    part_rest: &Isometry3<f64>,
    trace: &mut Trace,
    result: &mut TrialResult,
) -> Result<(), (FailureReason, String)> {
    let st = &ctx.settings;
    let world = &mut exec.world;
    let dt = world.dt;
    let record_every = (0.01 / dt).round().max(1.0) as u64;
    let trace_every = (0.02 / dt).round().max(1.0) as u64;
    let rest_z = part_rest.translation.vector.z;
    let timeout = st.timeout.get();
    let mut step: u64 = 0;
    let mut released_once = false;
    let tool_link_names: Vec<String> = world.robot.model.links.clone();
    for (i, seg) in ctx.skill.segments.iter().enumerate() {
        let tp = Instant::now();
        let rec_before = exec.recording_s;
        let q = world.arm_positions();
        let qd = world.arm_velocities();
        let tau = seg.dmp.tau_demo * st.time_scale.get();
        let mut roll = seg.dmp.start(&q, &qd, &goals[i], tau).map_err(|e| {
            (
                FailureReason::PhysicsError,
                format!("segment `{}`: {e}", seg.name),
            )
        })?;
        let seg_start = world.time;
        loop {
            let actual = world.arm_positions();
            roll.step(dt, Some(&actual));
            result.max_slowdown = result.max_slowdown.max(roll.slowdown());
            world.set_position_targets(&roll.y, Some(&roll.velocity()));
            world
                .step()
                .map_err(|e| (FailureReason::PhysicsError, e.to_string()))?;
            step += 1;
            observe(world, rest_z, &tool_link_names, result);
            if step.is_multiple_of(100)
                && tracing::enabled!(tracing::Level::TRACE)
                && let Some(p) = world.part_pose()
            {
                let e = world.ee_pose().translation.vector;
                let v = p.translation.vector;
                tracing::trace!(
                    "trial {} `{}` t {:.2}: tool ({:.3}, {:.3}, {:.3}) part ({:.3}, {:.3}, {:.3}) tilt {:.1}° fingers {:?} contacts {:?}",
                    result.index,
                    seg.name,
                    world.time,
                    e.x,
                    e.y,
                    e.z,
                    v.x,
                    v.y,
                    v.z,
                    (p.rotation * Vector3::z())
                        .z
                        .clamp(-1.0, 1.0)
                        .acos()
                        .to_degrees(),
                    world.gripper_positions(),
                    world
                        .contacts()
                        .iter()
                        .filter(|c| c.0 == "part" || c.1 == "part")
                        .collect::<Vec<_>>()
                );
            }
            if step.is_multiple_of(record_every)
                && let Some(m) = mcap.as_deref_mut()
            {
                let t = Instant::now();
                write_state(m, world)
                    .map_err(|e| (FailureReason::PhysicsError, trace.record_failed(e)))?;
                exec.recording_s += t.elapsed().as_secs_f64();
            }
            if step.is_multiple_of(trace_every) {
                trace.ee_path.push(to3(&world.ee_pose().translation.vector));
                if ctx.rrd.is_some() && step.is_multiple_of(2 * trace_every) {
                    trace
                        .frames
                        .push((world.time, world.link_poses(), world.part_pose()));
                }
            }
            let tracked = actual
                .iter()
                .zip(&goals[i])
                .all(|(a, g)| (a - g).abs() < 5e-3);
            if roll.t >= tau && roll.converged(2e-3) && tracked {
                break;
            }
            if world.time - seg_start > 3.0 * tau + 2.0 || world.time > timeout {
                exec.physics_s += tp.elapsed().as_secs_f64() - (exec.recording_s - rec_before);
                return Err((
                    FailureReason::Timeout,
                    format!(
                        "sub-task `{}` did not reach its goal in {:.1} s (slow-down ×{:.1})",
                        seg.name,
                        world.time - seg_start,
                        roll.slowdown()
                    ),
                ));
            }
        }
        if let Some(p) = world.part_pose() {
            let e = world.ee_pose().translation.vector;
            let v = p.translation.vector;
            tracing::debug!(
                "trial {}: `{}` done at {:.2} s: tool ({:.3}, {:.3}, {:.3}), part ({:.3}, {:.3}, {:.3}) tilted {:.1}°, fingers {:?}",
                result.index,
                seg.name,
                world.time,
                e.x,
                e.y,
                e.z,
                v.x,
                v.y,
                v.z,
                (p.rotation * Vector3::z())
                    .z
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees(),
                world.gripper_positions()
            );
        }
        // The gripper action that ended this sub-task in the demonstration.
        let cmd = ctx.gripper_after.get(i).map(String::as_str);
        let want = match cmd {
            Some("close") => Some(GripperCommand::Close),
            Some("open") => Some(GripperCommand::Open),
            _ => None,
        };
        if let Some(c) = want
            && c != world.robot.gripper_command()
        {
            if c == GripperCommand::Open {
                // The release: is the part still between the fingers?
                let ee = world.ee_pose().translation.vector;
                let p = world
                    .part_pose()
                    .map(|p| p.translation.vector)
                    .unwrap_or_default();
                let held = ((ee.x - p.x).powi(2) + (ee.y - p.y).powi(2)).sqrt() < 0.015
                    && (ee.z - p.z).abs() < 0.05;
                if !released_once {
                    result.grasp_success = held && result.max_lift_m >= st.lift_threshold.get();
                    released_once = true;
                }
            }
            world.hold_position();
            world.set_gripper(c);
            let t_cmd = world.time;
            let mut settled_for = 0.0;
            while world.time - t_cmd < 1.5 && settled_for < 0.1 {
                world
                    .step()
                    .map_err(|e| (FailureReason::PhysicsError, e.to_string()))?;
                step += 1;
                observe(world, rest_z, &tool_link_names, result);
                if world.gripper_velocities().iter().all(|v| v.abs() < 2e-3)
                    && world.time - t_cmd > 0.05
                {
                    settled_for += dt;
                } else {
                    settled_for = 0.0;
                }
                if step.is_multiple_of(record_every)
                    && let Some(m) = mcap.as_deref_mut()
                {
                    let t = Instant::now();
                    write_state(m, world)
                        .map_err(|e| (FailureReason::PhysicsError, trace.record_failed(e)))?;
                    exec.recording_s += t.elapsed().as_secs_f64();
                }
            }
        }
        exec.physics_s += tp.elapsed().as_secs_f64() - (exec.recording_s - rec_before);
    }
    // Let the released part settle.
    let tp = Instant::now();
    world.hold_position();
    world
        .run_for(0.3)
        .map_err(|e| (FailureReason::PhysicsError, e.to_string()))?;
    exec.physics_s += tp.elapsed().as_secs_f64();
    if !released_once {
        result.grasp_success = false;
    }
    Ok(())
}

/// Per-step bookkeeping: the part's lift, arm contacts with the furniture.
fn observe(world: &World, rest_z: f64, links: &[String], result: &mut TrialResult) {
    if let Some(p) = world.part_pose() {
        result.max_lift_m = result.max_lift_m.max(p.translation.vector.z - rest_z);
    }
    for (a, b, impulse) in world.contacts() {
        let (link, other) = if links.contains(&a) {
            (a, b)
        } else if links.contains(&b) {
            (b, a)
        } else {
            continue;
        };
        if other == "part" {
            continue;
        }
        result.peak_contact_force_n = result.peak_contact_force_n.max(impulse / world.dt);
        if (other == "table" || other == "tray")
            && !result.collisions.contains(&format!("{link}-{other}"))
        {
            result.collisions.push(format!("{link}-{other}"));
        }
    }
}

fn open_trial_mcap(
    path: &Path,
    ctx: &TrialContext<'_>,
    index: usize,
) -> Result<McapRecorder, RecordError> {
    let mut m = McapRecorder::create(path)?;
    for (topic, schema) in [
        (topics::JOINT_STATES, "simrig.JointState"),
        (topics::EE_POSE, "foxglove.PoseInFrame"),
        (topics::GRIPPER, "simrig.GripperState"),
        (topics::TF, "foxglove.FrameTransforms"),
        (topics::CAMERA_IMAGE, "foxglove.CompressedImage"),
        (topics::CAMERA_INFO, "foxglove.CameraCalibration"),
        (topics::PART_ESTIMATED, "foxglove.PoseInFrame"),
        (topics::PART_TRUE, "foxglove.PoseInFrame"),
        (topics::PLAN, "simrig.Plan"),
        (topics::SCORE, "simrig.TrialScore"),
    ] {
        m.add_channel(topic, schema)?;
    }
    let mut meta = BTreeMap::new();
    meta.insert("scenario".into(), ctx.scenario.file.name.clone());
    meta.insert("scenario_hash".into(), ctx.scenario.hash.clone());
    meta.insert("seed".into(), ctx.scenario.file.seed.to_string());
    meta.insert("trial".into(), index.to_string());
    meta.insert("perception".into(), ctx.estimator.name().to_string());
    meta.insert("simrig_version".into(), crate::VERSION.into());
    m.metadata("simrig", meta)?;
    Ok(m)
}

#[allow(clippy::too_many_arguments)]
fn write_perception(
    m: &mut McapRecorder,
    ctx: &TrialContext<'_>,
    frame: &Image,
    cam: &Isometry3<f64>,
    truth: &Isometry3<f64>,
    est: &Isometry3<f64>,
    plan: Option<&crate::dmp::SkillPlan>,
    world: &World,
) -> Result<(), RecordError> {
    let stamp = Time::from_secs(0.0);
    let mut jpeg = Vec::new();
    let enc = jpeg_encoder::Encoder::new(&mut jpeg, 90);
    enc.encode(
        &frame.rgb,
        frame.width as u16,
        frame.height as u16,
        jpeg_encoder::ColorType::Rgb,
    )
    .map_err(|e| RecordError::Mcap {
        path: PathBuf::from("camera image"),
        message: e.to_string(),
    })?;
    m.write(
        topics::CAMERA_IMAGE,
        0.0,
        &CompressedImageMsg {
            timestamp: stamp,
            frame_id: "camera".into(),
            data: base64(&jpeg),
            format: "jpeg".into(),
        },
    )?;
    let k = &ctx.k;
    m.write(
        topics::CAMERA_INFO,
        0.0,
        &CameraCalibrationMsg {
            timestamp: stamp,
            frame_id: "camera".into(),
            width: k.width,
            height: k.height,
            distortion_model: "plumb_bob".into(),
            D: vec![0.0; 5],
            K: vec![k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            R: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            P: vec![
                k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        },
    )?;
    m.write(
        topics::PART_TRUE,
        0.0,
        &PoseInFrame {
            timestamp: stamp,
            frame_id: "world".into(),
            pose: PoseMsg::from_iso(truth),
        },
    )?;
    m.write(
        topics::PART_ESTIMATED,
        0.0,
        &PoseInFrame {
            timestamp: stamp,
            frame_id: "world".into(),
            pose: PoseMsg::from_iso(est),
        },
    )?;
    let c = PoseMsg::from_iso(cam);
    m.write(
        topics::TF,
        0.0,
        &FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: stamp,
                parent_frame_id: "world".into(),
                child_frame_id: "camera".into(),
                translation: c.position,
                rotation: c.orientation,
            }],
        },
    )?;
    if let Some(p) = plan {
        let every = 2;
        let ee: Vec<Vec3> =
            p.y.iter()
                .step_by(every)
                .map(|q| {
                    let v = world.robot.model_ee_pose(q).translation.vector;
                    Vec3 {
                        x: v.x,
                        y: v.y,
                        z: v.z,
                    }
                })
                .collect();
        let msg = serde_json::json!({
            "timestamp": stamp, "joint_names": ctx.skill.joint_names, "t": p.t.iter().step_by(every).collect::<Vec<_>>(),
            "positions": p.y.iter().step_by(every).collect::<Vec<_>>(), "segment": p.segment.iter().step_by(every).collect::<Vec<_>>(),
            "segment_names": ctx.skill.segments.iter().map(|s| s.name.clone()).collect::<Vec<_>>(), "ee_path": ee,
        });
        m.write(topics::PLAN, 0.0, &msg)?;
    }
    Ok(())
}

fn write_state(m: &mut McapRecorder, world: &World) -> Result<(), RecordError> {
    let t = world.time;
    let stamp = Time::from_secs(t);
    let js = world.joint_state();
    let n_arm = world.robot.arm_dofs();
    m.write(
        topics::JOINT_STATES,
        t,
        &JointStateMsg {
            timestamp: stamp,
            name: js.names.clone(),
            position: js.position.clone(),
            velocity: js.velocity.clone(),
            effort: js.effort.clone(),
        },
    )?;
    m.write(
        topics::EE_POSE,
        t,
        &PoseInFrame {
            timestamp: stamp,
            frame_id: "world".into(),
            pose: PoseMsg::from_iso(&world.ee_pose()),
        },
    )?;
    let cmd = match world.robot.gripper_command() {
        GripperCommand::Open => "open",
        GripperCommand::Close => "close",
    };
    m.write(
        topics::GRIPPER,
        t,
        &GripperMsg {
            timestamp: stamp,
            command: cmd.into(),
            finger_positions: js.position[n_arm.min(js.position.len())..].to_vec(),
        },
    )?;
    let mut transforms: Vec<FrameTransform> = world
        .link_poses()
        .iter()
        .map(|(name, pose)| {
            let p = PoseMsg::from_iso(pose);
            FrameTransform {
                timestamp: stamp,
                parent_frame_id: "world".into(),
                child_frame_id: name.clone(),
                translation: p.position,
                rotation: p.orientation,
            }
        })
        .collect();
    if let Some(pp) = world.part_pose() {
        let p = PoseMsg::from_iso(&pp);
        transforms.push(FrameTransform {
            timestamp: stamp,
            parent_frame_id: "world".into(),
            child_frame_id: "part".into(),
            translation: p.position,
            rotation: p.orientation,
        });
    }
    m.write(topics::TF, t, &FrameTransforms { transforms })
}

/// One trial in the run's rerun recording: camera image with the true (green) and estimated
/// (orange) model points, planned vs executed tool paths, the outcome.
fn log_trial_rrd(
    r: &RrdRecorder,
    result: &TrialResult,
    trace: &Trace,
    offset: f64,
) -> Result<(), RecordError> {
    let rec = r.rec();
    rec.set_time_sequence("trial", result.index as i64);
    for (t, links, part) in &trace.frames {
        rec.set_duration_secs("run_time", offset + t);
        r.log_link_poses(links)?;
        if let Some(p) = part {
            rec.log("world/part", &crate::record::rerun_transform(p))
                .map_err(|e| r.err(e))?;
        }
    }
    rec.set_duration_secs("run_time", offset);
    let base = format!("trials/{}", result.index);
    if let Some((w, h, rgb)) = &trace.image {
        rec.log(
            format!("{base}/camera/image"),
            &rerun::Image::from_rgb24(rgb.clone(), [*w, *h]),
        )
        .map_err(|e| r.err(e))?;
        rec.log(
            format!("{base}/camera/image/true"),
            &rerun::Points2D::new(trace.true_px.clone())
                .with_colors([rerun::Color::from_rgb(40, 200, 60)])
                .with_radii([1.5]),
        )
        .map_err(|e| r.err(e))?;
        if !trace.est_px.is_empty() {
            rec.log(
                format!("{base}/camera/image/estimated"),
                &rerun::Points2D::new(trace.est_px.clone())
                    .with_colors([rerun::Color::from_rgb(255, 140, 0)])
                    .with_radii([1.5]),
            )
            .map_err(|e| r.err(e))?;
        }
    }
    if !trace.planned_path.is_empty() {
        rec.log(
            format!("{base}/world/planned_path"),
            &rerun::LineStrips3D::new([trace.planned_path.clone()])
                .with_colors([rerun::Color::from_rgb(80, 140, 255)]),
        )
        .map_err(|e| r.err(e))?;
    }
    if !trace.ee_path.is_empty() {
        rec.log(
            format!("{base}/world/executed_path"),
            &rerun::LineStrips3D::new([trace.ee_path.clone()]).with_colors([
                if result.outcome == "pass" {
                    rerun::Color::from_rgb(40, 200, 60)
                } else {
                    rerun::Color::from_rgb(230, 50, 50)
                },
            ]),
        )
        .map_err(|e| r.err(e))?;
    }
    let text = format!(
        "trial {}: {}{}{}",
        result.index,
        result.outcome,
        result
            .failure
            .map(|f| format!(" ({})", f.as_str()))
            .unwrap_or_default(),
        result
            .message
            .as_ref()
            .map(|m| format!(": {m}"))
            .unwrap_or_default()
    );
    rec.log(
        format!("{base}/outcome"),
        &rerun::TextLog::new(text).with_level(if result.outcome == "pass" {
            rerun::TextLogLevel::INFO
        } else {
            rerun::TextLogLevel::WARN
        }),
    )
    .map_err(|e| r.err(e))?;
    rec.log(
        "summary/grasp_success",
        &rerun::Scalars::single(if result.grasp_success { 1.0 } else { 0.0 }),
    )
    .map_err(|e| r.err(e))?;
    if let Some(pe) = &result.pose_error {
        rec.log(
            "summary/pose_error_mm",
            &rerun::Scalars::single(pe.translation_m * 1e3),
        )
        .map_err(|e| r.err(e))?;
    }
    Ok(())
}
