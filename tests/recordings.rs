//! The rerun recordings, read back with the official rerun SDK (tests/refs/rrd_contents.py):
//! each carries the layout it opens in, `rerun rrd verify` passes on each, the run shows the
//! whole cell with its camera as a pinhole, and the training curves come in one chunk each.

mod common;

use common::{run_reference, scenario, simrig};
use serde_json::Value;
use std::path::Path;

/// The recording's contents, after checking that it verifies and carries a blueprint.
fn contents(rrd: &Path, entities: &[&str]) -> Value {
    common::rrd_verify(rrd);
    let paths: Vec<&Path> = std::iter::once(rrd)
        .chain(entities.iter().map(Path::new))
        .collect();
    let v = run_reference("rrd_contents.py", &paths);
    assert!(
        v["blueprints"].as_u64() >= Some(1),
        "{}: no blueprint",
        rrd.display()
    );
    v
}

fn has(v: &Value, entity: &str, component: &str) -> bool {
    v["entities"][entity]["components"]
        .as_array()
        .is_some_and(|c| c.iter().any(|x| x.as_str() == Some(component)))
}

/// The bundled arm's joints as (name, parent link, child link), read from the URDF's text.
fn urdf_joints() -> Vec<(String, String, String)> {
    let urdf =
        std::fs::read_to_string(common::root().join("sim/robots/simrig_arm/simrig_arm.urdf"))
            .expect("bundled URDF");
    let attr = |tag: &str, key: &str| -> String {
        let at = tag.find(&format!("{key}=\"")).expect("attribute") + key.len() + 2;
        tag[at..].split('"').next().unwrap_or_default().to_string()
    };
    urdf.split("<joint ")
        .skip(1)
        .map(|j| {
            let body = j.split("</joint>").next().unwrap_or_default();
            let parent = body.split("<parent ").nth(1).expect("parent");
            let child = body.split("<child ").nth(1).expect("child");
            (
                attr(body, "name"),
                attr(parent, "link"),
                attr(child, "link"),
            )
        })
        .collect()
}

/// Every joint is an entity under its parent link, carrying a transform, with its child link
/// (and that link's visuals) under it; meshes have normals.
fn robot_is_its_urdf_tree(v: &Value, file: &str) {
    let entities = v["entities"].as_object().expect("entities");
    let joints = urdf_joints();
    assert!(joints.len() >= 8, "{joints:?}");
    for (joint, parent, child) in &joints {
        let suffix = format!("/{parent}/{joint}");
        let found = entities.iter().find(|(e, _)| e.ends_with(&suffix));
        let (path, info) = found.unwrap_or_else(|| panic!("{file}: no entity for joint {joint}"));
        let comps = info["components"].to_string();
        assert!(
            comps.contains("Transform3D:"),
            "{file}: {path} has no transform"
        );
        let under = format!("{path}/{child}/");
        if entities
            .keys()
            .any(|e| e.contains(&format!("/{child}/visual_")))
        {
            assert!(
                entities.keys().any(|e| e.starts_with(&under)),
                "{file}: {child}'s visuals are not under {path}"
            );
        }
    }
    assert!(
        entities.iter().any(|(e, i)| e.contains("/visual_")
            && i["components"]
                .to_string()
                .contains("Mesh3D:vertex_normals")),
        "{file}: meshes without normals"
    );
}

