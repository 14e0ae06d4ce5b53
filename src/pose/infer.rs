//! Inference: find the part in a downscaled full view, crop around it, segment and predict the
//! vector field, vote the keypoints (RANSAC), then solve the uncertainty-weighted PnP.

use super::PoseError;
use super::data::{Crop, Image, normalise};
use super::net::PvNet;
use super::pnp::{Correspondence, solve_pnp};
use super::voting::{VotingConfig, vote};
use crate::camera::Intrinsics;
use crate::dataset::geometry::BitMask;
use nalgebra::{Point3, Vector2};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

pub use super::hypotheses::REFINED_HYPOTHESES;
use super::hypotheses::{Refinement, keypoint_hypotheses};
pub use super::model::{
    ARCHITECTURE, DatasetRef, Estimate, MODEL_JSON, MODEL_PLY, ModelInfo, PoseEstimator,
    StageTimes, WEIGHTS,
};
use super::silhouette::{KeypointDepth, SilhouetteModel, on_two_cores};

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
    /// How many poses of keypoint subsets are refined beside the all-keypoint one, the best
    /// overlap kept (default [`REFINED_HYPOTHESES`]; 0: the all-keypoint pose's fit only,
    /// ~22 ms faster per image).
    pub hypotheses: usize,
    device: Device,
    /// Voting settings.
    pub voting: VotingConfig,
    /// The number format the network runs in (see [`Precision`]).
    precision: Precision,
    /// The full-view detection pass's long side, as a multiple of the network's input size:
    /// `model.json`'s ([`detection_scale_for`]), or 0.5 for a model that has none (a 64×48
    /// view for 128-pixel crops, a fifth of a crop pass).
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
pub(super) fn channels_last(t: &Tensor) -> Tensor {
    t.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

/// Gives the convolution weights of `vs` the NHWC layout (`on`) or the contiguous NCHW one:
/// the values are the same, only the strides change. The trainer runs in NHWC (oneDNN's native
/// layout on CPU: no reorder around each convolution, the channels-last kernels for batch norm
/// and upsampling; 1.4x faster on 2 cores, BENCHMARKS.md), and so does bf16 inference.
pub(super) fn set_channels_last(vs: &nn::VarStore, on: bool) {
    tch::no_grad(|| {
        for (_, mut v) in vs.variables() {
            if v.dim() == 4 {
                let laid_out = if on {
                    channels_last(&v)
                } else {
                    v.contiguous()
                };
                v.set_data(&laid_out);
            }
        }
    });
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
        check_info(&info, &mj)?;
        if info.detection_scale.is_none() {
            tracing::info!(
                "{}: no detection_scale (a model from before it was stored): the detection pass \
                 runs at 0.5; `simrig train` sizes it for the part",
                mj.display()
            );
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
        set_channels_last(&self.vs, precision == Precision::Bf16);
        self.precision = precision;
    }

    /// The number format the network runs in.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Wraps a network being trained (shares its variables).
    pub fn from_parts(info: ModelInfo, net: PvNet, vs: nn::VarStore, device: Device) -> Self {
        let detection_scale = info.detection_scale.unwrap_or(0.5);
        Self {
            info,
            net,
            vs,
            model: None,
            refine_silhouette: true,
            hypotheses: REFINED_HYPOTHESES,
            device,
            voting: VotingConfig::default(),
            precision: Precision::F32,
            detection_scale,
        }
    }

    /// Runs the network on one crop: the part's pixels (its main pieces,
    /// [`super::blobs::keep_main_pieces`]) and the vectors, `[H·W]`, `[2K, H·W]`.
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
        let mut fg: Vec<bool> = (0..plane).map(|i| raw[plane + i] > raw[i]).collect();
        let (w, h) = (crop.width as usize, crop.height as usize);
        super::blobs::keep_main_pieces(&mut fg, w, h, super::blobs::KEEP_FRACTION);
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
        let (lo, hi) = self.locate(image)?;
        let (crop, fg, vecs) = self.segment_crop(image, lo, hi)?;
        let network_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let size = self.info.input_size as usize;
        let idx: Vec<usize> = (0..size * size).filter(|&i| fg[i]).collect();
        if idx.len() < 8 {
            return Err(PoseError::NotFound(format!(
                "only {} part pixels in the crop",
                idx.len()
            )));
        }
        let (corr, keypoints_2d) = self.vote_keypoints(&idx, &vecs, &crop);
        let voting_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t2 = Instant::now();
        let sol =
            solve_pnp(&corr, k).map_err(|e| PoseError::NotFound(format!("PnP failed: {e}")))?;
        let pose = self.refine(sol.pose, &corr, k, &crop, &fg);
        let pnp_ms = t2.elapsed().as_secs_f64() * 1e3;
        Ok(Estimate {
            pose,
            keypoints_2d,
            mask: full_mask(image, &crop, &idx, size),
            times: StageTimes {
                network_ms,
                voting_ms,
                pnp_ms,
            },
        })
    }
}

