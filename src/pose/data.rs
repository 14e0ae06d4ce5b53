//! The dataset in memory, crops that keep labels consistent, colour augmentation and batches.
//!
//! A crop is an axis-aligned square of the full image resampled to the network's input size: a
//! similarity transform, so the unit vectors towards the keypoints are unchanged and only the
//! keypoints' positions move. Training draws crops at random scales and shifts (the part covers
//! 10–85 % of the crop), which is also what inference sees: a downscaled full view to find the
//! part, then a crop around it.

use super::PoseError;
use crate::assets::TriMeshData;
use crate::camera::Intrinsics;
use crate::dataset::pvnet::{read_camera_txt, read_ply, read_pose_npy, sample_count, sample_paths};
use nalgebra::{Isometry3, Point3, Vector2};
use rand::Rng;
use std::path::{Path, PathBuf};

/// The fraction of the crop the part's bounding box fills at inference.
pub const FILL: f64 = 0.7;

/// One image with its labels.
#[derive(Debug, Clone)]
pub struct Sample {
    /// RGB, row-major, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Foreground mask (true: part).
    pub mask: Vec<bool>,
    /// `camera_from_part`.
    pub pose: Isometry3<f64>,
    /// Bounding box of the mask: x0, y0, x1, y1 (inclusive), None for an empty mask.
    pub bbox: Option<[u32; 4]>,
}

impl Sample {
    /// The longer side of the mask's bounding box (px), None for an empty mask.
    pub fn bbox_side(&self) -> Option<f64> {
        self.bbox
            .map(|[x0, y0, x1, y1]| ((x1 - x0).max(y1 - y0) + 1) as f64)
    }
}

/// A clean-pvnet dataset loaded into memory.
#[derive(Debug, Clone)]
pub struct PoseDataset {
    /// The folder.
    pub dir: PathBuf,
    /// The camera.
    pub k: Intrinsics,
    /// The part model (metres).
    pub model: TriMeshData,
    /// The samples, by index: the folder's own, then those of the datasets mixed in.
    pub samples: Vec<Sample>,
    /// How many of the last samples come from datasets mixed in ([`PoseDataset::mix_in`]):
    /// trained on, never held out.
    pub mixed_in: usize,
}

/// An RGB image.
#[derive(Debug, Clone)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB bytes, row-major.
    pub rgb: Vec<u8>,
}

fn decode_rgb(path: &Path) -> Result<Image, PoseError> {
    let bytes =
        crate::input::read_bounded(path, crate::input::cap::DATA).map_err(|e| PoseError::Io {
            path: path.to_path_buf(),
            cause: e,
        })?;
    // A JPEG cut short still decodes (the missing rows come out grey): refuse one without its
    // end-of-image marker rather than train on it.
    if bytes.starts_with(&[0xFF, 0xD8]) && !jpeg_is_complete(&bytes) {
        return Err(PoseError::BadFile {
            path: path.to_path_buf(),
            message: "truncated JPEG (no end-of-image marker): re-render or remove the sample"
                .into(),
        });
    }
    let img = image::load_from_memory(&bytes)
        .map_err(|e| PoseError::BadFile {
            path: path.to_path_buf(),
            message: format!("cannot decode the image: {e}"),
        })?
        .to_rgb8();
    Ok(Image {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    })
}

/// Whether a JPEG ends with its end-of-image marker (FF D9), allowing trailing padding.
fn jpeg_is_complete(bytes: &[u8]) -> bool {
    let tail = &bytes[bytes.len().saturating_sub(64)..];
    tail.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// Loads sample `i` of the dataset in `dir`, checking its sizes against the camera.
pub fn load_sample(dir: &Path, i: usize, width: u32, height: u32) -> Result<Sample, PoseError> {
    let (rgb_p, mask_p, pose_p) = sample_paths(dir, i);
    let img = decode_rgb(&rgb_p)?;
    if (img.width, img.height) != (width, height) {
        return Err(PoseError::BadFile {
            path: rgb_p,
            message: format!(
                "image is {}×{}, the dataset's images are {width}×{height}",
                img.width, img.height
            ),
        });
    }
    if !mask_p.exists() {
        return Err(PoseError::BadFile {
            path: mask_p,
            message: format!("missing: sample {i} has an image but no mask"),
        });
    }
    let m = image::open(&mask_p)
        .map_err(|e| PoseError::BadFile {
            path: mask_p.clone(),
            message: format!("cannot decode the mask: {e}"),
        })?
        .to_luma8();
    if (m.width(), m.height()) != (width, height) {
        return Err(PoseError::BadFile {
            path: mask_p,
            message: format!(
                "mask is {}×{}, the image is {width}×{height}",
                m.width(),
                m.height()
            ),
        });
    }
    let mask: Vec<bool> = m.as_raw().iter().map(|v| *v > 127).collect();
    if !pose_p.exists() {
        return Err(PoseError::BadFile {
            path: pose_p,
            message: format!("missing: sample {i} has an image but no pose"),
        });
    }
    let pose = read_pose_npy(&pose_p)?;
    let bbox = mask_bbox(&mask, width, height);
    Ok(Sample {
        rgb: img.rgb,
        mask,
        pose,
        bbox,
    })
}

/// The bounding box of the true pixels.
pub fn mask_bbox(mask: &[bool], width: u32, height: u32) -> Option<[u32; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for y in 0..height {
        for x in 0..width {
            if mask[(y * width + x) as usize] {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x);
                y1 = y1.max(y);
            }
        }
    }
    (x0 != u32::MAX).then_some([x0, y0, x1, y1])
}

