//! The pose net: PnP, training on a generated dataset, save/reload, bad inputs.

mod common;

use nalgebra::{Isometry3, Matrix2, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use simrig::camera::Intrinsics;
use simrig::pose::data::{Image, PoseDataset};
use simrig::pose::infer::{DatasetRef, MODEL_JSON, WEIGHTS};
use simrig::pose::metrics::model_points;
use simrig::pose::pnp::{Correspondence, PnpError, solve_pnp};
use simrig::pose::train::{TrainConfig, save_model, train, validate};
use simrig::pose::{PoseError, PoseEstimator, PvNetEstimator};
use std::path::Path;

fn k() -> Intrinsics {
    Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics")
}

fn random_pose(rng: &mut impl Rng) -> Isometry3<f64> {
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let rot = UnitQuaternion::from_scaled_axis(axis.normalize() * rng.random_range(0.0..3.0));
    Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(0.15..0.6),
        ),
        rot,
    )
}

fn correspondences(
    model: &[Point3<f64>],
    pose: &Isometry3<f64>,
    noise: f64,
    rng: &mut impl Rng,
) -> Vec<Correspondence> {
    let k = k();
    model
        .iter()
        .map(|p| {
            let (u, v) = k.project(&(pose * p)).expect("in front");
            let n = Vector2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * noise;
            Correspondence {
                model: *p,
                pixel: Vector2::new(u, v) + n,
                covariance: None,
            }
        })
        .collect()
}

fn model_points_3d(rng: &mut impl Rng, n: usize) -> Vec<Point3<f64>> {
    (0..n)
        .map(|_| {
            Point3::new(
                rng.random_range(-0.02..0.02),
                rng.random_range(-0.02..0.02),
                rng.random_range(0.0..0.03),
            )
        })
        .collect()
}

#[test]
fn pnp_recovers_random_poses_exactly_and_degrades_gracefully_with_noise() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut worst_noisy: f64 = 0.0;
    for trial in 0..50 {
        let model = model_points_3d(&mut rng, if trial % 2 == 0 { 9 } else { 4 + trial % 5 });
        let pose = random_pose(&mut rng);
        let sol = solve_pnp(&correspondences(&model, &pose, 0.0, &mut rng), &k()).expect("pnp");
        let dt = (sol.pose.translation.vector - pose.translation.vector).norm();
        let dr = sol.pose.rotation.angle_to(&pose.rotation);
        assert!(
            dt < 1e-6 && dr < 1e-6,
            "trial {trial}: exact data gave {dt:e} m, {dr:e} rad"
        );
        // 1 px noise on 9 points: small, bounded error; refinement does not raise the RMS.
        let model = model_points_3d(&mut rng, 9);
        let sol = solve_pnp(&correspondences(&model, &pose, 1.0, &mut rng), &k()).expect("pnp");
        let dr = sol.pose.rotation.angle_to(&pose.rotation);
        let rel = (sol.pose.translation.vector - pose.translation.vector).norm()
            / pose.translation.vector.norm();
        worst_noisy = worst_noisy.max(rel);
        assert!(
            rel < 0.1 && dr < 0.35,
            "trial {trial}: 1 px noise gave {rel} relative, {dr} rad"
        );
        assert!(
            sol.rms_px <= sol.initial_rms_px + 1e-9,
            "LM raised the RMS {} → {}",
            sol.initial_rms_px,
            sol.rms_px
        );
        assert!(sol.rms_px < 1.2, "RMS {} px with 1 px noise", sol.rms_px);
    }
    assert!(worst_noisy > 0.0);
}

