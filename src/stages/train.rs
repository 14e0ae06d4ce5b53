//! `simrig train`: train the pose net on the scenario's dataset (clean-pvnet layout), write
//! `model/` (weights + model.json) atomically, the loss curves to `train.rrd` and
//! `train_log.json`.

use super::error::StageError;
use super::progress::progress_bar;
use crate::artefact::{Artefacts, dataset_content_sha, manifest_sha, model_inputs_hash};
use crate::pose::data::PoseDataset;
use crate::pose::infer::{DatasetRef, device_name};
use crate::pose::train::{EpochLog, TrainConfig, TrainObserver, save_model, train as train_net};
use crate::record::{AtomicFile, RrdRecorder};
use crate::scenario::{Scenario, TrainingConfig};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Options of the train stage.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Recordings root.
    pub recordings_root: PathBuf,
    /// Dataset folder (overrides the scenario).
    pub dataset: Option<PathBuf>,
    /// Model folder (overrides the scenario).
    pub out: Option<PathBuf>,
    /// Epochs (overrides the scenario).
    pub epochs: Option<usize>,
    /// Use only the first N images.
    pub limit: Option<usize>,
    /// Continue from the model folder's weights.
    pub resume: bool,
    /// Write `train.rrd`.
    pub write_rrd: bool,
    /// Progress bar.
    pub progress: bool,
    /// Ctrl-C flag.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What training produced.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The model folder.
    pub dir: PathBuf,
    /// Per-epoch log.
    pub log: Vec<EpochLog>,
    /// Device name.
    pub device: String,
    /// Wall time (s).
    pub seconds: f64,
}

/// The training settings of the scenario (defaults when it has no `training` section).
pub fn training_config(scenario: &Scenario) -> TrainingConfig {
    scenario.file.training.clone().unwrap_or_default()
}

struct Observer {
    bar: indicatif::ProgressBar,
    step: u64,
    /// The curves, sent to `train.rrd` as columns when the training ends (a scalar logged per
    /// step makes a chunk per step, which the viewer streams slowly).
    curves: Curves,
}

impl TrainObserver for Observer {
    fn step(&mut self, epoch: usize, step: usize, steps: usize, loss: f64) {
        self.step += 1;
        self.bar.inc(1);
        self.bar
            .set_message(format!("ep {epoch} {step}/{steps} loss {loss:.3}"));
        self.curves.loss.push((self.step as i64, loss));
    }
    fn epoch(&mut self, log: &EpochLog) {
        tracing::info!(
            "epoch {:>3}: loss {:.4} (seg {:.4}, vectors {:.4}), lr {:.5}{}, {:.0} s",
            log.epoch,
            log.loss,
            log.seg_loss,
            log.vec_loss,
            log.lr,
            log.val_add_s
                .map(|a| format!(", val ADD-S {:.1} %", 100.0 * a))
                .unwrap_or_default(),
            log.seconds
        );
        let step = self.step as i64;
        self.curves.epoch_loss.push((step, log.loss));
        if let Some(a) = log.val_add_s {
            self.curves.val_add_s.push((step, a));
        }
    }
}

/// The training curves on the `step` timeline.
#[derive(Default)]
struct Curves {
    loss: Vec<(i64, f64)>,
    epoch_loss: Vec<(i64, f64)>,
    val_add_s: Vec<(i64, f64)>,
}

impl Curves {
    /// Each curve as one chunk.
    fn send(&self, r: &RrdRecorder) -> Result<(), crate::record::RecordError> {
        for (path, points) in [
            ("train/loss", &self.loss),
            ("train/epoch_loss", &self.epoch_loss),
            ("val/add_s_accuracy", &self.val_add_s),
        ] {
            if points.is_empty() {
                continue;
            }
            let steps = rerun::TimeColumn::new_sequence("step", points.iter().map(|p| p.0));
            let values = rerun::Scalars::new(points.iter().map(|p| p.1))
                .columns_of_unit_batches()
                .map_err(|e| r.err(e))?;
            r.rec()
                .send_columns(path, [steps], values)
                .map_err(|e| r.err(e))?;
        }
        Ok(())
    }
}

/// The training settings of the net from the scenario's (`epochs` overrides its count).
fn train_config(
    scenario: &Scenario,
    tc: &TrainingConfig,
    epochs: Option<usize>,
) -> Result<TrainConfig, StageError> {
    let symmetry = crate::world::scenario_part(scenario)?.symmetry;
    Ok(TrainConfig {
        input_size: tc.input_size,
        epochs: epochs.unwrap_or(tc.epochs),
        batch: tc.batch.max(1),
        lr: tc.learning_rate.get(),
        val_fraction: tc.val_fraction.get(),
        base_channels: tc.base_channels.max(1) as i64,
        keypoints: tc.keypoints.max(3),
        val_every: tc.val_every,
        val_images: 50,
        seed: scenario.file.seed,
        threads: tc.threads,
        crop_fill: crate::pose::data::FILL,
        turned_labels: crate::pose::model::TurnedLabels::for_symmetry(&symmetry),
    })
}