impl PoseDataset {
    /// Sample `i`'s picture as the estimator takes it.
    pub fn image(&self, i: usize) -> Image {
        Image {
            width: self.k.width,
            height: self.k.height,
            rgb: self.samples[i].rgb.clone(),
        }
    }

    /// Loads the whole dataset (decoding on all cores), or only `limit` samples; `progress` is
    /// told (samples loaded, samples in all) after each one.
    pub fn load(
        dir: &Path,
        limit: Option<usize>,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Self, PoseError> {
        let n = sample_count(dir)?.min(limit.unwrap_or(usize::MAX));
        let first = decode_rgb(&sample_paths(dir, 0).0)?;
        let (w, h) = (first.width, first.height);
        let k = read_camera_txt(&dir.join("camera.txt"), w, h)?;
        let model = read_ply(&dir.join("model.ply"))?;
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(2)
            .min(8);
        let next = std::sync::atomic::AtomicUsize::new(0);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let results: Vec<(usize, Result<Sample, PoseError>)> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads)
                .map(|_| {
                    s.spawn(|| {
                        let mut out = Vec::new();
                        loop {
                            let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if i >= n {
                                break;
                            }
                            out.push((i, load_sample(dir, i, w, h)));
                            progress(
                                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                                n,
                            );
                        }
                        out
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_default())
                .collect()
        });
        let mut samples: Vec<Option<Sample>> = vec![None; n];
        let mut first_err: Option<(usize, PoseError)> = None;
        for (i, r) in results {
            match r {
                Ok(s) => samples[i] = Some(s),
                Err(e) => {
                    if first_err.as_ref().is_none_or(|(j, _)| i < *j) {
                        first_err = Some((i, e));
                    }
                }
            }
        }
        if let Some((_, e)) = first_err {
            return Err(e);
        }
        let samples = samples
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| PoseError::BadFile {
                path: dir.to_path_buf(),
                message: "a sample failed to load".into(),
            })?;
        if !samples.is_empty() && samples.iter().all(|s| s.bbox.is_none()) {
            return Err(PoseError::BadFile {
                path: dir.join("mask"),
                message: format!(
                    "all {} masks are empty: nothing to learn the part from",
                    samples.len()
                ),
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            k,
            model,
            samples,
            mixed_in: 0,
        })
    }

    /// The samples of the folder itself (the first ones; those after them were mixed in).
    pub fn own(&self) -> usize {
        self.samples.len() - self.mixed_in
    }

    /// Appends `other`'s samples as training images, after checking that it was taken with
    /// the same camera and labels the same part in the same frame (its model's bounds agree
    /// with this one's within 1 % of the part's size).
    pub fn mix_in(&mut self, other: PoseDataset) -> Result<(), PoseError> {
        let bad = |message: String| PoseError::BadFile {
            path: other.dir.join("camera.txt"),
            message,
        };
        let (a, b) = (self.k, other.k);
        let near = |x: f64, y: f64| (x - y).abs() <= 1e-6 * x.abs().max(1.0);
        if (a.width, a.height) != (b.width, b.height)
            || !(near(a.fx, b.fx) && near(a.fy, b.fy) && near(a.cx, b.cx) && near(a.cy, b.cy))
        {
            return Err(bad(format!(
                "a dataset mixed into the training must have the training set's camera: \
                 {}×{} fx {} fy {} cx {} cy {} here, {}×{} fx {} fy {} cx {} cy {} in {}",
                b.width,
                b.height,
                b.fx,
                b.fy,
                b.cx,
                b.cy,
                a.width,
                a.height,
                a.fx,
                a.fy,
                a.cx,
                a.cy,
                self.dir.display()
            )));
        }
        let corners = |m: &TriMeshData| {
            let (lo, hi) = m.bounds();
            (Point3::from(lo), Point3::from(hi))
        };
        let (lo, hi) = corners(&self.model);
        let (olo, ohi) = corners(&other.model);
        let size = (hi - lo).norm();
        if (lo - olo).norm().max((hi - ohi).norm()) > 0.01 * size {
            return Err(PoseError::BadFile {
                path: other.dir.join("model.ply"),
                message: format!(
                    "not the training set's part, or not in its frame: its bounds are \
                     [{:.4} {:.4} {:.4}]–[{:.4} {:.4} {:.4}] m, the training set's \
                     [{:.4} {:.4} {:.4}]–[{:.4} {:.4} {:.4}] m",
                    olo.x, olo.y, olo.z, ohi.x, ohi.y, ohi.z, lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
                ),
            });
        }
        self.mixed_in += other.samples.len();
        self.samples.extend(other.samples);
        Ok(())
    }
}

/// A crop: the square `side` px wide with its top-left corner at (`left`, `top`) in continuous
/// image coordinates (pixel (u, v) covers [u − ½, u + ½]), resampled to `size`×`size`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crop {
    /// Left edge.
    pub left: f64,
    /// Top edge.
    pub top: f64,
    /// Source pixels per output pixel, x.
    pub sx: f64,
    /// Source pixels per output pixel, y.
    pub sy: f64,
    /// Output width.
    pub width: u32,
    /// Output height.
    pub height: u32,
}