#[test]
fn pnp_refinement_lowers_the_error_of_a_perturbed_start() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let model = model_points_3d(&mut rng, 9);
    let pose = random_pose(&mut rng);
    let corr = correspondences(&model, &pose, 0.5, &mut rng);
    let start = Isometry3::from_parts(
        Translation3::from(pose.translation.vector + Vector3::new(0.01, -0.01, 0.02)),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.05, -0.1)) * pose.rotation,
    );
    let before = simrig::pose::pnp::rms(&corr, &k(), &start);
    let refined = simrig::pose::pnp::refine_lm(&corr, &k(), &start, 50);
    let after = simrig::pose::pnp::rms(&corr, &k(), &refined);
    assert!(
        after < 0.1 * before && after < 1.0,
        "RMS {before} → {after}"
    );
    // Covariance weighting: a point with a huge covariance hardly pulls the pose.
    let mut weighted = corr.clone();
    weighted[0].pixel += Vector2::new(40.0, 0.0);
    weighted[0].covariance = Some(Matrix2::identity() * 1e6);
    let w = simrig::pose::pnp::refine_lm(&weighted, &k(), &pose, 50);
    let mut unweighted = weighted.clone();
    unweighted[0].covariance = None;
    let u = simrig::pose::pnp::refine_lm(&unweighted, &k(), &pose, 50);
    let err = |p: &Isometry3<f64>| (p.translation.vector - pose.translation.vector).norm();
    assert!(
        err(&w) < 0.5 * err(&u),
        "weighted {} vs unweighted {}",
        err(&w),
        err(&u)
    );
}

#[test]
fn pnp_handles_coplanar_points_and_rejects_degenerate_input() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let pose = random_pose(&mut rng);
    let planar: Vec<Point3<f64>> = (0..6)
        .map(|_| {
            Point3::new(
                rng.random_range(-0.02..0.02),
                rng.random_range(-0.02..0.02),
                0.0,
            )
        })
        .collect();
    let sol = solve_pnp(&correspondences(&planar, &pose, 0.0, &mut rng), &k()).expect("planar pnp");
    assert!(
        (sol.pose.translation.vector - pose.translation.vector).norm() < 1e-6,
        "planar: {:?}",
        sol.pose
    );
    let three = model_points_3d(&mut rng, 3);
    assert_eq!(
        solve_pnp(&correspondences(&three, &pose, 0.0, &mut rng), &k()).unwrap_err(),
        PnpError::TooFewPoints(3)
    );
    let line: Vec<Point3<f64>> = (0..6)
        .map(|i| Point3::new(0.005 * i as f64, 0.002 * i as f64, 0.001 * i as f64))
        .collect();
    let e = solve_pnp(&correspondences(&line, &pose, 0.0, &mut rng), &k()).unwrap_err();
    assert_eq!(e, PnpError::Collinear);
    assert!(e.to_string().contains("collinear"));
}

fn small_dataset(dir: &Path, images: usize) -> std::path::PathBuf {
    let s = common::default_scenario();
    let out = dir.join("ds");
    let opts = simrig::stages::DatasetOptions {
        images: Some(images),
        out: Some(out.clone()),
        format: None,
        recordings_root: dir.to_path_buf(),
        progress: false,
        interrupt: None,
    };
    simrig::stages::dataset(&s, &opts).expect("dataset");
    out
}

#[test]
fn a_checkpoint_taken_while_training_reloads_and_training_continues_from_it() -> anyhow::Result<()>
{
    // The weights train in the NHWC layout; a checkpoint must still be a loadable model.
    let tmp = tempfile::tempdir()?;
    let ds_dir = small_dataset(tmp.path(), 16);
    let ds = PoseDataset::load(&ds_dir, None, &|_, _| {})?;
    let cfg = TrainConfig {
        epochs: 3,
        val_fraction: 0.25,
        val_every: 1,
        val_images: 2,
        seed: 5,
        ..TrainConfig::default()
    };
    let dataset = DatasetRef {
        dir: ds_dir.clone(),
        manifest_sha256: String::new(),
    };
    let ckpt = tmp.path().join("ckpt");
    let save = simrig::pose::train::Checkpoints {
        resume: None,
        save_to: Some(&ckpt),
    };
    let full = train(&ds, &cfg, dataset.clone(), "h".into(), save, &mut (), None)?;
    assert_eq!(full.log.len(), 3);
    // The last checkpoint is the one after epoch 2 (the last epoch's model is the caller's).
    let mut back = PvNetEstimator::load(&ckpt, tch::Device::Cpu)?;
    assert_eq!(back.info.epochs, 2);
    let img = ds.image(0);
    let _ = back.estimate(&img, &ds.k);
    let resume = simrig::pose::train::Checkpoints {
        resume: Some(&ckpt),
        save_to: None,
    };
    let resumed = train(&ds, &cfg, dataset, "h".into(), resume, &mut (), None)?;
    let epochs: Vec<usize> = resumed.log.iter().map(|l| l.epoch).collect();
    assert_eq!(
        epochs,
        [3],
        "only the epoch after the checkpoint is trained"
    );
    Ok(())
}

