//! `simrig fit` and `simrig teach --replay`: fitting the skill, from the scripted human's
//! demonstration or from one recorded on a robot (a rosbag2 bag), and what importing it found.

use crate::Cli;
use anyhow::Context;
use simrig::scenario::Scenario;
use simrig::stages::{self, FitOptions, ImportOptions, ImportOutcome};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The arguments of `simrig fit`.
#[derive(clap::Args)]
pub struct FitArgs {
    /// Scenario YAML file.
    scenario: PathBuf,
    /// Fit to a demonstration recorded on a robot: a rosbag2 bag (folder or .mcap) of
    /// sensor_msgs/JointState, written as the scenario's demo.mcap (replacing it) and fitted.
    #[arg(long, value_name = "BAG")]
    demo: Option<PathBuf>,
}

/// `simrig fit`.
pub fn cmd_fit(cli: &Cli, args: &FitArgs) -> anyhow::Result<ExitCode> {
    let FitArgs { scenario, demo } = args;
    let s = Scenario::load(scenario)?;
    let _lock = stages::artefact_lock(&simrig::artefact::Artefacts::new(&s, &cli.recordings))?;
    if let Some(bag) = demo {
        let out = import(cli, &s, bag, false, None)?;
        println!("{}", out.demo.display());
    }
    let out = stages::fit(
        &s,
        &FitOptions {
            recordings_root: cli.recordings.clone(),
            write_rrd: !cli.no_rrd,
        },
    )
    .with_context(|| format!("fitting {}", scenario.display()))?;
    let r = &out.skill.reproduction;
    for (j, name) in out.skill.skill.joint_names.iter().enumerate() {
        let range = out.joint_ranges[j];
        let rms = out.skill.reproduction_rms[j];
        let at_tau = r
            .subtasks
            .iter()
            .map(|s| s.goal_error[j])
            .fold(0.0, f64::max);
        tracing::info!(
            "{name:>22}: reproduction RMS {:.5} rad ({:.3} % of its {:.3} rad range), at most {:.4} % from a sub-task's goal at its end",
            rms,
            100.0 * rms / range.max(1e-9),
            range,
            100.0 * at_tau / range.max(1e-9)
        );
    }
    println!("{}", out.skill_path.display());
    if let Some(r) = out.rrd {
        println!("{}", r.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `simrig teach --replay BAG`: the robot's demonstration replayed in the cell as demo.mcap.
pub fn cmd_replay(
    cli: &Cli,
    s: &Scenario,
    bag: &Path,
    ros2: bool,
    interrupt: Arc<AtomicBool>,
) -> anyhow::Result<ExitCode> {
    let out = import(cli, s, bag, true, Some(interrupt))?;
    if let Some(r) = &out.replay {
        for (name, err, joint) in &r.tracking {
            tracing::info!(
                "{name:>10}: largest tracking error {:.2} mrad ({joint})",
                err * 1e3
            );
        }
        for (link, other, first, secs) in &r.contacts {
            tracing::info!("contact {link} – {other}: from {first:.2} s, {secs:.2} s in all");
        }
        let placed = r
            .place_error
            .map_or("no part".into(), |e| format!("{:.1} mm", e * 1e3));
        tracing::info!(
            "part lifted {:.0} mm ({}), ends {placed} from the place target ({})",
            r.part_peak_lift * 1e3,
            if r.picked {
                "picked"
            } else {
                "NOT picked: the replay does not grasp the part in simulation"
            },
            if r.placed { "placed" } else { "not placed" }
        );
    }
    println!("{}", out.demo.display());
    if ros2 {
        println!("{}", crate::outputs::replace_bag(&out.demo)?.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Imports the bag as the scenario's demonstration and logs how it was read and cut.
fn import(
    cli: &Cli,
    s: &Scenario,
    bag: &Path,
    replay: bool,
    interrupt: Option<Arc<AtomicBool>>,
) -> anyhow::Result<ImportOutcome> {
    let opts = ImportOptions {
        recordings_root: cli.recordings.clone(),
        bag: bag.to_path_buf(),
        replay,
        interrupt,
    };
    let out = stages::import_demo(s, &opts)?;
    let r = &out.report;
    tracing::info!(
        "{}: {} joint-state messages in {} file(s) -> {} samples over {:.2} s; joints {:?}",
        bag.display(),
        r.messages,
        r.files,
        r.samples,
        r.duration,
        r.joints
    );
    if r.out_of_order + r.duplicates > 0 {
        tracing::warn!(
            "{} out-of-order messages sorted, {} duplicated stamps dropped",
            r.out_of_order,
            r.duplicates
        );
    }
    tracing::info!(
        "longest gap {:.3} s ({}); cut by {}: gripper {:?}, {} pauses",
        r.largest_gap.0,
        r.largest_gap.1,
        r.segmented_by,
        r.gripper_events,
        r.pauses
    );
    for (name, a, b) in &out.subtasks {
        tracing::info!("{name:>10}: {a:6.2} – {b:6.2} s");
    }
    Ok(out)
}
