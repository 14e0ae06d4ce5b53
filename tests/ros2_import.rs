//! A demonstration recorded on a robot, as `ros2 bag record /joint_states` leaves it, written
//! by an independent writer (the PyPI `rosbags` library, `tests/refs/rosbag2_write.py`): only
//! joint states, the arm's joints under the robot's own names, the fingers from a node of their
//! own at half the rate, wall-clock stamps, messages out of order and duplicated, no sub-task
//! markers. `fit --demo` fits it; `teach --replay` picks and places the part with it in the
//! cell; `run` passes the default scenario's gate with the result.

mod common;

use simrig::artefact::SkillFile;
use simrig::record::{Demo, read_demo};
use std::path::{Path, PathBuf};

/// The robot's names for the arm's joints: `robot1/` + the URDF's.
const JOINT_MAP: &str = "teaching:\n  import:\n    joint_map:\n      robot1/shoulder_pan_joint: shoulder_pan_joint\n      robot1/shoulder_lift_joint: shoulder_lift_joint\n      robot1/elbow_joint: elbow_joint\n      robot1/forearm_roll_joint: forearm_roll_joint\n      robot1/wrist_pitch_joint: wrist_pitch_joint\n      robot1/flange_roll_joint: flange_roll_joint\n";

use common::simrig_on as on;

/// The scripted human's demonstration (`demo.mcap`, and its bag) and the robot's bag written
/// from its joint states by rosbags in `storage` (mcap or sqlite3).
fn taught_and_robot_bag(dir: &Path, storage: &str) -> (Demo, PathBuf) {
    let rec = dir.join("taught");
    let default = common::root().join("scenarios/brass_bushing.yaml");
    let (code, _, err) = on(&rec, "teach", &default, &["--ros2"]);
    assert_eq!(code, 0, "{err}");
    let bag = dir.join(format!("robot_{storage}"));
    let source = rec.join("brass_bushing/demo_ros2");
    let out = common::run_reference(
        "rosbag2_write.py",
        &[&source, &bag, Path::new("robot1/"), Path::new(storage)],
    );
    assert!(out["messages"].as_u64().unwrap() > 1000, "{out}");
    (
        read_demo(&rec.join("brass_bushing/demo.mcap")).unwrap(),
        bag,
    )
}

/// Each sub-task's end (s).
fn ends(d: &Demo) -> Vec<f64> {
    d.subtasks.iter().map(|s| s.end).collect()
}

#[test]
fn a_robots_bag_is_fitted_replayed_in_the_cell_and_passes_the_gate() {
    let dir = tempfile::tempdir().unwrap();
    let (taught, bag) = taught_and_robot_bag(dir.path(), "mcap");
    let scenario = common::scenario(dir.path(), "robot", &[("teaching:\n", JOINT_MAP)]);
    let bag_arg = bag.to_str().unwrap();
    // fit --demo: the bag becomes demo.mcap and the skill reproduces it within 1 % of each
    // joint's range.
    let rec = dir.path().join("fitted");
    let (code, _, err) = on(&rec, "fit", &scenario, &["--demo", bag_arg]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("out-of-order messages sorted"), "{err}");
    let (skill, _) = SkillFile::read(&rec.join("brass_bushing/skill.json")).unwrap();
    let r = &skill.reproduction;
    for (j, name) in skill.skill.joint_names.iter().enumerate() {
        assert!(
            r.rms[j] <= 0.01 * r.joint_ranges[j],
            "{name}: RMS {} of range {}",
            r.rms[j],
            r.joint_ranges[j]
        );
    }
    // The joint states are the robot's, renamed, on the teaching grid.
    let imported = read_demo(&rec.join("brass_bushing/demo.mcap")).unwrap();
    assert_eq!(imported.joint_names[..6], taught.joint_names[..6]);
    for (a, b) in imported.samples.iter().zip(&taught.samples) {
        assert!((a.t - b.t).abs() < 1e-6, "{} {}", a.t, b.t);
        assert!(
            (0..6).all(|j| (a.q[j] - b.q[j]).abs() < 1e-9),
            "at {} s",
            a.t
        );
    }
    // Cut where the scripted human's markers were: the gripper's events within 0.1 s of its
    // presses, the sub-tasks that press the gripper ending within 0.3 s of its markers, the
    // others within 0.5 s.
    assert_eq!(imported.gripper_events.len(), taught.gripper_events.len());
    for (a, b) in imported.gripper_events.iter().zip(&taught.gripper_events) {
        assert_eq!(a.1, b.1);
        assert!((a.0 - b.0).abs() < 0.1, "{a:?} vs {b:?}");
    }
    let names = |d: &Demo| {
        d.subtasks
            .iter()
            .map(|s| s.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&imported), names(&taught));
    let (ours, theirs) = (ends(&imported), ends(&taught));
    for (i, (a, b)) in ours.iter().zip(&theirs).enumerate().take(ours.len() - 1) {
        let tolerance = match names(&taught)[i].as_str() {
            "grasp" | "place" => 0.3,
            _ => 0.5,
        };
        assert!(
            (a - b).abs() < tolerance,
            "sub-task ends {ours:?} vs {theirs:?}"
        );
    }
    // teach --replay: the simulated arm follows the robot's motion and picks and places.
    let rec = dir.path().join("replayed");
    std::fs::create_dir_all(rec.join("brass_bushing")).unwrap();
    std::fs::write(
        rec.join("brass_bushing/demo.rrd"),
        b"an earlier demonstration",
    )
    .unwrap();
    let (code, _, err) = on(&rec, "teach", &scenario, &["--replay", bag_arg]);
    assert_eq!(code, 0, "{err}");
    assert!(
        !rec.join("brass_bushing/demo.rrd").exists(),
        "a stale demo.rrd stays beside the import"
    );
    assert!(
        err.contains("(picked)") && err.contains("(placed)"),
        "{err}"
    );
    // run: the skill from the replay passes the default scenario's gate.
    let (code, _, err) = on(
        &rec,
        "run",
        &scenario,
        &["--perception", "oracle", "--trials", "10"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        !err.contains("teaching"),
        "the replayed demonstration was replaced: {err}"
    );
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rec.join("brass_bushing/seed7-oracle/report.json")).unwrap(),
    )
    .unwrap();
    assert!(
        report["summary"]["success_rate"].as_f64().unwrap() >= 0.85,
        "{report}"
    );
    // The scenario changes: the bag is imported again (replayed), not taught by the script.
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(&scenario, text.replace("count: 50", "count: 2")).unwrap();
    let (code, _, err) = on(&rec, "run", &scenario, &["--perception", "oracle"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("again (the scenario changed)"), "{err}");
    let again = read_demo(&rec.join("brass_bushing/demo.mcap")).unwrap();
    assert!(again.metadata.contains_key(simrig::stages::IMPORT_METADATA));
    // Changed again with the bag gone: one line, and the scripted human does not take over.
    std::fs::remove_dir_all(&bag).unwrap();
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(&scenario, text.replace("count: 2", "count: 3")).unwrap();
    let (code, _, err) = on(&rec, "run", &scenario, &["--perception", "oracle"]);
    assert_eq!((code, err.trim().lines().count()), (2, 1), "{err}");
    assert!(
        err.contains("which is gone") && err.contains("--demo BAG"),
        "{err}"
    );
}