#[test]
fn training_lowers_the_loss_and_a_saved_model_reloads_identically() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let ds_dir = small_dataset(tmp.path(), 48);
    let ds = PoseDataset::load(&ds_dir, None, &|_, _| {})?;
    let cfg = TrainConfig {
        epochs: 12,
        val_fraction: 0.25,
        val_every: 0,
        val_images: 12,
        seed: 3,
        ..TrainConfig::default()
    };
    // The untrained net, for comparison.
    let untrained = train(
        &ds,
        &TrainConfig {
            epochs: 0,
            ..cfg.clone()
        },
        DatasetRef {
            dir: ds_dir.clone(),
            manifest_sha256: String::new(),
        },
        "h".into(),
        Default::default(),
        &mut (),
        None,
    )?;
    let trained = train(
        &ds,
        &cfg,
        DatasetRef {
            dir: ds_dir.clone(),
            manifest_sha256: String::new(),
        },
        "h".into(),
        Default::default(),
        &mut (),
        None,
    )?;
    let first = trained.log.first().expect("epochs").loss;
    let last = trained.log.last().expect("epochs").loss;
    assert!(last < 0.7 * first, "loss {first} → {last}");
    let val = trained.estimator.info.val_indices.clone();
    assert_eq!(val.len(), 12);
    let mut untrained_est = untrained.estimator;
    let (_, err_untrained) = validate(&ds, &mut untrained_est, &val);
    let mut est = trained.estimator;
    let (_, err_trained) = validate(&ds, &mut est, &val);
    // (A short run on 36 images cannot reach ADD-S accuracy; BENCHMARKS.md has the real figure.)
    assert!(
        err_trained <= err_untrained,
        "mean ADD-S {err_untrained} m untrained → {err_trained} m trained"
    );
    // The segmentation has learnt the part: held-out masks overlap the truth, far better than
    // the untrained net's. (36 training images of a dataset randomised to cover path-traced
    // looks — pale brass on pale floors, wood under brass — is a short run: BENCHMARKS.md has
    // the real figure, 0.93.)
    let mean_iou = |est: &mut PvNetEstimator| {
        let mut iou = 0.0;
        for &i in &val {
            let s = &ds.samples[i];
            let img = ds.image(i);
            iou += est
                .estimate(&img, &ds.k)
                .map(|e| simrig::pose::metrics::mask_iou(&e.mask, &s.mask))
                .unwrap_or(0.0);
        }
        iou / val.len() as f64
    };
    let (iou, iou_untrained) = (mean_iou(&mut est), mean_iou(&mut untrained_est));
    assert!(
        iou > 0.4 && iou > 2.0 * iou_untrained,
        "mean held-out mask IoU {iou}, untrained {iou_untrained}"
    );

    let mdir = tmp.path().join("model");
    save_model(&est, &mdir)?;
    let mut back = PvNetEstimator::load(&mdir, tch::Device::Cpu)?;
    assert_eq!(back.info, est.info);
    let img = ds.image(val[0]);
    let (a, b) = (est.estimate(&img, &ds.k), back.estimate(&img, &ds.k));
    match (a, b) {
        (Ok(a), Ok(b)) => {
            assert_eq!(a.pose, b.pose, "reloaded model gives another pose");
            assert_eq!(a.mask, b.mask);
        }
        (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
        (a, b) => panic!(
            "original {:?} vs reloaded {:?}",
            a.map(|e| e.pose),
            b.map(|e| e.pose)
        ),
    }
    // The bf16 inference pass (the default on CPUs with bf16 arithmetic) sees what f32 sees:
    // the same part, its mask within rounding.
    let mut b16 = PvNetEstimator::load(&mdir, tch::Device::Cpu)?;
    b16.set_precision(simrig::pose::infer::Precision::Bf16);
    assert_eq!(b16.precision(), simrig::pose::infer::Precision::Bf16);
    let mut agree = 0.0;
    for &i in &val {
        let img = ds.image(i);
        if let (Ok(a), Ok(b)) = (back.estimate(&img, &ds.k), b16.estimate(&img, &ds.k)) {
            agree += simrig::pose::metrics::mask_iou(&b.mask, &a.mask);
        }
    }
    agree /= val.len() as f64;
    assert!(
        agree > 0.8,
        "bf16 and f32 masks overlap by {agree} on average"
    );

    // A model.json of another architecture, and weights that do not fit, are clear errors.
    let json = std::fs::read_to_string(mdir.join(MODEL_JSON))?;
    std::fs::write(
        mdir.join(MODEL_JSON),
        json.replace("simrig-pvnet-resunet-v1", "resnet18-pvnet"),
    )?;
    let e = PvNetEstimator::load(&mdir, tch::Device::Cpu)
        .err()
        .expect("wrong architecture is an error")
        .to_string();
    assert!(
        e.contains("model.json") && e.contains("resnet18-pvnet"),
        "{e}"
    );
    std::fs::write(
        mdir.join(MODEL_JSON),
        json.replace("\"base_channels\": 16", "\"base_channels\": 24"),
    )?;
    let e = PvNetEstimator::load(&mdir, tch::Device::Cpu)
        .err()
        .expect("mismatched weights are an error")
        .to_string();
    assert!(e.contains(WEIGHTS) && e.contains("do not fit"), "{e}");
    // An image of the wrong size.
    std::fs::write(mdir.join(MODEL_JSON), &json)?;
    let mut m = PvNetEstimator::load(&mdir, tch::Device::Cpu)?;
    let small = Image {
        width: 320,
        height: 240,
        rgb: vec![0; 320 * 240 * 3],
    };
    let e = m
        .estimate(&small, &ds.k)
        .expect_err("wrong size is an error");
    assert!(
        matches!(e, PoseError::ImageSize { .. }) && e.to_string().contains("320×240"),
        "{e}"
    );
    // An empty scene: "not found", not a bogus pose.
    let blank = Image {
        width: 640,
        height: 480,
        rgb: vec![255; 640 * 480 * 3],
    };
    assert!(matches!(
        m.estimate(&blank, &ds.k),
        Err(PoseError::NotFound(_))
    ));
    let _ = model_points(&ds.model, 10);
    Ok(())
}

