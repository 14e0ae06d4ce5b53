//! The motion is checked before it is executed: every link swept along the planned path
//! against the cell. With the bundled gripper opened wide (45 mm a finger, the fingers reach
//! 57 mm from the tool), a part lying 45 mm from the tray centre puts a finger into the tray
//! wall at the demonstrated yaw: the trial takes an equivalent grasp of the turned part instead
//! and never touches the tray; in the tray's corner every equivalent grasp collides and the
//! trial is `collision_predicted`, naming the link and the obstacle, before anything moves.

mod common;

use common::{scenario, simrig};

fn run(dir: &std::path::Path, name: &str, part_offset: &str) -> serde_json::Value {
    let s = scenario(
        dir,
        name,
        &[
            ("    open_position: 0.02 ", "    open_position: 0.045"),
            (
                "  offset_range: [0.04, 0.04]",
                &format!("  offset_range: [0.003, 0.003]\n  part_offset: {part_offset}"),
            ),
        ],
    );
    run_trials(dir, &s, name)
}

/// Three oracle trials of the scenario at `s`: the report.
fn run_trials(dir: &std::path::Path, s: &std::path::Path, name: &str) -> serde_json::Value {
    let rec = dir.join("rec").to_string_lossy().into_owned();
    let out = dir.join(name);
    let (code, stdout, stderr) = simrig(&[
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        s.to_str().unwrap_or_default(),
        "--trials",
        "3",
        "--perception",
        "oracle",
        "--no-mcap",
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(code == 0 || code == 1, "exit {code}\n{stdout}\n{stderr}");
    serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report")).expect("json")
}

#[test]
fn a_grasp_into_the_tray_wall_is_turned_to_an_equivalent_one_and_a_cornered_part_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    // Next to the +y wall: the fingers, along y at the demonstrated yaw, would reach 102 mm
    // from the tray centre; its wall is at 80 mm.
    let r = run(tmp.path(), "by_the_wall", "[0.0, 0.045]");
    for t in r["trials"].as_array().unwrap() {
        assert_eq!(t["outcome"], "pass", "{t}");
        let turned = t["grasp_turned_rad"].as_f64().unwrap_or(0.0);
        assert!(
            turned.abs() > 0.5,
            "the grasp was not turned away from the wall: {t}"
        );
        let collisions = t["collisions"].as_array().unwrap();
        assert!(collisions.is_empty(), "touched the cell: {t}");
    }
    // In the corner, 50 mm from both walls, a finger reaches a wall at every yaw.
    let r = run(tmp.path(), "in_the_corner", "[0.05, 0.05]");
    for t in r["trials"].as_array().unwrap() {
        assert_eq!(t["failure"], "collision_predicted", "{t}");
        let m = t["message"].as_str().unwrap();
        assert!(m.contains("finger_") && m.contains("into the tray"), "{m}");
        assert!(m.contains("so do the 23 other equivalent grasps"), "{m}");
        // Refused before execution: nothing moved, so nothing was lifted or touched.
        assert_eq!(t["max_lift_m"].as_f64(), Some(0.0), "{t}");
        assert!(t["collisions"].as_array().unwrap().is_empty(), "{t}");
    }
}

#[test]
fn a_thin_part_by_the_tray_wall_is_picked_with_the_gripper_opened_only_as_wide_as_it_needs() {
    // The L-bracket 42 mm from the tray centre with its 3 mm upright along the +y wall (28 mm
    // from it): the 40 mm opening would put the outer finger 4 mm into the wall at every one of
    // its grasps; opened to the upright and 5 mm either side, it passes 9.5 mm clear.
    let tmp = tempfile::tempdir().unwrap();
    let root = common::root();
    let mut text =
        std::fs::read_to_string(root.join("scenarios/aluminium_l_bracket.yaml")).unwrap();
    for (a, b) in [
        (
            "  offset_range: [0.04, 0.04]",
            "  offset_range: [0.002, 0.002]\n  part_offset: [0.0, 0.042]",
        ),
        ("  yaw_range: 3.141592653589793", "  yaw_range: 0.02"),
    ] {
        assert!(text.contains(a), "{a:?}");
        text = text.replacen(a, b, 1);
    }
    let text = text.replace("../sim/", &format!("{}/sim/", root.display()));
    let s = tmp.path().join("bracket_by_the_wall.yaml");
    std::fs::write(&s, text).unwrap();
    let r = run_trials(tmp.path(), &s, "bracket_by_the_wall");
    for t in r["trials"].as_array().unwrap() {
        assert_eq!(t["outcome"], "pass", "{t}");
        assert!(
            t["collisions"].as_array().unwrap().is_empty(),
            "touched the cell: {t}"
        );
    }
}
