//! The cell camera's lens (`camera.distortion`, OpenCV plumb-bob): the model agrees with
//! OpenCV's own (`tests/refs/opencv_lens.py`), a pose survives projecting through the lens,
//! undistorting and PnP, and the cell camera's distorted image rectifies back to the pinhole
//! camera's.

mod common;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2};
use simrig::camera::{Distortion, Intrinsics, PixelMap};
use simrig::pose::pnp::{Correspondence, solve_pnp};
use simrig::trial::scene::{CellCamera, PART_ID};

/// A wide-angle lens as a calibration gives it: barrel distortion and a little decentring.
const D: [f64; 5] = [-0.25, 0.08, 0.0008, -0.0006, 0.01];

fn k() -> Intrinsics {
    Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).unwrap()
}

#[test]
fn the_lens_model_is_opencvs() {
    let (d, k) = (Distortion::from_coefficients(D), k());
    let mut points = Vec::new();
    for i in 0..7 {
        for j in 0..5 {
            let z = 0.2 + 0.05 * ((i + j) % 4) as f64;
            let (x, y) = (-0.34 + 0.68 * i as f64 / 6.0, -0.25 + 0.5 * j as f64 / 4.0);
            points.push(Point3::new(x * z, y * z, z));
        }
    }
    let pixels: Vec<[f64; 2]> = (0..60)
        .map(|i| [(i * 53 % 640) as f64 + 0.25, (i * 37 % 480) as f64 + 0.5])
        .collect();
    let samples: Vec<[u32; 2]> = (0..60).map(|i| [i * 47 % 640, i * 29 % 480]).collect();
    let input = serde_json::json!({
        "K": [900.0, 0.0, 319.5, 0.0, 900.0, 239.5, 0.0, 0.0, 1.0], "D": D, "width": 640, "height": 480,
        "points": points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        "pixels": pixels, "samples": samples,
    });
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("lens.json");
    std::fs::write(&file, input.to_string()).unwrap();
    let cv = common::run_reference("opencv_lens.py", &[&file]);
    let pair = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    for (p, want) in points.iter().zip(cv["projected"].as_array().unwrap()) {
        let (u, v) = d.project(&k, p).unwrap();
        let w = pair(want);
        assert!(
            (u - w[0]).abs() < 1e-6 && (v - w[1]).abs() < 1e-6,
            "{p}: ({u}, {v}) vs {w:?}"
        );
    }
    for (px, want) in pixels.iter().zip(cv["undistorted"].as_array().unwrap()) {
        let (u, v) = d.undistort_pixel(&k, px[0], px[1]).unwrap();
        let w = pair(want);
        assert!(
            (u - w[0]).abs() < 1e-6 && (v - w[1]).abs() < 1e-6,
            "{px:?}: ({u}, {v}) vs {w:?}"
        );
    }
    let map = PixelMap::rectifying(&d, &k);
    for (s, want) in samples.iter().zip(cv["rectify_map"].as_array().unwrap()) {
        let (at, w) = (map.at(s[0], s[1]), pair(want));
        assert!(
            (at[0] as f64 - w[0]).abs() < 1e-3 && (at[1] as f64 - w[1]).abs() < 1e-3,
            "{s:?}: {at:?} vs {w:?}"
        );
    }
}

