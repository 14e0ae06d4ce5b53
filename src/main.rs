//! The `simrig` command line: parse arguments, call the library, map errors to exit codes
//! (0 success, 1 gate failed, 2 bad input or error, 130 interrupted).

mod demos;
mod gap_cmd;
mod outputs;

use anyhow::Context;
use clap::{Parser, Subcommand};
use demos::{FitArgs, cmd_fit};
use gap_cmd::{GapArgs, cmd_gap};
use outputs::{BagArgs, append_step_summary, cmd_bag};
use simrig::scenario::{DatasetFormat, Perception, Scenario, json_schema};
use simrig::stages::{self, StageError, TeachOptions};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "simrig",
    version,
    about = "Simulation-in-the-loop test rig for teachable robot cells",
    after_help = "Examples:\n  simrig teach scenarios/brass_bushing.yaml     # kinesthetic demonstration -> recordings/<name>/demo.mcap\n  simrig fit scenarios/brass_bushing.yaml       # demo.mcap -> skill.json (one DMP per sub-task)\n  simrig dataset scenarios/brass_bushing.yaml   # synthetic pose dataset (clean-pvnet layout)\n  simrig train scenarios/brass_bushing.yaml     # pose net on the dataset -> recordings/<name>/model/\n  simrig eval scenarios/brass_bushing.yaml      # ADD(-S), 2D projection, 5cm5deg on the held-out split\n  simrig run scenarios/brass_bushing.yaml       # closed-loop trials, report.json + junit.xml, exit code = gate\n  simrig fit scenarios/brass_bushing.yaml --demo BAG   # the skill from a robot's rosbag2 demonstration\n  simrig gap scenarios/brass_bushing.yaml --dataset DIR  # the net on another renderer's or a camera's images\n  simrig schema > scenario.schema.json          # JSON Schema for editors and CI linting\n\nView recordings: rerun recordings/<name>/demo.rrd   (or open demo.mcap in Foxglove)"
)]
struct Cli {
    /// Recordings root folder.
    #[arg(long, global = true, default_value = "recordings")]
    recordings: PathBuf,
    /// Do not write rerun .rrd files.
    #[arg(long, global = true)]
    no_rrd: bool,
    /// More logging (-v debug, -vv trace).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Kinesthetic teaching: the scripted human pushes the compliant arm through the task;
    /// writes recordings/<scenario>/demo.mcap and demo.rrd.
    #[command(
        after_help = "Examples:\n  simrig teach scenarios/brass_bushing.yaml\n  simrig teach scenarios/brass_bushing.yaml --ros2   # also demo_ros2/, a rosbag2 bag\n  simrig teach scenarios/brass_bushing.yaml --replay ~/bags/pick_2026_12_18   # a robot's demonstration, replayed in the cell"
    )]
    Teach(TeachArgs),
    /// Learns the taught task: one DMP per sub-task of demo.mcap (or of a robot's rosbag2 bag,
    /// --demo); writes skill.json and fit.rrd.
    #[command(
        after_help = "Examples:\n  simrig fit scenarios/brass_bushing.yaml\n  simrig fit scenarios/brass_bushing.yaml --demo ~/bags/pick_2026_12_18   # a rosbag2 bag of /joint_states from the robot\n\nThe bag is recorded on the robot with:  ros2 bag record -s mcap /joint_states"
    )]
    Fit(FitArgs),
    /// Renders the synthetic pose dataset (clean-pvnet layout) of the scenario's part.
    #[command(
        after_help = "Examples:\n  simrig dataset scenarios/brass_bushing.yaml\n  simrig dataset scenarios/brass_bushing.yaml --images 50 --out /tmp/ds\n  simrig dataset scenarios/brass_bushing.yaml --format bop"
    )]
    Dataset(DatasetArgs),
    /// Trains the pose net (PVNet-style) on the scenario's dataset; writes recordings/<scenario>/model/.
    #[command(
        after_help = "Examples:\n  simrig train scenarios/brass_bushing.yaml\n  simrig train scenarios/brass_bushing.yaml --epochs 5 --limit 100\n  simrig train scenarios/brass_bushing.yaml --dataset /data/clean-pvnet/custom --resume\n\nView the loss curves: rerun recordings/<scenario>/train.rrd"
    )]
    Train(TrainArgs),
    /// Pose metrics of the trained net on its held-out split: ADD, ADD-S (with its 95 % interval), 2D projection, 5 cm 5°, mask IoU, timing.
    #[command(
        after_help = "Examples:\n  simrig eval scenarios/brass_bushing.yaml\n  simrig eval scenarios/brass_bushing.yaml --model /tmp/model --limit 20\n  simrig eval scenarios/brass_bushing.yaml --dataset /tmp/unseen --all-images   # a dataset the net never saw"
    )]
    Eval(EvalArgs),
    /// The synthetic-to-real gap: the pose net on other datasets (another renderer's, a path
    /// tracer's, real photos labelled elsewhere) beside its own held-out split, per camera
    /// elevation, each rate and each gap with its 95 % interval; writes
    /// recordings/<scenario>/gap/{gap.json, gap.md, gap.png}.
    #[command(
        after_help = "Examples:\n  simrig gap scenarios/brass_bushing.yaml --dataset /data/cycles_white --dataset /data/cycles_table\n  simrig gap scenarios/brass_bushing.yaml --dataset /data/cell_photos --limit 50\n\nA path-traced reference set of the default part: scripts/pathtrace-reference.sh (Blender Cycles)"
    )]
    Gap(GapArgs),
    /// Runs the closed-loop pick-and-place trials (building missing artefacts first), scores them
    /// and applies the scenario's gate: exit 0 pass, 1 fail, 2 bad input or error.
    #[command(
        after_help = "Examples:\n  simrig run scenarios/brass_bushing.yaml\n  simrig run scenarios/brass_bushing.yaml --trials 10 --perception oracle\n  simrig run scenarios/brass_bushing.yaml --shard 0/4      # trials 0, 4, 8, ... (CI matrix / Kubernetes Indexed Job)\n  simrig run scenarios/brass_bushing.yaml --jobs 1         # one trial at a time (default: one per core)\n  simrig run scenarios/brass_bushing.yaml --trial 17       # replay trial 17 alone (its MCAP, rrd and result)\n  simrig merge recordings/brass_bushing/seed7-pvnet-shard*/report.json\n\nOutputs: recordings/<scenario>/seed<S>-<perception>[-shard<i>of<n> or -trial<K>]/{report.json, junit.xml, trial_<k>.mcap, run.rrd}"
    )]
    Run(RunArgs),
    /// Merges shard reports into the report (and gate) of the whole run.
    #[command(
        after_help = "Example:\n  simrig merge shard0/report.json shard1/report.json --out merged/"
    )]
    Merge(MergeArgs),
    /// Is the new run worse than the base? Paired trial by trial when the seeds agree
    /// (McNemar's exact test on the success outcomes), unpaired otherwise (Fisher's exact test);
    /// exit 1 on a significant regression, 2 when the reports are of different scenarios.
    #[command(
        after_help = "Examples:\n  simrig compare main/report.json branch/report.json\n  simrig compare base.json new.json --confidence 0.99\n\nIn a pull request: run main and the branch on the same seed, then compare their reports."
    )]
    Compare(CompareArgs),
    /// Writes a recording (demo.mcap, trial_<k>.mcap) as a rosbag2 bag ROS 2 tools read: a
    /// folder with metadata.yaml and an MCAP of CDR messages (JointState, TFMessage,
    /// PoseStamped, WrenchStamped, CompressedImage, CameraInfo, String sub-task markers).
    #[command(
        after_help = "Examples:\n  simrig bag recordings/brass_bushing/demo.mcap          # -> recordings/brass_bushing/demo_ros2/\n  simrig bag recordings/brass_bushing/seed7-pvnet/trial_3.mcap --out /tmp/trial3\n\nThen: ros2 bag info recordings/brass_bushing/demo_ros2   (or ros2 bag play it)"
    )]
    Bag(BagArgs),
    /// Prints the JSON Schema of scenario files.
    Schema,
}

