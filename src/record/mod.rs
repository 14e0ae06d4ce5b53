//! Recordings: MCAP (JSON-encoded channels with JSON Schemas, Foxglove schema names where one
//! exists), rerun `.rrd`, and reading demonstrations back for the DMP stage. Every file is written
//! under a temporary name and renamed when complete.

pub mod atomic;
mod bag_read;
pub mod blueprints;
mod demo;
mod mcap_file;
mod messages;
mod robot_state;
mod ros2;
mod ros2_msgs;
mod rrd;
mod rrd_robot;
mod rrd_scene;

pub use atomic::AtomicFile;
pub use bag_read::{BagDemo, BagJointState, read_bag};
pub use demo::{
    Demo, DemoError, DemoSample, MIN_SAMPLES as MIN_DEMO_SAMPLES, SubtaskSpan, read_demo,
};
pub use mcap_file::{McapRecorder, RecordError};
pub use messages::*;
pub use ros2::{ExportError, Ros2Export, default_bag_dir, export_ros2};
pub use rrd::{RrdRecorder, transform as rerun_transform};
pub use rrd_scene::CAMERA;