#[test]
fn a_pose_survives_the_lens_undistortion_and_pnp() {
    let (d, k) = (Distortion::from_coefficients(D), k());
    let part = common::default_scenario();
    let mesh = simrig::world::scenario_part(&part).unwrap().mesh;
    let model = simrig::pose::metrics::model_points(&mesh, 200);
    // The part towards the image's corner, where the lens bends most.
    let pose = Isometry3::from_parts(
        Translation3::new(0.07, 0.05, 0.25),
        UnitQuaternion::from_euler_angles(0.9, -0.4, 0.3),
    );
    let through_lens: Vec<(Point3<f64>, (f64, f64))> = (model.iter())
        .map(|p| (*p, d.project(&k, &(pose * p)).unwrap()))
        .collect();
    let pnp = |undistort: bool| {
        let corr: Vec<Correspondence> = (through_lens.iter())
            .map(|(m, (u, v))| {
                let (u, v) = match undistort {
                    true => d.undistort_pixel(&k, *u, *v).unwrap(),
                    false => (*u, *v),
                };
                Correspondence {
                    model: *m,
                    pixel: Vector2::new(u, v),
                    covariance: None,
                }
            })
            .collect();
        let s = solve_pnp(&corr, &k).unwrap();
        (s.pose.translation.vector - pose.translation.vector).norm()
    };
    let (rectified, raw) = (pnp(true), pnp(false));
    assert!(rectified < 1e-6, "undistorted, then PnP: {rectified} m off");
    assert!(
        raw > 3e-3,
        "the lens should matter here: PnP on the raw pixels {raw} m off"
    );
}

#[test]
fn the_cell_cameras_image_is_distorted_and_rectifies_back_to_the_pinhole_one() {
    let scenario = common::default_scenario();
    let part = simrig::world::scenario_part(&scenario).unwrap();
    let world = simrig::world::World::from_scenario(&scenario).unwrap();
    // The part 6 cm off the tray centre in x and y, away from the image centre.
    let mut at = world.part_pose().unwrap();
    at.translation.vector += nalgebra::Vector3::new(0.06, 0.06, 0.0);
    let d = Distortion::from_coefficients(D);
    let pinhole = CellCamera::new(&scenario, k(), None, &part)
        .unwrap()
        .capture(&at)
        .unwrap();
    let lens = CellCamera::new(&scenario, k(), Some(d), &part).unwrap();
    let camera = lens.capture(&at).unwrap();
    assert_eq!(
        (camera.width, camera.height, camera.rgb.len()),
        (640, 480, 640 * 480 * 3)
    );
    let rectified = lens.rectify(camera.rgb.clone());
    let rect_ids = PixelMap::rectifying(&d, &k()).labels(&camera.ids);
    let mask = |ids: &[u32]| ids.iter().map(|&i| i == PART_ID).collect::<Vec<bool>>();
    let iou = simrig::dataset::geometry::iou;
    let (raw_iou, rect_iou) = (
        iou(&mask(&camera.ids), &mask(&pinhole.ids)),
        iou(&mask(&rect_ids), &mask(&pinhole.ids)),
    );
    assert!(
        rect_iou > 0.98 && raw_iou < 0.9,
        "part mask IoU with the pinhole camera's: rectified {rect_iou}, raw {raw_iou}"
    );
    // Colour: the rectified image is the pinhole one within resampling, where the lens saw.
    let diff = |a: &[u8]| {
        let (mut sum, mut n) = (0.0, 0);
        for (i, px) in rectified.chunks(3).enumerate() {
            if px.iter().any(|&c| c > 0) {
                sum += (0..3)
                    .map(|c| (a[i * 3 + c] as f64 - pinhole.rgb[i * 3 + c] as f64).abs())
                    .sum::<f64>()
                    / 3.0;
                n += 1;
            }
        }
        sum / n as f64
    };
    let (rect_diff, raw_diff) = (diff(&rectified), diff(&camera.rgb));
    assert!(
        rect_diff < 2.0 && raw_diff > 3.0 * rect_diff,
        "mean |Δ| per channel: rectified {rect_diff}, raw {raw_diff}"
    );
}

#[test]
fn a_lens_that_folds_the_image_is_one_line_naming_camera_distortion() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::scenario(
        dir.path(),
        "folding",
        &[(
            "  cy: 239.5\n",
            "  cy: 239.5\n  distortion: [-3.0, 0.0, 0.0, 0.0, 0.0]\n",
        )],
    );
    let rec = dir.path().join("rec");
    let (code, _, err) = common::simrig_on(
        &rec,
        "run",
        &scenario,
        &["--trials", "1", "--perception", "oracle"],
    );
    assert_eq!((code, err.trim().lines().count()), (2, 1), "{err}");
    assert!(
        err.contains("camera.distortion") && err.contains("fold"),
        "{err}"
    );
}
