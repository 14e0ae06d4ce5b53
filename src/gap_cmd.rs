//! `simrig gap`: the scenario's pose net on other datasets beside its own held-out split.

use crate::Cli;
use simrig::scenario::Scenario;
use simrig::stages::{self, GapOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `simrig gap`.
#[derive(clap::Args)]
pub struct GapArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// A dataset in the clean-pvnet layout to score the net on, every image (repeat for
    /// several: one per background or renderer).
    #[arg(long, value_name = "DIR", required = true)]
    dataset: Vec<PathBuf>,
    /// Model folder (default: recordings/<scenario>/model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// At most this many images of each dataset (the held-out split is scored in full).
    #[arg(long)]
    limit: Option<usize>,
}

/// `simrig gap`.
pub fn cmd_gap(cli: &Cli, args: &GapArgs) -> anyhow::Result<ExitCode> {
    let s = Scenario::load(&args.scenario)?;
    let out = stages::gap(
        &s,
        &GapOptions {
            recordings_root: cli.recordings.clone(),
            model: args.model.clone(),
            datasets: args.dataset.clone(),
            limit: args.limit,
            progress: true,
        },
    )?;
    print!("{}", stages::gap_markdown(&out.rows));
    for f in &out.files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
