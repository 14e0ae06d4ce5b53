//! What commands write beside their stages' artefacts: recordings as rosbag2 bags (`simrig
//! bag`, `teach --ros2`, `run --ros2`) and a run's summary on the CI page.

use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The arguments of `simrig bag`.
#[derive(Debug, clap::Args)]
pub struct BagArgs {
    /// The simrig recording (MCAP).
    recording: PathBuf,
    /// The bag folder to create (default: <recording stem>_ros2 beside the recording).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cmd_bag(args: &BagArgs) -> anyhow::Result<ExitCode> {
    let out =
        (args.out.clone()).unwrap_or_else(|| simrig::record::default_bag_dir(&args.recording));
    let e = simrig::record::export_ros2(&args.recording, &out)?;
    for (topic, ty, n) in &e.topics {
        println!("{topic:<24} {ty:<34} {n:>6} messages");
    }
    if !e.skipped.is_empty() {
        println!(
            "not exported (no ROS 2 message type): {}",
            e.skipped.join(", ")
        );
    }
    println!("{}", e.bag.display());
    Ok(ExitCode::SUCCESS)
}

/// `teach --ros2`: the demonstration's bag, replacing the previous demonstration's (the
/// scenario's lock is held); `run --ros2` the same for each trial's recording.
pub fn replace_bag(demo: &Path) -> anyhow::Result<PathBuf> {
    let bag = simrig::record::default_bag_dir(demo);
    if bag.exists() {
        std::fs::remove_dir_all(&bag)
            .map_err(|e| anyhow::anyhow!("{}: cannot replace the bag: {e}", bag.display()))?;
    }
    Ok(simrig::record::export_ros2(demo, &bag)?.bag)
}

/// `run --ros2`: a bag beside every `trial_<k>.mcap` of the run folder.
pub fn trial_bags(dir: &Path) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("{}", dir.display()))?;
    let mut mcaps: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            name.is_some_and(|n| n.starts_with("trial_") && n.ends_with(".mcap"))
        })
        .collect();
    mcaps.sort();
    for m in &mcaps {
        replace_bag(m)?;
    }
    tracing::info!("{} trial recordings written as rosbag2 bags", mcaps.len());
    Ok(())
}

/// Appends a run folder's `summary.md` to the CI page `$GITHUB_STEP_SUMMARY`, when it is set.
pub fn append_step_summary(dir: &Path) -> anyhow::Result<()> {
    use std::io::Write;
    let Some(page) = std::env::var_os("GITHUB_STEP_SUMMARY") else {
        return Ok(());
    };
    let md = dir.join(simrig::artefact::SUMMARY_MD);
    let text = std::fs::read_to_string(&md).with_context(|| format!("{}", md.display()))?;
    let page = std::path::PathBuf::from(page);
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(&page)
        .and_then(|mut f| f.write_all(format!("{text}\n").as_bytes()))
        .with_context(|| format!("GITHUB_STEP_SUMMARY {}", page.display()))
}
