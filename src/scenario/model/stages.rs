//! The sections of the later stages: the dataset, the training of the pose net, the trials
//! and the gate's pass criteria.

use super::{nonneg, pos};
use crate::scenario::units::{
    Confidence, Distance, Fraction, Length, NonNegative, Positive, Seconds, SplitFraction,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Dataset stage settings (used by `simrig dataset`).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// Number of images (default 500).
    #[serde(
        default = "default_images",
        deserialize_with = "crate::scenario::units::count::<_, 1, 1000000>"
    )]
    pub images: usize,
    /// Camera distance range from the part in m (default [0.12, 0.30]).
    #[serde(default = "default_ds_radius")]
    pub radius: [Length; 2],
    /// Elevation range in rad above the part's horizontal plane (default [0.2, 1.4]).
    #[serde(
        default = "default_ds_elevation",
        deserialize_with = "crate::scenario::units::coords"
    )]
    pub elevation: [f64; 2],
    /// How camera elevations are drawn within the range (default part_sphere).
    #[serde(default)]
    pub sampling: DatasetSampling,
    /// Largest in-plane camera roll in rad (default 0.5).
    #[serde(default = "default_ds_roll")]
    pub max_roll: NonNegative,
    /// Output layout (default pvnet).
    #[serde(default)]
    pub format: DatasetFormat,
    /// Output folder relative to the scenario (default `recordings/<name>/dataset`).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// What is behind the part (default white, the paper's case).
    #[serde(default)]
    pub background: DatasetBackground,
    /// Randomise lights, material and sensor noise per image (default true).
    #[serde(default = "default_true")]
    pub randomize: bool,
    /// Range of the Gaussian camera blur in px (σ, default [0, 0]: off; e.g. [0, 0.8] when
    /// randomising; it costs about half the dataset throughput on two CPU cores).
    #[serde(default = "default_blur")]
    pub blur_px: [NonNegative; 2],
    /// A folder of JPEG/PNG images to put behind the part, one drawn per image (relative to the
    /// scenario; BlenderProc's random backgrounds). Unset: the `background` setting alone.
    #[serde(default)]
    pub background_images: Option<PathBuf>,
}
fn default_blur() -> [NonNegative; 2] {
    [nonneg(0.0), nonneg(0.0)]
}
fn default_images() -> usize {
    500
}
fn default_ds_radius() -> [Length; 2] {
    [pos(0.12), pos(0.30)]
}
fn default_ds_elevation() -> [f64; 2] {
    [0.2, 1.4]
}
fn default_ds_roll() -> NonNegative {
    nonneg(0.5)
}
fn default_true() -> bool {
    true
}

/// Dataset layout.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum DatasetFormat {
    /// clean-pvnet custom layout.
    #[default]
    Pvnet,
    /// BOP layout (`train_pbr/000000/` with scene_camera / scene_gt / scene_gt_info, mm).
    Bop,
}

/// How the dataset draws its cameras' elevations (BlenderProc's two samplers).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DatasetSampling {
    /// Uniform over the sphere's area within the band: views near the horizon are the most
    /// common, a top-down view rare (`part_sphere`).
    #[default]
    PartSphere,
    /// Uniform in angle: as many steep and top-down views as oblique ones — a camera above a
    /// tray (`shell`).
    Shell,
}

/// The dataset background.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DatasetBackground {
    /// Plain white.
    #[default]
    White,
    /// A table plane with a random procedural texture (checker, noise, wood) and distractors.
    Table,
}

