//! Synthetic datasets: every label agrees with its mask, files follow clean-pvnet's layout,
//! labels are canonical about the symmetry axis, runs are deterministic, bad input is clear.

mod common;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use simrig::assets::PartModel;
use simrig::camera::Intrinsics;
use simrig::dataset::geometry::{iou, near_mask, project_vertices, silhouette};
use simrig::stages::{DatasetOptions, dataset};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The default scenario on the paper's white background (no occluding distractors).
/// The default scenario on the white background, without its camera blur (the tests that want
/// a blur set their own).
fn white_text() -> String {
    let text = common::default_text_with("  background: table", "  background: white")
        .replace("../sim/", &format!("{}/sim/", common::root().display()));
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("blur_px:"))
        .collect();
    lines.join("\n") + "\n"
}

fn generate(dir: &Path, images: usize) -> anyhow::Result<std::path::PathBuf> {
    let opts = DatasetOptions {
        images: Some(images),
        format: None,
        out: Some(dir.join("ds")),
        recordings_root: dir.to_path_buf(),
        progress: false,
        interrupt: None,
    };
    let scenario = common::scenario_from_text(dir, "white.yaml", &white_text())?;
    Ok(dataset(&scenario, &opts)?.dir)
}

fn read_k(dir: &Path) -> anyhow::Result<Intrinsics> {
    let text = std::fs::read_to_string(dir.join("camera.txt"))?;
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse())
        .collect::<Result<_, _>>()?;
    assert_eq!(v.len(), 9, "camera.txt is 3x3");
    let mask = image::open(dir.join("mask/0.png"))?;
    Intrinsics::new(v[0], v[4], v[2], v[5], mask.width(), mask.height()).map_err(anyhow::Error::msg)
}

fn read_pose(path: &Path) -> anyhow::Result<Isometry3<f64>> {
    let bytes = std::fs::read(path)?;
    let npy = npyz::NpyFile::new(&bytes[..])?;
    assert_eq!(npy.shape(), &[3, 4], "{}", path.display());
    assert_eq!(npy.dtype(), npyz::DType::Plain("<f8".parse()?));
    let v: Vec<f64> = npy.into_vec()?;
    let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Ok(Isometry3::from_parts(
        Translation3::new(v[3], v[7], v[11]),
        rot,
    ))
}

#[test]
fn every_label_projects_into_its_mask() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let dir = generate(tmp.path(), 12)?;
    let part = PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    let k = read_k(&dir)?;
    for i in 0..12 {
        let pose = read_pose(&dir.join(format!("pose/pose{i}.npy")))?;
        let mask_img = image::open(dir.join(format!("mask/{i}.png")))?.to_luma8();
        let mask: Vec<bool> = mask_img.pixels().map(|p| p.0[0] > 127).collect();
        let (w, h) = (k.width as usize, k.height as usize);
        let proj = project_vertices(&part.mesh, &pose, &k);
        let total = proj.iter().flatten().count();
        let inside = proj
            .iter()
            .flatten()
            .filter(|(u, v)| near_mask(&mask, w, h, *u, *v, 1.0))
            .count();
        assert!(
            inside as f64 >= 0.99 * total as f64,
            "image {i}: {inside}/{total} vertices inside the mask"
        );
        let score = iou(&mask, &silhouette(&part.mesh, &pose, &k));
        assert!(score >= 0.95, "image {i}: mask IoU {score}");
        let rgb = image::open(dir.join(format!("rgb/{i}.jpg")))?;
        assert_eq!((rgb.width(), rgb.height()), (k.width, k.height));
        // Canonical about the symmetry axis: the camera sits at azimuth 0 of the part frame.
        let c = pose.inverse().translation.vector;
        assert!(
            c.y.abs() < 1e-9 && c.x > 0.0,
            "image {i}: camera at {c:?} in the part frame"
        );
    }
    for f in ["camera.txt", "model.ply", "diameter.txt", "manifest.json"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let d: f64 = std::fs::read_to_string(dir.join("diameter.txt"))?
        .trim()
        .parse()?;
    // Farthest pair: the chamfered bottom rim (r 10.2 mm, z 0) and the far side of the chamfered
    // top edge (r 7.2 mm, z 34 mm).
    let expect = ((0.0102f64 + 0.0072).powi(2) + 0.034f64.powi(2)).sqrt();
    assert!((d - expect).abs() < 2e-4, "diameter {d}, expected {expect}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json"))?)?;
    assert_eq!(
        manifest["scenario_hash"],
        simrig::scenario::Scenario::load(tmp.path().join("white.yaml"))?.hash
    );
    assert!(
        manifest["inputs_hash"]
            .as_str()
            .is_some_and(|h| h.len() == 64)
    );
    assert!(manifest["adapter"].as_str().is_some_and(|a| !a.is_empty()));
    Ok(())
}

