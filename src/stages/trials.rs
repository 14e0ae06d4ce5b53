//! Running a run's trials: in index order on one worker, or on several (each with its own
//! world, camera and estimator: the first takes the run's own, so it starts at once) whose
//! results are put back in index order. A trial depends on
//! its index alone, so the report, the JUnit file and every trial MCAP are the same for any
//! number of workers; the rerun recording is written in index order as trials complete.

use super::error::StageError;
use super::progress::progress_bar;
use crate::assets::PartModel;
use crate::camera::Intrinsics;
use crate::dmp::Skill;
use crate::pose::PoseEstimator;
use crate::record::RrdRecorder;
use crate::scenario::{Scenario, TrialsConfig};
use crate::trial::cell::Camera;
use crate::trial::scene::CellCamera;
use crate::trial::{Estimator, TrialContext, TrialResult, TrialTiming, TrialTrace, run_trial};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// One finished trial: its result, timing and trace.
type Finished = (TrialResult, TrialTiming, TrialTrace);

/// What every trial of the run shares (the camera and the estimator are each worker's own).
pub(super) struct Shared<'a> {
    pub scenario: &'a Scenario,
    pub settings: TrialsConfig,
    pub part: &'a PartModel,
    pub skill: &'a Skill,
    pub gripper_after: &'a [String],
    pub gripper_at_s: &'a [Option<f64>],
    pub k: Intrinsics,
    pub mcap_dir: Option<PathBuf>,
    pub rerun: bool,
    pub perturb: Option<u32>,
}

impl Shared<'_> {
    /// A trial context with this camera and estimator.
    fn context<'b>(&'b self, camera: &'b dyn Camera, estimator: Estimator<'b>) -> TrialContext<'b> {
        TrialContext {
            scenario: self.scenario,
            settings: self.settings.clone(),
            part: self.part,
            skill: self.skill,
            gripper_after: self.gripper_after,
            gripper_at_s: self.gripper_at_s,
            camera,
            k: self.k,
            estimator,
            mcap_dir: self.mcap_dir.clone(),
            rerun: self.rerun,
            perturb: self.perturb,
        }
    }
}

/// A camera and an estimator (None: the oracle).
pub(super) type Eyes = (CellCamera, Option<Box<dyn PoseEstimator + Send>>);

fn estimator_of(e: &mut Option<Box<dyn PoseEstimator + Send>>) -> Estimator<'_> {
    match e.as_mut() {
        Some(e) => Estimator::Net(e.as_mut()),
        None => Estimator::Oracle,
    }
}

/// The run's trials and how to run them.
pub(super) struct Plan<'a> {
    pub shared: Shared<'a>,
    /// Builds a camera and an estimator for each worker beyond the first (which takes the
    /// run's own).
    pub make_worker: &'a (dyn Fn() -> Result<Eyes, StageError> + Sync),
    /// The trials to run.
    pub indices: &'a [usize],
    /// Workers.
    pub jobs: usize,
    /// Ctrl-C.
    pub interrupt: Option<&'a AtomicBool>,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop as soon as the gate is decided (trials taken in index order).
    pub sequential: Option<crate::report::SequentialGate>,
}

/// The trials run so far, in index order.
pub(super) struct Ran {
    pub trials: Vec<TrialResult>,
    pub timings: Vec<TrialTiming>,
    /// Stopped by Ctrl-C before every trial ran.
    pub interrupted: bool,
    /// Stopped because the sequential gate was decided.
    pub decided: Option<crate::report::SequentialStop>,
    /// The flakiness check, when the run made one.
    pub flakiness: Option<crate::report::Flakiness>,
}

/// Puts finished trials in index order, logging each to the rerun recording in turn.
struct Collector<'a> {
    rrd: Option<&'a RrdRecorder>,
    /// Where the next trial starts on the recording's `run_time` timeline (s).
    offset: f64,
    bar: indicatif::ProgressBar,
    pending: BTreeMap<usize, Finished>,
    ran: Ran,
    sequential: Option<crate::report::SequentialGate>,
    /// The lines the per-trial plots draw beside the trials' figures.
    limits: Limits,
}