/// The arguments of `simrig teach`.
#[derive(clap::Args)]
struct TeachArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Also write the demonstration as a rosbag2 bag (recordings/<scenario>/demo_ros2/).
    #[arg(long)]
    ros2: bool,
    /// Instead of the scripted human, replay a demonstration recorded on a robot (a rosbag2
    /// bag folder or .mcap of sensor_msgs/JointState) in the cell, in position mode.
    #[arg(long, value_name = "BAG")]
    replay: Option<PathBuf>,
}

/// The arguments of `simrig dataset`.
#[derive(clap::Args)]
struct DatasetArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Number of images (default: the scenario's dataset.images).
    #[arg(long, value_parser = count_arg::<1, 1_000_000>)]
    images: Option<usize>,
    /// Output folder (default: recordings/<scenario>/dataset).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Layout: pvnet (clean-pvnet's custom layout) or bop (default: the scenario's).
    #[arg(long, value_enum)]
    format: Option<DatasetFormat>,
}

/// The arguments of `simrig train`.
#[derive(clap::Args)]
struct TrainArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Dataset folder in the clean-pvnet layout (default: the scenario's dataset).
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Model folder (default: recordings/<scenario>/model).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Epochs (default: the scenario's training.epochs).
    #[arg(long, value_parser = count_arg::<1, 100_000>)]
    epochs: Option<usize>,
    /// Use only the first N images.
    #[arg(long)]
    limit: Option<usize>,
    /// Continue from the weights in the model folder.
    #[arg(long)]
    resume: bool,
}

/// The arguments of `simrig eval`.
#[derive(clap::Args)]
struct EvalArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Model folder (default: recordings/<scenario>/model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Dataset folder (default: the one the model was trained on).
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// At most N held-out images.
    #[arg(long)]
    limit: Option<usize>,
    /// Every image of the dataset, not only the model's held-out split (for a dataset the
    /// model was not trained on, e.g. one rendered with another seed).
    #[arg(long)]
    all_images: bool,
}

/// The arguments of `simrig run`.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Number of trials (default: the scenario's trials.count).
    #[arg(long, value_parser = count_arg::<1, 1_000_000>)]
    trials: Option<usize>,
    /// Seed (default: the scenario's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Run only the trials with index = i mod n.
    #[arg(long, value_name = "i/n")]
    shard: Option<String>,
    /// Pose estimator: pvnet (the trained net) or oracle (the true pose).
    #[arg(long, value_enum)]
    perception: Option<Perception>,
    /// Output folder (default: recordings/<scenario>/<run-id>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not write trial_<k>.mcap files.
    #[arg(long)]
    no_mcap: bool,
    /// Trials run at once, each on its own world, camera and estimator (default: one per core);
    /// the report is the same for any number.
    #[arg(long, short = 'j', value_parser = count_arg::<1, 256>)]
    jobs: Option<usize>,
    /// Rerun only trial K of the run (the same result, MCAP and rrd as in the full run; a failed
    /// trial's replay command is in the table, report.json and junit.xml).
    #[arg(long, value_name = "K")]
    trial: Option<usize>,
    /// Stop as soon as the gate's verdict is decided at its confidence (a sequential test per
    /// rate, valid at every trial; as `pass_criteria.sequential: true`).
    #[arg(long)]
    until_decided: bool,
    /// Rerun every trial R times with the part placed up to 0.5 mm and 0.2° away, and report
    /// the trials whose outcome flips (flaky trials).
    #[arg(long, value_name = "R", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100))]
    perturb: u32,
    /// Also write each trial's recording as a rosbag2 bag (trial_<k>_ros2/ beside trial_<k>.mcap).
    #[arg(long, conflicts_with = "no_mcap")]
    ros2: bool,
}

