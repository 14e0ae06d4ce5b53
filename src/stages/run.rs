//! `simrig run`: everything. Builds the artefacts that are missing or stale (dataset → train,
//! teach → fit), runs the seeded trials (or one shard of them), scores them, writes
//! `report.json`, `junit.xml`, `trial_{k}.mcap` and `run.rrd` into
//! `recordings/<scenario>/<run-id>/`, and decides the gate.

use super::dataset;
use super::ensure::ensure_artefacts;
use super::error::StageError;
use super::trials::{Eyes, Plan, Ran, Shared, run_trials};
use crate::artefact::{Artefacts, JUNIT_XML, REPORT_JSON, RUN_RRD, SUMMARY_MD, SkillFile};
use crate::assets::PartModel;
use crate::pose::infer::{device_name, pick_device};
use crate::pose::{PoseEstimator, PvNetEstimator};
use crate::record::{AtomicFile, RrdRecorder};
use crate::report::{Report, Timing, fill_timing, gate, junit, summarise};
use crate::scenario::{Perception, Scenario};
use crate::trial::TrialResult;
use crate::trial::scene::CellCamera;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Options of the run stage.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// Number of trials (overrides the scenario).
    pub trials: Option<usize>,
    /// Seed (overrides the scenario).
    pub seed: Option<u64>,
    /// Run only trials with index ≡ i (mod n).
    pub shard: Option<(usize, usize)>,
    /// Estimator (overrides the scenario).
    pub perception: Option<Perception>,
    /// Write `run.rrd`.
    pub write_rrd: bool,
    /// Write `trial_{k}.mcap` (overrides the scenario's `trials.record_mcap` when false).
    pub write_mcap: bool,
    /// Output folder (default `recordings/<scenario>/<run-id>`).
    pub out: Option<PathBuf>,
    /// Progress bar.
    pub progress: bool,
    /// Ctrl-C flag.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Trials run at once, each worker with its own world, camera and estimator (None: one per
    /// core). The report is the same for any number.
    pub jobs: Option<usize>,
    /// Run only this trial (a replay of one trial of a full run: the same result, MCAP and rrd).
    pub trial: Option<usize>,
    /// Stop as soon as the gate is decided (as `pass_criteria.sequential`).
    pub until_decided: bool,
    /// Rerun every trial this many times with the part placed a fraction of a millimetre
    /// away, and report the trials whose outcome flips (0: no check).
    pub perturb: u32,
}

/// One worker per core.
fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run folder.
    pub dir: PathBuf,
    /// The report.
    pub report: Report,
    /// Artefacts built on the way (`dataset`, `model`, `demo`, `skill`).
    pub built: Vec<String>,
}

/// Parses `i/n`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("shard `{s}`: expected i/n, e.g. 0/4"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| format!("shard `{s}`: `{i}` is not a number"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("shard `{s}`: `{n}` is not a number"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("shard `{s}`: expected 0 ≤ i < n"));
    }
    Ok((i, n))
}

/// The deterministic run id: seed, perception, and the shard or the one trial replayed.
pub fn run_id(
    seed: u64,
    perception: Perception,
    shard: Option<(usize, usize)>,
    trial: Option<usize>,
) -> String {
    let p = perception.name();
    match (shard, trial) {
        (_, Some(k)) => format!("seed{seed}-{p}-trial{k}"),
        (Some((i, n)), None) => format!("seed{seed}-{p}-shard{i}of{n}"),
        (None, None) => format!("seed{seed}-{p}"),
    }
}