/// The lines each trial's figures are judged against.
#[derive(Debug, Clone, Copy)]
struct Limits {
    /// The gate's minimum success rate.
    success_rate: Option<f64>,
    /// The gate's maximum mean cycle time (s).
    mean_cycle_time_s: Option<f64>,
    /// 10 % of the part's diameter (mm).
    pose_error_mm: f64,
}

/// The run's success rate and mean cycle time so far beside the gate's limits, and the pose
/// error's limit, at the current trial on the `trial` timeline.
fn log_running_figures(
    rec: &RrdRecorder,
    trials: &[TrialResult],
    limits: &Limits,
) -> Result<(), StageError> {
    use crate::trial::series;
    let passed = trials
        .iter()
        .filter(|t| t.outcome == crate::trial::Outcome::Pass)
        .count();
    let n = trials.len().max(1) as f64;
    let mean_cycle = trials.iter().map(|t| t.cycle_time_s).sum::<f64>() / n;
    let mut lines = vec![
        (series::SUCCESS_RATE, passed as f64 / n),
        (series::MEAN_CYCLE_TIME, mean_cycle),
        (series::POSE_ERROR_LIMIT, limits.pose_error_mm),
    ];
    lines.extend(limits.success_rate.map(|m| (series::GATE_SUCCESS_RATE, m)));
    lines.extend(
        limits
            .mean_cycle_time_s
            .map(|m| (series::GATE_CYCLE_TIME, m)),
    );
    for (path, value) in lines {
        rec.rec()
            .log(path, &rerun::Scalars::single(value))
            .map_err(|e| rec.err(e))?;
    }
    Ok(())
}

impl Collector<'_> {
    /// Accepts the trial at position `pos` of the run; logs every trial now in order.
    fn accept(&mut self, pos: usize, finished: Finished) -> Result<(), StageError> {
        if self.ran.decided.is_some() {
            // Decided: a worker's later trial is not part of the run.
            return Ok(());
        }
        self.pending.insert(pos, finished);
        while let Some((r, mut t, trace)) = self.pending.remove(&self.ran.trials.len()) {
            if let Some(rec) = self.rrd {
                let t0 = std::time::Instant::now();
                trace.log_rrd(rec, &r, self.offset)?;
                // A recording that can no longer be written (a full disk) ends the run now.
                rec.check()?;
                t.recording_s += t0.elapsed().as_secs_f64();
            }
            self.offset += r.cycle_time_s + 1.0;
            tracing::debug!(
                "trial {}: {} {:?} {:?}",
                r.index,
                r.outcome,
                r.failure,
                r.message
            );
            self.ran.trials.push(r);
            self.ran.timings.push(t);
            if let Some(rec) = self.rrd {
                log_running_figures(rec, &self.ran.trials, &self.limits)?;
            }
            let passed = self.ran.trials.iter().filter(|t| t.grasp_success).count();
            self.bar
                .set_message(format!("grasp {passed}/{}", self.ran.trials.len()));
            self.bar.inc(1);
            let last = self.ran.trials.last();
            if let (Some(g), Some(t)) = (self.sequential.as_mut(), last)
                && let Some(stop) = g.observe(t)
            {
                self.ran.decided = Some(stop);
                self.pending.clear();
                break;
            }
        }
        Ok(())
    }
}

