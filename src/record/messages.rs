//! Message types of simrig's MCAP channels (JSON encoding) and their JSON Schemas. Foxglove
//! schema names are used where Foxglove defines the message (FrameTransforms, PoseInFrame), so
//! Foxglove Studio shows the 3D scene directly.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

/// Topic names of a demonstration recording.
pub mod topics {
    /// Joint states.
    pub const JOINT_STATES: &str = "/joint_states";
    /// End-effector pose.
    pub const EE_POSE: &str = "/ee_pose";
    /// Gripper state.
    pub const GRIPPER: &str = "/gripper";
    /// The human's wrench on the tool.
    pub const HUMAN_WRENCH: &str = "/human/wrench";
    /// Sub-task markers.
    pub const SUBTASK: &str = "/subtask";
    /// Link transforms.
    pub const TF: &str = "/tf";
    /// Every channel a demonstration has.
    pub const DEMO: [&str; 6] = [JOINT_STATES, EE_POSE, GRIPPER, HUMAN_WRENCH, SUBTASK, TF];
}

/// Seconds + nanoseconds, as Foxglove and ROS stamp messages.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: u32,
    /// Nanoseconds.
    pub nsec: u32,
}

impl Time {
    /// From simulation seconds.
    pub fn from_secs(t: f64) -> Self {
        let ns = nanos(t);
        Self { sec: (ns / 1_000_000_000) as u32, nsec: (ns % 1_000_000_000) as u32 }
    }
}

/// Simulation seconds to integer nanoseconds (MCAP log time).
pub fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// `simrig.JointState`: ROS sensor_msgs/JointState in JSON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JointStateMsg {
    /// Stamp.
    pub timestamp: Time,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// Position x, y, z.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Vec3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// Unit quaternion x, y, z, w.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Quat {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// A pose.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PoseMsg {
    /// Position.
    pub position: Vec3,
    /// Orientation.
    pub orientation: Quat,
}

impl PoseMsg {
    /// From an isometry.
    pub fn from_iso(p: &Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let q = p.rotation.quaternion();
        Self { position: Vec3 { x: t.x, y: t.y, z: t.z }, orientation: Quat { x: q.i, y: q.j, z: q.k, w: q.w } }
    }

    /// To an isometry.
    pub fn to_iso(&self) -> Isometry3<f64> {
        let p = &self.position;
        let o = &self.orientation;
        Isometry3::from_parts(
            nalgebra::Translation3::new(p.x, p.y, p.z),
            nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z)),
        )
    }
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PoseInFrame {
    /// Stamp.
    pub timestamp: Time,
    /// Frame of the pose.
    pub frame_id: String,
    /// The pose.
    pub pose: PoseMsg,
}

/// One transform of `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameTransform {
    /// Stamp.
    pub timestamp: Time,
    /// Parent frame.
    pub parent_frame_id: String,
    /// Child frame.
    pub child_frame_id: String,
    /// Translation of the child in the parent.
    pub translation: Vec3,
    /// Rotation of the child in the parent.
    pub rotation: Quat,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// `simrig.GripperState`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct GripperMsg {
    /// Stamp.
    pub timestamp: Time,
    /// `open` or `close`: the commanded state.
    pub command: String,
    /// Opening of each finger (m).
    pub finger_positions: Vec<f64>,
}

/// `simrig.Wrench`: the human's push on the tool, world frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct WrenchMsg {
    /// Stamp.
    pub timestamp: Time,
    /// Frame (always `world`).
    pub frame_id: String,
    /// Point of application.
    pub point: Vec3,
    /// Force in N.
    pub force: Vec3,
    /// Torque in N·m.
    pub torque: Vec3,
    /// Where the hand is (its target).
    pub hand: PoseMsg,
}

/// `simrig.SubtaskMarker`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SubtaskMsg {
    /// Stamp.
    pub timestamp: Time,
    /// Sub-task name.
    pub subtask: String,
    /// `begin` or `end`.
    pub event: String,
}

/// The JSON Schema text for a schema name (used when registering channels).
pub fn schema_for(name: &str) -> String {
    const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}},"required":["sec","nsec"]}"#;
    const VEC3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#;
    const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#;
    let pose = format!(r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}},"required":["position","orientation"]}}"#);
    let body = match name {
        "simrig.JointState" => r#""timestamp":TIME,"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"}},"velocity":{"type":"array","items":{"type":"number"}},"effort":{"type":"array","items":{"type":"number"}}"#,
        "foxglove.PoseInFrame" => r#""timestamp":TIME,"frame_id":{"type":"string"},"pose":POSE"#,
        "foxglove.FrameTransforms" => r#""transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":TIME,"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":VEC3,"rotation":QUAT}}}"#,
        "simrig.GripperState" => r#""timestamp":TIME,"command":{"type":"string","enum":["open","close"]},"finger_positions":{"type":"array","items":{"type":"number"}}"#,
        "simrig.Wrench" => r#""timestamp":TIME,"frame_id":{"type":"string"},"point":VEC3,"force":VEC3,"torque":VEC3,"hand":POSE"#,
        "simrig.SubtaskMarker" => r#""timestamp":TIME,"subtask":{"type":"string"},"event":{"type":"string","enum":["begin","end"]}"#,
        _ => "",
    };
    let body = body.replace("TIME", TIME).replace("VEC3", VEC3).replace("QUAT", QUAT).replace("POSE", &pose);
    format!(r#"{{"title":"{name}","type":"object","properties":{{{body}}}}}"#)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_valid_json_objects() {
        for name in ["simrig.JointState", "foxglove.PoseInFrame", "foxglove.FrameTransforms", "simrig.GripperState", "simrig.Wrench", "simrig.SubtaskMarker"] {
            let v: serde_json::Value = serde_json::from_str(&schema_for(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(v["title"], name);
            assert!(v["properties"].as_object().is_some_and(|p| !p.is_empty()), "{name}");
        }
    }
}