impl PvNetEstimator {
    /// Pass 1: where is the part? Its extent in image pixels, from the segmentation of the
    /// downscaled full view.
    fn locate(&self, image: &Image) -> Result<(Vector2<f64>, Vector2<f64>), PoseError> {
        let (dw, dh) = self.detection_size(image.width, image.height);
        let full = Crop::full(image.width, image.height, dw, dh);
        let (fg, _) = self.run(image, &full)?;
        let pts = foreground_in_image(&fg, &full);
        if pts.len() < 4 {
            return Err(PoseError::NotFound(
                "the segmentation found no part in the image".into(),
            ));
        }
        Ok(robust_extent(&pts, full.sx.max(full.sy)))
    }

    /// Pass 2: a crop around the part at the scale the network knows best, its segmentation
    /// and vector field; once more when the crop's own segmentation says the part's extent
    /// differs by more than 25 %.
    fn segment_crop(
        &self,
        image: &Image,
        lo: Vector2<f64>,
        hi: Vector2<f64>,
    ) -> Result<(Crop, Vec<bool>, Vec<f32>), PoseError> {
        let size = self.info.input_size;
        let (mut lo, mut hi) = (lo, hi);
        let mut pass = 0;
        loop {
            let side = ((hi - lo).max() / self.info.crop_fill).max(16.0);
            let c = (lo + hi) / 2.0;
            let crop = Crop::square(c.x, c.y, side, size);
            let (fg, vecs) = self.run(image, &crop)?;
            pass += 1;
            if pass >= 2 {
                return Ok((crop, fg, vecs));
            }
            let pts = foreground_in_image(&fg, &crop);
            if pts.len() < 8 {
                return Ok((crop, fg, vecs));
            }
            let (l2, h2) = robust_extent(&pts, crop.sx);
            let new_side = (h2 - l2).max() / self.info.crop_fill;
            if (new_side / side - 1.0).abs() < 0.25 && ((l2 + h2) / 2.0 - c).norm() < 0.1 * side {
                return Ok((crop, fg, vecs));
            }
            (lo, hi) = (l2, h2);
        }
    }

