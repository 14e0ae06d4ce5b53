//! The typed scenario model. Every struct denies unknown fields; every default is documented.

use super::units::{
    Confidence, Damping, Distance, Finite, FocalLength, Force, Fraction, Frequency, Gain, Length,
    NonNegative, Positive, Seconds, SecondsOrZero, SplitFraction, TimeStep,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A whole scenario: the cell, the robot, the part, and each pipeline stage's settings.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Scenario name; recordings go to `recordings/<name>/`.
    pub name: String,
    /// The one seed every stage derives its RNG from (with the stage name and trial index).
    #[serde(default)]
    pub seed: u64,
    /// The physical cell: time step, gravity, table, tray, place target.
    #[serde(default)]
    pub cell: CellConfig,
    /// The robot: URDF, end-effector link, gripper, control gains, home posture.
    pub robot: RobotConfig,
    /// The part to pick.
    pub part: PartConfig,
    /// The virtual camera (used by the dataset, pose-net and trial stages).
    #[serde(default)]
    pub camera: Option<CameraConfig>,
    /// The kinesthetic demonstration.
    pub teaching: TeachingConfig,
    /// DMP fitting settings.
    #[serde(default)]
    pub skill: SkillConfig,
    /// Synthetic dataset generation.
    #[serde(default)]
    pub dataset: Option<DatasetConfig>,
    /// Pose-net training.
    #[serde(default)]
    pub training: Option<TrainingConfig>,
    /// Closed-loop trials.
    #[serde(default)]
    pub trials: Option<TrialsConfig>,
    /// The CI gate.
    #[serde(default)]
    pub pass_criteria: Option<PassCriteria>,
}

/// A position (m) and fixed-axis roll-pitch-yaw (rad), URDF convention.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// Position in metres.
    #[serde(default, deserialize_with = "crate::scenario::units::coords")]
    pub position: [f64; 3],
    /// Roll, pitch, yaw in radians: `Rz(yaw) * Ry(pitch) * Rx(roll)`.
    #[serde(default, deserialize_with = "crate::scenario::units::coords")]
    pub rpy: [f64; 3],
}

impl Default for PoseConfig {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            rpy: [0.0; 3],
        }
    }
}

/// The cell around the robot.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    /// Physics time step in seconds (default 0.001).
    #[serde(default = "default_dt")]
    pub dt: TimeStep,
    /// Gravity in m/s², z up (default [0, 0, -9.81]).
    #[serde(
        default = "default_gravity",
        deserialize_with = "crate::scenario::units::coords"
    )]
    pub gravity: [f64; 3],
    /// Solver iterations per step (default 1: rapier's default of 4 is sized for 60 Hz steps;
    /// at dt = 1 ms one iteration holds the grasp and the joints as well, at 2-3x the speed).
    #[serde(
        default = "default_iterations",
        deserialize_with = "crate::scenario::units::count32::<_, 1, 100>"
    )]
    pub solver_iterations: u32,
    /// rapier's length unit in m (default 1.0): contact tolerances (allowed penetration,
    /// prediction distance) scale with it. Smaller values tighten contacts but let fast fingers
    /// tunnel into a small part between two steps.
    #[serde(default = "default_length_unit")]
    pub length_unit: Positive,
    /// Natural frequency of rapier's soft contacts between moving bodies in Hz (default 100;
    /// rapier's own default is 30). Contact stiffness scales with the bodies' masses: between
    /// 50 g fingers and a 50 g part, 30 Hz lets a 10 N grip push the fingers through the part,
    /// while much stiffer settings (300 Hz) make speculative contacts catch fingers ~2 cm early.
    #[serde(default = "default_contact_hz")]
    pub contact_frequency_hz: Frequency,
    /// The table the robot stands on; its top is the world plane z = `top_z`.
    #[serde(default)]
    pub table: TableConfig,
    /// The tray the part lies in.
    #[serde(default)]
    pub tray: TrayConfig,
    /// Where the part must be placed (x, y on the table, yaw).
    #[serde(default)]
    pub place_target: PlaceTarget,
}

impl Default for CellConfig {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            gravity: default_gravity(),
            solver_iterations: default_iterations(),
            length_unit: default_length_unit(),
            contact_frequency_hz: default_contact_hz(),
            table: TableConfig::default(),
            tray: TrayConfig::default(),
            place_target: PlaceTarget::default(),
        }
    }
}