/// The run's settings: the scenario's trials section with the command line's overrides, and
/// the scenario with the seed override.
fn run_settings(
    scenario: &Scenario,
    opts: &RunOptions,
) -> Result<(crate::scenario::TrialsConfig, Scenario), StageError> {
    let mut settings = scenario.file.trials.clone().ok_or_else(|| {
        StageError::from(scenario.invalid(
            "trials",
            "missing: `simrig run` needs a trials section (count, offset_range)",
        ))
    })?;
    if let Some(n) = opts.trials {
        settings.count = n;
    }
    if let Some(p) = opts.perception {
        settings.perception = p;
    }
    if let Some(k) = opts.trial {
        if opts.shard.is_some() {
            return Err(StageError::from(scenario.invalid(
                "trials",
                "--trial reruns one trial: it cannot be combined with --shard",
            )));
        }
        if k >= settings.count {
            return Err(StageError::from(scenario.invalid(
                "trials.count",
                format!(
                    "--trial {k}: the run has trials 0 to {}",
                    settings.count - 1
                ),
            )));
        }
    }
    let mut scenario = scenario.clone();
    if let Some(s) = opts.seed {
        scenario.file.seed = s;
    }
    Ok((settings, scenario))
}

/// Runs the trials.
pub fn run(scenario: &Scenario, opts: &RunOptions) -> Result<RunOutcome, StageError> {
    let started = now_rfc3339();
    let (settings, scenario) = run_settings(scenario, opts)?;
    let (scenario, perception) = (&scenario, settings.perception);
    // Checked before anything is built: a bad request costs nothing.
    let sequential = sequential_gate(scenario, opts)?;
    let lens = dataset::distortion(scenario)?;
    let root = &opts.recordings_root;
    let built = ensure_artefacts(
        scenario,
        root,
        perception,
        opts.progress,
        opts.interrupt.clone(),
    )?;
    // The run's own time starts here: building artefacts is not trial time.
    let t0 = std::time::Instant::now();
    let artefacts_at = Artefacts::new(scenario, root);
    let mut l = load_inputs(scenario, &artefacts_at, perception, lens)?;
    let id = run_id(scenario.file.seed, perception, opts.shard, opts.trial);
    let out = (opts.out.clone()).unwrap_or_else(|| artefacts_at.dir().join(&id));
    let _run_lock = claim_run_dir(&out)?;
    let rrd = opts
        .write_rrd
        .then(|| open_run_rrd(&out, scenario, &l))
        .transpose()?;
    let Ran {
        trials,
        timings,
        interrupted,
        decided,
        flakiness,
    } = trials_of(
        scenario,
        &settings,
        opts,
        &mut l,
        Outputs {
            dir: &out,
            rrd: rrd.as_ref(),
        },
        &built,
        sequential,
    )?;
    if interrupted {
        if let Some(r) = rrd {
            r.finish()?;
        }
        return Err(StageError::RunInterrupted {
            finished: trials.len(),
            dir: out,
        });
    }
    let timing = run_timing(t0, &l, started, timings);
    if decided.is_some() {
        remove_undecided_mcaps(&out, &trials)?;
    }
    let mut report = Report {
        flakiness,
        demo_duration_s: Some(l.skill.demo_duration_s),
        ..make_report(scenario, &settings, opts.shard, l.artefacts, trials, timing)
    };
    if let (Some(stop), Some(g)) = (decided, report.gate.as_mut()) {
        g.passed = stop.passed;
        g.sequential = Some(stop);
    }
    if let Some(r) = rrd {
        let plots = crate::report::plots::PlotData::of(&report);
        crate::report::plots::log_to_rrd(r.rec(), &plots).map_err(|e| r.err(e))?;
        r.finish()?;
    }
    write_report(&out, &report)?;
    Ok(RunOutcome {
        dir: out,
        report,
        built,
    })
}

/// The run's wall-clock figures.
fn run_timing(
    t0: std::time::Instant,
    l: &Loaded,
    started: String,
    trials: Vec<crate::trial::TrialTiming>,
) -> Timing {
    let n = trials.len();
    let mut timing = Timing {
        wall_s: t0.elapsed().as_secs_f64(),
        adapter: l.eyes.0.adapter().to_string(),
        device: l.device_name.clone(),
        started,
        trials,
        ..Default::default()
    };
    fill_timing(&mut timing, n);
    timing
}

