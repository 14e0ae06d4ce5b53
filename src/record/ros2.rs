//! A simrig recording (`demo.mcap`, `trial_<k>.mcap`) as a rosbag2 bag that ROS 2 tools read:
//! a folder with `metadata.yaml` and one MCAP file (profile `ros2`), CDR-encoded messages with
//! the official message definitions as `ros2msg` schemas. The bag appears complete or not at
//! all: it is written into a hidden sibling folder and renamed into place.

use super::messages::{
    CameraCalibrationMsg, CompressedImageMsg, FrameTransforms, JointStateMsg, PoseInFrame,
    SubtaskMsg, Time, WrenchMsg,
};
use super::ros2_msgs::{self as ros, RosTime, cdr, schema};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An export that failed, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ExportError {
    /// The file or folder.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2Export {
    /// The bag folder.
    pub bag: PathBuf,
    /// Messages per topic written: (topic, ROS type, count).
    pub topics: Vec<(String, String, u64)>,
    /// simrig channels with no ROS 2 message type (`/gripper`, `/plan`, `/score`): skipped.
    pub skipped: Vec<String>,
}

/// One converted message: ROS type, CDR bytes.
type Converted = (&'static str, Vec<u8>);

fn header(t: &Time, frame_id: &str) -> ros::Header {
    ros::Header {
        stamp: RosTime {
            sec: t.sec.min(i32::MAX as u32) as i32,
            nanosec: t.nsec,
        },
        frame_id: frame_id.to_string(),
    }
}

fn v3(v: &super::messages::Vec3) -> ros::Vector3 {
    ros::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn quat(q: &super::messages::Quat) -> ros::Quaternion {
    ros::Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

/// A simrig message from its JSON.
fn parse<'a, T: serde::Deserialize<'a>>(d: &'a [u8]) -> Result<T, String> {
    serde_json::from_slice(d).map_err(|e| e.to_string())
}

/// The ROS 2 form of one simrig message, by its schema; None for a schema without one.
fn convert(schema_name: &str, data: &[u8]) -> Result<Option<Converted>, String> {
    Ok(Some(match schema_name {
        "simrig.JointState" => {
            let m: JointStateMsg = parse(data)?;
            let msg = ros::JointState {
                header: header(&m.timestamp, ""),
                name: m.name,
                position: m.position,
                velocity: m.velocity,
                effort: m.effort,
            };
            ("sensor_msgs/msg/JointState", cdr(&msg)?)
        }
        "foxglove.FrameTransforms" => {
            let m: FrameTransforms = parse(data)?;
            let transforms = m
                .transforms
                .iter()
                .map(|t| ros::TransformStamped {
                    header: header(&t.timestamp, &t.parent_frame_id),
                    child_frame_id: t.child_frame_id.clone(),
                    transform: ros::Transform {
                        translation: v3(&t.translation),
                        rotation: quat(&t.rotation),
                    },
                })
                .collect();
            (
                "tf2_msgs/msg/TFMessage",
                cdr(&ros::TfMessage { transforms })?,
            )
        }
        "foxglove.PoseInFrame" => {
            let m: PoseInFrame = parse(data)?;
            let msg = ros::PoseStamped {
                header: header(&m.timestamp, &m.frame_id),
                pose: ros::Pose {
                    position: v3(&m.pose.position),
                    orientation: quat(&m.pose.orientation),
                },
            };
            ("geometry_msgs/msg/PoseStamped", cdr(&msg)?)
        }
        "simrig.Wrench" => {
            let m: WrenchMsg = parse(data)?;
            let msg = ros::WrenchStamped {
                header: header(&m.timestamp, &m.frame_id),
                wrench: ros::Wrench {
                    force: v3(&m.force),
                    torque: v3(&m.torque),
                },
            };
            ("geometry_msgs/msg/WrenchStamped", cdr(&msg)?)
        }
        "simrig.SubtaskMarker" => {
            let m: SubtaskMsg = parse(data)?;
            let msg = ros::StringMsg {
                data: format!("{} {}", m.event, m.subtask),
            };
            ("std_msgs/msg/String", cdr(&msg)?)
        }
        other => return convert_camera(other, data),
    }))
}

/// The camera's messages in their ROS 2 form.
fn convert_camera(schema_name: &str, data: &[u8]) -> Result<Option<Converted>, String> {
    Ok(Some(match schema_name {
        "foxglove.CompressedImage" => {
            let m: CompressedImageMsg = parse(data)?;
            let msg = ros::CompressedImage {
                header: header(&m.timestamp, &m.frame_id),
                format: m.format,
                data: base64_decode(&m.data).ok_or("image data is not base64")?,
            };
            ("sensor_msgs/msg/CompressedImage", cdr(&msg)?)
        }
        "foxglove.CameraCalibration" => {
            let m: CameraCalibrationMsg = parse(data)?;
            let fixed = |v: &[f64], n: usize| -> Result<Vec<f64>, String> {
                (v.len() == n)
                    .then(|| v.to_vec())
                    .ok_or_else(|| format!("camera calibration: {} values, expected {n}", v.len()))
            };
            let (k, r, p) = (fixed(&m.K, 9)?, fixed(&m.R, 9)?, fixed(&m.P, 12)?);
            let msg = ros::CameraInfo {
                header: header(&m.timestamp, &m.frame_id),
                height: m.height,
                width: m.width,
                distortion_model: m.distortion_model,
                d: m.D,
                k: k.try_into().map_err(|_| "K")?,
                r: r.try_into().map_err(|_| "R")?,
                p: p.try_into().map_err(|_| "P")?,
                binning_x: 0,
                binning_y: 0,
                roi: ros::RegionOfInterest::default(),
            };
            ("sensor_msgs/msg/CameraInfo", cdr(&msg)?)
        }
        _ => return Ok(None),
    }))
}

/// Decodes standard base64 (with padding); None for anything else.
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let b = s.as_bytes();
    if !b.len().is_multiple_of(4) {
        return None;
    }
    let mut out = Vec::with_capacity(b.len() / 4 * 3);
    for chunk in b.chunks(4) {
        let pad = chunk.iter().rev().take_while(|&&c| c == b'=').count();
        if pad > 2 {
            return None;
        }
        let mut n = 0u32;
        for &c in &chunk[..4 - pad] {
            n = n << 6 | val(c)?;
        }
        n <<= 6 * pad as u32;
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad]);
    }
    Some(out)
}