#[test]
fn bad_datasets_are_clear_errors() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let ds_dir = small_dataset(tmp.path(), 3);
    let err = |dir: &Path| {
        PoseDataset::load(dir, None, &|_, _| {})
            .expect_err("an error")
            .to_string()
    };
    // A missing mask.
    let d = tmp.path().join("nomask");
    copy_dir(&ds_dir, &d)?;
    std::fs::remove_file(d.join("mask/1.png"))?;
    let e = err(&d);
    assert!(e.contains("mask/1.png") && e.contains("no mask"), "{e}");
    // A pose that is not 3×4.
    let d = tmp.path().join("badpose");
    copy_dir(&ds_dir, &d)?;
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (4, 4), }";
    let padded = format!("{header:<117}\n");
    npy.extend_from_slice(&(padded.len() as u16).to_le_bytes());
    npy.extend_from_slice(padded.as_bytes());
    npy.extend(std::iter::repeat_n(0u8, 16 * 8));
    std::fs::write(d.join("pose/pose2.npy"), npy)?;
    let e = err(&d);
    assert!(
        e.contains("pose2.npy") && e.contains("3×4") && e.contains("(4,4)"),
        "{e}"
    );
    // An image of the wrong size.
    let d = tmp.path().join("badsize");
    copy_dir(&ds_dir, &d)?;
    image::RgbImage::new(320, 240).save(d.join("rgb/2.jpg"))?;
    let e = err(&d);
    assert!(e.contains("rgb/2.jpg") && e.contains("320×240"), "{e}");
    // A JPEG cut short (it would still decode, its lower rows grey).
    let d = tmp.path().join("truncated");
    copy_dir(&ds_dir, &d)?;
    let jpg = std::fs::read(d.join("rgb/1.jpg"))?;
    std::fs::write(d.join("rgb/1.jpg"), &jpg[..jpg.len() / 2])?;
    let e = err(&d);
    assert!(
        e.contains("rgb/1.jpg") && e.contains("truncated JPEG"),
        "{e}"
    );
    // Every mask empty: nothing to learn the part from.
    let d = tmp.path().join("emptymasks");
    copy_dir(&ds_dir, &d)?;
    for i in 0..3 {
        image::GrayImage::new(640, 480).save(d.join(format!("mask/{i}.png")))?;
    }
    let e = err(&d);
    assert!(
        e.contains("mask") && e.contains("all 3 masks are empty"),
        "{e}"
    );
    // Not a dataset at all.
    let e = err(tmp.path());
    assert!(e.contains("rgb/"), "{e}");
    Ok(())
}

