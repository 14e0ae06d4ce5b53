//! Executing the plan in closed loop: each sub-task's DMP is started from the arm's actual
//! state and stepped against the measured joints (phase stopping on tracking error), the
//! gripper action that ended the sub-task in the demonstration follows, and every step is
//! observed (lift, contacts) and recorded. Generic over the [`Cell`], so that the trial's
//! logic is tested with a kinematic double.

use super::cell::Cell;
use super::{FailureReason, TrialContext, TrialResult, to3};
use crate::record::RecordError;
use crate::world::GripperCommand;
use nalgebra::{Isometry3, Vector3};
use std::time::Instant;

/// How a step ends the execution early.
pub(super) type Stopped = (FailureReason, String);

/// The world being driven and the wall time spent on it.
pub(super) struct Execution<W> {
    pub world: W,
    pub physics_s: f64,
    pub recording_s: f64,
}

/// Writes the world's state into the trial's recording (every 10 ms of simulated time).
pub(super) type RecordState<'r, W> = &'r mut dyn FnMut(&W) -> Result<(), RecordError>;

/// The per-step bookkeeping of an execution: the step count, the recording, the trace.
struct Stepper<'r, W> {
    step: u64,
    record_every: u64,
    trace_every: u64,
    record: Option<RecordState<'r, W>>,
    rest_z: f64,
    links: Vec<String>,
    animate: bool,
    /// Whether the part has been released (the grasp is judged at the first release).
    released: bool,
}

impl<W: Cell> Stepper<'_, W> {
    /// Steps the world once and observes, records and (for motion) traces it.
    fn step(
        &mut self,
        exec: &mut Execution<W>,
        trace: &mut super::Trace,
        result: &mut TrialResult,
        motion: bool,
    ) -> Result<(), Stopped> {
        let world = &mut exec.world;
        world
            .step()
            .map_err(|e| (FailureReason::PhysicsError, e.to_string()))?;
        self.step += 1;
        observe(world, self.rest_z, &self.links, result);
        if motion && self.step.is_multiple_of(100) && tracing::enabled!(tracing::Level::TRACE) {
            trace_state(world, result.index, "motion");
        }
        if self.step.is_multiple_of(self.record_every)
            && let Some(record) = self.record.as_mut()
        {
            let t = Instant::now();
            record(world).map_err(|e| (FailureReason::PhysicsError, trace.record_failed(e)))?;
            exec.recording_s += t.elapsed().as_secs_f64();
        }
        if motion && self.step.is_multiple_of(self.trace_every) {
            trace.ee_path.push(to3(&world.ee_pose().translation.vector));
            if self.animate && self.step.is_multiple_of(2 * self.trace_every) {
                let frame = (world.time(), world.link_poses(), world.part_pose());
                trace.frames.push(frame);
            }
        }
        Ok(())
    }
}

/// How close (rad or m, every arm joint) the arm must be to the sub-task's goal for the gripper
/// to act within the sub-task: a grasp from a pose still settling holds the part off-centre.
const GRIPPER_AT_GOAL: f64 = 5e-4;

/// One sub-task's gripper action: the command the demonstration gave within or at the end of
/// the sub-task, and when within it (phase time) if within.
struct GripperStep {
    command: GripperCommand,
    at: Option<f64>,
    /// World time it was commanded at.
    commanded_at: Option<f64>,
    /// How long the fingers have been still since.
    still_for: f64,
}

impl GripperStep {
    /// Sub-task `i`'s action, if it changes the gripper's command.
    fn of<W: Cell>(ctx: &TrialContext<'_>, i: usize, world: &W) -> Option<Self> {
        let command = GripperCommand::from_name(ctx.gripper_after.get(i)?)?;
        (command != world.gripper_command()).then_some(Self {
            command,
            at: ctx.gripper_at_s.get(i).copied().flatten(),
            commanded_at: None,
            still_for: 0.0,
        })
    }

    /// Commands the gripper; before the first release, whether the part is held and lifted.
    fn issue<W: Cell>(
        &mut self,
        ctx: &TrialContext<'_>,
        world: &mut W,
        released: &mut bool,
        result: &mut TrialResult,
    ) {
        if self.command == GripperCommand::Open && !*released {
            result.grasp_success =
                held(world) && result.max_lift_m >= ctx.settings.lift_threshold.get();
            *released = true;
        }
        world.set_gripper(self.command);
        self.commanded_at = Some(world.time());
    }

    /// Tracks whether the fingers have come to rest (still for 0.1 s, 50 ms after the command).
    fn observe<W: Cell>(&mut self, world: &W) {
        let Some(t_cmd) = self.commanded_at else {
            return;
        };
        if world.gripper_velocities().iter().all(|v| v.abs() < 2e-3) && world.time() - t_cmd > 0.05
        {
            self.still_for += world.dt();
        } else {
            self.still_for = 0.0;
        }
    }

