//! Bad input: every malformed scenario, URDF, mesh or part file under tests/bad/ gives one
//! line on stderr that names the file and the key or line, exit code 2, and no panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::simrig;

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
    assert!(
        files_under(rec.path()).is_empty(),
        "no output left behind: {:?}",
        files_under(rec.path())
    );
}

/// Every file under `dir` but the advisory lock files (which hold nothing and must stay: a
/// lock file removed while another process waits on it would let a third one in).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else if !p.to_string_lossy().ends_with(".lock") {
            out.push(p);
        }
    }
    out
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
        (
            "old_scaling_name.yaml",
            &[
                ":48:12:",
                "demo_amplitude",
                "`travel`, `goal_distance`, `none`",
            ],
        ),
        ("unclosed_bracket.yaml", &[":9:"]),
        ("bad_indentation.yaml", &[":16:"]),
        (
            "zero_rate.yaml",
            &[":33:", "invalid value 0", "(0, 1e5] Hz"],
        ),
        ("no_waypoints.yaml", &["teaching.waypoints", "at least one"]),
        (
            "no_gate_criterion.yaml",
            &["pass_criteria", "no criterion", "success_rate"],
        ),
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
            "parts/in_mm.yaml",
            &["bushing_mm.stl", "m across", "set `units: mm`"],
        ),
        (
            "part",
            "parts/open_mesh.yaml",
            &["open.stl", "not a closed"],
        ),
        (
            "part",
            "parts/grasp_from_below.yaml",
            &["grasp_frames[0].rpy", "point down"],
        ),
        ("part", "parts/zero_scale.yaml", &["scale", "(0, 1e6]"]),
        (
            "part",
            "parts/unknown_origin.yaml",
            &["origin", "\"centre\"", "bottom_center"],
        ),
        (
            "part",
            "parts/nan_origin.yaml",
            &["nan_origin.yaml:3", "non-finite"],
        ),
        (
            "part",
            "parts/huge_segments.yaml",
            &["collision[0]", "segments 4000000000", "3 to 256"],
        ),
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

/// The 1-based line of the first line of `file` that contains `needle`.
fn line_of(file: &Path, needle: &str) -> usize {
    std::fs::read_to_string(file)
        .expect("read")
        .lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("{needle:?} not in {}", file.display()))
}

#[test]
fn out_of_range_nan_and_unsafe_values_are_refused_at_their_line() {
    // (file, the text on the bad line, what the error mentions)
    let cases: &[(&str, &str, &[&str])] = &[
        ("nan_camera_pose.yaml", ".nan", &["NaN", "finite"]),
        ("nan_base_pose.yaml", ".nan", &["NaN", "finite"]),
        ("nan_part_offset.yaml", ".nan", &["NaN", "finite"]),
        ("huge_offset_range.yaml", "1e308", &["1e308", "distance"]),
        ("huge_fx.yaml", "1e308", &["1e308", "focal length"]),
        ("huge_hand_stiffness.yaml", "1e308", &["1e308", "gain"]),
        ("huge_duration.yaml", "1e308", &["1e308", "duration"]),
        ("huge_settle_time.yaml", "1e308", &["1e308", "duration"]),
        ("huge_gravity.yaml", "1e308", &["-1e308", "finite"]),
        (
            "huge_solver_iterations.yaml",
            "4294967295",
            &["4294967295", "[1, 100]"],
        ),
        (
            "huge_basis_functions.yaml",
            "100000000",
            &["100000000", "[2, 1000]"],
        ),
        (
            "huge_images.yaml",
            "1000000000000",
            &["1000000000000", "[1, 1000000]"],
        ),
        (
            "zero_trials.yaml",
            "count: 0",
            &["invalid value 0", "[1, 1000000]"],
        ),
        ("zero_batch.yaml", "batch: 0", &["[1, 1024]"]),
        (
            "too_many_hypotheses.yaml",
            "pose_hypotheses: 46",
            &["invalid value 46", "[0, 45]"],
        ),
        ("zero_keypoints.yaml", "keypoints: 0", &["[4, 64]"]),
        ("zero_base_channels.yaml", "base_channels: 0", &["[4, 256]"]),
        ("val_fraction_one.yaml", "val_fraction", &["1", "[0, 0.9]"]),
        ("low_confidence.yaml", "confidence: 0.0", &["(0.5, 1)"]),
    ];
    for (file, needle, mentions) in cases {
        let path = bad(file);
        let line = format!(":{}:", line_of(&path, needle));
        let mut all: Vec<&str> = mentions.to_vec();
        all.push(&line);
        expect_error(&path, file, &all);
    }
    // Rules across fields name the key instead of a line.
    expect_error(
        &bad("odd_input_size.yaml"),
        "training.input_size",
        &["36", "multiple of 8"],
    );
    // A name is one safe path component: never the recordings root or its parent.
    for file in ["name_dotdot.yaml", "name_dot.yaml", "name_slash.yaml"] {
        expect_error(&bad(file), "name", &["recordings folder"]);
    }
}