/// The hash of what the model is made from: the dataset (its manifest's hash), the datasets
/// mixed in ([`refs_of`]), the training settings `tc`, the seed and the labels of a symmetric
/// part (the train stage stamps it on the model; `ensure` retrains when it changes).
pub(super) fn model_hash(
    scenario: &Scenario,
    tc: &TrainingConfig,
    dataset_sha: &str,
    mixed_in: &[DatasetRef],
) -> Result<String, StageError> {
    let turned = crate::pose::model::TurnedLabels::for_symmetry(
        &crate::world::scenario_part(scenario)?.symmetry,
    );
    let mixed: Vec<String> = (mixed_in.iter())
        .map(|r| r.manifest_sha256.clone())
        .collect();
    Ok(model_inputs_hash(
        dataset_sha,
        &mixed,
        tc,
        scenario.file.seed,
        turned,
    ))
}

/// The training images: the dataset in `dir` (its first `limit`), then those of the datasets
/// of `training.mix_in`, which must have its camera and part.
fn load_mixed(
    scenario: &Scenario,
    dir: &Path,
    limit: Option<usize>,
    mix_in: &[PathBuf],
    progress: bool,
) -> Result<PoseDataset, StageError> {
    // Before the long load of the dataset: a folder that is not there.
    if let Some(other) = mix_in.iter().find(|d| !d.join("rgb").is_dir()) {
        return Err(StageError::Input(format!(
            "{}: training.mix_in: {} is not a dataset in the clean-pvnet layout (no rgb/ folder)",
            scenario.path.display(),
            other.display()
        )));
    }
    let mut ds = super::progress::load_dataset(dir, limit, progress)?;
    for other in mix_in {
        ds.mix_in(super::progress::load_dataset(other, None, progress)?)?;
    }
    Ok(ds)
}

/// What `model.json` says of the datasets mixed in: each folder and its content's hash (read
/// once: the model's hash and `model.json` both take it from here).
pub(super) fn refs_of(mix_in: &[PathBuf]) -> Vec<DatasetRef> {
    (mix_in.iter())
        .map(|d| DatasetRef {
            dir: d.clone(),
            manifest_sha256: dataset_content_sha(d),
        })
        .collect()
}

/// The log line a training starts with: what it trains on, how, on what.
fn log_start(ds: &PoseDataset, dir: &Path, cfg: &TrainConfig) {
    tracing::info!(
        "training on {} images of {}{} ({}×{} crops, {} epochs) on {}",
        ds.own(),
        dir.display(),
        match ds.mixed_in {
            0 => String::new(),
            n => format!(" and {n} mixed in (training.mix_in)"),
        },
        cfg.input_size,
        cfg.input_size,
        cfg.epochs,
        device_name(crate::pose::infer::pick_device())
    );
}

/// The model folder to continue from: `out`, when asked to resume and it holds a model.
fn resume_from<'a>(opts: &TrainOptions, out: &'a std::path::Path) -> Option<&'a std::path::Path> {
    let resume = (opts.resume && out.join(crate::pose::infer::MODEL_JSON).exists()).then_some(out);
    if let Some(r) = resume {
        tracing::info!("resuming from {}", r.display());
    }
    resume
}

/// `train_log.json`: the loss and validation of every epoch.
fn write_log(path: &std::path::Path, log: &[EpochLog]) -> Result<(), StageError> {
    let io = |cause| StageError::Io {
        path: path.to_path_buf(),
        cause,
    };
    let json = serde_json::to_string_pretty(log).map_err(|e| io(std::io::Error::other(e)))?;
    AtomicFile::write_all(path, json.as_bytes())
        .map(|_| ())
        .map_err(io)
}

