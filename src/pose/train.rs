//! Training: smooth-L1 on the vector field inside the true mask (normalised by mask size and
//! channels, as clean-pvnet) + cross-entropy on the segmentation, Adam with a cosine schedule,
//! batches built on a worker thread while libtorch computes.

use super::PoseError;
use super::data::{PoseDataset, training_example};
use super::infer::{
    ARCHITECTURE, DatasetRef, MODEL_JSON, ModelInfo, PoseEstimator, PvNetEstimator, WEIGHTS,
    channels_last, set_channels_last,
};
use super::keypoints::pvnet_keypoints;
use super::metrics::{ADD_THRESHOLD, add_s, model_points};
use super::model::TurnedLabels;
use super::net::{NetConfig, PvNet};
use nalgebra::Point3;
use rand::seq::SliceRandom;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use tch::{Kind, Reduction, Tensor, nn, nn::OptimizerConfig};

/// Training settings.
#[derive(Debug, Clone)]
pub struct TrainConfig {
    /// Square crop size (px, multiple of 8).
    pub input_size: u32,
    /// Epochs.
    pub epochs: usize,
    /// Batch size.
    pub batch: usize,
    /// Initial learning rate.
    pub lr: f64,
    /// Fraction held out for validation.
    pub val_fraction: f64,
    /// Base channels of the network.
    pub base_channels: i64,
    /// Surface keypoints (the centre is added).
    pub keypoints: usize,
    /// Validate (ADD-S on up to `val_images`) every this many epochs (0: only at the end).
    pub val_every: usize,
    /// Images used for each validation.
    pub val_images: usize,
    /// Seed.
    pub seed: u64,
    /// libtorch threads (0: all cores).
    pub threads: usize,
    /// Fraction of the crop the part fills at inference.
    pub crop_fill: f64,
    /// Label the keypoints as a turned part's (a part with an n-fold symmetry; see
    /// [`TurnedLabels`]).
    pub turned_labels: Option<TurnedLabels>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            input_size: 128,
            epochs: 40,
            batch: 8,
            lr: 2e-3,
            val_fraction: 0.2,
            base_channels: 16,
            keypoints: 8,
            val_every: 10,
            val_images: 50,
            seed: 0,
            threads: 0,
            crop_fill: super::data::FILL,
            turned_labels: None,
        }
    }
}

/// What the trainer does beyond its settings, in the model's inputs hash: a change here makes
/// other weights from the same inputs, so `ensure` retrains. 2: training in the NHWC layout
/// (the same arithmetic in another order: weights equal to rounding at the first steps, a
/// different net after thousands).
pub const TRAINER_REVISION: u32 = 2;

/// One line of the training log.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpochLog {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean total loss.
    pub loss: f64,
    /// Mean segmentation loss.
    pub seg_loss: f64,
    /// Mean vector loss.
    pub vec_loss: f64,
    /// Learning rate at the end of the epoch.
    pub lr: f64,
    /// Validation ADD-S accuracy (< 10 % of the diameter), when measured.
    pub val_add_s: Option<f64>,
    /// Wall time since the start (s).
    pub seconds: f64,
}

/// Callbacks while training (progress bars, recordings).
pub trait TrainObserver {
    /// After each step: epoch, step within epoch, steps per epoch, loss.
    fn step(&mut self, _epoch: usize, _step: usize, _steps: usize, _loss: f64) {}
    /// After each epoch.
    fn epoch(&mut self, _log: &EpochLog) {}
}

impl TrainObserver for () {}

/// The result of training.
pub struct Trained {
    /// The model, ready for inference.
    pub estimator: PvNetEstimator,
    /// Per-epoch log.
    pub log: Vec<EpochLog>,
}

/// The validation split: a seeded shuffle, the last `fraction` held out.
pub fn split(n: usize, fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut crate::math::stage_rng(seed, "split", 0));
    let nval = ((n as f64 * fraction).round() as usize)
        .clamp(if n > 1 { 1 } else { 0 }, n.saturating_sub(1));
    let val = idx.split_off(n - nval);
    let mut val = val;
    val.sort_unstable();
    idx.sort_unstable();
    (idx, val)
}

/// The training and held-out images of `ds`: [`split`] over its own images, then every image
/// mixed in from other datasets trained on, none held out.
pub fn training_split(ds: &PoseDataset, fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let (mut train, val) = split(ds.own(), fraction, seed);
    train.extend(ds.own()..ds.samples.len());
    (train, val)
}

struct CpuBatch {
    input: Vec<f32>,
    mask: Vec<i64>,
    vectors: Vec<f32>,
    n: usize,
}

