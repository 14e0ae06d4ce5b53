//! `simrig bag` and `teach --ros2`: recordings as rosbag2 bags.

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
/// scenario's lock is held).
pub fn replace_bag(demo: &Path) -> anyhow::Result<PathBuf> {
    let bag = simrig::record::default_bag_dir(demo);
    if bag.exists() {
        std::fs::remove_dir_all(&bag)
            .map_err(|e| anyhow::anyhow!("{}: cannot replace the bag: {e}", bag.display()))?;
    }
    Ok(simrig::record::export_ros2(demo, &bag)?.bag)
}