/// Where a run's trials record: the run folder (their MCAPs) and the rerun recording.
struct Outputs<'a> {
    dir: &'a Path,
    rrd: Option<&'a RrdRecorder>,
}

/// The trials of the run (its shard), on its workers.
fn trials_of(
    scenario: &Scenario,
    settings: &crate::scenario::TrialsConfig,
    opts: &RunOptions,
    l: &mut Loaded,
    outputs: Outputs<'_>,
    built: &[String],
    sequential: Option<crate::report::SequentialGate>,
) -> Result<Ran, StageError> {
    let Outputs { dir: out, rrd } = outputs;
    let indices = match opts.trial {
        Some(k) => vec![k],
        None => shard_indices(settings.count, opts.shard),
    };
    log_start(&indices, opts, settings, l, built);
    let mcap_dir = (opts.write_mcap && settings.record_mcap).then(|| out.to_path_buf());
    let (k, part, root, perception) = (l.k, &l.part, &opts.recordings_root, settings.perception);
    let (skill, gripper_after) = (&l.skill.skill, &l.skill.gripper_after);
    let gripper_at_s = &l.skill.gripper_at_s;
    // The run's own trials record; a perturbed rerun records nothing.
    let shared = |perturb: Option<u32>| Shared {
        scenario,
        settings: settings.clone(),
        part,
        skill,
        gripper_after,
        gripper_at_s,
        k,
        mcap_dir: mcap_dir.clone().filter(|_| perturb.is_none()),
        rerun: rrd.is_some() && perturb.is_none(),
        perturb,
    };
    let lens = l.lens;
    let make_worker = || -> Result<Eyes, StageError> {
        let camera = CellCamera::new(scenario, k, lens, part)?;
        let device = pick_device();
        let estimator = load_estimator(scenario, root, perception, device, &mut BTreeMap::new())?;
        Ok((camera, estimator.0))
    };
    let jobs = opts.jobs.unwrap_or_else(default_jobs);
    let plan = |shared, indices, sequential| Plan {
        shared,
        make_worker: &make_worker,
        indices,
        jobs,
        interrupt: opts.interrupt.as_deref(),
        progress: opts.progress,
        sequential,
    };
    let first = plan(shared(None), &indices[..], sequential);
    let mut ran = run_trials(first, &mut l.eyes, rrd)?;
    if opts.perturb > 0 && !ran.interrupted {
        let ran_indices: Vec<usize> = ran.trials.iter().map(|t| t.index).collect();
        let mut flips = vec![0u32; ran.trials.len()];
        for r in 1..=opts.perturb {
            // A rerun runs every trial the run ran, and records nothing.
            let rerun = plan(shared(Some(r)), &ran_indices[..], None);
            let again = run_trials(rerun, &mut l.eyes, None)?;
            if again.interrupted {
                ran.interrupted = true;
                return Ok(ran);
            }
            for (f, (a, b)) in flips.iter_mut().zip(ran.trials.iter().zip(&again.trials)) {
                *f += u32::from(a.outcome != b.outcome);
            }
        }
        let flaky = ran_indices
            .into_iter()
            .zip(flips)
            .filter(|(_, f)| *f > 0)
            .collect();
        ran.flakiness = Some(crate::report::Flakiness {
            reruns: opts.perturb,
            flaky,
        });
    }
    Ok(ran)
}

/// What the trials use that was made before them.
struct Loaded {
    skill: SkillFile,
    /// The part as the cell holds it: with the grasps synthesised for the robot's gripper when
    /// part.yaml declares none.
    part: PartModel,
    /// The robot, for the recording.
    robot: crate::assets::RobotModel,
    k: crate::camera::Intrinsics,
    /// The cell camera's lens distortion (none: a pinhole camera).
    lens: Option<crate::camera::Distortion>,
    /// The cell camera and the trained net (None: the oracle) of the run's first worker.
    eyes: Eyes,
    /// Where the net runs, in words ("CPU (2 threads), bf16").
    device_name: String,
    /// The hashes of the artefacts used (the report records them).
    artefacts: BTreeMap<String, String>,
}

