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
    /// For a part with an n-fold symmetry: the keypoints were labelled as if the part were
    /// turned (see [`TurnedLabels`]). Absent: labelled with the dataset's own poses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turned_labels: Option<TurnedLabels>,
    /// The full-view detection pass's long side as a multiple of `input_size`, chosen at
    /// training for the part's size in the training views
    /// ([`super::infer::detection_scale_for`]). Absent (a model from before it was stored):
    /// 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_scale: Option<f64>,
    /// The datasets whose images were mixed into the training (`training.mix_in`), each with
    /// the hash of its content ([`crate::artefact::dataset_content_sha`]): `eval` and `gap`
    /// name a dataset scored that is one of them. Absent: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mixed_in: Vec<DatasetRef>,
}

impl ModelInfo {
    /// The keypoints in the part frame (m), in the order of the network's vector channels.
    pub fn keypoint_points(&self) -> Vec<nalgebra::Point3<f64>> {
        self.keypoints
            .iter()
            .map(|k| nalgebra::Point3::new(k[0], k[1], k[2]))
            .collect()
    }

    /// A description for tests: `keypoints` (the last the centre), base width 16, 128 px crops,
    /// the dataset folder `dir`, everything else empty or absent.
    #[cfg(test)]
    pub(crate) fn for_test(keypoints: Vec<[f64; 3]>, dir: PathBuf) -> Self {
        Self {
            format: "simrig.model/1".into(),
            architecture: super::infer::ARCHITECTURE.into(),
            net: NetConfig {
                keypoints: keypoints.len() as i64,
                base_channels: 16,
            },
            input_size: 128,
            keypoints,
            crop_fill: 0.7,
            dataset: DatasetRef {
                dir,
                manifest_sha256: String::new(),
            },
            val_indices: vec![],
            epochs: 1,
            simrig: crate::VERSION.into(),
            inputs_hash: String::new(),
            turned_labels: None,
            detection_scale: None,
            mixed_in: Vec::new(),
        }
    }

    /// The pose whose keypoints the network was taught to vote for, given a true
    /// `camera_from_part`: that pose, or for turned labels, the pose turned ([`TurnedLabels`]).
    pub fn label_pose(&self, camera_from_part: &Isometry3<f64>) -> Isometry3<f64> {
        TurnedLabels::label_or_pose(self.turned_labels, camera_from_part)
    }
}

/// Keypoint labels of an n-fold symmetric part posed as a turned part's: each training pose is
/// turned about the axis so that the camera lies at the axis's azimuth 0
/// ([`crate::dataset::sampling::canonical_label`] with a continuous symmetry). The keypoints then
/// depend only on where the camera is relative to the axis, not on which way the part's n
/// faces point, which a network learns as well as it does for a turned part; with the dataset's
/// n-fold labels (the camera within ±π/n) views either side of a sector's edge look alike but
/// are labelled 2π/n apart. The turn within a sector is then found from the silhouette.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct TurnedLabels {
    /// The symmetry axis in the part frame (through its origin).
    pub axis: [f64; 3],
    /// The symmetry's order n.
    pub order: u32,
}

impl TurnedLabels {
    /// The pose the keypoints are labelled with: `camera_from_part` turned by `turned` when
    /// the part's labels are turned ones, else itself. Training teaches it, and evaluation and
    /// the recordings measure against it.
    pub fn label_or_pose(
        turned: Option<Self>,
        camera_from_part: &Isometry3<f64>,
    ) -> Isometry3<f64> {
        turned.map_or(*camera_from_part, |t| t.label(camera_from_part))
    }

    /// For a part with `symmetry`: Some for an n-fold one.
    pub fn for_symmetry(symmetry: &crate::assets::Symmetry) -> Option<Self> {
        match symmetry {
            crate::assets::Symmetry::Discrete { axis, order } if *order >= 2 => Some(Self {
                axis: [axis.x, axis.y, axis.z],
                order: *order,
            }),
            _ => None,
        }
    }

    /// The axis as a unit vector (None when model.json's is not a usable direction).
    pub fn unit_axis(&self) -> Option<nalgebra::Unit<nalgebra::Vector3<f64>>> {
        let v = nalgebra::Vector3::from(self.axis);
        (v.iter().all(|c| c.is_finite()) && v.norm() > 1e-6)
            .then(|| nalgebra::Unit::new_normalize(v))
    }

    /// A training pose as the keypoints are labelled: turned about the axis.
    pub fn label(&self, camera_from_part: &Isometry3<f64>) -> Isometry3<f64> {
        match self.unit_axis() {
            Some(axis) => crate::dataset::sampling::canonical_label(
                camera_from_part,
                &crate::assets::Symmetry::Continuous { axis },
            ),
            None => *camera_from_part,
        }
    }
}

/// A reference to the dataset a model was trained on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DatasetRef {
    /// Folder.
    pub dir: PathBuf,
    /// SHA-256 of its `manifest.json` (empty when it has none); for a dataset mixed in, of
    /// its content ([`crate::artefact::dataset_content_sha`]).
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
    /// Voted keypoints in image pixels, in the model's keypoint order (`model.json`
    /// `keypoints`); None where the votes found none (empty for an exact pose).
    pub keypoints_2d: Vec<Option<Vector2<f64>>>,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::Symmetry;
    use nalgebra::{Point3, Unit, Vector3};

    #[test]
    fn turned_labels_of_views_either_side_of_a_sector_edge_agree_where_the_datasets_do_not() {
        let axis = Unit::new_normalize(Vector3::z());
        let six = Symmetry::Discrete { axis, order: 6 };
        let turned = TurnedLabels::for_symmetry(&six).expect("6-fold");
        assert!(TurnedLabels::for_symmetry(&Symmetry::Continuous { axis }).is_none());
        assert!(TurnedLabels::for_symmetry(&Symmetry::None).is_none());
        // The camera 0.25 m away, 40° above the part, at azimuths 0.2° either side of 30°.
        let view = |az_deg: f64| {
            let (az, el) = (az_deg.to_radians(), 40f64.to_radians());
            let eye = Point3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * 0.25;
            Isometry3::look_at_rh(&eye, &Point3::origin(), &Vector3::z())
        };
        let (a, b) = (view(29.8), view(30.2));
        let corner = Point3::new(0.0104, 0.0, 0.005);
        let apart = |p: &Isometry3<f64>, q: &Isometry3<f64>| (p * corner - q * corner).norm();
        let dataset = |p: &Isometry3<f64>| crate::dataset::sampling::canonical_label(p, &six);
        assert!(
            apart(&dataset(&a), &dataset(&b)) > 0.008,
            "the dataset's labels jump"
        );
        assert!(
            apart(&turned.label(&a), &turned.label(&b)) < 2e-4,
            "turned labels move with the view: {} m",
            apart(&turned.label(&a), &turned.label(&b))
        );
    }
}