#[test]
fn a_bag_that_cannot_be_used_is_one_line_and_keeps_the_demonstration() {
    let dir = tempfile::tempdir().unwrap();
    let (_, sqlite) = taught_and_robot_bag(dir.path(), "sqlite3");
    let rec = dir.path().join("taught");
    let demo = rec.join("brass_bushing/demo.mcap");
    let before = std::fs::read(&demo).unwrap();
    let scenario = common::scenario(dir.path(), "robot", &[("teaching:\n", JOINT_MAP)]);
    let refused = |s: &Path, bag: &Path| {
        let (code, _, err) = on(&rec, "fit", s, &["--demo", bag.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert_eq!(std::fs::read(&demo).unwrap(), before, "demo.mcap changed");
        err
    };
    let e = refused(&scenario, &sqlite);
    assert!(
        e.contains("\"sqlite3\"") && e.contains("ros2 bag convert"),
        "{e}"
    );
    // The robot's own joint names without a joint_map: the line says what the bag has.
    let mcap_bag = dir.path().join("robot_mcap");
    let source = rec.join("brass_bushing/demo_ros2");
    common::run_reference(
        "rosbag2_write.py",
        &[&source, &mcap_bag, Path::new("robot1/"), Path::new("mcap")],
    );
    let default = common::root().join("scenarios/brass_bushing.yaml");
    let e = refused(&default, &mcap_bag);
    assert!(
        e.contains("robot1/shoulder_pan_joint") && e.contains("teaching.import.joint_map"),
        "{e}"
    );
    // A task with a press the bag does not show (a third, closing at the lift).
    let three = common::scenario(
        dir.path(),
        "three",
        &[
            ("teaching:\n", JOINT_MAP),
            ("duration: 1.5}\n", "duration: 1.5, gripper: close}\n"),
        ],
    );
    let e = refused(&three, &mcap_bag);
    assert!(e.contains("the fingers close, then open in the bag"), "{e}");
    // Not a bag at all.
    let e = refused(&scenario, dir.path());
    assert!(e.contains("not a rosbag2 bag"), "{e}");
}

#[test]
fn the_operators_subtask_markers_cut_the_demonstration_where_they_were_given() {
    let dir = tempfile::tempdir().unwrap();
    let (taught, _) = taught_and_robot_bag(dir.path(), "mcap");
    let bag = dir.path().join("with_markers");
    let source = dir.path().join("taught/brass_bushing/demo_ros2");
    common::run_reference(
        "rosbag2_write.py",
        &[
            &source,
            &bag,
            Path::new("robot1/"),
            Path::new("mcap"),
            Path::new("/operator/subtask"),
        ],
    );
    let with_markers = format!("{JOINT_MAP}    marker_topic: /operator/subtask\n");
    let scenario = common::scenario(dir.path(), "robot", &[("teaching:\n", &with_markers)]);
    let rec = dir.path().join("fitted");
    let (code, _, err) = on(&rec, "fit", &scenario, &["--demo", bag.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("cut by markers"), "{err}");
    let imported = read_demo(&rec.join("brass_bushing/demo.mcap")).unwrap();
    let (ours, theirs) = (ends(&imported), ends(&taught));
    assert!(
        (ours.iter().zip(&theirs)).all(|(a, b)| (a - b).abs() < 0.015),
        "{ours:?} vs {theirs:?}"
    );
    // Markers that name other sub-tasks than the task's: one line naming both.
    let renamed = common::scenario(
        dir.path(),
        "renamed",
        &[
            ("teaching:\n", &with_markers),
            ("subtask: lift", "subtask: raise"),
        ],
    );
    let (code, _, err) = on(&rec, "fit", &renamed, &["--demo", bag.to_str().unwrap()]);
    assert_eq!((code, err.trim().lines().count()), (2, 1), "{err}");
    assert!(
        err.contains("\"lift\"") && err.contains("\"raise\""),
        "{err}"
    );
}
