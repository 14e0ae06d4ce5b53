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
    /// Camera image (foxglove.CompressedImage, JPEG).
    pub const CAMERA_IMAGE: &str = "/camera/image";
    /// Camera intrinsics (foxglove.CameraCalibration).
    pub const CAMERA_INFO: &str = "/camera/calibration";
    /// The estimated part pose (foxglove.PoseInFrame, world frame).
    pub const PART_ESTIMATED: &str = "/part/estimated_pose";
    /// The true part pose (foxglove.PoseInFrame, world frame).
    pub const PART_TRUE: &str = "/part/true_pose";
    /// The planned joint trajectory and its tool path (simrig.Plan).
    pub const PLAN: &str = "/plan";
    /// The trial's score (simrig.TrialScore).
    pub const SCORE: &str = "/score";
    /// Channels of a trial recording.
    pub const TRIAL: [&str; 10] = [
        JOINT_STATES,
        EE_POSE,
        GRIPPER,
        TF,
        CAMERA_IMAGE,
        CAMERA_INFO,
        PART_ESTIMATED,
        PART_TRUE,
        PLAN,
        SCORE,
    ];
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
        Self {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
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
        Self {
            position: Vec3 {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: Quat {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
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
    let pose = format!(
        r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}},"required":["position","orientation"]}}"#
    );
    let body = match name {
        "simrig.JointState" => {
            r#""timestamp":TIME,"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"}},"velocity":{"type":"array","items":{"type":"number"}},"effort":{"type":"array","items":{"type":"number"}}"#
        }
        "foxglove.PoseInFrame" => r#""timestamp":TIME,"frame_id":{"type":"string"},"pose":POSE"#,
        "foxglove.FrameTransforms" => {
            r#""transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":TIME,"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":VEC3,"rotation":QUAT}}}"#
        }
        "simrig.GripperState" => {
            r#""timestamp":TIME,"command":{"type":"string","enum":["open","close"]},"finger_positions":{"type":"array","items":{"type":"number"}}"#
        }
        "simrig.Wrench" => {
            r#""timestamp":TIME,"frame_id":{"type":"string"},"point":VEC3,"force":VEC3,"torque":VEC3,"hand":POSE"#
        }
        "simrig.SubtaskMarker" => {
            r#""timestamp":TIME,"subtask":{"type":"string"},"event":{"type":"string","enum":["begin","end"]}"#
        }
        "foxglove.CompressedImage" => {
            r#""timestamp":TIME,"frame_id":{"type":"string"},"data":{"type":"string","contentEncoding":"base64"},"format":{"type":"string"}"#
        }
        "foxglove.CameraCalibration" => {
            r#""timestamp":TIME,"frame_id":{"type":"string"},"width":{"type":"integer"},"height":{"type":"integer"},"distortion_model":{"type":"string"},"D":{"type":"array","items":{"type":"number"}},"K":{"type":"array","items":{"type":"number"}},"R":{"type":"array","items":{"type":"number"}},"P":{"type":"array","items":{"type":"number"}}"#
        }
        "simrig.Plan" => {
            r#""timestamp":TIME,"joint_names":{"type":"array","items":{"type":"string"}},"t":{"type":"array","items":{"type":"number"}},"positions":{"type":"array","items":{"type":"array","items":{"type":"number"}}},"segment":{"type":"array","items":{"type":"integer"}},"segment_names":{"type":"array","items":{"type":"string"}},"ee_path":{"type":"array","items":VEC3}"#
        }
        "simrig.TrialScore" => {
            r#""timestamp":TIME,"trial":{"type":"integer"},"outcome":{"type":"string","enum":["pass","fail"]},"failure":{"type":["string","null"]},"grasp_success":{"type":"boolean"},"place_success":{"type":"boolean"},"details":{"type":"object"}"#
        }
        _ => "",
    };
    let body = body
        .replace("TIME", TIME)
        .replace("VEC3", VEC3)
        .replace("QUAT", QUAT)
        .replace("POSE", &pose);
    format!(r#"{{"title":"{name}","type":"object","properties":{{{body}}}}}"#)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_valid_json_objects() {
        for name in [
            "simrig.JointState",
            "foxglove.PoseInFrame",
            "foxglove.FrameTransforms",
            "simrig.GripperState",
            "simrig.Wrench",
            "simrig.SubtaskMarker",
            "foxglove.CompressedImage",
            "foxglove.CameraCalibration",
            "simrig.Plan",
            "simrig.TrialScore",
        ] {
            let v: serde_json::Value =
                serde_json::from_str(&schema_for(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(v["title"], name);
            assert!(
                v["properties"].as_object().is_some_and(|p| !p.is_empty()),
                "{name}"
            );
        }
    }
}

/// `foxglove.CompressedImage` (JSON encoding: `data` is base64).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CompressedImageMsg {
    /// Stamp.
    pub timestamp: Time,
    /// Camera frame.
    pub frame_id: String,
    /// Encoded image, base64.
    pub data: String,
    /// `jpeg` or `png`.
    pub format: String,
}

/// `foxglove.CameraCalibration` (OpenCV pinhole, no distortion).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct CameraCalibrationMsg {
    /// Stamp.
    pub timestamp: Time,
    /// Camera frame.
    pub frame_id: String,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// `plumb_bob`.
    pub distortion_model: String,
    /// Distortion, plumb-bob `[k1, k2, p1, p2, k3]`.
    pub D: Vec<f64>,
    /// K, row-major 3×3.
    pub K: Vec<f64>,
    /// Rectification (identity).
    pub R: Vec<f64>,
    /// Projection, row-major 3×4.
    pub P: Vec<f64>,
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

#[cfg(test)]
mod base64_tests {
    #[test]
    fn rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(super::base64(i.as_bytes()), o);
        }
    }
}
