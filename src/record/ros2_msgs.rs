//! The ROS 2 messages a rosbag2 export writes, as their CDR layout (field order and types of
//! the official `.msg` definitions), and those definitions as MCAP `ros2msg` schema text: the
//! message's own fields, then each message it uses after a `MSG:` separator, as rosbag2 writes
//! them.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq, Deserialize)]
pub struct RosTime {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct Header {
    /// Stamp.
    pub stamp: RosTime,
    /// Frame.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3` (also the layout of `Point`).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad or m).
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Parent from child.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Pose {
    /// Position (a `Point`).
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Wrench {
    /// Force (N).
    pub force: Vector3,
    /// Torque (N·m).
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct WrenchStamped {
    /// Header.
    pub header: Header,
    /// Wrench.
    pub wrench: Wrench,
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// `jpeg` or `png`.
    pub format: String,
    /// The encoded image.
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Default)]
pub struct RegionOfInterest {
    /// x offset.
    pub x_offset: u32,
    /// y offset.
    pub y_offset: u32,
    /// Height.
    pub height: u32,
    /// Width.
    pub width: u32,
    /// Rectify.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Height (px).
    pub height: u32,
    /// Width (px).
    pub width: u32,
    /// `plumb_bob` and the like.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsics, row major.
    pub k: [f64; 9],
    /// Rectification.
    pub r: [f64; 9],
    /// Projection, row major.
    pub p: [f64; 12],
    /// Binning x.
    pub binning_x: u32,
    /// Binning y.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

/// CDR little-endian: the encapsulation header, then the message.
pub fn cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>, String> {
    let body = re_cdr::to_vec::<T, re_cdr::LittleEndian>(msg).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A message from CDR with its encapsulation header: plain CDR, little- or big-endian (the
/// only encodings ROS 2 writes by default).
pub fn from_cdr<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, String> {
    let Some(body) = data.get(4..) else {
        return Err(format!(
            "{} bytes: shorter than the 4-byte CDR header",
            data.len()
        ));
    };
    let decoded = match (data[0], data[1]) {
        (0, 1) => re_cdr::from_bytes::<T, re_cdr::LittleEndian>(body),
        (0, 0) => re_cdr::from_bytes::<T, re_cdr::BigEndian>(body),
        (a, b) => {
            return Err(format!(
                "CDR encapsulation {a:#04x}{b:02x}: expected plain CDR (0x0001 little-endian or 0x0000 big-endian)"
            ));
        }
    };
    decoded.map(|(m, _)| m).map_err(|e| e.to_string())
}

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";

/// The `ros2msg` schema of a message type: its definition, then its dependencies'.
pub fn schema(msg_type: &str) -> Option<String> {
    let header = [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
    ];
    let (own, deps): (&str, Vec<(&str, &str)>) = match msg_type {
        "sensor_msgs/msg/JointState" => (
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            header.to_vec(),
        ),
        "tf2_msgs/msg/TFMessage" => (
            "geometry_msgs/TransformStamped[] transforms\n",
            [
                (
                    "geometry_msgs/TransformStamped",
                    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
                ),
                header[0],
                header[1],
                (
                    "geometry_msgs/Transform",
                    "Vector3 translation\nQuaternion rotation\n",
                ),
                ("geometry_msgs/Vector3", VECTOR3),
                ("geometry_msgs/Quaternion", QUATERNION),
            ]
            .to_vec(),
        ),
        "geometry_msgs/msg/PoseStamped" => (
            "std_msgs/Header header\nPose pose\n",
            [
                header[0],
                header[1],
                ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"),
                ("geometry_msgs/Point", VECTOR3),
                ("geometry_msgs/Quaternion", QUATERNION),
            ]
            .to_vec(),
        ),
        "geometry_msgs/msg/WrenchStamped" => (
            "std_msgs/Header header\nWrench wrench\n",
            [
                header[0],
                header[1],
                ("geometry_msgs/Wrench", "Vector3 force\nVector3 torque\n"),
                ("geometry_msgs/Vector3", VECTOR3),
            ]
            .to_vec(),
        ),
        "sensor_msgs/msg/CompressedImage" => (
            "std_msgs/Header header\nstring format\nuint8[] data\n",
            header.to_vec(),
        ),
        "sensor_msgs/msg/CameraInfo" => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
             float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
             uint32 binning_y\nRegionOfInterest roi\n",
            [
                header[0],
                header[1],
                (
                    "sensor_msgs/RegionOfInterest",
                    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
                ),
            ]
            .to_vec(),
        ),
        "std_msgs/msg/String" => ("string data\n", Vec::new()),
        _ => return None,
    };
    let sep = "================================================================================\n";
    let mut text = own.to_string();
    for (name, def) in deps {
        text.push_str(&format!("{sep}MSG: {name}\n{def}"));
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_lays_out_a_joint_state_as_ros_2_does() {
        // Hand-computed CDR of a JointState: header, then u32-counted sequences, strings with
        // their NUL, float64s aligned to 8 bytes from the start of the payload.
        let msg = JointState {
            header: Header {
                stamp: RosTime { sec: 1, nanosec: 2 },
                frame_id: "a".into(),
            },
            name: vec!["j".into()],
            position: vec![0.5],
            velocity: vec![],
            effort: vec![],
        };
        let b = cdr(&msg).unwrap();
        let mut want: Vec<u8> = vec![0, 1, 0, 0];
        want.extend(1i32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(b"a\0");
        want.extend([0, 0]); // align 4
        want.extend(1u32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(b"j\0");
        want.extend([0, 0]);
        want.extend(1u32.to_le_bytes()); // ends at payload offset 32: 8-aligned, no padding
        want.extend(0.5f64.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        assert_eq!(b, want);
        assert!(
            schema("sensor_msgs/msg/JointState")
                .unwrap()
                .contains("MSG: std_msgs/Header")
        );
        assert!(schema("nav_msgs/msg/Odometry").is_none());
        // And back, from either byte order; a truncated message is an error, not a panic.
        assert_eq!(from_cdr::<JointState>(&b).unwrap(), msg);
        let be = re_cdr::to_vec::<_, re_cdr::BigEndian>(&msg).unwrap();
        assert_eq!(
            from_cdr::<JointState>(&[&[0u8, 0, 0, 0][..], &be].concat()).unwrap(),
            msg
        );
        assert!(from_cdr::<JointState>(&b[..b.len() - 3]).is_err());
        assert!(from_cdr::<JointState>(&b[..2]).is_err());
    }

    #[test]
    fn mangled_cdr_is_an_error_never_a_panic_or_a_huge_allocation() {
        use rand::{Rng, SeedableRng};
        let msg = JointState {
            header: Header {
                stamp: RosTime { sec: 5, nanosec: 7 },
                frame_id: "base".into(),
            },
            name: vec!["shoulder".into(), "elbow".into()],
            position: vec![0.1, -0.2],
            velocity: vec![],
            effort: vec![],
        };
        let good = cdr(&msg).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..5000 {
            let mut b = good.clone();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(4..b.len());
                b[i] = rng.random();
            }
            b.truncate(rng.random_range(4..=b.len()));
            let _ = from_cdr::<JointState>(&b);
        }
        // Sequence and string lengths of 4 G: refused for want of bytes.
        for at in [12, 24] {
            // 12: frame_id's length; 24: the number of names (after "base\0" and padding).
            let mut huge = good.clone();
            huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
            assert!(from_cdr::<JointState>(&huge).is_err());
        }
    }
}