    fn settled<W: Cell>(&self, world: &W) -> bool {
        self.still_for >= 0.1 || self.commanded_at.is_some_and(|t| world.time() - t >= 1.5)
    }
}

/// Executes the skill segment by segment towards `goals`, each sub-task's gripper action at the
/// moment of the phase the demonstration gave it (once the arm is at the sub-task's goal), else
/// after the sub-task with the arm at rest. Err: why it stopped early.
pub(super) fn execute<W: Cell>(
    ctx: &TrialContext<'_>,
    goals: &[Vec<f64>],
    exec: &mut Execution<W>,
    record: Option<RecordState<'_, W>>,
    part_rest: &Isometry3<f64>,
    trace: &mut super::Trace,
    result: &mut TrialResult,
) -> Result<(), Stopped> {
    let dt = exec.world.dt();
    let mut stepper = Stepper {
        step: 0,
        record_every: (0.01 / dt).round().max(1.0) as u64,
        trace_every: (0.02 / dt).round().max(1.0) as u64,
        record,
        rest_z: part_rest.translation.vector.z,
        links: exec.world.link_names(),
        animate: ctx.rerun,
        released: false,
    };
    for (i, goal) in goals.iter().enumerate() {
        let tp = Instant::now();
        let rec_before = exec.recording_s;
        let mut gripper = GripperStep::of(ctx, i, &exec.world);
        let seg = Segment {
            index: i,
            goal,
            settle: i + 1 == goals.len() || gripper.is_some(),
        };
        let outcome = run_segment(ctx, &seg, &mut gripper, exec, &mut stepper, trace, result)
            .and_then(|()| match gripper.as_mut() {
                Some(g) => finish_gripper(ctx, g, exec, &mut stepper, trace, result),
                None => Ok(()),
            });
        exec.physics_s += tp.elapsed().as_secs_f64() - (exec.recording_s - rec_before);
        outcome?;
        if tracing::enabled!(tracing::Level::DEBUG) {
            trace_state(&exec.world, result.index, &ctx.skill.segments[i].name);
        }
    }
    // Let the released part settle.
    let tp = Instant::now();
    exec.world.hold_position();
    exec.world
        .run_for(0.3)
        .map_err(|e| (FailureReason::PhysicsError, e.to_string()))?;
    exec.physics_s += tp.elapsed().as_secs_f64();
    if !stepper.released {
        result.grasp_success = false;
    }
    Ok(())
}

/// A sub-task to run: its index, goal, and whether the arm must come to rest at its end (before
/// a gripper action, at the end of the task) or may flow into the next sub-task.
struct Segment<'g> {
    index: usize,
    goal: &'g [f64],
    settle: bool,
}

/// Runs sub-task `seg`'s DMP from the arm's state until its phase has reached τ and the arm
/// tracks its goal (at rest, where it must settle), or the sub-task times out; gives the
/// gripper command at its demonstrated moment once the arm is at the goal.
fn run_segment<W: Cell>(
    ctx: &TrialContext<'_>,
    seg: &Segment<'_>,
    gripper: &mut Option<GripperStep>,
    exec: &mut Execution<W>,
    stepper: &mut Stepper<'_, W>,
    trace: &mut super::Trace,
    result: &mut TrialResult,
) -> Result<(), Stopped> {
    let (sub, goal) = (&ctx.skill.segments[seg.index], seg.goal);
    let (q, qd) = (exec.world.arm_positions(), exec.world.arm_velocities());
    let tau = sub.dmp.tau_demo * ctx.settings.time_scale.get();
    let mut roll = sub.dmp.start(&q, &qd, goal, tau).map_err(|e| {
        (
            FailureReason::PhysicsError,
            format!("segment `{}`: {e}", sub.name),
        )
    })?;
    let (dt, seg_start, timeout) = (
        exec.world.dt(),
        exec.world.time(),
        ctx.settings.timeout.get(),
    );
    let mut tracking = TrackingSum::default();
    let outcome = loop {
        let actual = exec.world.arm_positions();
        tracking.add(&roll.y, &actual);
        roll.step(dt, Some(&actual));
        result.max_slowdown = result.max_slowdown.max(roll.slowdown());
        exec.world
            .set_position_targets(&roll.y, Some(&roll.velocity()));
        if let Err(stopped) = stepper.step(exec, trace, result, true) {
            break Err(stopped);
        }
        let tracked = actual.iter().zip(goal).all(|(a, g)| (a - g).abs() < 5e-3);
        let at_rest = tracked && roll.converged(2e-3);
        if let Some(g) = gripper.as_mut() {
            let there = actual
                .iter()
                .zip(goal)
                .all(|(a, g)| (a - g).abs() < GRIPPER_AT_GOAL);
            let due =
                g.at.is_some_and(|at| roll.t >= at * ctx.settings.time_scale.get());
            if g.commanded_at.is_none() && due && at_rest && there {
                g.issue(ctx, &mut exec.world, &mut stepper.released, result);
            }
            g.observe(&exec.world);
        }
        if roll.t >= tau && tracked && (!seg.settle || at_rest) {
            break Ok(());
        }
        let now = exec.world.time();
        if now - seg_start > 3.0 * tau + 2.0 || now > timeout {
            break Err((
                FailureReason::Timeout,
                format!(
                    "sub-task `{}` did not reach its goal in {:.1} s (slow-down ×{:.1})",
                    sub.name,
                    now - seg_start,
                    roll.slowdown()
                ),
            ));
        }
    };
    result
        .tracking
        .push(tracking.finish(sub, &ctx.skill.joint_names));
    outcome
}