impl Crop {
    /// The whole image, resampled to `width`×`height`.
    pub fn full(src_w: u32, src_h: u32, width: u32, height: u32) -> Self {
        Self {
            left: -0.5,
            top: -0.5,
            sx: src_w as f64 / width as f64,
            sy: src_h as f64 / height as f64,
            width,
            height,
        }
    }
    /// A square of `side` px centred on (`cu`, `cv`), resampled to `size`².
    pub fn square(cu: f64, cv: f64, side: f64, size: u32) -> Self {
        Self {
            left: cu - side / 2.0,
            top: cv - side / 2.0,
            sx: side / size as f64,
            sy: side / size as f64,
            width: size,
            height: size,
        }
    }
    /// Full-image pixel → crop pixel.
    pub fn to_crop(&self, p: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            (p.x - self.left) / self.sx - 0.5,
            (p.y - self.top) / self.sy - 0.5,
        )
    }
    /// Crop pixel → full-image pixel.
    pub fn to_image(&self, p: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.left + (p.x + 0.5) * self.sx,
            self.top + (p.y + 0.5) * self.sy,
        )
    }
    /// Resamples RGB bilinearly (edges clamped) into a `[3, H, W]` float buffer, normalised.
    pub fn sample_rgb(&self, rgb: &[u8], w: u32, h: u32, out: &mut [f32]) {
        let plane = (self.width * self.height) as usize;
        for j in 0..self.height {
            let y = (self.top + (j as f64 + 0.5) * self.sy).clamp(0.0, (h - 1) as f64);
            let y0 = y.floor() as u32;
            let y1 = (y0 + 1).min(h - 1);
            let fy = (y - y0 as f64) as f32;
            for i in 0..self.width {
                let x = (self.left + (i as f64 + 0.5) * self.sx).clamp(0.0, (w - 1) as f64);
                let x0 = x.floor() as u32;
                let x1 = (x0 + 1).min(w - 1);
                let fx = (x - x0 as f64) as f32;
                let px = |xx: u32, yy: u32, c: usize| rgb[((yy * w + xx) * 3) as usize + c] as f32;
                for c in 0..3 {
                    let top = px(x0, y0, c) * (1.0 - fx) + px(x1, y0, c) * fx;
                    let bot = px(x0, y1, c) * (1.0 - fx) + px(x1, y1, c) * fx;
                    let v = top * (1.0 - fy) + bot * fy;
                    out[c * plane + (j * self.width + i) as usize] = v;
                }
            }
        }
    }
    /// Resamples a mask (nearest) into `out`.
    pub fn sample_mask(&self, mask: &[bool], w: u32, h: u32, out: &mut [bool]) {
        for j in 0..self.height {
            let y = (self.top + (j as f64 + 0.5) * self.sy).round();
            for i in 0..self.width {
                let x = (self.left + (i as f64 + 0.5) * self.sx).round();
                out[(j * self.width + i) as usize] = x >= 0.0
                    && y >= 0.0
                    && (x as u32) < w
                    && (y as u32) < h
                    && mask[(y as u32 * w + x as u32) as usize];
            }
        }
    }
}

/// Normalises 0–255 values in place to the network's input range.
pub fn normalise(buf: &mut [f32]) {
    for v in buf {
        *v = (*v / 255.0 - 0.5) / 0.25;
    }
}