/// The skill, the part and the robot (from the cell), the cell camera (with its `lens`) and the
/// pose estimator.
fn load_inputs(
    scenario: &Scenario,
    artefacts_at: &Artefacts,
    perception: Perception,
    lens: Option<crate::camera::Distortion>,
) -> Result<Loaded, StageError> {
    let (skill, skill_text) = SkillFile::read(&artefacts_at.skill())?;
    let cell = crate::world::World::from_scenario(scenario)?;
    let robot = cell.robot.model.clone();
    let part = match cell.part_model {
        Some(part) => part,
        None => crate::world::scenario_part(scenario)?,
    };
    let k = super::dataset::intrinsics(scenario)?;
    let camera = CellCamera::new(scenario, k, lens, &part)?;
    let mut artefacts = BTreeMap::from([
        ("skill_demo_sha256".to_string(), skill.demo_hash.clone()),
        (
            "skill_sha256".to_string(),
            crate::math::sha256_hex(skill_text.as_bytes()),
        ),
    ]);
    let device = pick_device();
    let (estimator, precision) = load_estimator(
        scenario,
        artefacts_at.root(),
        perception,
        device,
        &mut artefacts,
    )?;
    Ok(Loaded {
        skill,
        part,
        robot,
        k,
        lens,
        eyes: (camera, estimator),
        device_name: inference_device(device, precision),
        artefacts,
    })
}

/// Removes the MCAPs of trials a worker ran past the sequential verdict (they are not part of
/// the run, and one worker would not have run them).
fn remove_undecided_mcaps(out: &Path, trials: &[TrialResult]) -> Result<(), StageError> {
    let kept: std::collections::BTreeSet<String> = trials
        .iter()
        .map(|t| format!("trial_{}.mcap", t.index))
        .collect();
    let io = |cause| StageError::Io {
        path: out.to_path_buf(),
        cause,
    };
    for entry in std::fs::read_dir(out).map_err(io)?.flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        if name.starts_with("trial_") && name.ends_with(".mcap") && !kept.contains(&name) {
            std::fs::remove_file(entry.path()).map_err(io)?;
        }
    }
    Ok(())
}

/// Locks the run folder and empties it of a previous run's trials. Two runs on one folder take
/// turns instead of writing over each other's trials.
fn claim_run_dir(out: &Path) -> Result<crate::record::atomic::DirLock, StageError> {
    let lock_path = out.with_extension("lock");
    let lock = crate::record::atomic::DirLock::acquire(&lock_path, "this run folder").map_err(
        |source| StageError::Io {
            path: lock_path.clone(),
            cause: source,
        },
    )?;
    prepare_run_dir(out)?;
    Ok(lock)
}

/// The sequential gate when the run stops as soon as it is decided.
fn sequential_gate(
    scenario: &Scenario,
    opts: &RunOptions,
) -> Result<Option<crate::report::SequentialGate>, StageError> {
    let spec = scenario.file.pass_criteria.as_ref();
    if !(opts.until_decided || spec.is_some_and(|p| p.sequential)) {
        return Ok(None);
    }
    let spec = spec.ok_or_else(|| {
        StageError::from(scenario.invalid(
            "pass_criteria",
            "missing: stopping when decided needs a gate to decide",
        ))
    })?;
    if opts.shard.is_some() || opts.trial.is_some() {
        return Err(StageError::from(scenario.invalid(
            "pass_criteria.sequential",
            "a sequential run takes the trials in index order: not with --shard or --trial",
        )));
    }
    crate::report::SequentialGate::new(spec)
        .map(Some)
        .map_err(|m| StageError::from(scenario.invalid("pass_criteria.confidence", m)))
}