    /// RANSAC voting of every keypoint from the vector field at the part's pixels `idx`: the
    /// PnP correspondences and the voted keypoints in image pixels. Each keypoint draws from
    /// its own seeded stream: an estimate is a function of its image alone (shards and reruns
    /// agree), however the keypoints are shared out.
    fn vote_keypoints(
        &self,
        idx: &[usize],
        vecs: &[f32],
        crop: &Crop,
    ) -> (Vec<Correspondence>, Vec<Option<Vector2<f64>>>) {
        let size = self.info.input_size as usize;
        let plane = size * size;
        let px: Vec<Vector2<f64>> = idx
            .iter()
            .map(|&i| Vector2::new((i % size) as f64, (i / size) as f64))
            .collect();
        let kcount = self.info.keypoints.len();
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
            let mut rng = crate::math::stage_rng(0, "voting", kk as u64);
            vote(&px, &dirs, &voting, &mut rng)
        };
        // Half the keypoints on a second core (the network's threads are idle meanwhile).
        let voted = on_two_cores(kcount, vote_one);
        let mut corr = Vec::with_capacity(kcount);
        let mut kp2d = Vec::with_capacity(kcount);
        for (kk, v) in voted.into_iter().enumerate() {
            let Some(v) = v else {
                kp2d.push(None);
                continue;
            };
            let pos = crop.to_image(v.position);
            let cov = v.covariance * (crop.sx * crop.sy);
            kp2d.push(Some(pos));
            let m = self.info.keypoints[kk];
            corr.push(Correspondence {
                model: Point3::new(m[0], m[1], m[2]),
                pixel: pos,
                covariance: Some(cov),
            });
        }
        (corr, kp2d)
    }

    /// The refined pose: the keypoint poses ([`keypoint_hypotheses`]) each refined by the
    /// part's silhouette against the crop's segmentation `fg`, the best overlap kept
    /// ([`Refinement::best_of`]); `pose` (the PnP pose of every keypoint) when there is no part
    /// model.
    fn refine(
        &self,
        pose: nalgebra::Isometry3<f64>,
        corr: &[Correspondence],
        k: &Intrinsics,
        crop: &Crop,
        fg: &[bool],
    ) -> nalgebra::Isometry3<f64> {
        let Some(model) = &self.model else {
            return pose;
        };
        let size = self.info.input_size as usize;
        let hyps = if self.refine_silhouette && self.hypotheses > 0 {
            keypoint_hypotheses(pose, corr, k)
        } else {
            vec![pose]
        };
        let refinement = Refinement {
            model,
            turned: self.info.turned_labels.as_ref(),
            k,
            crop,
            seg: BitMask::from_bools(fg, size, size),
            fit: self.refine_silhouette,
            depth: KeypointDepth::of(model, &hyps),
        };
        refinement.best_of(&hyps, self.hypotheses).unwrap_or(pose)
    }
}

/// The part's size in the detection view at which the network finds it reliably (px across its
/// bounding box): the training crops that teach the detection pass show the part 13 to 64 px
/// across in a 128-pixel input. Measured on the nut's unseen views (BENCHMARKS.md): 72 % within
/// ADD-S with the smallest parts 16–20 px across, 65 % at 7 px (a 64-pixel view, one part in
/// thirteen not found), 70 % at 26.
pub const DETECTION_PART_PX: f64 = 16.0;

/// The detection pass's scale ([`PvNetEstimator::detection_scale`]) for a net trained on the
/// images `idx` of `ds` with `input_size`-pixel crops: the long side at which the part, as
/// small as in the smallest 5 % of those views, is [`DETECTION_PART_PX`] across; in eighths,
/// at least 1 (the view as large as a crop: the bracket and the bushing place 5–14 % more
/// views within ADD-S than at 0.5, the pass costs three quarters of a crop's instead of a
/// fifth) and at most 2.5.
pub fn detection_scale_for(ds: &super::data::PoseDataset, idx: &[usize], input_size: u32) -> f64 {
    let mut sides: Vec<f64> = idx
        .iter()
        .filter_map(|&i| ds.samples.get(i)?.bbox_side())
        .collect();
    if sides.is_empty() {
        return 1.0;
    }
    sides.sort_by(f64::total_cmp);
    let small = sides[(sides.len() - 1) / 20];
    let long = ds.k.width.max(ds.k.height) as f64;
    let scale = DETECTION_PART_PX * long / (small * input_size as f64);
    ((scale * 8.0).ceil() / 8.0).clamp(1.0, 2.5)
}