#[test]
fn devices_fifos_and_folders_are_refused_without_reading_them() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fifo = dir.path().join("scenario.yaml");
    let made = Command::new("mkfifo").arg(&fifo).status();
    let mut inputs = vec![dir.path().to_path_buf()];
    if made.is_ok_and(|s| s.success()) {
        inputs.push(fifo);
    }
    if Path::new("/dev/zero").exists() {
        inputs.push(PathBuf::from("/dev/zero"));
    }
    for input in inputs {
        let start = std::time::Instant::now();
        let (code, _, err) = simrig(&["teach", &input.to_string_lossy(), "--no-rrd"]);
        assert_eq!(code, 2, "{}: {err}", input.display());
        assert!(
            err.contains("regular file") || err.contains("a folder"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            start.elapsed().as_secs() < 20,
            "{} took too long",
            input.display()
        );
    }
    // The same for a report given to merge.
    let (code, _, err) = simrig(&["merge", "/dev/zero"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("regular file"),
        "{err}"
    );
}

#[test]
fn deeply_nested_urdfs_and_lying_mesh_counts_are_errors_not_crashes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let urdf = dir.path().join("deep.urdf");
    std::fs::write(
        &urdf,
        format!(
            "<?xml version=\"1.0\"?>\n<robot name=\"deep\">\n{}{}\n</robot>\n",
            "<a>".repeat(100_000),
            "</a>".repeat(100_000)
        ),
    )
    .expect("write");
    let s = scenario_with(dir.path(), "urdf", &urdf);
    expect_error(&s, "deep.urdf", &["nest more than 64"]);
    let s = scenario_with(dir.path(), "part", &bad("parts/stl_count_lie.yaml"));
    expect_error(
        &s,
        "stl_count_lie.stl",
        &["declares 4000000000 triangles", "hold 0"],
    );
    for (file, mention) in [
        ("ply_huge_face_list.ply", "expected 0 to 256"),
        (
            "ply_face_count_overflow.ply",
            "declares 10000000000000 `face` elements",
        ),
    ] {
        let e = simrig::dataset::pvnet::read_ply(&bad(file))
            .map(|_| ())
            .expect_err(file)
            .to_string();
        assert!(e.contains(file) && e.contains(mention), "{e}");
    }
}

#[test]
fn command_line_mistakes_are_one_line() {
    let scenario = common::root().join("scenarios/brass_bushing.yaml");
    let s = scenario.to_string_lossy();
    for (args, mention) in [
        (vec!["run", &*s, "--trials", "-1"], "-1"),
        (vec!["run", &*s, "--trials", "0"], "[1, 1000000]"),
        (
            vec!["run", &*s, "--trials", "18446744073709551615"],
            "[1, 1000000]",
        ),
        (vec!["run", &*s, "--shard", "-1/2"], "-1"),
        (vec!["run", &*s, "--perception", "foo"], "foo"),
        (vec!["dataset", &*s, "--images", "0"], "--images"),
        (vec!["train", &*s, "--epochs", "0"], "--epochs"),
    ] {
        let (code, stdout, err) = simrig(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(mention),
            "{args:?}: {err}"
        );
        assert!(stdout.is_empty());
    }
}

#[test]
fn a_dataset_to_mix_in_that_is_not_there_is_named_before_any_loading() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = common::scenario(
        dir.path(),
        "mix",
        &[(
            "    - ../sim/parts/brass_bushing/pathtraced/white\n",
            "    - frames/nowhere\n",
        )],
    );
    // No dataset exists either: the mix-in folder is checked first.
    let (code, _, err) = common::simrig_on(dir.path(), "train", &scenario, &[]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("training.mix_in")
            && err.contains("frames/nowhere")
            && err.contains("mix.yaml"),
        "{err}"
    );
}
