//! The teaching section (the scripted human, its hand and tremor, the waypoints) and the
//! skill section (the DMPs learned from the demonstration).

use super::{nonneg, pos};
use crate::scenario::units::{
    Damping, Distance, Force, Fraction, Frequency, Gain, Length, NonNegative, Seconds,
    SecondsOrZero,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
    /// How a demonstration recorded on a real robot (a rosbag2 bag of `/joint_states`) is read:
    /// `simrig fit --demo BAG`, `simrig teach --replay BAG`.
    #[serde(default)]
    pub import: ImportConfig,
}

/// Reading a rosbag2 demonstration: its topics, the joint names, and how it is cut into the
/// task's sub-tasks when it has no markers (at the gripper's events and at the tool's pauses).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImportConfig {
    /// The `sensor_msgs/msg/JointState` topic (default `/joint_states`); the arm's and the
    /// fingers' joints may come in separate messages on it.
    #[serde(default = "default_import_topic")]
    pub topic: String,
    /// Joint renames, the bag's name to the URDF's (`{arm/joint_1: shoulder_pan_joint}`);
    /// names not listed are taken as they are.
    #[serde(default)]
    pub joint_map: std::collections::BTreeMap<String, String>,
    /// A `std_msgs/msg/String` topic of sub-task markers (default none): each message names
    /// the sub-task that starts then (`approach`), or is `end` to end the current one.
    #[serde(default)]
    pub marker_topic: Option<String>,
    /// The tool is pausing below this speed (m/s, default 0.01).
    #[serde(default = "default_pause_speed")]
    pub pause_speed: Length,
    /// For at least this long (s, default 0.1).
    #[serde(default = "default_pause_time")]
    pub pause_time: Seconds,
    /// The longest interval between two samples of a joint that is interpolated (s, default
    /// 0.25); a longer gap is an error naming the joint and when.
    #[serde(default = "default_max_gap")]
    pub max_gap: Seconds,
}
impl Default for ImportConfig {
    fn default() -> Self {
        Self {
            topic: default_import_topic(),
            joint_map: Default::default(),
            marker_topic: None,
            pause_speed: default_pause_speed(),
            pause_time: default_pause_time(),
            max_gap: default_max_gap(),
        }
    }
}
fn default_import_topic() -> String {
    "/joint_states".into()
}
fn default_pause_speed() -> Length {
    pos(0.01)
}
fn default_pause_time() -> Seconds {
    pos(0.1)
}
fn default_max_gap() -> Seconds {
    pos(0.25)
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
pub(super) fn default_zero() -> Distance {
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
    /// Default: a joint whose sub-task travels at least `min_travel` of the joint's range over
    /// the whole demonstration shrinks its taught shape by |g − y0| / |g_demo − y0_demo| for a
    /// shorter move and keeps it for a longer one (never amplified, never mirrored, also when the
    /// goal crosses the start); every other joint keeps the taught shape unscaled, so a joint
    /// that only trembles is never amplified.
    #[default]
    Travel,
    /// Ijspeert 2013 on every joint: scaled by (g − y0) / (g_demo − y0_demo), signed (mirrors when
    /// the goal crosses the start, blows up when the demonstrated goal is near the start).
    GoalDistance,
    /// The taught shape unscaled on every joint.
    None,
}

/// Regression used to learn the forcing term.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Regression {
    /// Default: ridge least squares on the rollout itself (the weights whose replay is closest
    /// to the demonstration at its samples, with the goal reached at τ).
    #[default]
    Trajectory,
    /// Locally weighted regression of the forcing term (Ijspeert 2013).
    Lwr,
    /// Global ridge regression of the forcing term over the normalised basis.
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
    /// Amplitude scaling (default travel).
    #[serde(default)]
    pub scaling: AmplitudeScaling,
    /// `travel` scaling: the share of a joint's range over the whole demonstration that a
    /// sub-task must travel for its shape to scale with the goal (default 0.25).
    #[serde(default = "default_min_travel")]
    pub min_travel: Fraction,
    /// Regression (default trajectory).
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
            min_travel: default_min_travel(),
            regression: Regression::default(),
            ridge_lambda: default_ridge(),
            smoothing_window: default_smooth(),
        }
    }
}
fn default_min_travel() -> Fraction {
    nonneg(0.25)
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