/// Where and how a training run keeps checkpoints and continues from them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Checkpoints<'a> {
    /// Continue from the model folder here (its weights and epoch count).
    pub resume: Option<&'a Path>,
    /// Save the model into this folder at every validation (atomically).
    pub save_to: Option<&'a Path>,
}

/// Trains a network on `ds`.
pub fn train(
    ds: &PoseDataset,
    cfg: &TrainConfig,
    dataset_ref: DatasetRef,
    inputs_hash: String,
    checkpoints: Checkpoints<'_>,
    observer: &mut dyn TrainObserver,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<Trained, PoseError> {
    if !cfg.input_size.is_multiple_of(8) || cfg.input_size < 32 {
        return Err(PoseError::Config(format!(
            "input_size {} must be a multiple of 8 and at least 32",
            cfg.input_size
        )));
    }
    if cfg.threads > 0 {
        tch::set_num_threads(cfg.threads as i32);
    }
    tch::manual_seed(cfg.seed as i64);
    let device = super::infer::pick_device();
    let (train_idx, val_idx) = training_split(ds, cfg.val_fraction, cfg.seed);
    if train_idx.is_empty() {
        return Err(PoseError::Config(
            "no training images after the validation split".into(),
        ));
    }
    let kps = pvnet_keypoints(&ds.model, cfg.keypoints, cfg.seed);
    let net_cfg = NetConfig {
        keypoints: kps.len() as i64,
        base_channels: cfg.base_channels,
    };
    let vs = nn::VarStore::new(device);
    let net = PvNet::new(&vs.root(), net_cfg);
    let detection_scale = super::infer::detection_scale_for(ds, &train_idx, cfg.input_size);
    let info = model_info(
        cfg,
        net_cfg,
        &kps,
        &dataset_ref,
        &val_idx,
        &inputs_hash,
        detection_scale,
    );
    let mut est = PvNetEstimator::from_parts(ModelInfo { epochs: 0, ..info }, net, vs, device);
    est.set_model(ds.model.clone());
    let start_epoch = match checkpoints.resume {
        Some(dir) => resume_from(&mut est, dir, cfg, device)?,
        None => 0,
    };
    set_channels_last(&est.vs, true);
    let mut run = Run {
        ds,
        cfg,
        kps: &kps,
        val_idx: &val_idx,
        steps_per_epoch: train_idx.len().div_ceil(cfg.batch),
        checkpoints,
        started: std::time::Instant::now(),
        log: Vec::new(),
    };
    // Batches are made on a worker thread, one epoch ahead at most.
    let (tx, rx) = mpsc::sync_channel::<CpuBatch>(4);
    let stop = AtomicBool::new(false);
    let (kps_ref, train_ref, stop_ref) = (&kps, &train_idx, &stop);
    std::thread::scope(|s| -> Result<(), PoseError> {
        // The batch maker owns the sender: when it is done, a receive past the end fails.
        s.spawn(move || make_batches(ds, cfg, kps_ref, train_ref, start_epoch, &tx, stop_ref));
        let r = run.epochs(&mut est, start_epoch, &rx, observer, interrupt.as_deref());
        // Stops the batch maker (it may be blocked on a full queue: dropping rx frees it).
        stop.store(true, Ordering::Relaxed);
        drop(rx);
        r
    })?;
    set_channels_last(&est.vs, false);
    est.info.epochs = cfg.epochs;
    Ok(Trained {
        estimator: est,
        log: run.log,
    })
}

/// Loads the weights of the checkpoint in `dir` into `est`; the epoch to continue from.
fn resume_from(
    est: &mut PvNetEstimator,
    dir: &Path,
    cfg: &TrainConfig,
    device: tch::Device,
) -> Result<usize, PoseError> {
    let prev = PvNetEstimator::load(dir, device)?;
    if prev.info.net != est.info.net
        || prev.info.input_size != cfg.input_size
        || prev.info.keypoints != est.info.keypoints
    {
        return Err(PoseError::BadFile {
            path: dir.join(MODEL_JSON),
            message: "the checkpoint's architecture or keypoints differ from the training settings"
                .into(),
        });
    }
    est.vs
        .load(dir.join(WEIGHTS))
        .map_err(|e| PoseError::Torch(e.to_string()))?;
    Ok(prev.info.epochs.min(cfg.epochs))
}

/// The batch maker: every epoch's shuffled training examples (augmented, seeded per epoch),
/// `cfg.batch` at a time, until the epochs are done or `stop` is set.
fn make_batches(
    ds: &PoseDataset,
    cfg: &TrainConfig,
    kps: &[Point3<f64>],
    train_idx: &[usize],
    start_epoch: usize,
    tx: &mpsc::SyncSender<CpuBatch>,
    stop: &AtomicBool,
) {
    let plane = (cfg.input_size as usize).pow(2);
    for epoch in start_epoch..cfg.epochs {
        let mut rng = crate::math::stage_rng(cfg.seed, "train-batches", epoch as u64);
        let mut order = train_idx.to_vec();
        order.shuffle(&mut rng);
        for chunk in order.chunks(cfg.batch) {
            let mut b = CpuBatch {
                input: Vec::with_capacity(chunk.len() * 3 * plane),
                mask: Vec::with_capacity(chunk.len() * plane),
                vectors: Vec::with_capacity(chunk.len() * 2 * kps.len() * plane),
                n: chunk.len(),
            };
            for &i in chunk {
                let s = &ds.samples[i];
                let label = TurnedLabels::label_or_pose(cfg.turned_labels, &s.pose);
                let ex = training_example(ds, s, &label, kps, cfg.input_size, true, &mut rng);
                b.input.extend_from_slice(&ex.input);
                b.mask.extend_from_slice(&ex.mask);
                b.vectors.extend_from_slice(&ex.vectors);
            }
            if stop.load(Ordering::Relaxed) || tx.send(b).is_err() {
                return;
            }
        }
    }
}

/// What the training loop keeps across epochs.
struct Run<'a> {
    ds: &'a PoseDataset,
    cfg: &'a TrainConfig,
    kps: &'a [Point3<f64>],
    val_idx: &'a [usize],
    steps_per_epoch: usize,
    checkpoints: Checkpoints<'a>,
    started: std::time::Instant,
    log: Vec<EpochLog>,
}

