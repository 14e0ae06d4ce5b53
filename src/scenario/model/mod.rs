//! The typed scenario model. Every struct denies unknown fields; every default is documented.

use super::units::{
    Damping, Finite, FocalLength, Force, Frequency, Gain, Length, NonNegative, Positive, TimeStep,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

mod stages;
mod teaching;
pub use stages::*;
pub use teaching::*;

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

impl PoseConfig {
    /// The pose as an isometry (`Rz(yaw) * Ry(pitch) * Rx(roll)` after the position).
    pub fn isometry(&self) -> nalgebra::Isometry3<f64> {
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(self.position)),
            crate::math::rot_from_rpy(self.rpy),
        )
    }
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
pub(super) fn pos<T: TryFrom<f64>>(v: f64) -> T {
    T::try_from(v).unwrap_or_else(|_| unreachable!("default {v} is in range"))
}
pub(super) fn nonneg<T: TryFrom<f64>>(v: f64) -> T {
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
    /// URDF file, relative to the scenario file, or `package://<package>/<path>` through the
    /// package search path (SIMRIG_PACKAGE_PATH, ROS_PACKAGE_PATH, AMENT_PREFIX_PATH). Meshes
    /// resolve relative to the URDF or, for `package://` meshes, through the same search path.
    pub urdf: PathBuf,
    /// Pose of the URDF root in the world (default: identity, on the table top).
    #[serde(default)]
    pub base_pose: PoseConfig,
    /// Link whose frame is the end effector / tool centre point (default `tcp`).
    #[serde(default = "default_ee_link")]
    pub ee_link: String,
    /// The tool centre point in `ee_link`'s frame (default: the link's own origin), for a
    /// description without a link at its fingers' grasp point; the tool's z points along the
    /// fingers (down when it grasps from above).
    #[serde(default)]
    pub tcp_offset: PoseConfig,
    /// Arm joints in chain order. Default: every revolute/prismatic joint from the root to
    /// `ee_link` that is not a gripper joint.
    #[serde(default)]
    pub arm_joints: Option<Vec<String>>,
    /// Joint positions at the start of teaching and of every trial (rad / m), one per arm joint.
    pub home: Vec<f64>,
    /// A tool description from its own package mounted on the arm (e.g. a Robotiq 2F-85 on a
    /// UR flange); its links and joints join the robot, so `ee_link` and `gripper` may name them.
    #[serde(default)]
    pub tool: Option<ToolConfig>,
    /// The parallel-jaw gripper (omit for an arm without one).
    #[serde(default)]
    pub gripper: Option<GripperConfig>,
    /// Controller gains for the two joint control modes.
    #[serde(default)]
    pub control: ControlConfig,
    /// How the physics uses the links' collision meshes (default `as_shipped`).
    #[serde(default)]
    pub collision_meshes: CollisionMeshes,
}

/// How the physics uses a robot description's collision meshes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, JsonSchema, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum CollisionMeshes {
    /// The triangle meshes as the description ships them.
    #[default]
    AsShipped,
    /// Each mesh replaced by its convex decomposition (VHACD, computed once per mesh in a
    /// process): contacts against a few convex pieces instead of thousands of triangles, for a
    /// description whose collision meshes are dense scans or CAD exports.
    ConvexParts,
}

/// A tool URDF bolted onto a link of the arm's URDF, both as their packages ship them.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolConfig {
    /// The tool's URDF, relative to the scenario file or `package://<package>/<path>`; its
    /// meshes resolve relative to it.
    pub urdf: PathBuf,
    /// The arm link the tool is mounted on (e.g. `tool0`, `flange`).
    pub parent_link: String,
    /// The tool's root link in `parent_link`'s frame (default: coincident).
    #[serde(default)]
    pub origin: PoseConfig,
    /// Prepended to the tool's link and joint names (default none); needed when the two
    /// descriptions share a name such as `base_link`.
    #[serde(default)]
    pub prefix: String,
}

fn default_ee_link() -> String {
    "tcp".into()
}

/// The gripper as the URDF ships it, driven by force-limited velocity motors: prismatic jaws
/// (two joints, or one and a `<mimic>`), a revolute jaw against a fixed finger, or a linkage
/// whose other joints `<mimic>` the actuated one.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// The finger joints (prismatic or revolute), e.g. [finger_left_joint, finger_right_joint];
    /// a `<mimic>` joint may be listed after its leader or left out (it follows anyway).
    pub joints: Vec<String>,
    /// Grip force limit per finger in N, or torque in N·m for a revolute jaw (default 10).
    #[serde(default = "default_grip_force")]
    pub max_force: Force,
    /// Finger speed in m/s (rad/s for a revolute jaw) when opening or closing (default 0.05).
    #[serde(default = "default_grip_speed")]
    pub speed: Positive,
    /// Joint position when open, in m or rad (default 0.02), within the joint's limits.
    #[serde(default = "default_open")]
    pub open_position: Finite,
    /// Joint position when fully closed (default: the joint limit nearer zero, where robot
    /// descriptions put a closed gripper); closing moves from the open position towards it.
    #[serde(default)]
    pub closed_position: Option<Finite>,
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
fn default_open() -> Finite {
    pos(0.02)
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

/// Position-mode PD gains: one value for every arm joint, or a list with one per arm joint in
/// chain order (a real arm's wrist joints are tuned softer than its shoulder).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PositionGains {
    /// Stiffness in N·m/rad (N/m for a prismatic joint), default 3000.
    #[serde(default = "default_kp")]
    pub stiffness: PerJoint<Gain>,
    /// Damping in N·m·s/rad, default 150.
    #[serde(default = "default_kd")]
    pub damping: PerJoint<Damping>,
}
impl Default for PositionGains {
    fn default() -> Self {
        Self {
            stiffness: default_kp(),
            damping: default_kd(),
        }
    }
}
fn default_kp() -> PerJoint<Gain> {
    PerJoint::All(pos(3000.0))
}
fn default_kd() -> PerJoint<Damping> {
    PerJoint::All(nonneg(150.0))
}

/// One value for every arm joint, or one per arm joint in chain order.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum PerJoint<T> {
    /// The same for every joint.
    All(T),
    /// One per arm joint.
    Each(Vec<T>),
}

impl<T: Copy> PerJoint<T> {
    /// The value of each of `n` arm joints; Err says how many the list has against `n`.
    pub fn per_joint(&self, n: usize) -> Result<Vec<T>, String> {
        match self {
            Self::All(v) => Ok(vec![*v; n]),
            Self::Each(v) if v.len() == n => Ok(v.clone()),
            Self::Each(v) => Err(format!(
                "{} values for {n} arm joints: expected one value, or one per arm joint",
                v.len()
            )),
        }
    }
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
    /// Lens distortion, OpenCV plumb-bob `[k1, k2, p1, p2, k3]` as a calibration gives it (ROS
    /// `CameraInfo.D`; default none). The cell camera's image is distorted by it, and rectified
    /// to the pinhole K before the pose net, as `image_proc` does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[Finite; 5]>,
}