fn default_dt() -> TimeStep {
    TimeStep::new(0.001).unwrap_or_else(|_| unreachable!())
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn default_iterations() -> u32 {
    1
}
fn default_contact_hz() -> Frequency {
    pos(100.0)
}
fn default_length_unit() -> Positive {
    pos(1.0)
}
/// A default value of a checked type (the defaults are in range by construction).
fn pos<T: TryFrom<f64>>(v: f64) -> T {
    T::try_from(v).unwrap_or_else(|_| unreachable!("default {v} is in range"))
}
fn nonneg<T: TryFrom<f64>>(v: f64) -> T {
    pos(v)
}

/// A box table whose top face is at `top_z`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// Size x, y, thickness in metres (default [1.2, 1.0, 0.05]).
    #[serde(default = "default_table_size")]
    pub size: [Length; 3],
    /// Centre of the top face in x, y (default [0.3, 0.0]).
    #[serde(
        default = "default_table_center",
        deserialize_with = "crate::scenario::units::coords"
    )]
    pub center_xy: [f64; 2],
    /// Height of the top face (default 0).
    #[serde(default, deserialize_with = "crate::scenario::units::coord")]
    pub top_z: f64,
    /// Coulomb friction coefficient (default 0.6).
    #[serde(default = "default_friction")]
    pub friction: NonNegative,
}

impl Default for TableConfig {
    fn default() -> Self {
        Self {
            size: default_table_size(),
            center_xy: default_table_center(),
            top_z: 0.0,
            friction: default_friction(),
        }
    }
}
fn default_table_size() -> [Length; 3] {
    [pos(1.2), pos(1.0), pos(0.05)]
}
fn default_table_center() -> [f64; 2] {
    [0.3, 0.0]
}
fn default_friction() -> NonNegative {
    nonneg(0.6)
}

/// An open box tray standing on the table.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrayConfig {
    /// Centre of the tray in x, y on the table (default [0.45, 0.15]).
    #[serde(
        default = "default_tray_center",
        deserialize_with = "crate::scenario::units::coords"
    )]
    pub center_xy: [f64; 2],
    /// Inner size x, y in metres (default [0.16, 0.16]).
    #[serde(default = "default_tray_inner")]
    pub inner_size: [Length; 2],
    /// Wall height above the floor's top (default 0.025).
    #[serde(default = "default_tray_wall_h")]
    pub wall_height: Length,
    /// Wall and floor thickness (default 0.008).
    #[serde(default = "default_tray_thick")]
    pub thickness: Length,
    /// Friction coefficient (default 0.6).
    #[serde(default = "default_friction")]
    pub friction: NonNegative,
}

impl Default for TrayConfig {
    fn default() -> Self {
        Self {
            center_xy: default_tray_center(),
            inner_size: default_tray_inner(),
            wall_height: default_tray_wall_h(),
            thickness: default_tray_thick(),
            friction: default_friction(),
        }
    }
}
fn default_tray_center() -> [f64; 2] {
    [0.45, 0.15]
}
fn default_tray_inner() -> [Length; 2] {
    [pos(0.16), pos(0.16)]
}
fn default_tray_wall_h() -> Length {
    pos(0.025)
}
fn default_tray_thick() -> Length {
    pos(0.008)
}

/// The place target on the table.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlaceTarget {
    /// x, y on the table (default [0.45, -0.15]).
    #[serde(
        default = "default_place_xy",
        deserialize_with = "crate::scenario::units::coords"
    )]
    pub xy: [f64; 2],
    /// Yaw about world z (rad, default 0).
    #[serde(default, deserialize_with = "crate::scenario::units::coord")]
    pub yaw: f64,
}

impl Default for PlaceTarget {
    fn default() -> Self {
        Self {
            xy: default_place_xy(),
            yaw: 0.0,
        }
    }
}
fn default_place_xy() -> [f64; 2] {
    [0.45, -0.15]
}

/// The robot arm and its gripper.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file, relative to the scenario file. Meshes resolve relative to the URDF.
    pub urdf: PathBuf,
    /// Pose of the URDF root in the world (default: identity, on the table top).
    #[serde(default)]
    pub base_pose: PoseConfig,
    /// Link whose frame is the end effector / tool centre point (default `tcp`).
    #[serde(default = "default_ee_link")]
    pub ee_link: String,
    /// Arm joints in chain order. Default: every revolute/prismatic joint from the root to
    /// `ee_link` that is not a gripper joint.
    #[serde(default)]
    pub arm_joints: Option<Vec<String>>,
    /// Joint positions at the start of teaching and of every trial (rad / m), one per arm joint.
    pub home: Vec<f64>,
    /// The parallel-jaw gripper (omit for an arm without one).
    #[serde(default)]
    pub gripper: Option<GripperConfig>,
    /// Controller gains for the two joint control modes.
    #[serde(default)]
    pub control: ControlConfig,
}