/// The ranges the scenario's training settings allow, checked on a loaded `model.json` (`mj`):
/// a hand-edited or hostile one must be an error here, not a panic inside libtorch or a huge
/// allocation.
fn check_info(info: &ModelInfo, mj: &Path) -> Result<(), PoseError> {
    let bad = |message: String| PoseError::BadFile {
        path: mj.to_path_buf(),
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
    if let Some(d) = info.detection_scale
        && !(0.25..=8.0).contains(&d)
    {
        return Err(bad(format!(
            "detection_scale {d}: expected 0.25 to 8 (the detection view's long side over input_size)"
        )));
    }
    if let Some(t) = info.turned_labels {
        if t.unit_axis().is_none() {
            return Err(bad(format!(
                "turned_labels.axis {:?}: expected a finite, non-zero direction",
                t.axis
            )));
        }
        if !(2..=64).contains(&t.order) {
            return Err(bad(format!(
                "turned_labels.order {}: expected 2 to 64",
                t.order
            )));
        }
    }
    Ok(())
}

/// The predicted mask at full resolution, from the crop's part pixels `idx`.
fn full_mask(image: &Image, crop: &Crop, idx: &[usize], size: usize) -> Vec<bool> {
    let mut mask = vec![false; (image.width * image.height) as usize];
    for &i in idx {
        let p = crop.to_image(Vector2::new((i % size) as f64, (i / size) as f64));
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
    mask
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

/// The foreground pixels of a network output over `crop`, in image pixels.
fn foreground_in_image(fg: &[bool], crop: &Crop) -> Vec<Vector2<f64>> {
    let w = crop.width as usize;
    (0..fg.len())
        .filter(|&i| fg[i])
        .map(|i| crop.to_image(Vector2::new((i % w) as f64, (i / w) as f64)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hostile_model_json_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let info = |base_channels: i64, input_size: u32, crop_fill: f64| {
            let mut info = ModelInfo::for_test(vec![[0.0; 3]; 9], dir.path().to_path_buf());
            info.net.base_channels = base_channels;
            (info.input_size, info.crop_fill) = (input_size, crop_fill);
            info
        };
        let turned = |axis: [f64; 3], order: u32| ModelInfo {
            turned_labels: Some(super::super::model::TurnedLabels { axis, order }),
            ..info(16, 128, 0.7)
        };
        for (info, mention) in [
            (info(-1, 128, 0.7), "base_channels -1"),
            (info(100_000, 128, 0.7), "base_channels 100000"),
            (info(16, 65_536, 0.7), "input_size 65536"),
            (info(16, 128, -5.0), "crop_fill -5"),
            (turned([0.0, 0.0, 0.0], 6), "turned_labels.axis"),
            (turned([0.0, 0.0, 1.0], 1), "turned_labels.order 1"),
            (
                ModelInfo {
                    detection_scale: Some(1e6),
                    ..info(16, 128, 0.7)
                },
                "detection_scale 1000000",
            ),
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
    #[test]
    fn the_detection_view_is_sized_so_that_the_smallest_views_part_is_found() {
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics");
        // Parts `sides` px across (square boxes at the image centre), 100 views.
        let dataset = |sides: &dyn Fn(usize) -> u32| crate::pose::data::PoseDataset {
            dir: std::path::PathBuf::new(),
            k,
            model: crate::assets::TriMeshData::cuboid([0.01; 3]),
            samples: (0..100)
                .map(|i| crate::pose::data::Sample {
                    rgb: Vec::new(),
                    mask: Vec::new(),
                    pose: nalgebra::Isometry3::identity(),
                    bbox: Some([300, 200, 300 + sides(i) - 1, 200 + sides(i) - 1]),
                })
                .collect(),
            mixed_in: 0,
        };
        let all: Vec<usize> = (0..100).collect();
        // A nut 0.12–0.30 m away (65–164 px, the 5th percentile 69): a view of 160 pixels or
        // more, where the 64-pixel one showed it 7 px across.
        let nut = dataset(&|i| 65 + i as u32);
        let s = detection_scale_for(&nut, &all, 128);
        let long = 128.0 * s;
        assert!(
            long * 69.0 / 640.0 >= DETECTION_PART_PX && s <= 1.5,
            "nut: scale {s}"
        );
        // Parts a third of the image across: a view as large as a crop.
        assert_eq!(detection_scale_for(&dataset(&|_| 220), &all, 128), 1.0);
        // A few tiny views below the 5th percentile do not set the scale; most of them do.
        let few = dataset(&|i| if i < 4 { 10 } else { 200 });
        assert_eq!(detection_scale_for(&few, &all, 128), 1.0);
        let many = dataset(&|i| if i < 30 { 10 } else { 200 });
        assert_eq!(detection_scale_for(&many, &all, 128), 2.5, "clamped");
        // Larger crops see more of the view at the same scale.
        assert!(detection_scale_for(&nut, &all, 256) < s);
        // No labelled views: a crop's size.
        assert_eq!(detection_scale_for(&nut, &[], 128), 1.0);
    }
}