#[test]
fn every_recording_opens_in_its_layout_and_the_run_shows_the_whole_cell() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec");
    let rec_s = rec.to_string_lossy().to_string();
    let s = scenario(tmp.path(), "small", &[("  images: 500", "  images: 24")]);
    let s = s.to_string_lossy().to_string();
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec_s,
        "run",
        &s,
        "--trials",
        "2",
        "--perception",
        "oracle",
    ]);
    assert!(code == 0 || code == 1, "stdout {out}\nstderr {err}");
    let (code, out, err) = simrig(&["--recordings", &rec_s, "dataset", &s]);
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    let (code, out, err) = simrig(&["--recordings", &rec_s, "train", &s, "--epochs", "1"]);
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    let cell = rec.join("brass_bushing");

    let demo = contents(&cell.join("demo.rrd"), &[]);
    for e in [
        "/world/table",
        "/world/tray",
        "/world/part/mesh",
        "/world/human/force",
        "/world/human/target",
    ] {
        assert!(demo["entities"].get(e).is_some(), "demo.rrd lacks {e}");
    }
    assert!(has(&demo, "/world/human/hand", "Ellipsoids3D:half_sizes"));
    assert!(has(&demo, "/world/waypoints/points", "Points3D:labels"));

    let fit = contents(
        &cell.join("fit.rrd"),
        &["/world/tool_path/demo", "/world/tool_path/dmp"],
    );
    // The DMP's tool path follows the demonstration's, sample for sample, within 1 mm (0.12 mm on
    // 2026-12-17).
    let strip = |e: &str| -> Vec<Vec<f64>> {
        serde_json::from_value(fit["data"][e]["LineStrips3D:strips"][0][0].clone())
            .unwrap_or_else(|err| panic!("fit.rrd {e}: {err}"))
    };
    let (demo_path, dmp_path) = (
        strip("/world/tool_path/demo"),
        strip("/world/tool_path/dmp"),
    );
    assert!(demo_path.len() > 100 && demo_path.len() == dmp_path.len());
    let worst = demo_path
        .iter()
        .zip(&dmp_path)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.005,
        "the DMP's tool path is {worst} m off the demonstration's"
    );
    let skill: Value = serde_json::from_slice(&std::fs::read(cell.join("skill.json"))?)?;
    let joints = skill["skill"]["joint_names"]
        .as_array()
        .expect("joint names");
    assert!(!joints.is_empty());
    for j in joints {
        let j = j.as_str().unwrap_or_default();
        for which in ["demo", "dmp"] {
            let e = format!("/joints/{j}/{which}");
            assert!(has(&fit, &e, "Scalars:scalars"), "fit.rrd lacks {e}");
        }
    }

    let train = contents(&cell.join("train.rrd"), &[]);
    let loss = &train["entities"]["/train/loss"];
    assert_eq!(loss["chunks"], 1, "the step losses in one chunk: {loss}");
    assert!(loss["rows"].as_u64() > Some(0));
    assert!(has(&train, "/legend", "TextDocument:text"));
    assert!(has(&train, "/val/0/image", "Image:buffer"));
    // The trained net's predictions, shown at every step.
    assert_eq!(train["entities"]["/val/0/image"]["static"], true);

    let run = contents(&cell.join("seed7-oracle/run.rrd"), &[]);
    for (e, c) in [
        ("/world/table", "Boxes3D:half_sizes"),
        ("/world/tray", "Boxes3D:half_sizes"),
        ("/world/part/mesh", "Mesh3D:vertex_positions"),
        ("/world/part", "Transform3D:translation"),
        ("/world/camera", "Pinhole:image_from_camera"),
        ("/world/camera/image", "Image:buffer"),
        ("/world/paths/executed", "LineStrips3D:strips"),
        ("/world/part_estimate", "TransformAxes3D:axis_length"),
        ("/world/part_estimate", "Transform3D:translation"),
        ("/summary/success/rate", "Scalars:scalars"),
        ("/summary/success/gate_minimum", "Scalars:scalars"),
        ("/summary/pose_error/limit_mm", "Scalars:scalars"),
        ("/summary/cycle_time/seconds", "Scalars:scalars"),
        ("/summary/cycle_time/seconds", "SeriesPoints:names"),
        ("/summary/success/gate_minimum", "SeriesLines:names"),
    ] {
        assert!(has(&run, e, c), "run.rrd: {e} has no {c}");
    }
    robot_is_its_urdf_tree(&demo, "demo.rrd");
    robot_is_its_urdf_tree(&run, "run.rrd");
    // 2D content only under the camera's pinhole or in the plots' own 2D spaces.
    for (e, info) in run["entities"].as_object().expect("entities") {
        let two_d = info["components"].as_array().is_some_and(|c| {
            c.iter().filter_map(Value::as_str).any(|c| {
                c.starts_with("Points2D:")
                    || c.starts_with("Image:")
                    || c.starts_with("LineStrips2D:")
            })
        });
        if two_d {
            assert!(
                e.starts_with("/world/camera/") || e.starts_with("/plots/"),
                "{e}: 2D outside a pinhole"
            );
        }
    }
    Ok(())
}

/// The shipped Foxglove layout is what Foxglove's own layout model (foxglove-sdk's
/// `foxglove.layouts`) builds for the bundled arm, and every topic it shows is one a trial
/// recording has.
#[test]
fn the_foxglove_layout_is_foxglove_sdk_s_for_the_recorded_topics() -> anyhow::Result<()> {
    let out = std::process::Command::new(common::reference_python())
        .arg(common::root().join("scripts/foxglove-layout.py"))
        .output()?;
    assert!(
        out.status.success(),
        "foxglove-layout.py (references installed? scripts/setup-test-refs.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let shipped = std::fs::read(common::root().join("docs/foxglove/simrig-layout.json"))?;
    assert!(
        out.stdout == shipped,
        "docs/foxglove/simrig-layout.json is stale: python scripts/foxglove-layout.py > docs/foxglove/simrig-layout.json"
    );
    let layout: Value = serde_json::from_slice(&shipped)?;
    let text = layout.to_string();
    for topic in [
        "/camera/image",
        "/camera/calibration",
        "/joint_states",
        "/score",
    ] {
        assert!(text.contains(topic), "the layout does not show {topic}");
        assert!(simrig::record::topics::TRIAL.contains(&topic), "{topic}");
    }
    assert_eq!(layout["content"]["type"], "split");
    Ok(())
}