#[test]
fn images_mixed_in_are_trained_on_never_held_out_and_must_share_camera_and_part()
-> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let ds_dir = small_dataset(tmp.path(), 3);
    let load = |dir: &Path| PoseDataset::load(dir, None, &|_, _| {});
    // Another tool's frames of the same part under the same camera (here: a copy).
    let other = tmp.path().join("other");
    copy_dir(&ds_dir, &other)?;
    let mut ds = load(&ds_dir)?;
    ds.mix_in(load(&other)?)?;
    ds.mix_in(load(&other)?)?;
    assert_eq!((ds.own(), ds.mixed_in, ds.samples.len()), (3, 6, 9));
    for seed in 0..20 {
        let (train, val) = simrig::pose::train::training_split(&ds, 0.34, seed);
        assert_eq!(val.len(), 1, "one of the 3 own images held out");
        assert!(val.iter().all(|&i| i < 3), "held out {val:?}");
        assert!((3..9).all(|i| train.contains(&i)), "trained on {train:?}");
        assert_eq!(train.len() + val.len(), 9);
        // The held-out split is the one without the images mixed in.
        assert_eq!(val, simrig::pose::train::split(3, 0.34, seed).1);
    }
    // Another camera: named, with both cameras.
    let d = tmp.path().join("camera");
    copy_dir(&ds_dir, &d)?;
    std::fs::write(d.join("camera.txt"), "800 0 319.5\n0 800 239.5\n0 0 1\n")?;
    let e = load(&ds_dir)?
        .mix_in(load(&d)?)
        .expect_err("another camera")
        .to_string();
    assert!(
        e.contains("camera.txt") && e.contains("fx 800") && e.contains("fx 900"),
        "{e}"
    );
    // Another part: named, with both parts' bounds.
    let d = tmp.path().join("part");
    copy_dir(&ds_dir, &d)?;
    let cube = simrig::assets::TriMeshData::cuboid([0.02, 0.02, 0.01]);
    std::fs::write(
        d.join("model.ply"),
        simrig::dataset::pvnet::model_ply(&cube),
    )?;
    let e = load(&ds_dir)?
        .mix_in(load(&d)?)
        .expect_err("another part")
        .to_string();
    assert!(
        e.contains("model.ply") && e.contains("not the training set's part"),
        "{e}"
    );
    Ok(())
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let p = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &p)?
        } else {
            std::fs::copy(e.path(), p).map(|_| ())?
        }
    }
    Ok(())
}
