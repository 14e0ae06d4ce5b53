//! The `simrig` command line: parse arguments, call the library, map errors to exit codes
//! (0 success, 1 gate failed, 2 bad input or error, 130 interrupted).

use anyhow::Context;
use clap::{Parser, Subcommand};
use simrig::scenario::{DatasetFormat, Scenario, json_schema};
use simrig::stages::{self, FitOptions, StageError, TeachOptions};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "simrig",
    version,
    about = "Simulation-in-the-loop test rig for teachable robot cells",
    after_help = "Examples:\n  simrig teach scenarios/brass_bushing.yaml     # kinesthetic demonstration -> recordings/<name>/demo.mcap\n  simrig fit scenarios/brass_bushing.yaml       # demo.mcap -> skill.json (one DMP per sub-task)\n  simrig dataset scenarios/brass_bushing.yaml   # synthetic pose dataset (clean-pvnet layout)\n  simrig schema > scenario.schema.json          # JSON Schema for editors and CI linting\n\nView recordings: rerun recordings/<name>/demo.rrd   (or open demo.mcap in Foxglove)"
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
    #[command(after_help = "Example:\n  simrig teach scenarios/brass_bushing.yaml")]
    Teach {
        /// Scenario YAML file.
        scenario: PathBuf,
    },
    /// Learns the taught task: one DMP per sub-task of demo.mcap; writes skill.json and fit.rrd.
    #[command(after_help = "Example:\n  simrig fit scenarios/brass_bushing.yaml")]
    Fit {
        /// Scenario YAML file.
        scenario: PathBuf,
    },
    /// Renders the synthetic pose dataset (clean-pvnet layout) of the scenario's part.
    #[command(after_help = "Examples:\n  simrig dataset scenarios/brass_bushing.yaml\n  simrig dataset scenarios/brass_bushing.yaml --images 50 --out /tmp/ds\n  simrig dataset scenarios/brass_bushing.yaml --format bop")]
    Dataset {
        /// Scenario YAML file.
        scenario: PathBuf,
        /// Number of images (default: the scenario's dataset.images).
        #[arg(long)]
        images: Option<usize>,
        /// Output folder (default: recordings/<scenario>/dataset).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Layout: pvnet (clean-pvnet's custom layout) or bop (default: the scenario's).
        #[arg(long, value_parser = ["pvnet", "bop"])]
        format: Option<String>,
    },
    /// Prints the JSON Schema of scenario files.
    Schema,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("simrig={level},warn")));
    tracing_subscriber::fmt().with_env_filter(filter).with_target(false).with_writer(std::io::stderr).init();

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
            let interrupted = e.downcast_ref::<StageError>().is_some_and(|s| matches!(s, StageError::Interrupted));
            // One line: each cause once (library errors already quote their sources).
            let mut line = String::new();
            for cause in e.chain() {
                let msg = cause.to_string();
                if !line.contains(&msg) {
                    if !line.is_empty() {
                        line.push_str(": ");
                    }
                    line.push_str(&msg);
                }
            }
            eprintln!("error: {}", line.replace('\n', " "));
            if interrupted { ExitCode::from(130) } else { ExitCode::from(2) }
        }
    }
}

fn run(cli: &Cli, interrupt: Arc<AtomicBool>) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Command::Schema => {
            println!("{}", json_schema());
        }
        Command::Teach { scenario } => {
            let s = Scenario::load(scenario)?;
            let opts = TeachOptions { recordings_root: cli.recordings.clone(), write_rrd: !cli.no_rrd, progress: true, interrupt: Some(interrupt) };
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
        }
        Command::Dataset { scenario, images, out, format } => {
            let s = Scenario::load(scenario)?;
            let format = format.as_deref().map(|f| if f == "bop" { DatasetFormat::Bop } else { DatasetFormat::Pvnet });
            let opts = stages::DatasetOptions { images: *images, out: out.clone(), format, recordings_root: cli.recordings.clone(), progress: true, interrupt: Some(interrupt) };
            let out = stages::dataset(&s, &opts)?;
            tracing::info!("{} images in {:.1} s ({:.1} images/s) on {}", out.images, out.seconds, out.images as f64 / out.seconds.max(1e-9), out.adapter);
            println!("{}", out.dir.display());
        }
        Command::Fit { scenario } => {
            let s = Scenario::load(scenario)?;
            let out = stages::fit(&s, &FitOptions { recordings_root: cli.recordings.clone(), write_rrd: !cli.no_rrd })
                .with_context(|| format!("fitting {}", scenario.display()))?;
            for (j, name) in out.skill.skill.joint_names.iter().enumerate() {
                let range = out.joint_ranges[j];
                let rms = out.skill.reproduction_rms[j];
                tracing::info!("{name:>22}: reproduction RMS {:.5} rad ({:.2} % of its {:.3} rad range)", rms, 100.0 * rms / range.max(1e-9), range);
            }
            println!("{}", out.skill_path.display());
            if let Some(r) = out.rrd {
                println!("{}", r.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