/// The trials of a shard (index ≡ i mod n), or all of them.
fn shard_indices(count: usize, shard: Option<(usize, usize)>) -> Vec<usize> {
    (0..count)
        .filter(|i| shard.is_none_or(|(s, n)| i % n == s))
        .collect()
}

/// The command that reruns exactly trial `index` of this run (`simrig run --trial`).
pub fn replay_command(scenario: &Scenario, perception: Perception, index: usize) -> String {
    format!(
        "simrig run {} --seed {} --perception {} --trial {index}",
        scenario.path.display(),
        scenario.file.seed,
        perception.name()
    )
}

/// `run.rrd` with its layout, the robot, the cell, the part's mesh and the cell camera.
fn open_run_rrd(out: &Path, scenario: &Scenario, l: &Loaded) -> Result<RrdRecorder, StageError> {
    let r = RrdRecorder::create(&out.join(RUN_RRD), "simrig_run")?;
    r.send_blueprint(crate::record::blueprints::run())?;
    r.log_robot_visuals(&l.robot)?;
    r.log_cell(&scenario.file.cell)?;
    r.log_part_mesh(&l.part)?;
    r.rec()
        .log_static("world/part", &rerun::TransformAxes3D::new(0.03))
        .map_err(|e| r.err(e))?;
    r.log_camera_rig(&l.eyes.0.world_from_camera, &l.k)?;
    crate::trial::log_series_styles(&r)?;
    Ok(r)
}

/// What the run is about to do, in one line.
fn log_start(
    indices: &[usize],
    opts: &RunOptions,
    settings: &crate::scenario::TrialsConfig,
    loaded: &Loaded,
    built: &[String],
) {
    tracing::info!(
        "{} trials{} with {} perception on {} / {}{}",
        indices.len(),
        opts.shard
            .map(|(i, n)| format!(" (shard {i}/{n} of {})", settings.count))
            .unwrap_or_default(),
        settings.perception.name(),
        loaded.eyes.0.adapter(),
        loaded.device_name,
        if built.is_empty() {
            String::new()
        } else {
            format!("; built {}", built.join(", "))
        }
    );
}

/// A run's pose estimator and the net's precision (None, None for the oracle).
type LoadedEstimator = (
    Option<Box<dyn PoseEstimator + Send>>,
    Option<crate::pose::infer::Precision>,
);

/// The pose estimator of a run (and the artefact hashes it adds to the report): the oracle, or
/// the trained net in the precision its device runs best.
fn load_estimator(
    scenario: &Scenario,
    root: &Path,
    perception: Perception,
    device: tch::Device,
    artefacts: &mut BTreeMap<String, String>,
) -> Result<LoadedEstimator, StageError> {
    Ok(match perception {
        Perception::Oracle => (None, None),
        Perception::Pvnet => {
            let mdir = Artefacts::new(scenario, root).model().to_path_buf();
            let mut est = PvNetEstimator::load_for_inference(&mdir, device)?;
            est.hypotheses = scenario.pose_hypotheses();
            let precision = Some(est.precision());
            artefacts.insert(
                "model_inputs_hash".to_string(),
                est.info.inputs_hash.clone(),
            );
            artefacts.insert(
                "dataset_manifest_sha256".to_string(),
                est.info.dataset.manifest_sha256.clone(),
            );
            artefacts.insert(
                "model_weights_sha256".to_string(),
                crate::math::sha256_hex(
                    &crate::input::read_bounded(
                        &mdir.join(crate::pose::infer::WEIGHTS),
                        crate::input::cap::WEIGHTS,
                    )
                    .unwrap_or_default(),
                ),
            );
            (Some(Box::new(est)), precision)
        }
    })
}