#[test]
fn the_brass_part_renders_as_a_metal() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let dir = generate(tmp.path(), 4)?;
    for i in 0..4 {
        let rgb = image::open(dir.join(format!("rgb/{i}.jpg")))?.to_rgb8();
        let mask = image::open(dir.join(format!("mask/{i}.png")))?.to_luma8();
        let px: Vec<[f32; 3]> = rgb
            .pixels()
            .zip(mask.pixels())
            .filter(|(_, m)| m.0[0] > 127)
            .map(|(p, _)| p.0.map(|c| c as f32))
            .collect();
        let mean = px
            .iter()
            .fold([0.0f32; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
            .map(|s| s / px.len() as f32);
        // Warm: red over green over blue. On a white sheet under a bright sky polished brass
        // mirrors white and reads pale gold (Blender Cycles draws it at R/B 1.12–1.14 in the
        // same scenes, tests/calibration.rs), so the margin is modest.
        assert!(
            mean[0] > mean[1] && mean[1] > mean[2] && mean[0] > mean[2] * 1.08,
            "image {i}: brass should be gold, mean {mean:?}"
        );
        let lum: Vec<f32> = px
            .iter()
            .map(|p| 0.3 * p[0] + 0.6 * p[1] + 0.1 * p[2])
            .collect();
        let (lo, hi) = (
            lum.iter().cloned().fold(255.0, f32::min),
            lum.iter().cloned().fold(0.0, f32::max),
        );
        // Metal: reflections span from dark to highlights.
        assert!(
            hi - lo > 120.0,
            "image {i}: luminance range {lo}..{hi} is not specular"
        );
    }
    Ok(())
}

#[test]
fn same_seed_same_dataset() -> anyhow::Result<()> {
    let (a, b) = (tempfile::tempdir()?, tempfile::tempdir()?);
    let (da, db) = (generate(a.path(), 3)?, generate(b.path(), 3)?);
    for i in 0..3 {
        for f in [
            format!("pose/pose{i}.npy"),
            format!("mask/{i}.png"),
            format!("rgb/{i}.jpg"),
        ] {
            assert_eq!(
                std::fs::read(da.join(&f))?,
                std::fs::read(db.join(&f))?,
                "{f} differs"
            );
        }
    }
    Ok(())
}

#[test]
fn bad_dataset_input_is_a_clear_error() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    // The output path is a file.
    let file = tmp.path().join("ds");
    std::fs::write(&file, b"not a folder")?;
    let opts = DatasetOptions {
        images: Some(1),
        format: None,
        out: Some(file.clone()),
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: None,
    };
    let err = dataset(&common::default_scenario(), &opts)
        .expect_err("file as output")
        .to_string();
    assert!(err.contains("is a file"), "{err}");
    assert_eq!(
        std::fs::read(&file)?,
        b"not a folder",
        "the file is untouched"
    );
    // An empty elevation range and zero-area intrinsics are rejected when the scenario loads.
    let dir = common::root().join("scenarios");
    for (from, to, expect) in [
        (
            "elevation: [0.2, 1.4]",
            "elevation: [0.8, 0.8]",
            "dataset.elevation",
        ),
        ("  width: 640", "  width: 0", "[1, 8192]"),
    ] {
        let text = common::default_text_with(from, to);
        let err = common::scenario_from_text(&dir, ".test_bad_dataset.yaml", &text)
            .expect_err(expect)
            .to_string();
        assert!(err.contains(expect), "{err}");
    }
    let _ = std::fs::remove_file(dir.join(".test_bad_dataset.yaml"));
    // A background folder that is not there: the key named, no dataset skeleton left behind.
    let text = common::default_text_with(
        "  randomize: true",
        "  randomize: true\n  background_images: no_such_folder",
    );
    let s = common::scenario_from_text(&dir, ".test_no_backgrounds.yaml", &text)?;
    let _ = std::fs::remove_file(dir.join(".test_no_backgrounds.yaml"));
    let out = tmp.path().join("nobg");
    let opts = DatasetOptions {
        images: Some(2),
        format: None,
        out: Some(out.clone()),
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: None,
    };
    let err = dataset(&s, &opts)
        .expect_err("missing backgrounds")
        .to_string();
    assert!(
        err.contains("dataset.background_images") && err.contains("no_such_folder"),
        "{err}"
    );
    let left: Vec<String> = std::fs::read_dir(tmp.path())?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("nobg"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    // Interrupted before the first image: nothing that looks like a dataset is left.
    let out = tmp.path().join("interrupted");
    let opts = DatasetOptions {
        images: Some(5),
        format: None,
        out: Some(out.clone()),
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: Some(Arc::new(AtomicBool::new(true))),
    };
    assert!(dataset(&common::default_scenario(), &opts).is_err());
    let left: Vec<String> = std::fs::read_dir(tmp.path())?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("interrupted"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    let _ = Vector3::<f64>::zeros();
    Ok(())
}

#[test]
fn bop_layout_has_the_toolkit_fields_and_consistent_labels() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    // The table background: textures, distractors and so occlusions.
    let text = common::default_text_with("  background: table", "  background: table");
    let text = text.replace("../sim/", &format!("{}/sim/", common::root().display()));
    let scenario = common::scenario_from_text(tmp.path(), "table.yaml", &text)?;
    let opts = DatasetOptions {
        images: Some(6),
        format: Some(simrig::scenario::DatasetFormat::Bop),
        out: Some(tmp.path().join("bop")),
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: None,
    };
    let dir = dataset(&scenario, &opts)?.dir;
    let scene = dir.join("train_pbr/000000");
    let read = |p: &Path| -> anyhow::Result<serde_json::Value> {
        Ok(serde_json::from_slice(&std::fs::read(p)?)?)
    };
    let (cams, gts, infos) = (
        read(&scene.join("scene_camera.json"))?,
        read(&scene.join("scene_gt.json"))?,
        read(&scene.join("scene_gt_info.json"))?,
    );
    let part = PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    for i in 0..6 {
        let key = i.to_string();
        let cam_k: Vec<f64> = serde_json::from_value(cams[&key]["cam_K"].clone())?;
        assert_eq!(cam_k.len(), 9);
        let k = Intrinsics::new(cam_k[0], cam_k[4], cam_k[2], cam_k[5], 640, 480)
            .map_err(anyhow::Error::msg)?;
        let gt = &gts[&key][0];
        assert_eq!(gt["obj_id"], 1);
        let r: Vec<f64> = serde_json::from_value(gt["cam_R_m2c"].clone())?;
        let t: Vec<f64> = serde_json::from_value(gt["cam_t_m2c"].clone())?;
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(
            &Matrix3::from_row_slice(&r),
        ));
        // mm → m for the check against the metre mesh.
        let pose = Isometry3::from_parts(
            Translation3::new(t[0] / 1000.0, t[1] / 1000.0, t[2] / 1000.0),
            rot,
        );
        let full: Vec<bool> = image::open(scene.join(format!("mask/{i:06}_000000.png")))?
            .to_luma8()
            .pixels()
            .map(|p| p.0[0] > 127)
            .collect();
        let visib: Vec<bool> = image::open(scene.join(format!("mask_visib/{i:06}_000000.png")))?
            .to_luma8()
            .pixels()
            .map(|p| p.0[0] > 127)
            .collect();
        assert!(
            iou(&full, &silhouette(&part.mesh, &pose, &k)) >= 0.95,
            "image {i}: full mask vs cam_R/cam_t"
        );
        assert!(
            visib.iter().zip(&full).all(|(v, f)| !*v || *f),
            "image {i}: the visible mask lies within the full mask"
        );
        let info = &infos[&key][0];
        let frac = info["visib_fract"].as_f64().expect("visib_fract");
        assert!((0.0..=1.0).contains(&frac));
        assert_eq!(
            info["px_count_all"].as_u64(),
            Some(full.iter().filter(|m| **m).count() as u64)
        );
        for f in ["bbox_obj", "bbox_visib", "px_count_valid", "px_count_visib"] {
            assert!(!info[f].is_null(), "scene_gt_info lacks {f}");
        }
        assert!(scene.join(format!("rgb/{i:06}.jpg")).is_file());
    }
    let models = read(&dir.join("models/models_info.json"))?;
    assert!(
        (models["1"]["diameter"].as_f64().expect("diameter") - part.mesh.diameter() * 1000.0).abs()
            < 1e-6
    );
    assert!(dir.join("models/obj_000001.ply").is_file() && dir.join("camera.json").is_file());
    Ok(())
}

