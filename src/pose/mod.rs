//! The pose net: PVNet-style keypoint voting (Peng et al. 2019) on tch (libtorch).
//!
//! - [`keypoints`]: farthest-point keypoints on the part model.
//! - [`data`]: the dataset in memory, label-consistent crops, augmentation.
//! - [`net`]: the encoder–decoder network.
//! - [`train`]: losses, Adam, validation, saving.
//! - [`voting`]: RANSAC keypoint voting with uncertainty.
//! - [`pnp`]: EPnP + uncertainty-weighted Levenberg–Marquardt.
//! - [`model`]: `model.json` and the [`PoseEstimator`] seam.
//! - [`infer`]: the network estimator (detect, crop, vote, PnP, silhouette refinement).
//! - `hypotheses`: the keypoint subsets' poses, refined, the best silhouette overlap kept.
//! - [`metrics`]: ADD, ADD-S, 2D projection, 5 cm 5°, mask IoU.

mod blobs;
pub mod data;
mod hypotheses;
pub mod infer;
pub mod keypoints;
pub mod metrics;
pub mod model;
pub mod net;
pub mod pnp;
mod silhouette;
pub mod train;
pub mod voting;

pub use infer::{
    Estimate, ModelInfo, PoseEstimator, PvNetEstimator, REFINED_HYPOTHESES, StageTimes,
};
use std::path::PathBuf;

/// Errors of the pose stages.
#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    /// A file could not be read.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A file's content is wrong.
    #[error("{}: {message}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What was expected.
        message: String,
    },
    /// An image of the wrong size.
    #[error("image is {}×{}, the camera is {}×{}", got.0, got.1, expected.0, expected.1)]
    ImageSize {
        /// Its size.
        got: (u32, u32),
        /// The camera's.
        expected: (u32, u32),
    },
    /// The part was not found.
    #[error("part not found: {0}")]
    NotFound(String),
    /// A bad setting.
    #[error("training settings: {0}")]
    Config(String),
    /// libtorch failed.
    #[error("libtorch: {0}")]
    Torch(String),
    /// Ctrl-C.
    #[error("interrupted")]
    Interrupted,
}

impl From<crate::dataset::LayoutError> for PoseError {
    fn from(e: crate::dataset::LayoutError) -> Self {
        match e {
            crate::dataset::LayoutError::Io { path, cause } => Self::Io { path, cause },
            crate::dataset::LayoutError::BadFile { path, message } => {
                Self::BadFile { path, message }
            }
        }
    }
}
