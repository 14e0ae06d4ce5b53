//! Bad input: every malformed scenario, URDF, mesh or part file under tests/bad/ gives one
//! line on stderr that names the file and the key or line, exit code 2, and no panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn simrig(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_simrig"))
        .args(args)
        .output()
        .expect("run simrig");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `simrig teach` on a scenario and checks the one-line error.
fn expect_error(scenario: &Path, names: &str, mentions: &[&str]) {
    let rec = tempfile::tempdir().expect("tempdir");
    let scenario_s = scenario.to_string_lossy().into_owned();
    let rec_s = rec.path().to_string_lossy().into_owned();
    let (code, stdout, stderr) =
        simrig(&["teach", &scenario_s, "--no-rrd", "--recordings", &rec_s]);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        code,
        2,
        "{}: exit code {code}, stderr: {stderr}",
        scenario.display()
    );
    assert!(
        !stderr.contains("panicked"),
        "{}: panicked: {stderr}",
        scenario.display()
    );
    assert_eq!(
        lines.len(),
        1,
        "{}: expected one line, got: {stderr}",
        scenario.display()
    );
    let line = lines[0];
    assert!(line.starts_with("error: "), "{line}");
    assert!(
        line.contains(names),
        "{}: the error should name {names:?}: {line}",
        scenario.display()
    );
    for m in mentions {
        assert!(
            line.contains(m),
            "{}: the error should mention {m:?}: {line}",
            scenario.display()
        );
    }
    assert!(stdout.is_empty(), "nothing on stdout: {stdout}");
    assert_eq!(
        std::fs::read_dir(rec.path()).expect("read").count(),
        0,
        "no output left behind"
    );
}

fn bad(name: &str) -> PathBuf {
    common::root().join("tests/bad").join(name)
}

#[test]
fn malformed_scenarios_give_one_clear_line() {
    let cases: &[(&str, &[&str])] = &[
        ("unknown_key.yaml", &[":5:1:", "unknown field `colour`"]),
        ("wrong_type.yaml", &[":4:7:", "invalid u64"]),
        ("negative_dt.yaml", &[":7:", "-0.001", "time step"]),
        ("empty.yaml", &["empty"]),
        ("binary_garbage.yaml", &["not UTF-8"]),
        ("missing_robot.yaml", &["missing field `robot`"]),
        ("bad_enum.yaml", &[":26:", "magic", "`exact` or `model`"]),
        ("unclosed_bracket.yaml", &[":9:"]),
        ("bad_indentation.yaml", &[":16:"]),
        ("zero_rate.yaml", &[":33:", "> 0"]),
        ("no_waypoints.yaml", &["teaching.waypoints", "at least one"]),
        ("bad_name.yaml", &["name", "recordings folder"]),
        (
            "home_wrong_length.yaml",
            &["robot.home", "5 values for 6 arm joints"],
        ),
        (
            "unknown_gripper_joint.yaml",
            &["robot.gripper.joints", "thumb_joint"],
        ),
        (
            "missing_urdf.yaml",
            &["robot.urdf", "no_such_robot.urdf", "No such file"],
        ),
    ];
    for (file, mentions) in cases {
        expect_error(&bad(file), file, mentions);
    }
}

/// A copy of the default scenario whose robot (or part) is a bad file from tests/bad/.
fn scenario_with(dir: &Path, key: &str, value: &Path) -> PathBuf {
    let text =
        std::fs::read_to_string(common::root().join("scenarios/brass_bushing.yaml")).expect("read");
    let root = common::root();
    let text = text.replace("../sim/", &format!("{}/sim/", root.display()));
    let text = match key {
        "urdf" => text.replace(
            &format!("{}/sim/robots/simrig_arm/simrig_arm.urdf", root.display()),
            &value.to_string_lossy(),
        ),
        _ => text.replace(
            &format!("{}/sim/parts/brass_bushing/part.yaml", root.display()),
            &value.to_string_lossy(),
        ),
    };
    let path = dir.join(format!(
        "with_{}.yaml",
        value.file_stem().and_then(|s| s.to_str()).unwrap_or("x")
    ));
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn malformed_urdfs_meshes_and_parts_give_one_clear_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "urdf",
            "urdf_unknown_parent.urdf",
            &["joint \"j1\"", "parent link \"basee\" does not exist"],
        ),
        ("urdf", "urdf_cycle.urdf", &["cycle"]),
        (
            "urdf",
            "urdf_negative_mass.urdf",
            &["link \"arm\"", "mass -2.5"],
        ),
        (
            "urdf",
            "urdf_missing_mesh.urdf",
            &["link \"arm\"", "missing.stl", "not found"],
        ),
        (
            "urdf",
            "urdf_broken_mesh.urdf",
            &["link \"arm\"", "broken.stl"],
        ),
        (
            "urdf",
            "urdf_duplicate_joint.urdf",
            &["joint \"j1\"", "defined twice"],
        ),
        ("urdf", "urdf_not_xml.urdf", &["not a valid URDF"]),
        ("part", "parts/negative_density.yaml", &["density", "-8470"]),
        (
            "part",
            "parts/missing_mesh.yaml",
            &["nowhere.stl", "not found"],
        ),
    ];
    for (key, file, mentions) in cases {
        let s = scenario_with(dir.path(), key, &bad(file));
        let name = Path::new(file)
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or(file);
        expect_error(&s, name, mentions);
        // The scenario key that led to the file is named too.
        let key_name = if *key == "urdf" {
            "robot.urdf"
        } else {
            "part.model"
        };
        expect_error(&s, key_name, &[]);
    }
}

#[test]
fn schema_is_valid_json_and_describes_the_scenario() -> anyhow::Result<()> {
    let (code, stdout, _) = simrig(&["schema"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout)?;
    let props = v["properties"].as_object().expect("properties");
    for key in [
        "name",
        "seed",
        "cell",
        "robot",
        "part",
        "camera",
        "teaching",
        "skill",
        "dataset",
        "training",
        "trials",
        "pass_criteria",
    ] {
        assert!(props.contains_key(key), "schema lacks {key}");
    }
    assert!(
        v["required"]
            .as_array()
            .is_some_and(|r| r.iter().any(|k| k == "robot"))
    );
    Ok(())
}

#[test]
fn help_shows_examples() {
    let (code, stdout, _) = simrig(&["--help"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("Examples:") && stdout.contains("simrig teach scenarios/"));
}
