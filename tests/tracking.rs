//! How closely the arm follows its plan, per sub-task (`tracking` in report.json and
//! summary.md), and position gains per arm joint: a joint tuned softer than the rest tracks
//! worse, and is the one the report names.

mod common;

use common::{scenario, simrig};
use simrig::report::read_report;

/// One oracle trial of a copy of the default scenario with these position gains: the report.
fn one_trial(dir: &std::path::Path, name: &str, gains: &str) -> simrig::report::Report {
    let path = scenario(
        dir,
        name,
        &[("    position: {stiffness: 3000.0, damping: 150.0}", gains)],
    );
    let (rec, out) = (
        dir.join(format!("rec_{name}")),
        dir.join(format!("out_{name}")),
    );
    let (code, stdout, stderr) = simrig(&[
        "--recordings",
        rec.to_str().unwrap(),
        "--no-rrd",
        "run",
        path.to_str().unwrap(),
        "--perception",
        "oracle",
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{stdout}\n{stderr}");
    read_report(&out.join("report.json")).expect("report")
}

#[test]
fn a_joint_tuned_softer_tracks_worse_and_the_report_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let stiff = one_trial(
        dir.path(),
        "stiff",
        "    position: {stiffness: 3000.0, damping: 150.0}",
    );
    let soft = one_trial(
        dir.path(),
        "soft",
        "    position: {stiffness: [3000.0, 150.0, 3000.0, 3000.0, 3000.0, 3000.0], damping: 150.0}",
    );
    // One entry per executed sub-task, in order, in the trial and in the summary.
    let names: Vec<&str> = stiff.trials[0]
        .tracking
        .iter()
        .map(|t| t.subtask.as_str())
        .collect();
    assert_eq!(
        names,
        ["approach", "grasp", "lift", "transfer", "place", "retreat"]
    );
    assert_eq!(stiff.summary.tracking.len(), names.len());
    let worst = |r: &simrig::report::Report| {
        r.trials[0]
            .tracking
            .iter()
            .max_by(|a, b| a.max_error.total_cmp(&b.max_error))
            .cloned()
            .unwrap()
    };
    let (s, w) = (worst(&stiff), worst(&soft));
    assert!(
        s.max_error < 5e-3,
        "the default gains track within 5 mrad: {s:?}"
    );
    assert!(
        w.max_error > 2.0 * s.max_error,
        "soft {w:?} against stiff {s:?}"
    );
    assert_eq!(w.worst_joint, "shoulder_lift_joint", "{w:?}");
    let md = std::fs::read_to_string(dir.path().join("out_soft/summary.md")).unwrap();
    assert!(
        md.contains("| transfer | 1 |") && md.contains("shoulder_lift_joint"),
        "{md}"
    );
}

#[test]
fn a_gain_list_of_the_wrong_length_is_one_line_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(
        dir.path(),
        "bad_gains",
        &[(
            "    position: {stiffness: 3000.0, damping: 150.0}",
            "    position: {stiffness: [3000.0, 3000.0], damping: 150.0}",
        )],
    );
    let line = common::teach_refused(&dir.path().join("rec"), &path);
    assert!(
        line.contains("robot.control.position.stiffness")
            && line.contains("2 values for 6 arm joints"),
        "{line}"
    );
}