/// Projects model points to pixels.
pub fn project(k: &Intrinsics, pose: &Isometry3<f64>, pts: &[Point3<f64>]) -> Vec<Vector2<f64>> {
    pts.iter()
        .map(|p| {
            let c = pose * p;
            Vector2::new(k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy)
        })
        .collect()
}

/// One training example in network layout.
#[derive(Debug, Clone)]
pub struct Example {
    /// `[3, S, S]`, normalised.
    pub input: Vec<f32>,
    /// `[S, S]` class (0 background, 1 part).
    pub mask: Vec<i64>,
    /// `[2K, S, S]` unit vectors towards the keypoints (zero off the part).
    pub vectors: Vec<f32>,
}

/// A randomly cropped, colour-jittered training example of `sample`, its keypoints placed by
/// `label` (`camera_from_part`: the sample's pose, or that pose turned for an n-fold part's
/// labels, [`super::model::TurnedLabels`]).
pub fn training_example<R: Rng>(
    ds: &PoseDataset,
    sample: &Sample,
    label: &Isometry3<f64>,
    keypoints: &[Point3<f64>],
    size: u32,
    augment: bool,
    rng: &mut R,
) -> Example {
    let (w, h) = (ds.k.width, ds.k.height);
    let crop = match (sample.bbox, sample.bbox_side()) {
        (Some([x0, y0, x1, y1]), Some(bs)) => {
            // Mostly the scale inference crops at (the part fills ~70 %), a share of small ones
            // for the first, full-view pass that finds the part.
            let frac = if !augment {
                FILL
            } else if rng.random::<f64>() < 0.7 {
                rng.random_range(0.5..0.85)
            } else {
                (rng.random_range(0.1f64.ln()..0.5f64.ln())).exp()
            };
            let side = (bs / frac).max(8.0);
            let slack = (side - bs) / 2.0 * 0.9;
            let (cu, cv) = ((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0);
            let (du, dv) = if augment {
                (
                    rng.random_range(-1.0..=1.0) * slack,
                    rng.random_range(-1.0..=1.0) * slack,
                )
            } else {
                (0.0, 0.0)
            };
            Crop::square(cu + du, cv + dv, side, size)
        }
        _ => Crop::square(w as f64 / 2.0, h as f64 / 2.0, h as f64, size),
    };
    example_from_crop(ds, sample, label, keypoints, &crop, augment, rng)
}

/// The example for a given crop (`label` as in [`training_example`]).
pub fn example_from_crop<R: Rng>(
    ds: &PoseDataset,
    sample: &Sample,
    label: &Isometry3<f64>,
    keypoints: &[Point3<f64>],
    crop: &Crop,
    augment: bool,
    rng: &mut R,
) -> Example {
    let (w, h) = (ds.k.width, ds.k.height);
    let plane = (crop.width * crop.height) as usize;
    let mut input = vec![0f32; 3 * plane];
    crop.sample_rgb(&sample.rgb, w, h, &mut input);
    if augment {
        let brightness = rng.random_range(0.7..1.3f32);
        let contrast = rng.random_range(0.7..1.3f32);
        let gains = [
            rng.random_range(0.9..1.1f32),
            rng.random_range(0.9..1.1f32),
            rng.random_range(0.9..1.1f32),
        ];
        let noise = rng.random_range(0.0..6.0f32);
        let normal =
            rand_distr::Normal::new(0.0f32, 1.0).unwrap_or_else(|_| unreachable!("σ = 1 is valid"));
        for c in 0..3 {
            for v in &mut input[c * plane..(c + 1) * plane] {
                let x = ((*v - 128.0) * contrast + 128.0) * brightness * gains[c]
                    + noise * rng.sample(normal);
                *v = x.clamp(0.0, 255.0);
            }
        }
    }
    normalise(&mut input);
    let mut m = vec![false; plane];
    crop.sample_mask(&sample.mask, w, h, &mut m);
    let kp: Vec<Vector2<f64>> = project(&ds.k, label, keypoints)
        .into_iter()
        .map(|p| crop.to_crop(p))
        .collect();
    let mut vectors = vec![0f32; 2 * kp.len() * plane];
    for j in 0..crop.height {
        for i in 0..crop.width {
            let idx = (j * crop.width + i) as usize;
            if !m[idx] {
                continue;
            }
            for (k, p) in kp.iter().enumerate() {
                let d = Vector2::new(p.x - i as f64, p.y - j as f64);
                let n = d.norm().max(1e-6);
                vectors[2 * k * plane + idx] = (d.x / n) as f32;
                vectors[(2 * k + 1) * plane + idx] = (d.y / n) as f32;
            }
        }
    }
    Example {
        input,
        mask: m.into_iter().map(i64::from).collect(),
        vectors,
    }
}
