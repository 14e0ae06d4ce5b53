//! Inference: find the part in a downscaled full view, crop around it, segment and predict the
//! vector field, vote the keypoints (RANSAC), then solve the uncertainty-weighted PnP.

use super::PoseError;
use super::data::{Crop, Image, normalise};
use super::net::{NetConfig, PvNet};
use super::pnp::{Correspondence, solve_pnp};
use super::voting::{VotingConfig, vote};
use crate::camera::Intrinsics;
use crate::dataset::geometry::BitMask;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

/// The file name of the weights inside a model folder.
pub const WEIGHTS: &str = "weights.safetensors";
/// The file name of the part model kept beside the weights.
pub const MODEL_PLY: &str = "model.ply";
/// The file name of the model description.
pub const MODEL_JSON: &str = "model.json";

/// `model.json`: everything needed to rebuild and use the network.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ModelInfo {
    /// Format tag.
    pub format: String,
    /// Network architecture name.
    pub architecture: String,
    /// Architecture parameters.
    pub net: NetConfig,
    /// Square crop size fed to the network (px).
    pub input_size: u32,
    /// Keypoints in the part frame (m); the last is the centre.
    pub keypoints: Vec<[f64; 3]>,
    /// Fraction of the crop the part's bounding box fills at inference.
    pub crop_fill: f64,
    /// The training dataset: folder and manifest hash.
    pub dataset: DatasetRef,
    /// Sample indices held out for validation / evaluation.
    pub val_indices: Vec<usize>,
    /// Epochs trained.
    pub epochs: usize,
    /// simrig version.
    pub simrig: String,
    /// Hash of the inputs that made this model (dataset manifest + training settings).
    pub inputs_hash: String,
}

/// A reference to the dataset a model was trained on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DatasetRef {
    /// Folder.
    pub dir: PathBuf,
    /// SHA-256 of its `manifest.json` (empty when it has none).
    pub manifest_sha256: String,
}

/// The architecture tag written to and checked in `model.json`.
pub const ARCHITECTURE: &str = "simrig-pvnet-resunet-v1";

/// Time spent per stage of one estimate (ms).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct StageTimes {
    /// Both network passes, with resampling.
    pub network_ms: f64,
    /// Keypoint voting.
    pub voting_ms: f64,
    /// PnP.
    pub pnp_ms: f64,
}

/// One pose estimate.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// `camera_from_part`.
    pub pose: Isometry3<f64>,
    /// Voted keypoints in image pixels (empty for an exact pose).
    pub keypoints_2d: Vec<Vector2<f64>>,
    /// The predicted mask at full resolution (empty for an exact pose).
    pub mask: Vec<bool>,
    /// Timing.
    pub times: StageTimes,
}

impl Estimate {
    /// A pose known exactly (the trial's oracle, which reads it from the scene).
    pub fn exact(camera_from_part: Isometry3<f64>) -> Self {
        Self {
            pose: camera_from_part,
            keypoints_2d: Vec::new(),
            mask: Vec::new(),
            times: StageTimes::default(),
        }
    }
}

/// Something that estimates the part's pose from a camera image.
pub trait PoseEstimator {
    /// A short name (`pvnet`).
    fn name(&self) -> &str;
    /// Estimates `camera_from_part` from the image alone.
    /// `Err(PoseError::NotFound)` when the part is not in the image.
    fn estimate(&mut self, image: &Image, k: &Intrinsics) -> Result<Estimate, PoseError>;
}

/// The trained network with its description.
pub struct PvNetEstimator {
    /// `model.json`.
    pub info: ModelInfo,
    pub(crate) net: PvNet,
    pub(crate) vs: nn::VarStore,
    /// The part model (`model.ply` beside the weights): its silhouette refines the depth.
    /// With it, whether it is closed and outward-facing (its outline then needs only the
    /// front faces). Set through [`PvNetEstimator::set_model`].
    model: Option<SilhouetteModel>,
    /// Refine the pose by silhouette overlap after the area-based depth (default true).
    pub refine_silhouette: bool,
    device: Device,
    /// Voting settings.
    pub voting: VotingConfig,
    /// The number format the network runs in (see [`Precision`]).
    precision: Precision,
    /// The full-view detection pass's long side, as a multiple of the network's input size
    /// (default 0.5: a 64×48 view for 128-pixel crops; it only places the crop, and costs a
    /// fifth of a crop pass where 1.25 cost more than a whole one).
    pub detection_scale: f64,
}