/// Runs the plan's trials (on one worker with `own`, the run's camera and estimator); the
/// results in index order.
pub(super) fn run_trials(
    plan: Plan<'_>,
    own: &mut Eyes,
    rrd: Option<&RrdRecorder>,
) -> Result<Ran, StageError> {
    let mut collector = Collector {
        rrd,
        offset: 0.0,
        bar: progress_bar(plan.indices.len() as u64, "trials", plan.progress),
        pending: BTreeMap::new(),
        ran: Ran {
            trials: Vec::new(),
            timings: Vec::new(),
            interrupted: false,
            decided: None,
            flakiness: None,
        },
        sequential: plan.sequential.clone(),
        limits: {
            let criteria = plan.shared.scenario.file.pass_criteria.as_ref();
            Limits {
                success_rate: criteria.and_then(|c| c.success_rate).map(|f| f.get()),
                mean_cycle_time_s: criteria
                    .and_then(|c| c.max_mean_cycle_time_s)
                    .map(|s| s.get()),
                pose_error_mm: crate::pose::metrics::ADD_THRESHOLD
                    * plan.shared.part.mesh.diameter()
                    * 1e3,
            }
        },
    };
    let interrupted = || plan.interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
    if plan.jobs <= 1 || plan.indices.len() <= 1 {
        let mut ctx = plan.shared.context(&own.0, estimator_of(&mut own.1));
        for (pos, &i) in plan.indices.iter().enumerate() {
            if interrupted() {
                break;
            }
            collector.accept(pos, run_trial(&mut ctx, i)?)?;
            if collector.ran.decided.is_some() {
                break;
            }
        }
    } else {
        on_workers(&plan, own, &mut collector)?;
    }
    collector.bar.finish_and_clear();
    let mut ran = collector.ran;
    ran.interrupted =
        ran.decided.is_none() && ran.trials.len() < plan.indices.len() && interrupted();
    Ok(ran)
}

/// The trials on `plan.jobs` workers, each taking the next trial when it is free; the first
/// worker uses the run's own camera and estimator and starts at once.
fn on_workers(
    plan: &Plan<'_>,
    own: &mut Eyes,
    collector: &mut Collector<'_>,
) -> Result<(), StageError> {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Result<(usize, Finished), StageError>>();
    let mut first_error = None;
    std::thread::scope(|s| {
        let mut own = Some(own);
        for _ in 0..plan.jobs.min(plan.indices.len()) {
            let tx = tx.clone();
            let (next, stop, eyes) = (&next, &stop, own.take());
            s.spawn(move || {
                if let Err(e) = worker(plan, eyes, next, stop, &tx) {
                    stop.store(true, Ordering::Relaxed);
                    // The receiver lives until every worker has ended.
                    tx.send(Err(e)).ok();
                }
            });
        }
        drop(tx);
        for message in rx {
            let accepted = message.and_then(|(pos, finished)| collector.accept(pos, finished));
            if let Err(e) = accepted {
                stop.store(true, Ordering::Relaxed);
                first_error.get_or_insert(e);
            }
            if collector.ran.decided.is_some() {
                stop.store(true, Ordering::Relaxed);
            }
        }
    });
    match first_error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// One worker: the run's camera and estimator (`own`) or its own, then trials until none are
/// left (or the run stops).
fn worker(
    plan: &Plan<'_>,
    own: Option<&mut Eyes>,
    next: &AtomicUsize,
    stop: &AtomicBool,
    tx: &mpsc::Sender<Result<(usize, Finished), StageError>>,
) -> Result<(), StageError> {
    let mut made;
    let eyes = match own {
        Some(eyes) => eyes,
        None => {
            made = (plan.make_worker)()?;
            &mut made
        }
    };
    let mut ctx = plan.shared.context(&eyes.0, estimator_of(&mut eyes.1));
    loop {
        let interrupted = plan.interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
        if stop.load(Ordering::Relaxed) || interrupted {
            return Ok(());
        }
        let pos = next.fetch_add(1, Ordering::Relaxed);
        let Some(&index) = plan.indices.get(pos) else {
            return Ok(());
        };
        let finished = run_trial(&mut ctx, index)?;
        if tx.send(Ok((pos, finished))).is_err() {
            return Ok(());
        }
    }
}