/// Pose-net training settings (used by `simrig train`).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrainingConfig {
    /// Square crop fed to the network in px, a multiple of 8 (default 128).
    #[serde(
        default = "default_input_size",
        deserialize_with = "crate::scenario::units::count32::<_, 32, 1024>"
    )]
    pub input_size: u32,
    /// Epochs (default 40).
    #[serde(
        default = "default_epochs",
        deserialize_with = "crate::scenario::units::count::<_, 1, 100000>"
    )]
    pub epochs: usize,
    /// Images per batch (default 8).
    #[serde(
        default = "default_batch",
        deserialize_with = "crate::scenario::units::count::<_, 1, 1024>"
    )]
    pub batch: usize,
    /// Initial Adam learning rate, cosine-annealed to 5 % (default 0.002).
    #[serde(default = "default_lr")]
    pub learning_rate: Positive,
    /// Fraction of the dataset held out for validation and `simrig eval` (default 0.2).
    #[serde(default = "default_val_fraction")]
    pub val_fraction: SplitFraction,
    /// Channels of the network's first stage (default 16).
    #[serde(
        default = "default_base_channels",
        deserialize_with = "crate::scenario::units::count32::<_, 4, 256>"
    )]
    pub base_channels: u32,
    /// Surface keypoints from farthest point sampling; the centre is added (default 8).
    #[serde(
        default = "default_keypoints",
        deserialize_with = "crate::scenario::units::count::<_, 4, 64>"
    )]
    pub keypoints: usize,
    /// Validate every this many epochs (default 10; 0: at the end only).
    #[serde(
        default = "default_val_every",
        deserialize_with = "crate::scenario::units::count::<_, 0, 100000>"
    )]
    pub val_every: usize,
    /// libtorch threads (default 0: all cores).
    #[serde(
        default,
        deserialize_with = "crate::scenario::units::count::<_, 0, 1024>"
    )]
    pub threads: usize,
    /// Dataset folder relative to the scenario (default: the dataset stage's output).
    #[serde(default)]
    pub dataset: Option<PathBuf>,
    /// Model folder relative to the scenario (default `recordings/<name>/model`).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// Other datasets whose images join the training images and are never held out: folders
    /// in the clean-pvnet layout, relative to the scenario, with the scenario's camera and part
    /// (e.g. a few path-traced frames, `scripts/pathtrace-training.sh`; default none).
    #[serde(default)]
    pub mix_in: Vec<PathBuf>,
}
impl Default for TrainingConfig {
    fn default() -> Self {
        Self {
            input_size: default_input_size(),
            epochs: default_epochs(),
            batch: default_batch(),
            learning_rate: default_lr(),
            val_fraction: default_val_fraction(),
            base_channels: default_base_channels(),
            keypoints: default_keypoints(),
            val_every: default_val_every(),
            threads: 0,
            dataset: None,
            out: None,
            mix_in: Vec::new(),
        }
    }
}
fn default_input_size() -> u32 {
    128
}
fn default_epochs() -> usize {
    40
}
fn default_batch() -> usize {
    8
}
fn default_lr() -> Positive {
    pos(0.002)
}
fn default_val_fraction() -> SplitFraction {
    pos(0.2)
}
fn default_base_channels() -> u32 {
    16
}
fn default_keypoints() -> usize {
    8
}
fn default_val_every() -> usize {
    10
}

/// Trial stage settings (used by `simrig run`).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrialsConfig {
    /// Number of trials (default 50).
    #[serde(
        default = "default_trial_count",
        deserialize_with = "crate::scenario::units::count::<_, 1, 1000000>"
    )]
    pub count: usize,
    /// Half-range of the part's offset from the tray centre, x and y, in m (uniform).
    pub offset_range: [Distance; 2],
    /// A fixed offset of the part from the tray centre, x and y, in m (default none; for reach
    /// studies: beyond the tray's walls the part rests on the table).
    #[serde(default, deserialize_with = "crate::scenario::units::coords")]
    pub part_offset: [f64; 2],
    /// Half-range of the part's yaw in rad (default π: any yaw).
    #[serde(default = "default_yaw_range")]
    pub yaw_range: NonNegative,
    /// Pose estimator (default pvnet: the trained net; oracle: the true pose, for ablations).
    #[serde(default)]
    pub perception: Perception,
    /// Use the support plane (default true): the part rests upright on the tray floor, so the
    /// estimate is moved along its camera ray onto that plane and stood upright before the grasp
    /// is planned (a monocular estimate is least certain in depth). False: the raw estimate.
    #[serde(default = "default_true")]
    pub rest_on_plane: bool,
    /// Keypoint-subset poses refined beside the all-keypoint pose per camera shot, the best
    /// silhouette overlap kept (default 8; 0: the all-keypoint pose alone, ~13 ms an image on
    /// 2 cores instead of ~33, a few points of ADD(-S) less; at most 45, every subset). `simrig
    /// eval` and `simrig gap` score the net with the same setting.
    #[serde(
        default = "default_pose_hypotheses",
        deserialize_with = "crate::scenario::units::count::<_, 0, 45>"
    )]
    pub pose_hypotheses: usize,
    /// Gaussian noise added to every estimate (ablations): σ of position (m) and rotation (rad).
    #[serde(default)]
    pub perception_noise: PerceptionNoise,
    /// Place success: the part's final distance to the target (m, default 0.01) and tilt
    /// (rad, default 0.26).
    #[serde(default)]
    pub place_tolerance: PlaceTolerance,
    /// Height the part must be lifted above its rest height for a grasp to count (m, default 0.05).
    #[serde(default = "default_lift")]
    pub lift_threshold: Length,
    /// DMP time scaling (1: the demonstrated speed; default 1).
    #[serde(default = "default_one")]
    pub time_scale: Positive,
    /// Longest a trial may run in simulation time (s, default 40).
    #[serde(default = "default_trial_timeout")]
    pub timeout: Seconds,
    /// Write `trial_{k}.mcap` per trial (default true).
    #[serde(default = "default_true")]
    pub record_mcap: bool,
}
fn default_pose_hypotheses() -> usize {
    crate::pose::REFINED_HYPOTHESES
}
fn default_trial_count() -> usize {
    50
}
fn default_yaw_range() -> NonNegative {
    nonneg(std::f64::consts::PI)
}
fn default_lift() -> Length {
    pos(0.05)
}
fn default_one() -> Positive {
    pos(1.0)
}
fn default_trial_timeout() -> Seconds {
    pos(40.0)
}