/// The number format of the network's inference pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit floats, as trained: outputs identical to the training-time network.
    F32,
    /// bfloat16 weights and activations, channels-last: on a CPU with bf16 arithmetic (AMX or
    /// AVX-512 BF16) oneDNN runs a crop ~3x faster than in f32; keypoints and masks move by
    /// rounding only (BENCHMARKS.md compares the held-out figures).
    Bf16,
}

impl Precision {
    /// For inference on `device`: bf16 on a CPU that computes in it, f32 elsewhere (CUDA, or
    /// a CPU that would only emulate bf16). [`crate::settings`]' precision overrides.
    pub fn auto(device: Device) -> Self {
        if let Some(p) = crate::settings::get().precision {
            return p;
        }
        if device != Device::Cpu {
            return Self::F32;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512bf16") {
            return Self::Bf16;
        }
        Self::F32
    }

    /// `f32` / `bf16`.
    pub fn name(self) -> &'static str {
        match self {
            Self::F32 => "f32",
            Self::Bf16 => "bf16",
        }
    }
}

/// The same values with an NHWC memory layout (strides), shape unchanged.
fn channels_last(t: &Tensor) -> Tensor {
    t.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

/// The device: CUDA when available, else CPU (logged by the caller).
pub fn pick_device() -> Device {
    if tch::Cuda::is_available() {
        Device::Cuda(0)
    } else {
        Device::Cpu
    }
}

/// A human-readable name of the device.
pub fn device_name(d: Device) -> String {
    match d {
        Device::Cuda(i) => format!("CUDA:{i}"),
        _ => format!("CPU ({} threads)", tch::get_num_threads()),
    }
}

impl PvNetEstimator {
    /// Loads `model.json` and the weights from `dir`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PoseError> {
        let mj = dir.join(MODEL_JSON);
        let text =
            crate::input::read_text_bounded(&mj, crate::input::cap::REPORT).map_err(|e| {
                PoseError::Io {
                    path: mj.clone(),
                    cause: e,
                }
            })?;
        let info: ModelInfo = serde_json::from_str(&text).map_err(|e| PoseError::BadFile {
            path: mj.clone(),
            message: format!("line {}: {e}", e.line()),
        })?;
        if info.architecture != ARCHITECTURE {
            return Err(PoseError::BadFile {
                path: mj,
                message: format!(
                    "architecture `{}` is not `{ARCHITECTURE}`: retrain with `simrig train`",
                    info.architecture
                ),
            });
        }
        // The same ranges the scenario's training settings allow: a hand-edited or hostile
        // model.json must be an error here, not a panic inside libtorch or a huge allocation.
        let bad = |message: String| PoseError::BadFile {
            path: mj.clone(),
            message,
        };
        if !(4..=256).contains(&info.net.base_channels) {
            return Err(bad(format!(
                "net.base_channels {}: expected 4 to 256",
                info.net.base_channels
            )));
        }
        if !(4..=64).contains(&info.net.keypoints) {
            return Err(bad(format!(
                "net.keypoints {}: expected 4 to 64",
                info.net.keypoints
            )));
        }
        if info.keypoints.len() as i64 != info.net.keypoints {
            return Err(bad(format!(
                "{} keypoints listed for a net with {}",
                info.keypoints.len(),
                info.net.keypoints
            )));
        }
        if info.keypoints.iter().flatten().any(|c| !c.is_finite()) {
            return Err(bad("keypoints: expected finite coordinates".into()));
        }
        if !(info.crop_fill > 0.05 && info.crop_fill <= 1.0) {
            return Err(bad(format!(
                "crop_fill {}: expected a fraction in (0.05, 1]",
                info.crop_fill
            )));
        }
        if !info.input_size.is_multiple_of(8) || !(32..=1024).contains(&info.input_size) {
            return Err(bad(format!(
                "input_size {}: expected a multiple of 8 from 32 to 1024",
                info.input_size
            )));
        }
        let mut vs = nn::VarStore::new(device);
        let net = PvNet::new(&vs.root(), info.net);
        let wp = dir.join(WEIGHTS);
        vs.load(&wp).map_err(|e| PoseError::BadFile {
            path: wp.clone(),
            message: format!("weights do not fit the architecture in model.json: {e}"),
        })?;
        let mut est = Self::from_parts(info, net, vs, device);
        let ply = dir.join(MODEL_PLY);
        if ply.exists() {
            est.set_model(crate::dataset::pvnet::read_ply(&ply)?);
        }
        Ok(est)
    }

    /// [`PvNetEstimator::load`] for inference: the network in [`Precision::auto`]'s format.
    pub fn load_for_inference(dir: &Path, device: Device) -> Result<Self, PoseError> {
        let mut est = Self::load(dir, device)?;
        est.set_precision(Precision::auto(device));
        Ok(est)
    }

    /// Gives the estimator the part model whose silhouette refines its poses.
    pub fn set_model(&mut self, mesh: crate::assets::TriMeshData) {
        self.model = Some(SilhouetteModel::new(mesh));
    }

    /// The part model, if any.
    pub fn model(&self) -> Option<&crate::assets::TriMeshData> {
        self.model.as_ref().map(|m| &m.mesh)
    }

    /// Runs the network in `precision` from now on. To bf16 the weights are rounded (and laid
    /// out channels-last, the layout oneDNN's bf16 kernels take); back to f32 they keep the
    /// rounded values — load the model again for the exact ones.
    pub fn set_precision(&mut self, precision: Precision) {
        if precision == self.precision {
            return;
        }
        match precision {
            Precision::Bf16 => self.vs.bfloat16(),
            Precision::F32 => self.vs.float(),
        }
        tch::no_grad(|| {
            for (_, mut v) in self.vs.variables() {
                if v.dim() == 4 {
                    let laid_out = if precision == Precision::Bf16 {
                        channels_last(&v)
                    } else {
                        v.contiguous()
                    };
                    v.set_data(&laid_out);
                }
            }
        });
        self.precision = precision;
    }

    /// The number format the network runs in.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Wraps a network being trained (shares its variables).
    pub fn from_parts(info: ModelInfo, net: PvNet, vs: nn::VarStore, device: Device) -> Self {
        Self {
            info,
            net,
            vs,
            model: None,
            refine_silhouette: true,
            device,
            voting: VotingConfig::default(),
            precision: Precision::F32,
            detection_scale: 0.5,
        }
    }

    /// Runs the network on one crop: part probability map and vectors, `[H·W]`, `[2K, H·W]`.
    fn run(&self, image: &Image, crop: &Crop) -> Result<(Vec<bool>, Vec<f32>), PoseError> {
        let plane = (crop.width * crop.height) as usize;
        let mut buf = vec![0f32; 3 * plane];
        crop.sample_rgb(&image.rgb, image.width, image.height, &mut buf);
        normalise(&mut buf);
        let mut x = Tensor::from_slice(&buf)
            .view([1, 3, crop.height as i64, crop.width as i64])
            .to_device(self.device);
        if self.precision == Precision::Bf16 {
            x = channels_last(&x.to_kind(Kind::BFloat16));
        }
        // One copy of the head's output; the part is where its logit beats the background's.
        let out = tch::no_grad(|| self.net.forward_head(&x, false))
            .to_device(Device::Cpu)
            .to_kind(Kind::Float)
            .contiguous();
        let channels = out.size()[1] as usize;
        let mut raw = vec![0f32; channels * plane];
        out.f_copy_data(&mut raw, channels * plane)
            .map_err(|e| PoseError::Torch(e.to_string()))?;
        let fg: Vec<bool> = (0..plane).map(|i| raw[plane + i] > raw[i]).collect();
        raw.drain(..2 * plane);
        Ok((fg, raw))
    }

    /// The full-view detection size: `detection_scale` × the input size on the long side (at
    /// least 64 px), multiples of 8.
    fn detection_size(&self, w: u32, h: u32) -> (u32, u32) {
        let long =
            ((self.info.input_size as f64 * self.detection_scale / 8.0).round() as u32 * 8).max(64);
        let (dw, dh) = if w >= h {
            (
                long,
                ((h as f64 * long as f64 / w as f64 / 8.0).round() as u32 * 8).max(8),
            )
        } else {
            (
                ((w as f64 * long as f64 / h as f64 / 8.0).round() as u32 * 8).max(8),
                long,
            )
        };
        (dw, dh)
    }
}