fn default_ee_link() -> String {
    "tcp".into()
}

/// A two-finger parallel gripper driven by force-limited velocity motors.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// The finger joints (prismatic), e.g. [finger_left_joint, finger_right_joint].
    pub joints: Vec<String>,
    /// Grip force limit per finger in N (default 10).
    #[serde(default = "default_grip_force")]
    pub max_force: Force,
    /// Finger speed in m/s when opening or closing (default 0.05).
    #[serde(default = "default_grip_speed")]
    pub speed: Positive,
    /// Finger position when open, in m (default 0.02).
    #[serde(default = "default_open")]
    pub open_position: Distance,
    /// Friction coefficient of the finger pads (default 1.0).
    #[serde(default = "default_pad_friction")]
    pub pad_friction: NonNegative,
}
fn default_grip_force() -> Force {
    pos(10.0)
}
fn default_grip_speed() -> Positive {
    pos(0.05)
}
fn default_open() -> Distance {
    nonneg(0.02)
}
fn default_pad_friction() -> NonNegative {
    nonneg(1.0)
}

/// Controller settings for position and compliant modes.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Position mode: PD motor targets, effort-limited by the URDF `<limit effort>`.
    #[serde(default)]
    pub position: PositionGains,
    /// Compliant (teach) mode: zero stiffness, small damping, gravity compensated.
    #[serde(default)]
    pub compliant: CompliantConfig,
}

/// PD gains of the position mode (force-based: N·m/rad and N·m·s/rad).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PositionGains {
    /// Stiffness in N·m/rad (default 3000).
    #[serde(default = "default_kp")]
    pub stiffness: Gain,
    /// Damping in N·m·s/rad (default 150).
    #[serde(default = "default_kd")]
    pub damping: Damping,
}
impl Default for PositionGains {
    fn default() -> Self {
        Self {
            stiffness: default_kp(),
            damping: default_kd(),
        }
    }
}
fn default_kp() -> Gain {
    pos(3000.0)
}
fn default_kd() -> Damping {
    nonneg(150.0)
}

/// How gravity is compensated in compliant mode.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum GravityCompensation {
    /// Exact: gravity is switched off on the arm's links (gravity scale 0).
    #[default]
    Exact,
    /// Model-based: joint torques τ = −Σ Jᵢᵀ mᵢ g from the URDF inertials (optionally scaled,
    /// to simulate a model error).
    Model,
}

/// Compliant-mode settings.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CompliantConfig {
    /// Joint viscous damping in N·m·s/rad (default 2.0; must be > 0).
    #[serde(default = "default_compliant_damping")]
    pub damping: Positive,
    /// Gravity compensation mode (default exact).
    #[serde(default)]
    pub gravity_compensation: GravityCompensation,
    /// Scale on the URDF link masses used by the model-based compensation (default 1.0):
    /// 0.95 under-compensates by 5 %.
    #[serde(default = "default_mass_scale")]
    pub model_mass_scale: Positive,
}
impl Default for CompliantConfig {
    fn default() -> Self {
        Self {
            damping: default_compliant_damping(),
            gravity_compensation: GravityCompensation::Exact,
            model_mass_scale: default_mass_scale(),
        }
    }
}
fn default_compliant_damping() -> Positive {
    pos(2.0)
}
fn default_mass_scale() -> Positive {
    pos(1.0)
}

/// The part and where it lies during teaching.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PartConfig {
    /// `part.yaml`, relative to the scenario file.
    pub model: PathBuf,
    /// Where the part stands in the tray for the demonstration: offset from the tray centre
    /// (x, y in m) and yaw (rad).
    #[serde(default)]
    pub teach_placement: Placement,
}

/// A part placement in the tray.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Offset from the tray centre in x, y (m).
    #[serde(default, deserialize_with = "crate::scenario::units::coords")]
    pub offset_xy: [f64; 2],
    /// Yaw about world z (rad).
    #[serde(default, deserialize_with = "crate::scenario::units::coord")]
    pub yaw: f64,
}