/// Runs the train stage.
pub fn train(scenario: &Scenario, opts: &TrainOptions) -> Result<TrainOutcome, StageError> {
    let t0 = std::time::Instant::now();
    let tc = training_config(scenario);
    let artefacts = Artefacts::new(scenario, &opts.recordings_root);
    let ds_dir = opts
        .dataset
        .clone()
        .unwrap_or_else(|| artefacts.dataset().to_path_buf());
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| artefacts.model().to_path_buf());
    let ds = load_mixed(
        scenario,
        &ds_dir,
        opts.limit,
        artefacts.mix_in(),
        opts.progress,
    )?;
    let cfg = train_config(scenario, &tc, opts.epochs)?;
    let msha = manifest_sha(&ds_dir);
    let mixed_in = refs_of(artefacts.mix_in());
    let hash = model_hash(
        scenario,
        &TrainingConfig {
            epochs: cfg.epochs,
            ..tc.clone()
        },
        &msha,
        &mixed_in,
    )?;
    let trained_on = ds.own() as f64 * (1.0 - cfg.val_fraction) + ds.mixed_in as f64;
    let steps = trained_on.ceil() as u64 / cfg.batch as u64 + 1;
    let rrd_path = out.with_file_name("train.rrd");
    let rrd = (opts.write_rrd)
        .then(|| RrdRecorder::create(&rrd_path, "simrig_train"))
        .transpose()?;
    let mut obs = Observer {
        bar: progress_bar(steps * cfg.epochs as u64, "training", opts.progress),
        step: 0,
        curves: Curves::default(),
    };
    log_start(&ds, &ds_dir, &cfg);
    let resume = resume_from(opts, &out);
    let checkpoints = crate::pose::train::Checkpoints {
        resume,
        save_to: Some(out.as_path()),
    };
    let dataset = DatasetRef {
        dir: ds_dir.clone(),
        manifest_sha256: msha,
    };
    let interrupt = opts.interrupt.clone();
    let mut trained = train_net(&ds, &cfg, dataset, hash, checkpoints, &mut obs, interrupt)
        .map_err(|e| match e {
            crate::pose::PoseError::Interrupted => StageError::Interrupted,
            e => StageError::Pose(e),
        })?;
    obs.bar.finish_and_clear();
    trained.estimator.info.mixed_in = mixed_in;
    let dir = save_model(&trained.estimator, &out)?;
    let log = trained.log.clone();
    write_log(&out.with_file_name("train_log.json"), &log)?;
    // The recording is written after the model is saved: an error writing it fails the stage
    // with the model kept.
    if let Some(r) = rrd {
        obs.curves.send(&r)?;
        log_predictions(&r, &ds, trained.estimator)?;
        r.finish()?;
    }
    Ok(TrainOutcome {
        dir,
        log,
        device: device_name(crate::pose::infer::pick_device()),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A few held-out images with the predicted (orange) and true (green) keypoints and the
/// predicted mask's outline, so a person can see what the net learnt (static: the trained
/// net's, shown whatever the step).
fn log_predictions(
    r: &RrdRecorder,
    ds: &PoseDataset,
    mut est: crate::pose::PvNetEstimator,
) -> Result<(), StageError> {
    use crate::pose::PoseEstimator;
    let kps = est.info.keypoint_points();
    let shown = est.info.val_indices.len().min(6);
    r.send_blueprint(crate::record::blueprints::train(shown))?;
    let legend = "**Validation images**: green dots are the true keypoints, orange the keypoints \
                  voted by the net, blue the outline of the mask it predicted.";
    r.rec()
        .log_static("legend", &rerun::TextDocument::from_markdown(legend))
        .map_err(|e| r.err(e))?;
    for (n, &i) in est.info.val_indices.clone().iter().take(shown).enumerate() {
        let s = &ds.samples[i];
        let img = crate::pose::data::Image {
            width: ds.k.width,
            height: ds.k.height,
            rgb: s.rgb.clone(),
        };
        let base = format!("val/{n}");
        r.rec()
            .log_static(
                format!("{base}/image"),
                &rerun::Image::from_rgb24(s.rgb.clone(), [ds.k.width, ds.k.height]),
            )
            .map_err(|e| r.err(e))?;
        // Where the net was taught to vote: a turned part's keypoints under its turned label.
        let label = est.info.label_pose(&s.pose);
        let truth: Vec<[f32; 2]> = crate::pose::data::project(&ds.k, &label, &kps)
            .iter()
            .map(|p| [p.x as f32, p.y as f32])
            .collect();
        r.rec()
            .log_static(
                format!("{base}/image/true_keypoints"),
                &rerun::Points2D::new(truth)
                    .with_colors([rerun::Color::from_rgb(40, 200, 60)])
                    .with_radii([2.5]),
            )
            .map_err(|e| r.err(e))?;
        if let Ok(e) = est.estimate(&img, &ds.k) {
            let voted: Vec<[f32; 2]> = e
                .keypoints_2d
                .iter()
                .flatten()
                .map(|p| [p.x as f32, p.y as f32])
                .collect();
            r.rec()
                .log_static(
                    format!("{base}/image/voted_keypoints"),
                    &rerun::Points2D::new(voted)
                        .with_colors([rerun::Color::from_rgb(255, 140, 0)])
                        .with_radii([2.5]),
                )
                .map_err(|e| r.err(e))?;
            let w = ds.k.width as usize;
            let edge: Vec<[f32; 2]> = (0..e.mask.len())
                .filter(|&j| {
                    e.mask[j]
                        && (j % w == 0 || !e.mask[j - 1] || j + 1 >= e.mask.len() || !e.mask[j + 1])
                })
                .map(|j| [(j % w) as f32, (j / w) as f32])
                .collect();
            r.rec()
                .log_static(
                    format!("{base}/image/predicted_mask_edge"),
                    &rerun::Points2D::new(edge)
                        .with_colors([rerun::Color::from_rgb(80, 140, 255)])
                        .with_radii([0.7]),
                )
                .map_err(|e| r.err(e))?;
        }
    }
    Ok(())
}