impl Run<'_> {
    /// The epochs from `start_epoch`: steps on the batches, validation and checkpoints.
    fn epochs(
        &mut self,
        est: &mut PvNetEstimator,
        start_epoch: usize,
        rx: &mpsc::Receiver<CpuBatch>,
        observer: &mut dyn TrainObserver,
        interrupt: Option<&AtomicBool>,
    ) -> Result<(), PoseError> {
        let cfg = self.cfg;
        let mut opt = nn::Adam::default()
            .build(&est.vs, cfg.lr)
            .map_err(|e| PoseError::Torch(e.to_string()))?;
        let total_steps = (self.steps_per_epoch * cfg.epochs).max(1);
        let mut step = start_epoch * self.steps_per_epoch;
        for epoch in start_epoch..cfg.epochs {
            let mut sums = [0.0; 3];
            let mut count = 0usize;
            for k in 0..self.steps_per_epoch {
                if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                    return Err(PoseError::Interrupted);
                }
                let Ok(b) = rx.recv() else { break };
                opt.set_lr(opt_lr(cfg, step, total_steps));
                let losses = self.step(est, &mut opt, &b);
                let l = losses[0];
                if !l.is_finite() {
                    return Err(PoseError::Torch(format!(
                        "the loss became {l} at epoch {} step {}",
                        epoch + 1,
                        k + 1
                    )));
                }
                for (s, v) in sums.iter_mut().zip(losses) {
                    *s += v;
                }
                count += 1;
                step += 1;
                observer.step(epoch + 1, k + 1, self.steps_per_epoch, l);
            }
            let mean = sums.map(|s| s / count.max(1) as f64);
            let val_add_s = self.validate_and_save(est, epoch)?;
            let entry = EpochLog {
                epoch: epoch + 1,
                loss: mean[0],
                seg_loss: mean[1],
                vec_loss: mean[2],
                lr: opt_lr(cfg, step, total_steps),
                val_add_s,
                seconds: self.started.elapsed().as_secs_f64(),
            };
            observer.epoch(&entry);
            self.log.push(entry);
        }
        Ok(())
    }

    /// One optimiser step on a batch: the total, segmentation and vector-field losses.
    fn step(&self, est: &mut PvNetEstimator, opt: &mut nn::Optimizer, b: &CpuBatch) -> [f64; 3] {
        let (n, size, kcount) = (b.n as i64, self.cfg.input_size as i64, self.kps.len());
        let device = est.vs.device();
        let x = channels_last(
            &Tensor::from_slice(&b.input)
                .view([n, 3, size, size])
                .to_device(device),
        );
        let m = Tensor::from_slice(&b.mask)
            .view([n, size, size])
            .to_device(device);
        let v = channels_last(
            &Tensor::from_slice(&b.vectors)
                .view([n, 2 * kcount as i64, size, size])
                .to_device(device),
        );
        let (seg, vec) = est.net.forward(&x, true);
        let seg_loss = seg.cross_entropy_loss::<Tensor>(&m, None, Reduction::Mean, -100, 0.0);
        let w = m.unsqueeze(1).to_kind(Kind::Float);
        let vec_loss = (&vec * &w).smooth_l1_loss(&(&v * &w), Reduction::Sum, 1.0)
            / (w.sum(Kind::Float) * (2 * kcount) as f64 + 1.0);
        let loss = &seg_loss + &vec_loss;
        opt.backward_step(&loss);
        [
            loss.double_value(&[]),
            seg_loss.double_value(&[]),
            vec_loss.double_value(&[]),
        ]
    }

    /// ADD-S accuracy on the held-out images every `val_every` epochs and after the last, and
    /// a checkpoint with each validation before the last.
    fn validate_and_save(
        &self,
        est: &mut PvNetEstimator,
        epoch: usize,
    ) -> Result<Option<f64>, PoseError> {
        let cfg = self.cfg;
        let last = epoch + 1 == cfg.epochs;
        let due = last || (cfg.val_every > 0 && (epoch + 1).is_multiple_of(cfg.val_every));
        if self.val_idx.is_empty() || !due {
            return Ok(None);
        }
        let n = self.val_idx.len().min(cfg.val_images);
        let acc = validate(self.ds, est, &self.val_idx[..n]).0;
        if !last && let Some(dir) = self.checkpoints.save_to {
            est.info.epochs = epoch + 1;
            save_model(est, dir)?;
        }
        Ok(Some(acc))
    }
}