#[test]
fn background_images_and_blur_are_applied_and_bad_folders_are_errors() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let bg = tmp.path().join("backgrounds");
    std::fs::create_dir(&bg)?;
    // A saturated blue picture: any blue pixel in the output came from it.
    image::RgbImage::from_pixel(64, 48, image::Rgb([20, 40, 230])).save(bg.join("blue.png"))?;
    let text = white_text().replacen(
        "  randomize: true",
        &format!(
            "  randomize: true\n  blur_px: [1.0, 1.5]\n  background_images: {}",
            bg.display()
        ),
        1,
    );
    let scenario = common::scenario_from_text(tmp.path(), "bg.yaml", &text)?;
    let opts = DatasetOptions {
        images: Some(2),
        format: None,
        out: Some(tmp.path().join("ds")),
        recordings_root: tmp.path().to_path_buf(),
        progress: false,
        interrupt: None,
    };
    let dir = dataset(&scenario, &opts)?.dir;
    let rgb = image::open(dir.join("rgb/0.jpg"))?.to_rgb8();
    let mask = image::open(dir.join("mask/0.png"))?.to_luma8();
    let corner = rgb.get_pixel(5, 5).0;
    assert!(
        corner[2] > 150 && corner[0] < 80,
        "the background image shows behind the part: {corner:?}"
    );
    // Blur softens the part's silhouette: pixels just outside the mask mix in brass.
    let edge_mixed = rgb
        .enumerate_pixels()
        .filter(|(x, y, _)| mask.get_pixel(*x, *y).0[0] == 0)
        .filter(|(_, _, p)| p.0[0] > 80)
        .count();
    assert!(edge_mixed > 10, "blurred edges expected");
    // An empty folder is a clear error.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty)?;
    let text2 = text.replace(&bg.display().to_string(), &empty.display().to_string());
    let scenario = common::scenario_from_text(tmp.path(), "bg2.yaml", &text2)?;
    let err = dataset(&scenario, &opts)
        .expect_err("empty folder")
        .to_string();
    assert!(
        err.contains("no .jpg or .png") && err.contains("empty"),
        "{err}"
    );
    // A file that is not an image names the file.
    std::fs::write(empty.join("garbage.png"), b"not a png")?;
    let err = dataset(&scenario, &opts)
        .expect_err("garbage image")
        .to_string();
    assert!(
        err.contains("garbage.png") && err.contains("not a readable image"),
        "{err}"
    );
    Ok(())
}