/// The arguments of `simrig merge`.
#[derive(clap::Args)]
struct MergeArgs {
    /// Shard reports (report.json files).
    #[arg(required = true)]
    reports: Vec<PathBuf>,
    /// Output folder for the merged report.json and junit.xml (default: beside the first report, `merged/`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The arguments of `simrig compare`.
#[derive(clap::Args)]
struct CompareArgs {
    /// The base run's report.json (e.g. main).
    base: PathBuf,
    /// The new run's report.json (e.g. the pull request).
    new: PathBuf,
    /// Confidence of the verdict, in (0.5, 1).
    #[arg(long, default_value_t = 0.95, value_parser = confidence_arg)]
    confidence: f64,
}

fn confidence_arg(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.5 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!("{v}: expected a confidence in (0.5, 1), e.g. 0.95"))
    }
}

/// A count argument in `LO..=HI`, as the scenario's counts are bounded.
fn count_arg<const LO: usize, const HI: usize>(s: &str) -> Result<usize, String> {
    let v: usize = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    if (LO..=HI).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v}: expected a number in [{LO}, {HI}]"))
    }
}

/// Parses the command line; a usage error is one line on stderr and exit code 2 (help and
/// version print as usual).
fn parse_cli() -> Result<Cli, ExitCode> {
    match Cli::try_parse() {
        Ok(cli) => Ok(cli),
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            Err(ExitCode::SUCCESS)
        }
        Err(e) => {
            let rendered = e.render().to_string();
            let first = rendered
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty())
                .unwrap_or("invalid arguments");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("error: {first} (see simrig --help)");
            Err(ExitCode::from(2))
        }
    }
}