/// Pinhole camera, OpenCV convention.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width in pixels.
    #[serde(deserialize_with = "crate::scenario::units::count32::<_, 1, 8192>")]
    pub width: u32,
    /// Image height in pixels.
    #[serde(deserialize_with = "crate::scenario::units::count32::<_, 1, 8192>")]
    pub height: u32,
    /// Focal length x in pixels.
    pub fx: FocalLength,
    /// Focal length y in pixels.
    pub fy: FocalLength,
    /// Principal point x in pixels.
    pub cx: Finite,
    /// Principal point y in pixels.
    pub cy: Finite,
    /// `world_from_camera` (camera frame: x right, y down, z forward).
    pub pose: PoseConfig,
}

/// The scripted human's demonstration.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TeachingConfig {
    /// Recording rate of joint states and poses in Hz (default 100).
    #[serde(default = "default_rate")]
    pub record_rate_hz: Frequency,
    /// Time the arm rests before the human starts and after the last waypoint (s, default 0.3).
    #[serde(default = "default_settle")]
    pub settle_time: SecondsOrZero,
    /// The virtual hand holding the tool.
    #[serde(default)]
    pub hand: HandConfig,
    /// Hand tremor (band-limited noise on the hand target).
    #[serde(default)]
    pub tremor: TremorConfig,
    /// Waypoints of the task, in order.
    pub waypoints: Vec<Waypoint>,
}
fn default_rate() -> Frequency {
    pos(100.0)
}
fn default_settle() -> SecondsOrZero {
    nonneg(0.3)
}

/// The spring-damper between the human's hand and the tool, and what a person can push.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HandConfig {
    /// Translational stiffness in N/m (default 800).
    #[serde(default = "default_hand_k")]
    pub stiffness: Gain,
    /// Translational damping in N·s/m (default 60).
    #[serde(default = "default_hand_d")]
    pub damping: Damping,
    /// Rotational stiffness in N·m/rad (default 30).
    #[serde(default = "default_hand_kr")]
    pub rot_stiffness: Gain,
    /// Rotational damping in N·m·s/rad (default 1.5).
    #[serde(default = "default_hand_dr")]
    pub rot_damping: Damping,
    /// Force limit in N (a person pushes 10–50 N; default 40).
    #[serde(default = "default_hand_f")]
    pub max_force: Force,
    /// Torque limit in N·m (default 4).
    #[serde(default = "default_hand_t")]
    pub max_torque: Force,
    /// Position tolerance the human waits for at each waypoint (m, default 0.004).
    #[serde(default = "default_hand_tol")]
    pub tolerance: Length,
    /// Longest the human waits at a waypoint for the tool to arrive (s, default 3).
    #[serde(default = "default_hand_wait")]
    pub max_wait: Seconds,
}
impl Default for HandConfig {
    fn default() -> Self {
        Self {
            stiffness: default_hand_k(),
            damping: default_hand_d(),
            rot_stiffness: default_hand_kr(),
            rot_damping: default_hand_dr(),
            max_force: default_hand_f(),
            max_torque: default_hand_t(),
            tolerance: default_hand_tol(),
            max_wait: default_hand_wait(),
        }
    }
}
fn default_hand_k() -> Gain {
    pos(800.0)
}
fn default_hand_d() -> Damping {
    nonneg(60.0)
}
fn default_hand_kr() -> Gain {
    pos(30.0)
}
fn default_hand_dr() -> Damping {
    nonneg(1.5)
}
fn default_hand_f() -> Force {
    pos(40.0)
}
fn default_hand_t() -> Force {
    pos(4.0)
}
fn default_hand_tol() -> Length {
    pos(0.004)
}
fn default_hand_wait() -> Seconds {
    pos(3.0)
}

/// Hand tremor: low-pass filtered Gaussian noise added to the hand's target position.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TremorConfig {
    /// RMS amplitude in m (default 0: no tremor; physiological tremor is ~0.5–1 mm).
    #[serde(default = "default_zero")]
    pub amplitude: Distance,
    /// Filter cut-off in Hz (default 8, the physiological tremor band).
    #[serde(default = "default_tremor_hz")]
    pub frequency_hz: Frequency,
}
impl Default for TremorConfig {
    fn default() -> Self {
        Self {
            amplitude: default_zero(),
            frequency_hz: default_tremor_hz(),
        }
    }
}
fn default_zero() -> Distance {
    nonneg(0.0)
}
fn default_tremor_hz() -> Frequency {
    pos(8.0)
}

