//! Closed-loop pick-and-place trials: place the part at a random pose in the tray and let it
//! settle; capture the camera image; estimate the part's pose; resolve the taught waypoints in
//! the estimated part frame (the grasp yaw chosen by the part's symmetry, closest to the one
//! demonstrated); solve IK for every sub-task goal; replan the skill's DMPs from the robot's
//! actual state and execute them with the joint controllers in closed loop (phase stopping on
//! tracking error; the gripper closes by force, friction holds the part); score.

pub mod cell;
#[cfg(test)]
mod doubles;
mod execute;
mod grasp_choice;
pub(crate) mod recording;
pub mod scene;
mod steps;
#[cfg(test)]
mod tests;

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
use cell::Camera;
use execute::{Execution, execute};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
pub use recording::{log_series_styles, series};
use recording::{log_trial_rrd, open_trial_mcap, write_perception, write_state};
use scene::PART_ID;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A trial's verdict: `pass` when nothing failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Grasped, carried and placed within tolerance, nothing failed.
    Pass,
    /// A failure reason was recorded.
    Fail,
}

impl Outcome {
    /// `pass` or `fail`, as in report.json and the trial MCAP.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Fail => "fail",
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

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
    /// Every equivalent plan would run a link into the cell (found before executing it).
    CollisionPredicted,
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
            Self::CollisionPredicted => "collision_predicted",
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
    pub outcome: Outcome,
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
    /// For a failed trial: the command that reruns exactly this trial (set by the run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<String>,
    /// How far (rad) the grasp was turned from the demonstrated yaw, among the part's
    /// equivalent grasps, because the plan at the demonstrated one would have collided.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_turned_rad: Option<f64>,
    /// The part's grasp the trial used, when not its first (best) one: the plans at the ones
    /// before it would have collided.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_used: Option<String>,
    /// How closely the arm followed the plan, per sub-task executed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tracking: Vec<Tracking>,
}

/// How closely the arm's joints followed the commanded plan through one sub-task: the
/// position-controlled joint's error, commanded target minus measured position after the step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// The sub-task.
    pub subtask: String,
    /// The largest error of any arm joint (rad, or m for a prismatic one).
    pub max_error: f64,
    /// The arm joint it was on (its name).
    pub worst_joint: String,
    /// Root mean square over the sub-task's steps and arm joints.
    pub rms_error: f64,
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
    /// When within each segment (phase time) the demonstration gave that command, if it did
    /// within the segment; missing entries: after the segment.
    pub gripper_at_s: &'a [Option<f64>],
    /// The camera.
    pub camera: &'a dyn Camera,
    /// Its intrinsics.
    pub k: Intrinsics,
    /// The pose estimator.
    pub estimator: Estimator<'a>,
    /// Where `trial_{k}.mcap` goes (None: not written).
    pub mcap_dir: Option<PathBuf>,
    /// Collect what the run's rerun recording shows of the trial (its camera image, the
    /// animated robot): [`TrialTrace::log_rrd`] writes it.
    pub rerun: bool,
    /// A perturbed rerun (flakiness check): rerun r ≥ 1 of each trial places the part up to
    /// 0.5 mm and 0.2° away from the trial's own placement, drawn from (seed, trial, r).
    pub perturb: Option<u32>,
}

/// What the rerun recording shows of a finished trial.
pub struct TrialTrace(Trace);

impl TrialTrace {
    /// Logs the trial into the run's recording, starting at `time_offset` on its `run_time`
    /// timeline (trials play one after another).
    pub fn log_rrd(
        &self,
        rrd: &RrdRecorder,
        result: &TrialResult,
        time_offset: f64,
    ) -> Result<(), RecordError> {
        log_trial_rrd(rrd, result, &self.0, time_offset)
    }
}

/// Where the trial's pose estimate comes from.
pub enum Estimator<'a> {
    /// The true pose, read from the settled scene (ablation: separates perception failures
    /// from planning and control).
    Oracle,
    /// An estimator that sees the camera image only (the trained net).
    Net(&'a mut dyn PoseEstimator),
}

impl Estimator<'_> {
    /// `oracle`, or the estimator's name.
    pub fn name(&self) -> &str {
        match self {
            Self::Oracle => "oracle",
            Self::Net(e) => e.name(),
        }
    }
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
    /// `world_from_part` as estimated (None: no estimate).
    est_pose: Option<Isometry3<f64>>,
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

/// The yaws of the part frame to resolve `part` waypoints with, best first: for a turned part
/// the demonstrated yaw, then others every 15° either side of it (all are equivalent); for an
/// n-fold part its n equivalent yaws, the one nearest the demonstration first; else the
/// estimate's own. The trial takes the first whose plan does not collide.
fn grasp_yaws(estimated_yaw: f64, demo_yaw: f64, symmetry: &Symmetry) -> Vec<f64> {
    use std::f64::consts::{PI, TAU};
    let wrap = |a: f64| (a + PI).rem_euclid(TAU) - PI;
    match symmetry {
        Symmetry::Continuous { .. } => {
            let step = PI / 12.0;
            let mut out = vec![demo_yaw];
            for k in 1..=12 {
                out.push(demo_yaw + k as f64 * step);
                if k < 12 {
                    out.push(demo_yaw - k as f64 * step);
                }
            }
            out
        }
        Symmetry::Discrete { order, .. } => {
            let step = TAU / *order as f64;
            let d = wrap(estimated_yaw - demo_yaw);
            let nearest = demo_yaw + wrap(d - (d / step).round() * step);
            let mut out: Vec<f64> = (0..*order).map(|m| nearest + m as f64 * step).collect();
            out.iter_mut()
                .for_each(|y| *y = demo_yaw + wrap(*y - demo_yaw));
            out.sort_by(|a, b| (a - demo_yaw).abs().total_cmp(&(b - demo_yaw).abs()));
            out
        }
        Symmetry::None => vec![estimated_yaw],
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
) -> Result<(TrialResult, TrialTiming, TrialTrace), RecordError> {
    let t0 = Instant::now();
    let mut timing = TrialTiming {
        index,
        ..Default::default()
    };
    let mut trace = Trace::default();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        trial_inner(ctx, index, &mut timing, &mut trace)
    }));
    let result = match r {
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
    timing.total_s = t0.elapsed().as_secs_f64();
    match trace.record_error.take() {
        Some(e) => Err(e),
        None => Ok((result, timing, TrialTrace(trace))),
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
            outcome: Outcome::Fail,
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
            replay: None,
            grasp_turned_rad: None,
            grasp_used: None,
            tracking: Vec::new(),
        }
    }
}

fn trial_inner(
    ctx: &mut TrialContext<'_>,
    index: usize,
    timing: &mut TrialTiming,
    trace: &mut Trace,
) -> TrialResult {
    match steps::trial_steps(ctx, index, timing, trace) {
        Ok(r) => r,
        Err(r) => *r,
    }
}