fn opt_lr(cfg: &TrainConfig, step: usize, total: usize) -> f64 {
    cfg.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / total as f64).cos()))
}

fn model_info(
    cfg: &TrainConfig,
    net: NetConfig,
    kps: &[Point3<f64>],
    dataset: &DatasetRef,
    val: &[usize],
    inputs_hash: &str,
    detection_scale: f64,
) -> ModelInfo {
    ModelInfo {
        format: "simrig-pose-model-1".into(),
        architecture: ARCHITECTURE.into(),
        net,
        input_size: cfg.input_size,
        keypoints: kps.iter().map(|p| [p.x, p.y, p.z]).collect(),
        crop_fill: cfg.crop_fill,
        dataset: dataset.clone(),
        val_indices: val.to_vec(),
        epochs: 0,
        simrig: crate::VERSION.into(),
        inputs_hash: inputs_hash.into(),
        turned_labels: cfg.turned_labels,
        detection_scale: Some(detection_scale),
        mixed_in: Vec::new(),
    }
}

/// ADD-S accuracy (< 10 % of the model diameter) on the given samples, and the mean ADD-S (m).
pub fn validate(ds: &PoseDataset, est: &mut dyn PoseEstimator, idx: &[usize]) -> (f64, f64) {
    let pts = model_points(&ds.model, 500);
    let diameter = ds.model.diameter();
    let (mut ok, mut sum) = (0usize, 0.0);
    for &i in idx {
        let s = &ds.samples[i];
        let img = ds.image(i);
        let e = match est.estimate(&img, &ds.k) {
            Ok(e) => add_s(&pts, &e.pose, &s.pose),
            Err(_) => f64::INFINITY,
        };
        if e < ADD_THRESHOLD * diameter {
            ok += 1;
        }
        sum += e.min(diameter);
    }
    (
        ok as f64 / idx.len().max(1) as f64,
        sum / idx.len().max(1) as f64,
    )
}

/// Saves a model folder atomically: `<dir>.partial/` written, then renamed over `dir`.
pub fn save_model(est: &PvNetEstimator, dir: &Path) -> Result<PathBuf, PoseError> {
    let partial = crate::record::atomic::unique_partial(dir);
    let io = |path: &Path, e: std::io::Error| PoseError::Io {
        path: path.to_path_buf(),
        cause: e,
    };
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(|e| io(&partial, e))?;
    }
    std::fs::create_dir_all(&partial).map_err(|e| io(&partial, e))?;
    // Contiguous copies: a checkpoint taken while training holds the NHWC layout.
    let vars: Vec<(String, Tensor)> = est
        .vs
        .variables()
        .into_iter()
        .map(|(k, v)| (k, v.contiguous()))
        .collect();
    Tensor::write_safetensors(&vars, partial.join(WEIGHTS))
        .map_err(|e| PoseError::Torch(e.to_string()))?;
    let json =
        serde_json::to_string_pretty(&est.info).map_err(|e| PoseError::Torch(e.to_string()))?;
    std::fs::write(partial.join(MODEL_JSON), json).map_err(|e| io(&partial, e))?;
    if let Some(m) = est.model() {
        std::fs::write(
            partial.join(super::infer::MODEL_PLY),
            crate::dataset::pvnet::model_ply(m),
        )
        .map_err(|e| io(&partial, e))?;
    }
    crate::record::atomic::replace_dir(&partial, dir).map_err(|e| io(dir, e))?;
    Ok(dir.to_path_buf())
}