impl PoseEstimator for PvNetEstimator {
    fn name(&self) -> &str {
        "pvnet"
    }

    fn estimate(&mut self, image: &Image, k: &Intrinsics) -> Result<Estimate, PoseError> {
        if (image.width, image.height) != (k.width, k.height) {
            return Err(PoseError::ImageSize {
                got: (image.width, image.height),
                expected: (k.width, k.height),
            });
        }
        let t0 = Instant::now();
        // Pass 1: where is the part?
        let (dw, dh) = self.detection_size(image.width, image.height);
        let full = Crop::full(image.width, image.height, dw, dh);
        let (fg, _) = self.run(image, &full)?;
        let pts = foreground_in_image(&fg, &full);
        if pts.len() < 4 {
            return Err(PoseError::NotFound(
                "the segmentation found no part in the image".into(),
            ));
        }
        let (lo, hi) = robust_extent(&pts, full.sx.max(full.sy));
        // Pass 2: a crop around it at the scale the network knows best; once more when the
        // crop's own segmentation says the part's extent differs by more than 25 %.
        let size = self.info.input_size;
        let (mut lo, mut hi) = (lo, hi);
        let mut pass = 0;
        let (crop, fg2, vecs) = loop {
            let side = ((hi - lo).max() / self.info.crop_fill).max(16.0);
            let c = (lo + hi) / 2.0;
            let crop = Crop::square(c.x, c.y, side, size);
            let (fg2, vecs) = self.run(image, &crop)?;
            pass += 1;
            if pass >= 2 {
                break (crop, fg2, vecs);
            }
            let pts = foreground_in_image(&fg2, &crop);
            if pts.len() < 8 {
                break (crop, fg2, vecs);
            }
            let (l2, h2) = robust_extent(&pts, crop.sx);
            let new_side = (h2 - l2).max() / self.info.crop_fill;
            if (new_side / side - 1.0).abs() < 0.25 && ((l2 + h2) / 2.0 - c).norm() < 0.1 * side {
                break (crop, fg2, vecs);
            }
            (lo, hi) = (l2, h2);
        };
        let network_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let plane = (size * size) as usize;
        let idx: Vec<usize> = (0..plane).filter(|&i| fg2[i]).collect();
        if idx.len() < 8 {
            return Err(PoseError::NotFound(format!(
                "only {} part pixels in the crop",
                idx.len()
            )));
        }
        let px: Vec<Vector2<f64>> = idx
            .iter()
            .map(|&i| Vector2::new((i % size as usize) as f64, (i / size as usize) as f64))
            .collect();
        let kcount = self.info.keypoints.len();
        // Each keypoint's RANSAC draws from its own seeded stream: an estimate is a function of
        // its image alone (shards and reruns agree), however the keypoints are shared out.
        let voting = self.voting;
        let vote_one = |kk: usize| {
            let dirs: Vec<Vector2<f64>> = idx
                .iter()
                .map(|&i| {
                    Vector2::new(
                        vecs[2 * kk * plane + i] as f64,
                        vecs[(2 * kk + 1) * plane + i] as f64,
                    )
                })
                .collect();
            vote(
                &px,
                &dirs,
                &voting,
                &mut crate::math::stage_rng(0, "voting", kk as u64),
            )
        };
        // Half the keypoints on a second core (the network's threads are idle meanwhile).
        let voted = on_two_cores(kcount, vote_one);
        let mut corr = Vec::with_capacity(kcount);
        let mut kp2d = Vec::with_capacity(kcount);
        for (kk, v) in voted.into_iter().enumerate() {
            let Some(v) = v else { continue };
            let pos = crop.to_image(v.position);
            let cov = v.covariance * (crop.sx * crop.sy);
            kp2d.push(pos);
            let m = self.info.keypoints[kk];
            corr.push(Correspondence {
                model: Point3::new(m[0], m[1], m[2]),
                pixel: pos,
                covariance: Some(cov),
            });
        }
        let voting_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t2 = Instant::now();
        let sol =
            solve_pnp(&corr, k).map_err(|e| PoseError::NotFound(format!("PnP failed: {e}")))?;
        // Silhouette refinement. A monocular keypoint pose is least certain along the viewing
        // ray (and in tilt), while the segmentation is sharp: first slide the pose along its
        // ray until the model's silhouette has the segmented area (the area scales as 1/z²),
        // then a local search of the 6 pose parameters for the best overlap of the model's
        // silhouette with the segmented part ([`fit_silhouette`]), both in the crop's pixels.
        let mut pose = sol.pose;
        if let Some(model) = &self.model {
            let seg_px = idx.len() as f64;
            let seg = BitMask::from_bools(&fg2, size as usize, size as usize);
            let (mut sil, mut crossings) = (BitMask::new(size as usize, size as usize), Vec::new());
            for _ in 0..4 {
                model.draw(&pose, k, &crop, &mut sil, &mut crossings);
                let a = sil.count() as f64;
                if a < 16.0 || seg_px < 16.0 {
                    break;
                }
                let s = (a / seg_px).sqrt().clamp(0.7, 1.4);
                pose.translation.vector *= s;
                if (s - 1.0).abs() < 1e-3 {
                    break;
                }
            }
            if self.refine_silhouette {
                pose = fit_silhouette(model, &pose, k, &crop, &seg, HIDDEN_WEIGHT).0;
            }
        }
        let pnp_ms = t2.elapsed().as_secs_f64() * 1e3;
        // The mask at full resolution, from the crop.
        let mut mask = vec![false; (image.width * image.height) as usize];
        for &i in &idx {
            let p = crop.to_image(Vector2::new(
                (i % size as usize) as f64,
                (i / size as usize) as f64,
            ));
            let r = (crop.sx / 2.0).ceil() as i64;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (x, y) = (p.x.round() as i64 + dx, p.y.round() as i64 + dy);
                    if x >= 0 && y >= 0 && (x as u32) < image.width && (y as u32) < image.height {
                        mask[(y as u32 * image.width + x as u32) as usize] = true;
                    }
                }
            }
        }
        Ok(Estimate {
            pose,
            keypoints_2d: kp2d,
            mask,
            times: StageTimes {
                network_ms,
                voting_ms,
                pnp_ms,
            },
        })
    }
}