#[test]
fn a_missing_or_broken_part_mesh_is_a_clear_error() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let root = common::root();
    // A part whose mesh is a truncated STL, and one whose mesh does not exist.
    let parts = tmp.path().join("parts");
    std::fs::create_dir(&parts)?;
    std::fs::copy(root.join("tests/bad/broken.stl"), parts.join("broken.stl"))?;
    let yaml = std::fs::read_to_string(root.join("tests/bad/parts/missing_mesh.yaml"))?;
    std::fs::write(
        parts.join("broken.yaml"),
        yaml.replace("nowhere.stl", "broken.stl"),
    )?;
    std::fs::write(parts.join("missing.yaml"), &yaml)?;
    for (file, expect) in [("broken.yaml", "broken.stl"), ("missing.yaml", "not found")] {
        let text = common::default_text_with(
            "../sim/parts/brass_bushing/part.yaml",
            &parts.join(file).to_string_lossy(),
        );
        let text = text.replace("../sim/", &format!("{}/sim/", root.display()));
        let scenario = common::scenario_from_text(tmp.path(), "s.yaml", &text)?;
        let opts = DatasetOptions {
            images: Some(1),
            format: None,
            out: Some(tmp.path().join("ds")),
            recordings_root: tmp.path().to_path_buf(),
            progress: false,
            interrupt: None,
        };
        let err = dataset(&scenario, &opts).expect_err(file).to_string();
        assert!(err.contains(expect), "{file}: {err}");
        assert!(!tmp.path().join("ds").exists());
    }
    Ok(())
}