/// Which pose estimator the trials use.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Perception {
    /// The trained PVNet-style net on the rendered camera image.
    #[default]
    Pvnet,
    /// The true pose (ablation: separates perception from planning and control).
    Oracle,
}

impl Perception {
    /// The name used in the scenario, on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pvnet => "pvnet",
            Self::Oracle => "oracle",
        }
    }
    /// The estimator of a name (`pvnet`, `oracle`).
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Pvnet, Self::Oracle]
            .into_iter()
            .find(|p| p.name() == name)
    }
}

/// Perception noise for ablations.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PerceptionNoise {
    /// σ of the position error (m).
    #[serde(default = "super::teaching::default_zero")]
    pub position: Distance,
    /// σ of the rotation error (rad, about a random axis).
    #[serde(default = "zero")]
    pub rotation: NonNegative,
}
impl Default for PerceptionNoise {
    fn default() -> Self {
        Self {
            position: pos(0.0),
            rotation: zero(),
        }
    }
}
fn zero() -> NonNegative {
    nonneg(0.0)
}

/// Place tolerances.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaceTolerance {
    /// Largest horizontal distance from the place target (m).
    #[serde(default = "default_place_pos")]
    pub position: Length,
    /// Largest tilt of the part's axis from upright (rad).
    #[serde(default = "default_place_tilt")]
    pub tilt: Positive,
}
impl Default for PlaceTolerance {
    fn default() -> Self {
        Self {
            position: default_place_pos(),
            tilt: default_place_tilt(),
        }
    }
}
fn default_place_pos() -> Length {
    pos(0.01)
}
fn default_place_tilt() -> Positive {
    pos(0.26)
}

/// The CI gate: every criterion given must hold. Rates are compared as measured or, with
/// `confidence`, on their one-sided bound (the lower bound of a minimum rate, the upper bound of
/// a maximum rate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PassCriteria {
    /// Minimum rate of trials that passed (grasped, carried and placed, nothing failed).
    #[serde(default)]
    pub success_rate: Option<Fraction>,
    /// Minimum grasp success rate.
    #[serde(default)]
    pub grasp_success_rate: Option<Fraction>,
    /// Minimum place success rate.
    #[serde(default)]
    pub place_success_rate: Option<Fraction>,
    /// Maximum mean cycle time of the passing trials (s).
    #[serde(default)]
    pub max_mean_cycle_time_s: Option<Seconds>,
    /// Maximum rate of trials in which the arm touched the table or tray.
    #[serde(default)]
    pub max_collision_rate: Option<Fraction>,
    /// If set, rates are compared on their one-sided confidence bound at this level.
    #[serde(default)]
    pub confidence: Option<Confidence>,
    /// The bound: `clopper_pearson` (exact, the default) or `wilson`.
    #[serde(default)]
    pub bound: BoundMethod,
    /// Stop the run as soon as the gate's verdict is decided at `confidence` (a sequential
    /// probability ratio test per rate, valid at every trial); `simrig run --until-decided` too.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub sequential: bool,
}

/// How a rate's confidence bound is computed.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum BoundMethod {
    /// Clopper–Pearson: exact (the binomial tail), never optimistic.
    #[default]
    ClopperPearson,
    /// Wilson score interval (normal approximation).
    Wilson,
}