/// The extent of the detected pixels with isolated false positives ignored: the 2nd and 98th
/// percentiles, widened by one detection pixel.
fn robust_extent(pts: &[Vector2<f64>], pixel: f64) -> (Vector2<f64>, Vector2<f64>) {
    let mut xs: Vec<f64> = pts.iter().map(|p| p.x).collect();
    let mut ys: Vec<f64> = pts.iter().map(|p| p.y).collect();
    xs.sort_by(f64::total_cmp);
    ys.sort_by(f64::total_cmp);
    let q = |v: &[f64], f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    (
        Vector2::new(q(&xs, 0.02) - pixel, q(&ys, 0.02) - pixel),
        Vector2::new(q(&xs, 0.98) + pixel, q(&ys, 0.98) + pixel),
    )
}

/// The mean of the model's vertices (the point the silhouette search turns the part about).
fn centroid(mesh: &crate::assets::TriMeshData) -> Point3<f64> {
    Point3::from(
        mesh.vertices
            .iter()
            .fold(Vector3::zeros(), |a, v| a + v.coords)
            / mesh.vertices.len().max(1) as f64,
    )
}

/// The foreground pixels of a network output over `crop`, in image pixels.
fn foreground_in_image(fg: &[bool], crop: &Crop) -> Vec<Vector2<f64>> {
    let w = crop.width as usize;
    (0..fg.len())
        .filter(|&i| fg[i])
        .map(|i| crop.to_image(Vector2::new((i % w) as f64, (i / w) as f64)))
        .collect()
}