/// The default bag folder of a recording: `<file stem>_ros2` beside it.
pub fn default_bag_dir(recording: &Path) -> PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    recording.with_file_name(format!("{stem}_ros2"))
}

/// Converts `input` into the rosbag2 bag folder `bag` (which must not exist yet).
pub fn export_ros2(input: &Path, bag: &Path) -> Result<Ros2Export, ExportError> {
    let err = |path: &Path, message: String| ExportError {
        path: path.to_path_buf(),
        message,
    };
    if bag.exists() {
        return Err(err(
            bag,
            "already exists: expected a new folder for the bag (remove it to export again)".into(),
        ));
    }
    let bytes = crate::input::read_bounded(input, crate::input::cap::RECORDING)
        .map_err(|e| err(input, format!("cannot read: {e}")))?;
    let mut messages: Vec<(String, &'static str, u64, Vec<u8>)> = Vec::new();
    let mut skipped = Vec::new();
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| err(input, format!("not a readable MCAP file: {e}")))?;
    for m in stream {
        let m = m.map_err(|e| err(input, format!("not a readable MCAP file: {e}")))?;
        let schema_name = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let topic = &m.channel.topic;
        match convert(schema_name, &m.data).map_err(|e| err(input, format!("{topic}: {e}")))? {
            Some((ty, data)) => messages.push((topic.clone(), ty, m.log_time, data)),
            None if !skipped.contains(topic) => skipped.push(topic.clone()),
            None => {}
        }
    }
    let parent = bag
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = bag
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| err(bag, "expected a folder name for the bag".into()))?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let written = write_bag(&tmp, &name, &messages).map_err(|m| err(bag, m));
    let written = written.and_then(|topics| {
        std::fs::rename(&tmp, bag)
            .map(|()| topics)
            .map_err(|e| err(bag, format!("cannot move the bag into place: {e}")))
    });
    if written.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    Ok(Ros2Export {
        bag: bag.to_path_buf(),
        topics: written?,
        skipped,
    })
}