/// The run's report: the trials, their summary, the gate, the timing.
fn make_report(
    scenario: &Scenario,
    settings: &crate::scenario::TrialsConfig,
    shard: Option<(usize, usize)>,
    artefacts: BTreeMap<String, String>,
    trials: Vec<TrialResult>,
    timing: Timing,
) -> Report {
    let summary = summarise(&trials);
    let gate = scenario
        .file
        .pass_criteria
        .as_ref()
        .map(|p| gate(&summary, p));
    // Every failed trial says how to replay it alone.
    let perception = settings.perception;
    let trials = trials
        .into_iter()
        .map(|mut t| {
            if t.outcome == crate::trial::Outcome::Fail {
                t.replay = Some(replay_command(scenario, perception, t.index));
            }
            t
        })
        .collect();
    Report {
        format: crate::report::REPORT_FORMAT.into(),
        simrig_version: crate::VERSION.into(),
        scenario: scenario.file.name.clone(),
        scenario_hash: scenario.hash.clone(),
        seed: scenario.file.seed,
        trial_count: settings.count,
        shard: shard.map(|(i, n)| format!("{i}/{n}")),
        perception: settings.perception.name().into(),
        artefacts,
        trials,
        summary,
        gate,
        flakiness: None,
        demo_duration_s: None,
        tray_center_xy: Some(scenario.file.cell.tray.center_xy),
        timing,
    }
}

/// Empties a run folder of a previous run's trial files (so no stale trial remains). The
/// previous `report.json` and `junit.xml` stay until the new run replaces them, complete.
fn prepare_run_dir(out: &Path) -> Result<(), StageError> {
    let io = |e| StageError::Io {
        path: out.to_path_buf(),
        cause: e,
    };
    if out.is_dir() {
        for entry in std::fs::read_dir(out).map_err(io)?.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name == RUN_RRD
                || (name.starts_with("trial_") && name.ends_with(".mcap"))
                || name.ends_with(".partial")
            {
                std::fs::remove_file(entry.path()).map_err(io)?;
            }
        }
    }
    std::fs::create_dir_all(out).map_err(io)
}

/// Writes `report.json`, `summary.md`, `junit.xml` and the plots (each complete or absent).
pub fn write_report(dir: &Path, report: &Report) -> Result<(), StageError> {
    let p = dir.join(REPORT_JSON);
    let json = serde_json::to_string_pretty(report).map_err(|e| StageError::Io {
        path: p.clone(),
        cause: std::io::Error::other(e),
    })?;
    AtomicFile::write_all(&p, json.as_bytes()).map_err(|e| StageError::Io {
        path: p.clone(),
        cause: e,
    })?;
    let md = dir.join(SUMMARY_MD);
    let summary = crate::report::summary_markdown(report);
    AtomicFile::write_all(&md, summary.as_bytes()).map_err(|e| StageError::Io {
        path: md.clone(),
        cause: e,
    })?;
    let j = dir.join(JUNIT_XML);
    AtomicFile::write_all(&j, junit(report).as_bytes()).map_err(|e| StageError::Io {
        path: j.clone(),
        cause: e,
    })?;
    let plots = crate::report::plots::PlotData::of(report);
    let pngs = crate::report::plots::render_pngs(&plots).map_err(|e| StageError::Io {
        path: dir.to_path_buf(),
        cause: std::io::Error::other(format!("drawing the plots: {e}")),
    })?;
    for (name, png) in pngs {
        let p = dir.join(name);
        AtomicFile::write_all(&p, &png).map_err(|e| StageError::Io { path: p, cause: e })?;
    }
    Ok(())
}

fn now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86400, secs % 86400);
    // Civil from days (Howard Hinnant's algorithm).
    let z = days as i64 + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The inference device and, for the net, its number format ("CPU (2 threads), bf16").
fn inference_device(
    device: tch::Device,
    precision: Option<crate::pose::infer::Precision>,
) -> String {
    match precision {
        Some(p) => format!("{}, {}", device_name(device), p.name()),
        None => device_name(device),
    }
}