/// The part model whose silhouette refines a pose, prepared once: whether it is closed and
/// outward-facing (then only front faces count), and its outline model when it is (the fast
/// fill the search uses).
struct SilhouetteModel {
    mesh: crate::assets::TriMeshData,
    closed: bool,
    outline: Option<crate::dataset::geometry::OutlineModel>,
}

impl SilhouetteModel {
    fn new(mesh: crate::assets::TriMeshData) -> Self {
        let closed = mesh.is_closed_outward();
        let outline = if closed {
            crate::dataset::geometry::OutlineModel::new(&mesh)
        } else {
            None
        };
        Self {
            mesh,
            closed,
            outline,
        }
    }

    /// The model's silhouette in crop pixels (a pixel is set when its centre is inside).
    /// `crossings` is the outline fill's scratch.
    fn draw(
        &self,
        pose: &Isometry3<f64>,
        k: &Intrinsics,
        crop: &Crop,
        out: &mut BitMask,
        crossings: &mut Vec<(i64, f64, i32)>,
    ) {
        let to_crop = |u, v| {
            let p = crop.to_crop(Vector2::new(u, v));
            (p.x, p.y)
        };
        if let Some(outline) = &self.outline
            && outline
                .rasterize(pose, k, to_crop, out, crossings)
                .is_some()
        {
            return;
        }
        crate::dataset::geometry::rasterize_silhouette_bits(
            &self.mesh,
            pose,
            k,
            to_crop,
            self.closed,
            out,
        );
    }
}