/// The running sums of a sub-task's tracking error: the target the arm was last commanded to
/// (the DMP's state before it steps) against where the step took it.
#[derive(Default)]
struct TrackingSum {
    max: f64,
    worst: usize,
    sum_sq: f64,
    n: usize,
}

impl TrackingSum {
    fn add(&mut self, commanded: &[f64], actual: &[f64]) {
        for (j, (c, a)) in commanded.iter().zip(actual).enumerate() {
            let e = (c - a).abs();
            if e > self.max {
                (self.max, self.worst) = (e, j);
            }
            self.sum_sq += e * e;
            self.n += 1;
        }
    }

    fn finish(&self, sub: &crate::dmp::SkillSegment, joints: &[String]) -> super::Tracking {
        super::Tracking {
            subtask: sub.name.clone(),
            max_error: self.max,
            worst_joint: joints.get(self.worst).cloned().unwrap_or_default(),
            rms_error: (self.sum_sq / self.n.max(1) as f64).sqrt(),
        }
    }
}

/// After the sub-task: holds the arm, gives the gripper command if the sub-task did not, and
/// waits until the fingers have stopped (0.1 s still, at most 1.5 s after the command).
fn finish_gripper<W: Cell>(
    ctx: &TrialContext<'_>,
    g: &mut GripperStep,
    exec: &mut Execution<W>,
    stepper: &mut Stepper<'_, W>,
    trace: &mut super::Trace,
    result: &mut TrialResult,
) -> Result<(), Stopped> {
    exec.world.hold_position();
    if g.commanded_at.is_none() {
        g.issue(ctx, &mut exec.world, &mut stepper.released, result);
    }
    while !g.settled(&exec.world) {
        stepper.step(exec, trace, result, false)?;
        g.observe(&exec.world);
    }
    Ok(())
}

/// Whether the part is between the fingers: within 15 mm of the tool axis, 50 mm of its height.
fn held<W: Cell>(world: &W) -> bool {
    let ee = world.ee_pose().translation.vector;
    let p = world
        .part_pose()
        .map(|p| p.translation.vector)
        .unwrap_or_default();
    ((ee.x - p.x).powi(2) + (ee.y - p.y).powi(2)).sqrt() < 0.015 && (ee.z - p.z).abs() < 0.05
}

/// The tool, the part, its tilt and the fingers, for the debug and trace logs.
fn trace_state<W: Cell>(world: &W, index: usize, what: &str) {
    let Some(p) = world.part_pose() else { return };
    let e = world.ee_pose().translation.vector;
    let v = p.translation.vector;
    let tilt = (p.rotation * Vector3::z()).z.clamp(-1.0, 1.0).acos();
    let part_contacts: Vec<_> = world
        .contacts()
        .into_iter()
        .filter(|c| c.0 == "part" || c.1 == "part")
        .collect();
    tracing::debug!(
        "trial {index} `{what}` t {:.2}: tool ({:.3}, {:.3}, {:.3}) part ({:.3}, {:.3}, {:.3}) tilted {:.1}°, fingers {:?}, part contacts {:?}",
        world.time(),
        e.x,
        e.y,
        e.z,
        v.x,
        v.y,
        v.z,
        tilt.to_degrees(),
        world.gripper_positions(),
        part_contacts
    );
}

/// Per-step bookkeeping: the part's lift, arm contacts with the furniture.
pub(super) fn observe<W: Cell>(world: &W, rest_z: f64, links: &[String], result: &mut TrialResult) {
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
        result.peak_contact_force_n = result.peak_contact_force_n.max(impulse / world.dt());
        let pair = format!("{link}-{other}");
        if (other == "table" || other == "tray") && !result.collisions.contains(&pair) {
            result.collisions.push(pair);
        }
    }
}