/// The frame a waypoint is given in.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WaypointFrame {
    /// The part's frame where it lies (origin at its base, z along its axis).
    Part,
    /// The place target on the table.
    Place,
    /// The world frame.
    World,
    /// The part's grasp point where the part lies (its first `grasp_frames` entry): the offset is
    /// in world-aligned axes (z up), the tool yawed as the grasp. A task taught in `grasp` and
    /// `place_grasp` frames runs unchanged on another part.
    Grasp,
    /// The same grasp point with the part standing at the place target.
    PlaceGrasp,
}

/// A gripper button press on arrival at a waypoint.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GripperAction {
    /// Open the fingers to `gripper.open_position`.
    Open,
    /// Close the fingers with `gripper.max_force`.
    Close,
}

/// One waypoint of the taught task: the tool centre point is brought there with a
/// minimum-jerk hand motion, pointing down (tool z = −world z) rotated by `yaw`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Sub-task this motion belongs to (approach, grasp, lift, transfer, place, retreat …).
    pub subtask: String,
    /// Frame of `position` (default part).
    #[serde(default = "default_wp_frame")]
    pub frame: WaypointFrame,
    /// Tool centre point position in that frame (m).
    #[serde(deserialize_with = "crate::scenario::units::coords")]
    pub position: [f64; 3],
    /// Tool yaw about the frame's z (rad, default 0).
    #[serde(default, deserialize_with = "crate::scenario::units::coord")]
    pub yaw: f64,
    /// Duration of the hand's minimum-jerk motion (s).
    pub duration: Seconds,
    /// Button press on arrival.
    #[serde(default)]
    pub gripper: Option<GripperAction>,
    /// Time to hold still after arrival (and after a button press), in s (default 0.3).
    #[serde(default = "default_dwell")]
    pub dwell: SecondsOrZero,
}
fn default_wp_frame() -> WaypointFrame {
    WaypointFrame::Part
}
fn default_dwell() -> SecondsOrZero {
    nonneg(0.3)
}

/// How a DMP's forcing term is scaled when the goal changes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum AmplitudeScaling {
    /// Robust (default): like `goal_distance` for DoFs whose demonstration moves from start to
    /// goal, but scaled by the demonstration's amplitude (its range) for DoFs whose demonstrated
    /// goal is close to its start (an excursion), so g ≈ y0 neither blows up nor mirrors.
    #[default]
    DemoAmplitude,
    /// Ijspeert 2013: forcing term scaled by (g − y0) / (g_demo − y0_demo).
    GoalDistance,
}

/// Regression used to learn the forcing term.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Regression {
    /// Locally weighted regression (Ijspeert 2013).
    #[default]
    Lwr,
    /// Global ridge regression over the normalised basis.
    Ridge,
}

/// DMP skill settings.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SkillConfig {
    /// Basis functions per DMP (default 30).
    #[serde(
        default = "default_basis",
        deserialize_with = "crate::scenario::units::count::<_, 2, 1000>"
    )]
    pub basis_functions: usize,
    /// α_z (default 25; β_z = α_z / 4).
    #[serde(default = "default_alpha_z")]
    pub alpha_z: Gain,
    /// Amplitude scaling (default demo_amplitude).
    #[serde(default)]
    pub scaling: AmplitudeScaling,
    /// Regression (default lwr).
    #[serde(default)]
    pub regression: Regression,
    /// Ridge regularisation λ (default 1e-6).
    #[serde(default = "default_ridge")]
    pub ridge_lambda: NonNegative,
    /// Smoothing window of the differentiator, in s (default 0.05).
    #[serde(default = "default_smooth")]
    pub smoothing_window: Seconds,
}
impl Default for SkillConfig {
    fn default() -> Self {
        Self {
            basis_functions: default_basis(),
            alpha_z: default_alpha_z(),
            scaling: AmplitudeScaling::default(),
            regression: Regression::default(),
            ridge_lambda: default_ridge(),
            smoothing_window: default_smooth(),
        }
    }
}
fn default_basis() -> usize {
    30
}
fn default_alpha_z() -> Gain {
    pos(25.0)
}
fn default_ridge() -> NonNegative {
    nonneg(1e-6)
}
fn default_smooth() -> Seconds {
    pos(0.05)
}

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
    #[serde(default = "default_zero")]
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