/// `f(0)`, …, `f(n − 1)` in that order, the second half on another thread when the machine has
/// more than one core: the results do not depend on how the work was shared.
fn on_two_cores<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n < 2 || !std::thread::available_parallelism().is_ok_and(|c| c.get() > 1) {
        return (0..n).map(f).collect();
    }
    let split = n / 2;
    std::thread::scope(|scope| {
        let second = scope.spawn(|| (split..n).map(&f).collect::<Vec<_>>());
        let mut first: Vec<T> = (0..split).map(&f).collect();
        // A panic on the other thread is a bug; it surfaces here.
        first.extend(
            second
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e)),
        );
        first
    })
}

/// The silhouette fit: a local search from `start`, and when its score stays below
/// [`RESTART_BELOW`] — the search may have started in the wrong basin, usually the tilt —
/// four more from the result tilted ±12° about the camera's x and y axes (two of them on a
/// second core); the best of all. `hidden_weight` as in [`overlap_score`].
fn fit_silhouette(
    model: &SilhouetteModel,
    start: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    hidden_weight: f64,
) -> (Isometry3<f64>, f64) {
    let (pose, score) = search_silhouette(model, start, k, crop, seg, 150, hidden_weight);
    if score >= RESTART_BELOW {
        return (pose, score);
    }
    let c = pose * centroid(&model.mesh);
    let restart = |axis: Vector3<f64>| {
        let r = UnitQuaternion::from_scaled_axis(axis * 12f64.to_radians());
        let t = r * (pose.translation.vector - c.coords) + c.coords;
        let from = Isometry3::from_parts(Translation3::from(t), r * pose.rotation);
        search_silhouette(model, &from, k, crop, seg, 60, hidden_weight)
    };
    let axes = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()];
    let candidates = on_two_cores(axes.len(), |i| restart(axes[i]));
    candidates.into_iter().fold(
        (pose, score),
        |best, cand| if cand.1 > best.1 { cand } else { best },
    )
}

/// How much a model-silhouette pixel outside the segmentation counts against a pose,
/// relative to a segmented pixel outside the silhouette. Less than one: the part may be partly
/// hidden (by a box beside it, the tray's wall), and a hidden part's model rightly covers pixels
/// the network did not segment, while segmented pixels the model misses are errors whatever
/// hides what. With 1 (plain IoU) the search shrinks an occluded part's silhouette onto its
/// visible remainder, placing it centimetres too far; 0.5 fixed most of those on a dataset
/// rendered only for choosing it (BENCHMARKS.md).
const HIDDEN_WEIGHT: f64 = 0.5;

/// Below this overlap score the silhouette search restarts from tilted poses.
const RESTART_BELOW: f64 = 0.95;

/// The silhouette search's objective: the overlap `inter` of the model silhouette (`sil`
/// pixels) with the segmentation (`seg` pixels), over their union with the silhouette's excess
/// weighted by `hidden_weight` ([`HIDDEN_WEIGHT`]; 1 is plain IoU). 1 for a perfect fit.
fn overlap_score(inter: f64, sil: f64, seg: f64, hidden_weight: f64) -> f64 {
    let den = inter + hidden_weight * (sil - inter) + (seg - inter);
    if den <= 0.0 { 0.0 } else { inter / den }
}

