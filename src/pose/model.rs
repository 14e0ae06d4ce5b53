//! A trained model's description (`model.json`) and files, and what an estimate is: the
//! [`PoseEstimator`] seam between the trial and the net.

use super::PoseError;
use super::data::Image;
use super::net::NetConfig;
use crate::camera::Intrinsics;
use nalgebra::{Isometry3, Vector2};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