fn main() -> ExitCode {
    let cli = match parse_cli() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    // The library reads no environment: its process-wide choices are made here, once.
    let env = |k: &str| std::env::var(k).ok();
    simrig::settings::keep_freed_heap(env("GLIBC_TUNABLES").as_deref());
    match simrig::settings::Settings::from_env_values(
        env("SIMRIG_PRECISION").as_deref(),
        env("SIMRIG_JPEG").as_deref(),
    ) {
        Ok(s) => {
            simrig::settings::set(s);
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let level = match cli.verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("simrig={level},warn")));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(false)
        // Colour only on a terminal: CI logs and files get plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .init();

    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // Second Ctrl-C kills at once; the first lets the stage clean up.
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    match run(&cli, interrupt) {
        Ok(code) => code,
        Err(e) => {
            let interrupted = e.downcast_ref::<StageError>().is_some_and(|s| {
                matches!(
                    s,
                    StageError::Interrupted | StageError::RunInterrupted { .. }
                )
            });
            // One line. Library errors quote their causes in their message and do not chain
            // them, so the chain is main's own context (if any) followed by the library error.
            let line = e
                .chain()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(": ");
            eprintln!("error: {}", line.replace('\n', " "));
            if interrupted {
                ExitCode::from(130)
            } else {
                ExitCode::from(2)
            }
        }
    }
}

fn run(cli: &Cli, interrupt: Arc<AtomicBool>) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Command::Schema => {
            println!("{}", json_schema());
            Ok(ExitCode::SUCCESS)
        }
        Command::Teach(args) => cmd_teach(cli, args, interrupt),
        Command::Dataset(args) => cmd_dataset(cli, args, interrupt),
        Command::Run(args) => cmd_run(cli, args, interrupt),
        Command::Merge(args) => cmd_merge(args),
        Command::Compare(args) => cmd_compare(args),
        Command::Train(args) => cmd_train(cli, args, interrupt),
        Command::Eval(args) => cmd_eval(cli, args),
        Command::Gap(args) => cmd_gap(cli, args),
        Command::Fit(args) => cmd_fit(cli, args),
        Command::Bag(args) => cmd_bag(args),
    }
}