/// Writes `<dir>/<name>_0.mcap` and `<dir>/metadata.yaml`; the topics with their counts.
fn write_bag(
    dir: &Path,
    name: &str,
    messages: &[(String, &'static str, u64, Vec<u8>)],
) -> Result<Vec<(String, String, u64)>, String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let file_name = format!("{name}_0.mcap");
    let file = std::fs::File::create(dir.join(&file_name)).map_err(|e| e.to_string())?;
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library(format!("simrig {}", crate::VERSION))
        .create(std::io::BufWriter::new(file))
        .map_err(|e| e.to_string())?;
    let mut channels: BTreeMap<String, (u16, &'static str, u64)> = BTreeMap::new();
    let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    for (topic, ty, t, data) in messages {
        let sid = match schemas.get(ty) {
            Some(&s) => s,
            None => {
                let text = schema(ty).ok_or_else(|| format!("no schema for {ty}"))?;
                let s = w
                    .add_schema(ty, "ros2msg", text.as_bytes())
                    .map_err(|e| e.to_string())?;
                *schemas.entry(ty).or_insert(s)
            }
        };
        let entry = match channels.get_mut(topic) {
            Some(e) => e,
            None => {
                let cid = w
                    .add_channel(sid, topic, "cdr", &BTreeMap::new())
                    .map_err(|e| e.to_string())?;
                channels.entry(topic.clone()).or_insert((cid, ty, 0))
            }
        };
        entry.2 += 1;
        let header = mcap::records::MessageHeader {
            channel_id: entry.0,
            sequence: entry.2 as u32,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, data)
            .map_err(|e| e.to_string())?;
        (first, last) = (first.min(*t), last.max(*t));
    }
    w.finish().map_err(|e| e.to_string())?;
    let count = messages.len() as u64;
    let (start, duration) = if count == 0 {
        (0, 0)
    } else {
        (first, last - first)
    };
    let topics: Vec<(String, String, u64)> = channels
        .iter()
        .map(|(t, (_, ty, n))| (t.clone(), ty.to_string(), *n))
        .collect();
    let meta = metadata_yaml(&file_name, &topics, start, duration, count);
    std::fs::write(dir.join("metadata.yaml"), meta).map_err(|e| e.to_string())?;
    Ok(topics)
}

/// rosbag2's `metadata.yaml` (format version 9) for one MCAP file.
fn metadata_yaml(
    file: &str,
    topics: &[(String, String, u64)],
    start: u64,
    duration: u64,
    count: u64,
) -> String {
    let mut s = format!(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    \
         nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  \
         message_count: {count}\n  topics_with_message_count:\n"
    );
    for (topic, ty, n) in topics {
        s.push_str(&format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {ty}\n        \
             serialization_format: cdr\n        offered_qos_profiles: []\n        \
             type_description_hash: \"\"\n      message_count: {n}\n"
        ));
    }
    s.push_str(&format!(
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - \
         {file}\n  files:\n    - path: {file}\n      starting_time:\n        \
         nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      \
         message_count: {count}\n  custom_data: {{}}\n  ros_distro: \"\"\n"
    ));
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_round_trips() {
        for s in [
            "",
            "f",
            "fo",
            "foo",
            "foob",
            "fooba",
            "foobar",
            "\u{0}\u{ff}x",
        ] {
            let enc = super::super::messages::base64(s.as_bytes());
            assert_eq!(
                super::base64_decode(&enc).as_deref(),
                Some(s.as_bytes()),
                "{s:?}"
            );
        }
        assert_eq!(super::base64_decode("Zm9v!"), None);
        assert_eq!(super::base64_decode("Zg="), None);
    }
}