/// Local search (coordinate descent with shrinking steps) of the pose's 6 parameters — the
/// translation in the camera frame and small rotations about the camera axes through the part —
/// for the best [`overlap_score`] of the model's silhouette with the segmentation `seg`, in crop
/// pixels, from `start`, for at most `max_evals` evaluations; `hidden_weight` as in
/// [`overlap_score`].
#[allow(clippy::too_many_arguments)]
fn search_silhouette(
    model: &SilhouetteModel,
    start: &Isometry3<f64>,
    k: &Intrinsics,
    crop: &Crop,
    seg: &BitMask,
    max_evals: usize,
    hidden_weight: f64,
) -> (Isometry3<f64>, f64) {
    let mut buf = BitMask::new(seg.width, seg.height);
    let mut crossings = Vec::new();
    let seg_count = seg.count() as f64;
    let mesh = &model.mesh;
    let mut score = |p: &Isometry3<f64>| -> f64 {
        model.draw(p, k, crop, &mut buf, &mut crossings);
        let (inter, _) = buf.overlap(seg);
        overlap_score(inter as f64, buf.count() as f64, seg_count, hidden_weight)
    };
    let centre = centroid(mesh).coords;
    let apply = |p: &Isometry3<f64>, d: &[f64; 6]| -> Isometry3<f64> {
        let c = p * Point3::from(centre);
        let r = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]));
        let rot = r * p.rotation;
        // Rotate about the part's centre, then translate.
        let t = r * (p.translation.vector - c.coords) + c.coords + Vector3::new(d[0], d[1], d[2]);
        Isometry3::from_parts(Translation3::from(t), rot)
    };
    let z = start.translation.vector.z.max(1e-3);
    let px = z * crop.sx / k.fx; // one crop pixel at the part's depth, in metres
    let mut steps = [px, px, 0.01 * z, 0.03, 0.03, 0.03];
    let mut best = *start;
    let mut best_score = score(&best);
    let mut evals = 0;
    for _round in 0..5 {
        let mut improved = true;
        while improved && evals < max_evals {
            improved = false;
            for i in 0..6 {
                for sign in [1.0, -1.0] {
                    let mut d = [0.0; 6];
                    d[i] = sign * steps[i];
                    let cand = apply(&best, &d);
                    let s = score(&cand);
                    evals += 1;
                    if s > best_score + 1e-9 {
                        best = cand;
                        best_score = s;
                        improved = true;
                        break;
                    }
                }
            }
        }
        steps.iter_mut().for_each(|s| *s *= 0.5);
    }
    (best, best_score)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box mesh (half extents), the part frame at its bottom centre.
    fn part_box() -> crate::assets::TriMeshData {
        let h = [0.011, 0.008, 0.017];
        let vertices = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 4 != 0 { h[0] } else { -h[0] },
                    if i & 2 != 0 { h[1] } else { -h[1] },
                    if i & 1 != 0 { 2.0 * h[2] } else { 0.0 },
                )
            })
            .collect();
        let triangles = vec![
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ];
        crate::assets::TriMeshData {
            vertices,
            triangles,
        }
    }

    fn start_score(
        mesh: &crate::assets::TriMeshData,
        p: &Isometry3<f64>,
        k: &Intrinsics,
        crop: &Crop,
        seg: &BitMask,
    ) -> f64 {
        let mut buf = BitMask::new(seg.width, seg.height);
        SilhouetteModel::new(mesh.clone()).draw(p, k, crop, &mut buf, &mut Vec::new());
        overlap_score(
            buf.overlap(seg).0 as f64,
            buf.count() as f64,
            seg.count() as f64,
            HIDDEN_WEIGHT,
        )
    }

    #[test]
    fn silhouette_refinement_recovers_depth_from_a_mask_and_improves_tilt() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = part_box();
        assert!(mesh.is_closed_outward());
        let truth = Isometry3::from_parts(
            Translation3::new(0.01, -0.005, 0.22),
            UnitQuaternion::from_euler_angles(2.2, 0.3, 0.4),
        );
        let centre = truth * Point3::new(0.0, 0.0, 0.017);
        let (u, v) = k.project(&centre).expect("in view");
        let crop = Crop::square(u, v, 160.0, 128);
        let mut seg = BitMask::new(128, 128);
        // The target drawn with every triangle; the search fills the outline.
        let to_crop = |u, v| {
            let p = crop.to_crop(Vector2::new(u, v));
            (p.x, p.y)
        };
        crate::dataset::geometry::rasterize_silhouette_bits(
            &mesh, &truth, &k, to_crop, false, &mut seg,
        );
        assert!(seg.count() > 1000, "the part covers the crop");
        // 8 % too far and tilted by 4°.
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(4f64.to_radians(), 0.0, 0.0));
        let start = Isometry3::from_parts(
            Translation3::from(truth.translation.vector * 1.08),
            tilt * truth.rotation,
        );
        let model = SilhouetteModel::new(mesh.clone());
        assert!(model.outline.is_some(), "the search uses the outline fill");
        let (refined, score) =
            search_silhouette(&model, &start, &k, &crop, &seg, 300, HIDDEN_WEIGHT);
        let err = |p: &Isometry3<f64>| (p.translation.vector - truth.translation.vector).norm();
        assert!(score > 0.97, "final score {score}");
        assert!(
            err(&refined) < 0.25 * err(&start),
            "translation error {} → {}",
            err(&start),
            err(&refined)
        );
        // The outline constrains depth and position sharply, tilt less so: no worse than the start.
        assert!(
            refined.rotation.angle_to(&truth.rotation) < start.rotation.angle_to(&truth.rotation),
            "rotation error {}°",
            refined.rotation.angle_to(&truth.rotation).to_degrees()
        );
        assert!(score > super::tests::start_score(&mesh, &start, &k, &crop, &seg));
    }

    #[test]
    fn a_partly_hidden_part_is_not_pushed_away_to_fit_its_visible_remainder() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        let mesh = part_box();
        let truth = Isometry3::from_parts(
            Translation3::new(0.004, 0.002, 0.2),
            UnitQuaternion::from_euler_angles(2.0, 0.4, 0.6),
        );
        let (u, v) = k
            .project(&(truth * Point3::new(0.0, 0.0, 0.017)))
            .expect("in view");
        let crop = Crop::square(u, v, 150.0, 128);
        let model = SilhouetteModel::new(mesh.clone());
        let mut full = BitMask::new(128, 128);
        model.draw(&truth, &k, &crop, &mut full, &mut Vec::new());
        // A box in front hides the bottom quarter of the part's rows.
        let rows: Vec<usize> = (0..128)
            .filter(|&y| (0..128).any(|x| full.get(x, y)))
            .collect();
        let cut = rows[0] + (rows.len() as f64 * 0.75) as usize;
        let mut seen = BitMask::new(128, 128);
        for y in rows[0]..cut {
            for x in 0..128 {
                if full.get(x, y) {
                    seen.set(x, y);
                }
            }
        }
        assert!(seen.count() < full.count() * 17 / 20, "a real occlusion");
        // Started 5 % too far (a PnP depth error), the search comes back towards the truth.
        let start = Isometry3::from_parts(
            Translation3::from(truth.translation.vector * 1.05),
            truth.rotation,
        );
        let (found, _) = search_silhouette(&model, &start, &k, &crop, &seen, 300, HIDDEN_WEIGHT);
        let depth_err =
            |p: &Isometry3<f64>| (p.translation.vector.z - truth.translation.vector.z).abs();
        assert!(
            depth_err(&found) < 0.5 * depth_err(&start),
            "depth error {:.1} mm → {:.1} mm",
            depth_err(&start) * 1e3,
            depth_err(&found) * 1e3
        );
        // The same search on plain IoU, which a smaller outline over the visible remainder
        // suits, hardly corrects the depth.
        let (plain, _) = search_silhouette(&model, &start, &k, &crop, &seen, 300, 1.0);
        assert!(
            depth_err(&plain) > 0.8 * depth_err(&start),
            "plain IoU: depth error {:.1} mm → {:.1} mm",
            depth_err(&start) * 1e3,
            depth_err(&plain) * 1e3
        );
    }

    #[test]
    fn a_hostile_model_json_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let info = |base_channels: i64, input_size: u32, crop_fill: f64| ModelInfo {
            format: "simrig.model/1".into(),
            architecture: ARCHITECTURE.into(),
            net: NetConfig {
                keypoints: 9,
                base_channels,
            },
            input_size,
            keypoints: vec![[0.0; 3]; 9],
            crop_fill,
            dataset: DatasetRef {
                dir: dir.path().to_path_buf(),
                manifest_sha256: String::new(),
            },
            val_indices: vec![],
            epochs: 1,
            simrig: crate::VERSION.into(),
            inputs_hash: String::new(),
        };
        for (info, mention) in [
            (info(-1, 128, 0.7), "base_channels -1"),
            (info(100_000, 128, 0.7), "base_channels 100000"),
            (info(16, 65_536, 0.7), "input_size 65536"),
            (info(16, 128, -5.0), "crop_fill -5"),
        ] {
            std::fs::write(
                dir.path().join(MODEL_JSON),
                serde_json::to_string(&info).expect("json"),
            )
            .expect("write");
            let e = match PvNetEstimator::load(dir.path(), Device::Cpu) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{mention}: accepted"),
            };
            assert!(e.contains(mention) && e.contains("model.json"), "{e}");
        }
    }
}
