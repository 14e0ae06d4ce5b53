//! # simrig
//!
//! A headless simulation-in-the-loop test rig for teachable robot cells: a rapier3d world with a
//! URDF arm in compliant, gravity-compensated mode, a scripted human who teaches it by pushing it
//! (kinesthetic teaching), and Dynamic Movement Primitives that learn the taught task and replan it.
//!
//! ## Module map
//! - [`artefact`]: where each artefact lives, its typed manifest, and whether it is current.
//! - [`scenario`]: the typed scenario model, YAML loading with file:line:column errors, JSON Schema.
//! - [`assets`]: URDF checking and kinematics, meshes and their mass properties, the part model.
//! - [`camera`]: the wgpu virtual camera (PBR brass, masks, OpenCV intrinsics).
//! - [`dataset`]: viewpoint sampling and label/mask geometry.
//! - [`world`]: the rapier cell: robot multibody, gripper, table/tray/part, control modes, stepping.
//! - [`human`]: the scripted human operator (virtual hand, minimum-jerk timing, tremor, buttons).
//! - [`dmp`]: pure maths: canonical system, discrete DMPs, fitting, skills, Cartesian DMPs.
//! - [`record`]: MCAP and rerun writers, and reading demonstrations back (simrig's own and rosbag2 bags).
//! - [`import`]: a robot's rosbag2 demonstration as simrig's: renamed, resampled, cut into sub-tasks.
//! - [`pose`]: the PVNet-style pose net on tch: training, RANSAC voting, PnP, metrics.
//! - [`trial`]: closed-loop pick-and-place trials and their scoring.
//! - [`report`]: run reports, JUnit XML, the gate, merging shards.
//! - [`stages`]: the pipeline stages behind the CLI verbs (`teach`, `fit`, `dataset`, `train`,
//!   `eval`, `run`).
//! - [`math`]: small shared maths helpers (conversions, minimum-jerk, hashing).
//!
//! ## Cargo features
//! - `cuda`: links libtorch's CUDA kernels (needs the full PyPI torch install); the device is
//!   still chosen at run time, CPU when no GPU is present.
//!
//! ## Limitations
//! - rapier has no joint-torque input: joint torques (gravity compensation, the model-based mode)
//!   are applied as equal and opposite torque (or force) pairs on the two links of each joint,
//!   which is exact in generalised coordinates.
//! - Joint efforts in recordings are the commanded torques (compensation + motor law estimate),
//!   not constraint impulses read from the solver.
//! - The cell camera does not draw the arm (it is outside the view when the image is taken).
//! - Adam's moments are not saved: `simrig train --resume` continues from the weights and epoch.
//! - A lens's distortion is the plumb-bob model (`camera.distortion`); the dataset is rendered
//!   pinhole and the cell camera's image rectified before the net.

#![warn(missing_docs)]

pub mod artefact;
pub mod assets;
pub mod camera;
pub mod dataset;
pub mod dmp;
pub mod human;
pub mod import;
pub mod input;
pub mod math;
pub mod pose;
pub mod record;
pub mod report;
pub mod scenario;
pub mod settings;
pub mod stages;
pub mod trial;
pub mod world;

/// The simrig version recorded in every artefact's metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
