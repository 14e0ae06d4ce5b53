//! The renderer against a path tracer: stored Blender Cycles frames of the brass bushing
//! (tests/golden/cycles_{white,table}, made by scripts/pathtrace-reference.sh with seeds 501 and
//! 502, each with the scene it shows) drawn again by simrig at the same pose in the same scene
//! (simrig::camera::reference). The part's and the background's mean colours must agree within
//! a stated tolerance — and the renderer as it was before the calibration (its studio alone, no
//! floor in the metal, ACES) must not, so that the test can tell the two apart.

mod common;

use simrig::assets::PartModel;
use simrig::camera::reference::{ReferenceScene, objects};
use simrig::camera::{GpuContext, Renderer, SceneSetup, ToneCurve, bounding_sphere};
use simrig::dataset::pvnet::{read_camera_txt, read_pose_npy};
use std::path::Path;

/// Per-channel tolerance on a region's mean colour (8-bit sRGB levels): every frame within
/// `FRAME_TOL`, the frames' mean absolute difference within `MEAN_TOL`.
const FRAME_TOL: f64 = 22.0;
const MEAN_TOL: f64 = 12.0;

/// Mean sRGB colour of the part (inside its mask) and of the rest of the image.
fn region_means(rgb: &image::RgbImage, mask: &image::GrayImage) -> [[f64; 3]; 2] {
    let mut sum = [[0.0f64; 3]; 2];
    let mut n = [0.0f64; 2];
    for (p, m) in rgb.pixels().zip(mask.pixels()) {
        let r = usize::from(m.0[0] <= 127);
        n[r] += 1.0;
        for c in 0..3 {
            sum[r][c] += p.0[c] as f64;
        }
    }
    std::array::from_fn(|r| sum[r].map(|s| s / n[r].max(1.0)))
}

/// For each stored frame: (simrig's means, the path tracer's means), with `setup` changed by
/// `alter` before rendering.
fn compare(dir: &Path, alter: impl Fn(&mut SceneSetup)) -> anyhow::Result<Vec<[[[f64; 3]; 2]; 2]>> {
    let part = PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let k = read_camera_txt(&dir.join("camera.txt"), 640, 480)?;
    let mut r = Renderer::new(GpuContext::new()?, k)?;
    let mesh = r.add_part_mesh(&part.mesh);
    let sphere = bounding_sphere(&part.mesh);
    let mut out = Vec::new();
    for i in 0..2 {
        let scene = ReferenceScene::load(&dir.join(format!("scene/{i}.json")))
            .map_err(anyhow::Error::msg)?;
        let pose = read_pose_npy(&dir.join(format!("pose/pose{i}.npy")))?;
        let mut drawn = scene.draw(sphere);
        alter(&mut drawn.setup);
        let objs = objects(&mut r, mesh, &drawn);
        let f = r.render(&pose.inverse(), &objs, &drawn.setup)?;
        let ours = image::RgbImage::from_raw(f.width, f.height, f.rgb).expect("size");
        let theirs = image::open(dir.join(format!("rgb/{i}.jpg")))?.to_rgb8();
        let mask = image::open(dir.join(format!("mask/{i}.png")))?.to_luma8();
        assert!(
            mask.pixels().any(|p| p.0[0] > 127),
            "{}: empty mask {i}",
            dir.display()
        );
        out.push([region_means(&ours, &mask), region_means(&theirs, &mask)]);
    }
    Ok(out)
}

/// The worst per-channel difference of any frame and region, and the mean absolute one.
fn errors(pairs: &[[[[f64; 3]; 2]; 2]]) -> (f64, f64) {
    let diffs: Vec<f64> = pairs
        .iter()
        .flat_map(|[ours, theirs]| {
            (0..2).flat_map(move |r| (0..3).map(move |c| (ours[r][c] - theirs[r][c]).abs()))
        })
        .collect();
    let worst = diffs.iter().copied().fold(0.0, f64::max);
    (worst, diffs.iter().sum::<f64>() / diffs.len() as f64)
}

#[test]
fn simrig_draws_the_path_tracers_scenes_in_its_colours() -> anyhow::Result<()> {
    let golden = common::root().join("tests/golden");
    let mut all = Vec::new();
    for set in ["cycles_white", "cycles_table"] {
        let pairs = compare(&golden.join(set), |_| {})?;
        for (i, [ours, theirs]) in pairs.iter().enumerate() {
            eprintln!(
                "{set} {i}: part {:.0?} vs {:.0?}; rest {:.0?} vs {:.0?}",
                ours[0], theirs[0], ours[1], theirs[1]
            );
        }
        all.extend(pairs);
    }
    let (worst, mean) = errors(&all);
    eprintln!("calibrated: worst {worst:.1}, mean {mean:.1}");
    assert!(
        worst <= FRAME_TOL && mean <= MEAN_TOL,
        "simrig vs Cycles: worst region-channel difference {worst:.1} levels (≤ {FRAME_TOL}), mean {mean:.1} (≤ {MEAN_TOL})"
    );
    Ok(())
}

#[test]
fn the_uncalibrated_renderer_fails_the_same_comparison() -> anyhow::Result<()> {
    // The studio alone, its own dark floor in the metal, the ACES curve, no sky: simrig's
    // renderer before it was calibrated against Cycles (the lights as the scene's).
    let before = |s: &mut SceneSetup| {
        s.environment = 1.0;
        s.sky = [0.0; 3];
        s.ground = None;
        s.tone = ToneCurve::Aces;
    };
    let white = compare(&common::root().join("tests/golden/cycles_white"), before)?;
    let (worst, mean) = errors(&white);
    eprintln!("uncalibrated: worst {worst:.1}, mean {mean:.1}");
    assert!(
        worst > FRAME_TOL || mean > MEAN_TOL,
        "the comparison cannot tell the uncalibrated renderer apart: worst {worst:.1}, mean {mean:.1}"
    );
    Ok(())
}