/// `simrig teach`.
fn cmd_teach(cli: &Cli, args: &TeachArgs, interrupt: Arc<AtomicBool>) -> anyhow::Result<ExitCode> {
    let TeachArgs {
        scenario,
        ros2,
        replay,
    } = args;
    let s = Scenario::load(scenario)?;
    let _lock = stages::artefact_lock(&simrig::artefact::Artefacts::new(&s, &cli.recordings))?;
    if let Some(bag) = replay {
        return demos::cmd_replay(cli, &s, bag, *ros2, interrupt);
    }
    let opts = TeachOptions {
        recordings_root: cli.recordings.clone(),
        write_rrd: !cli.no_rrd,
        progress: true,
        interrupt: Some(interrupt),
    };
    let out = stages::teach(&s, &opts)?;
    let worst = out.arrival_errors.iter().cloned().fold(0.0, f64::max);
    tracing::info!(
        "taught {:.1} s, {} samples, {} waypoints reached (worst {:.1} mm), peak human force {:.1} N, part lifted {:.0} mm",
        out.duration,
        out.samples,
        out.arrival_errors.len(),
        worst * 1e3,
        out.peak_force,
        out.part_peak_lift * 1e3
    );
    if let Some(p) = out.part_final {
        let v = p.translation.vector;
        tracing::info!("part ends at ({:.3}, {:.3}, {:.3}) m", v.x, v.y, v.z);
    }
    println!("{}", out.demo.display());
    if let Some(r) = out.rrd {
        println!("{}", r.display());
    }
    if *ros2 {
        println!("{}", outputs::replace_bag(&out.demo)?.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `simrig dataset`.
fn cmd_dataset(
    cli: &Cli,
    args: &DatasetArgs,
    interrupt: Arc<AtomicBool>,
) -> anyhow::Result<ExitCode> {
    let DatasetArgs {
        scenario,
        images,
        out,
        format,
    } = args;
    let s = Scenario::load(scenario)?;
    let _lock = stages::artefact_lock(&simrig::artefact::Artefacts::new(&s, &cli.recordings))?;
    let format = *format;
    let opts = stages::DatasetOptions {
        images: *images,
        out: out.clone(),
        format,
        recordings_root: cli.recordings.clone(),
        progress: true,
        interrupt: Some(interrupt),
    };
    let out = stages::dataset(&s, &opts)?;
    tracing::info!(
        "{} images in {:.1} s ({:.1} images/s; start-up {:.2} s) on {}, JPEG by {}",
        out.images,
        out.seconds,
        out.images as f64 / out.seconds.max(1e-9),
        out.setup_seconds,
        out.adapter,
        simrig::dataset::jpeg::encoder_name()
    );
    println!("{}", out.dir.display());
    Ok(ExitCode::SUCCESS)
}

/// `simrig run`.
fn cmd_run(cli: &Cli, args: &RunArgs, interrupt: Arc<AtomicBool>) -> anyhow::Result<ExitCode> {
    let RunArgs {
        scenario,
        trials,
        seed,
        shard,
        perception,
        out,
        no_mcap,
        jobs,
        trial,
        until_decided,
        perturb,
        ros2,
    } = args;
    let s = Scenario::load(scenario)?;
    let shard = shard
        .as_deref()
        .map(stages::parse_shard)
        .transpose()
        .map_err(anyhow::Error::msg)?;
    let perception = *perception;
    let opts = stages::RunOptions {
        recordings_root: cli.recordings.clone(),
        trials: *trials,
        seed: *seed,
        shard,
        perception,
        write_rrd: !cli.no_rrd,
        write_mcap: !*no_mcap,
        out: out.clone(),
        progress: true,
        interrupt: Some(interrupt),
        jobs: *jobs,
        trial: *trial,
        until_decided: *until_decided,
        perturb: *perturb,
    };
    let out = stages::run(&s, &opts)?;
    append_step_summary(&out.dir)?;
    if *ros2 {
        outputs::trial_bags(&out.dir)?;
    }
    print!("{}", simrig::report::table(&out.report));
    let t = &out.report.timing;
    tracing::info!(
        "{:.1} trials/min; time in physics {:.0} %, rendering {:.0} %, inference {:.0} %, recording {:.0} %",
        t.trials_per_minute,
        100.0 * t.share.get("physics").unwrap_or(&0.0),
        100.0 * t.share.get("rendering").unwrap_or(&0.0),
        100.0 * t.share.get("inference").unwrap_or(&0.0),
        100.0 * t.share.get("recording").unwrap_or(&0.0)
    );
    println!("{}", out.dir.display());
    if out.report.gate.as_ref().is_some_and(|g| !g.passed) {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_compare(args: &CompareArgs) -> anyhow::Result<ExitCode> {
    let base = simrig::report::read_report(&args.base)?;
    let new = simrig::report::read_report(&args.new)?;
    let c = simrig::report::compare(&base, &new, args.confidence)
        .map_err(|m| anyhow::anyhow!("{} and {}: {m}", args.base.display(), args.new.display()))?;
    print!("{}", c.table());
    Ok(if c.regression {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn cmd_merge(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let MergeArgs { reports, out } = args;
    let mut loaded = Vec::new();
    for p in reports {
        loaded.push((p.clone(), simrig::report::read_report(p)?));
    }
    let merged = simrig::report::merge(&loaded)?;
    let dir = out.clone().unwrap_or_else(|| {
        reports[0]
            .parent()
            .and_then(|p| p.parent())
            .unwrap_or(std::path::Path::new("."))
            .join(format!(
                "{}-merged",
                stages::run_id(
                    merged.seed,
                    simrig::scenario::Perception::from_name(&merged.perception).unwrap_or_default(),
                    None,
                    None
                )
            ))
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    stages::write_report(&dir, &merged)?;
    append_step_summary(&dir)?;
    print!("{}", simrig::report::table(&merged));
    println!("{}", dir.display());
    if merged.gate.as_ref().is_some_and(|g| !g.passed) {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// `simrig train`.
fn cmd_train(cli: &Cli, args: &TrainArgs, interrupt: Arc<AtomicBool>) -> anyhow::Result<ExitCode> {
    let TrainArgs {
        scenario,
        dataset,
        out,
        epochs,
        limit,
        resume,
    } = args;
    let s = Scenario::load(scenario)?;
    let _lock = stages::artefact_lock(&simrig::artefact::Artefacts::new(&s, &cli.recordings))?;
    let opts = stages::TrainOptions {
        recordings_root: cli.recordings.clone(),
        dataset: dataset.clone(),
        out: out.clone(),
        epochs: *epochs,
        limit: *limit,
        resume: *resume,
        write_rrd: !cli.no_rrd,
        progress: true,
        interrupt: Some(interrupt),
    };
    let out = stages::train(&s, &opts)?;
    let last = out.log.last();
    tracing::info!(
        "trained {} epochs in {:.0} s on {}; final loss {:.4}{}",
        out.log.len(),
        out.seconds,
        out.device,
        last.map(|l| l.loss).unwrap_or(f64::NAN),
        last.and_then(|l| l.val_add_s)
            .map(|a| format!(", val ADD-S {:.1} %", a * 100.0))
            .unwrap_or_default()
    );
    println!("{}", out.dir.display());
    Ok(ExitCode::SUCCESS)
}

/// `simrig eval`.
fn cmd_eval(cli: &Cli, args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let EvalArgs {
        scenario,
        model,
        dataset,
        limit,
        all_images,
    } = args;
    let s = Scenario::load(scenario)?;
    let out = stages::eval(
        &s,
        &stages::EvalOptions {
            recordings_root: cli.recordings.clone(),
            model: model.clone(),
            dataset: dataset.clone(),
            limit: *limit,
            all_images: *all_images,
            progress: true,
        },
    )?;
    let m = &out.summary;
    println!("{:<28} {:>10}", "metric", "value");
    println!(
        "{:<28} {:>10}",
        "images (not found)",
        format!("{} ({})", m.images, m.not_found)
    );
    for (name, v) in [
        ("ADD < 10% diameter", m.add_accuracy),
        ("ADD-S < 10% diameter", m.add_s_accuracy),
        // The figure PVNet's and BOP's tables give: ADD-S for a symmetric part, else ADD.
        ("ADD(-S), the part's metric", m.add_or_add_s_accuracy),
        ("2D projection < 5 px", m.proj_2d_accuracy),
        ("5 cm 5 deg", m.cm5_deg5_accuracy),
        ("mean mask IoU", m.mean_mask_iou),
    ] {
        println!("{:<28} {:>9.1}%", name, 100.0 * v);
        if name.starts_with("ADD(-S)") {
            let [lo, hi] = m.add_or_add_s_ci95;
            let ci = format!("{:.1}–{:.1}%", 100.0 * lo, 100.0 * hi);
            println!("{:<28} {:>10}", "  95% interval (Wilson)", ci);
        }
    }
    println!(
        "{:<28} {:>10.2}",
        "median translation (mm)", m.median_translation_mm
    );
    println!(
        "{:<28} {:>10.2}",
        "median rotation (deg, sym)", m.median_rotation_deg
    );
    println!(
        "{:<28} {:>10.2}",
        "median 2D projection (px)", m.median_proj_2d_px
    );
    println!(
        "{:<28} {:>10.2}",
        "median depth error (mm)", m.median_depth_error_mm
    );
    println!(
        "{:<28} {:>10.2}",
        "median keypoint error (px)", m.median_keypoint_px
    );
    println!(
        "{:<28} {:>10}",
        "time net/vote/PnP (ms)",
        format!(
            "{:.1}/{:.1}/{:.1}",
            m.mean_network_ms, m.mean_voting_ms, m.mean_pnp_ms
        )
    );
    println!("{}", out.path.display());
    Ok(ExitCode::SUCCESS)
}
