//! `simrig gap`: the net on other datasets beside its own held-out split, per camera elevation,
//! each figure's gap to the held-out one; a dataset whose labels are 5 cm off scores nothing
//! and its gap is the whole held-out figure; labels turned about the part's axis score the same;
//! a path tracer's dataset gets its side-by-side picture.

mod common;

use simrig::dataset::pvnet::{npy_f64, read_pose_npy};
use simrig::pose::data::PoseDataset;
use simrig::pose::infer::DatasetRef;
use simrig::pose::train::{TrainConfig, save_model, train};
use std::path::Path;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        match e.file_type().unwrap().is_dir() {
            true => copy_dir(&e.path(), &target),
            false => drop(std::fs::copy(e.path(), target).unwrap()),
        }
    }
}

#[test]
fn the_gap_check_scores_other_datasets_beside_the_held_out_split() {
    let tmp = tempfile::tempdir().unwrap();
    let s = common::default_scenario();
    let ds_dir = tmp.path().join("ds");
    let opts = simrig::stages::DatasetOptions {
        images: Some(24),
        out: Some(ds_dir.clone()),
        format: None,
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: None,
    };
    simrig::stages::dataset(&s, &opts).unwrap();
    let ds = PoseDataset::load(&ds_dir, None, &|_, _| {}).unwrap();
    let cfg = TrainConfig {
        epochs: 2,
        val_fraction: 0.25,
        val_every: 0,
        val_images: 6,
        seed: 3,
        ..TrainConfig::default()
    };
    let reference = DatasetRef {
        dir: ds_dir.clone(),
        manifest_sha256: String::new(),
    };
    let trained = train(
        &ds,
        &cfg,
        reference,
        "h".into(),
        Default::default(),
        &mut (),
        None,
    )
    .unwrap();
    let model = tmp.path().join("model");
    save_model(&trained.estimator, &model).unwrap();
    // The same images with every label moved 5 cm: nothing is within 10 % of the diameter.
    let off = tmp.path().join("labels_off");
    copy_dir(&ds_dir, &off);
    for i in 0..24 {
        let p = off.join(format!("pose/pose{i}.npy"));
        let pose = read_pose_npy(&p).unwrap();
        let (r, t) = (pose.rotation.to_rotation_matrix(), pose.translation.vector);
        let m: Vec<f64> = (0..3)
            .flat_map(|row| (0..4).map(move |c| (row, c)))
            .map(|(row, c)| if c < 3 { r[(row, c)] } else { t[row] + 0.05 })
            .collect();
        std::fs::write(&p, npy_f64(&[3, 4], &m)).unwrap();
    }
    // The same images with every label turned about the part's axis (another tool's labels
    // need not be canonical about a turned part's symmetry): the same figures, ADD, 2D and
    // the voted keypoints' error too.
    let turned = tmp.path().join("labels_turned");
    copy_dir(&ds_dir, &turned);
    for i in 0..24 {
        let p = turned.join(format!("pose/pose{i}.npy"));
        let turn =
            nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.7 * i as f64);
        let pose =
            read_pose_npy(&p).unwrap() * nalgebra::Isometry3::from_parts(Default::default(), turn);
        std::fs::write(
            &p,
            npy_f64(&[3, 4], &simrig::dataset::pvnet::pose_3x4(&pose)),
        )
        .unwrap();
    }
    let rec = tmp.path().join("rec");
    let scenario = common::root().join("scenarios/brass_bushing.yaml");
    let gap_of = |datasets: &[&Path]| {
        let mut args: Vec<String> = ["--recordings", rec.to_str().unwrap(), "gap"]
            .map(String::from)
            .to_vec();
        args.extend(
            [
                scenario.to_str().unwrap(),
                "--model",
                model.to_str().unwrap(),
            ]
            .map(String::from),
        );
        for d in datasets {
            args.extend(["--dataset".to_string(), d.to_str().unwrap().to_string()]);
        }
        common::simrig(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let gap_on = |dataset: &Path| gap_of(&[dataset]);
    let (code, _, err) = gap_of(&[&ds_dir, &turned]);
    assert_eq!(code, 0, "{err}");
    let dir = rec.join("brass_bushing/gap");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gap.json")).unwrap()).unwrap();
    let all = |ds: &str| {
        let rows = json["rows"].as_array().unwrap();
        rows.iter()
            .find(|r| r["dataset"] == ds && r["group"] == "all")
            .unwrap()["summary"]
            .clone()
    };
    // (The same to rounding: the turned labels are turned back in floating point.)
    for metric in [
        "add_accuracy",
        "add_s_accuracy",
        "proj_2d_accuracy",
        "median_proj_2d_px",
        "median_rotation_deg",
        "median_keypoint_px",
    ] {
        let (a, b) = (
            all("ds")[metric].as_f64(),
            all("labels_turned")[metric].as_f64(),
        );
        assert!(
            (a.unwrap() - b.unwrap()).abs() < 1e-6,
            "{metric}: {a:?} against {b:?}: {json}"
        );
    }
    let (code, stdout, err) = gap_on(&off);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("| held out | all | 6 |"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gap.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    let row = |ds: &str, group: &str| {
        rows.iter()
            .find(|r| r["dataset"] == ds && r["group"] == group)
            .unwrap_or_else(|| panic!("no row {ds} {group}: {json}"))
    };
    let (held, moved) = (row("held out", "all"), row("labels_off", "all"));
    assert_eq!(moved["summary"]["images"], 24);
    assert_eq!(moved["summary"]["add_s_accuracy"], 0.0);
    let want = -100.0 * held["summary"]["add_s_accuracy"].as_f64().unwrap();
    assert!((moved["add_s_gap_pp"].as_f64().unwrap() - want).abs() < 1e-9);
    assert!(held["add_s_gap_pp"].is_null());
    // The gap's 95 % interval holds the point gap; none of 24 placed against most of the
    // held-out split is a gap these counts tell from chance (the interval is below 0). Each
    // rate's interval holds the rate.
    let ci: Vec<f64> = (moved["add_s_gap_ci95_pp"].as_array().unwrap().iter())
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(ci[0] <= want && want <= ci[1], "{ci:?} {want}");
    if want < -50.0 {
        assert!(ci[1] < 0.0, "{ci:?} {want}");
    }
    for r in [held, moved] {
        let (m, ci) = (&r["summary"], &r["summary"]["add_s_ci95"]);
        let rate = m["add_s_accuracy"].as_f64().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(0.0 <= lo && lo <= rate && rate <= hi && hi <= 1.0, "{r}");
    }
    // The elevation bins split the images: their counts add up to all of them.
    let binned: u64 = (rows.iter())
        .filter(|r| r["dataset"] == "labels_off" && r["group"] != "all")
        .map(|r| r["summary"]["images"].as_u64().unwrap())
        .sum();
    assert_eq!(binned, 24);
    assert!(image::open(dir.join("gap.png")).is_ok());
    assert!(
        std::fs::read_to_string(dir.join("gap.md"))
            .unwrap()
            .contains("| labels_off | all | 24 |")
    );
    // A path tracer's frames that carry their scenes: simrig's drawing of each beside it.
    let cycles = common::root().join("tests/golden/cycles_white");
    let (code, stdout, err) = gap_on(&cycles);
    assert_eq!(code, 0, "{err}");
    let side = dir.join("side_by_side_cycles_white.png");
    assert!(stdout.contains(side.to_str().unwrap()), "{stdout}");
    let sheet = image::open(&side).unwrap().to_rgb8();
    assert_eq!(sheet.dimensions(), (640, 480), "two pairs at half size");
    // Its right half is simrig's picture, not a copy of the path tracer's.
    let half = |x0: u32| (0..240).flat_map(move |y| (0..320).map(move |x| (x0 + x, y)));
    let differ = half(0)
        .zip(half(320))
        .filter(|(a, b)| sheet.get_pixel(a.0, a.1) != sheet.get_pixel(b.0, b.1))
        .count();
    assert!(differ > 1000, "{differ} pixels differ");
    // A scene file simrig cannot draw: one line naming it, nothing half-written in its place.
    let broken = tmp.path().join("cycles_broken");
    copy_dir(&cycles, &broken);
    let scene = broken.join("scene/1.json");
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, text.replace("\"AgX\"", "\"Filmic\"")).unwrap();
    std::fs::remove_file(dir.join("gap.json")).unwrap();
    let (code, _, err) = gap_on(&broken);
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!((code, errors.len()), (2, 1), "{err}");
    assert!(
        errors[0].contains(scene.to_str().unwrap())
            && errors[0].contains("expected AgX or Standard"),
        "{err}"
    );
    assert!(!dir.join("side_by_side_cycles_broken.png").exists());
    assert!(
        !dir.join("gap.json").exists(),
        "no table for a check that failed"
    );
    // `simrig eval`: the held-out split to eval.json beside the model; another dataset to
    // eval/<its name>.json, leaving the held-out figures in place.
    let eval_on = |dataset: Option<&Path>| {
        let mut args = vec![
            "eval".to_string(),
            scenario.to_str().unwrap().to_string(),
            "--model".into(),
            model.to_str().unwrap().into(),
        ];
        if let Some(d) = dataset {
            args.extend([
                "--dataset".into(),
                d.to_str().unwrap().into(),
                "--all-images".into(),
            ]);
        }
        common::simrig(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (code, _, err) = eval_on(None);
    assert_eq!(code, 0, "{err}");
    let held_out = std::fs::read_to_string(tmp.path().join("eval.json")).unwrap();
    let (code, stdout, err) = eval_on(Some(&turned));
    assert_eq!(code, 0, "{err}");
    let other = tmp.path().join("eval/labels_turned.json");
    assert!(stdout.contains(other.to_str().unwrap()), "{stdout}");
    let other: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&other).unwrap()).unwrap();
    assert_eq!(other["summary"]["images"], 24);
    assert_eq!(other["not_in_view"], serde_json::json!([]));
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("eval.json")).unwrap(),
        held_out
    );
    // An image whose mask shows none of the part (a box between it and the camera) is not
    // scored: it is named instead, and the other 23 are scored as before.
    let hidden = tmp.path().join("part_hidden");
    copy_dir(&turned, &hidden);
    let (w, h) = image::image_dimensions(hidden.join("mask/5.png")).unwrap();
    image::GrayImage::new(w, h)
        .save(hidden.join("mask/5.png"))
        .unwrap();
    let (code, _, err) = eval_on(Some(&hidden));
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("[5]"), "{err}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("eval/part_hidden.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["summary"]["images"], 23);
    assert_eq!(json["not_in_view"], serde_json::json!([5]));
    let scored: Vec<u64> = (json["images"].as_array().unwrap().iter())
        .map(|i| i["index"].as_u64().unwrap())
        .collect();
    assert_eq!(scored, (0..24).filter(|&i| i != 5).collect::<Vec<u64>>());
    // A net trained with datasets mixed in: scoring one of them (the same folder, or the same
    // images copied elsewhere) is named as trained on, in a warning and in the outputs.
    let original = std::fs::read_to_string(model.join("model.json")).unwrap();
    let mut info: serde_json::Value = serde_json::from_str(&original).unwrap();
    info["mixed_in"] = serde_json::json!([
        {"dir": off, "manifest_sha256": simrig::artefact::dataset_content_sha(&off)},
        {"dir": "/gone", "manifest_sha256": simrig::artefact::dataset_content_sha(&hidden)},
    ]);
    std::fs::write(model.join("model.json"), info.to_string()).unwrap();
    let copied = tmp.path().join("hidden_copy");
    copy_dir(&hidden, &copied);
    let (code, stdout, err) = gap_of(&[&off, &copied, &turned]);
    assert_eq!(code, 0, "{err}");
    for (name, trained) in [
        ("labels_off", true),
        ("hidden_copy", true),
        ("labels_turned", false),
    ] {
        let named = stdout.contains(&format!("| {name} (trained on) | all |"));
        assert_eq!(named, trained, "{name}: {stdout}");
        assert_eq!(
            err.contains(&format!("{name}: this net was trained on")),
            trained,
            "{err}"
        );
    }
    let (code, _, err) = eval_on(Some(&off));
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("eval/labels_off.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["mixed_into_training"], true);
    std::fs::write(model.join("model.json"), original).unwrap();
    // Without a dataset: clap's one line; a folder that is not a dataset: one line naming it.
    let (code, _, err) = common::simrig(&["gap", scenario.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = gap_on(&rec);
    assert_eq!((code, err.trim().lines().count()), (2, 1), "{err}");
    assert!(err.contains(rec.to_str().unwrap()), "{err}");
    // A model whose own dataset lost images its held-out split names: one line saying so.
    let small = tmp.path().join("small");
    copy_dir(&ds_dir, &small);
    for i in 1..24 {
        for f in [
            format!("rgb/{i}.jpg"),
            format!("mask/{i}.png"),
            format!("pose/pose{i}.npy"),
        ] {
            std::fs::remove_file(small.join(f)).unwrap();
        }
    }
    let json = std::fs::read_to_string(model.join("model.json")).unwrap();
    let moved = json.replace(ds_dir.to_str().unwrap(), small.to_str().unwrap());
    assert_ne!(json, moved, "model.json names its dataset");
    std::fs::write(model.join("model.json"), moved).unwrap();
    let (code, _, err) = gap_on(&off);
    assert_eq!((code, err.trim().lines().count()), (2, 1), "{err}");
    assert!(
        err.contains("is this the dataset it was trained on"),
        "{err}"
    );
}
