//! Reading a rosbag2 recording made on a robot: a bag folder (`metadata.yaml` and its MCAP
//! files) or one `.mcap` file; the CDR `sensor_msgs/msg/JointState` messages of one topic and,
//! optionally, the `std_msgs/msg/String` sub-task markers of another. Stamps are the messages'
//! header stamps (the robot's clock), or the log time where a header stamp is zero.

use super::demo::DemoError;
use super::ros2_msgs::{Header, StringMsg, from_cdr};
use std::path::{Path, PathBuf};

/// One joint-state message as it was in the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagJointState {
    /// Stamp (ns since the epoch of the robot's clock).
    pub stamp_ns: i64,
    /// Joint names, as the robot published them.
    pub name: Vec<String>,
    /// Positions, one per name.
    pub position: Vec<f64>,
}

/// What a bag holds for a demonstration, in the order of its files and messages.
#[derive(Debug, Clone)]
pub struct BagDemo {
    /// The bag (folder or file) as given.
    pub path: PathBuf,
    /// Its MCAP files, in order.
    pub files: Vec<PathBuf>,
    /// SHA-256 over the files' bytes, in order.
    pub hash: String,
    /// The joint-state messages of the topic.
    pub joint_states: Vec<BagJointState>,
    /// Sub-task markers: (stamp ns, text).
    pub markers: Vec<(i64, String)>,
    /// Every topic seen with its type, for messages that say what the bag has instead.
    pub topics: Vec<(String, String)>,
}

/// A `sensor_msgs/msg/JointState` as read (velocity and effort are not needed).
#[derive(serde::Deserialize)]
struct JointStateIn {
    header: Header,
    name: Vec<String>,
    position: Vec<f64>,
}

/// The bag's information file, as far as reading it needs.
#[derive(serde::Deserialize)]
struct Metadata {
    rosbag2_bagfile_information: BagInfo,
}

#[derive(serde::Deserialize)]
struct BagInfo {
    storage_identifier: String,
    #[serde(default)]
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_format: String,
}

/// Reads the joint states on `topic` (and the markers on `marker_topic`) of the bag at `path`.
pub fn read_bag(
    path: &Path,
    topic: &str,
    marker_topic: Option<&str>,
) -> Result<BagDemo, DemoError> {
    let invalid = |p: &Path, message: String| DemoError::Invalid {
        path: p.to_path_buf(),
        message,
    };
    let files = bag_files(path)?;
    let mut bag = BagDemo {
        path: path.to_path_buf(),
        files: files.clone(),
        hash: String::new(),
        joint_states: Vec::new(),
        markers: Vec::new(),
        topics: Vec::new(),
    };
    let mut hashes = String::new();
    for file in &files {
        let bytes =
            crate::input::read_bounded(file, crate::input::cap::RECORDING).map_err(|cause| {
                DemoError::Read {
                    path: file.clone(),
                    cause,
                }
            })?;
        hashes.push_str(&crate::math::sha256_hex(&bytes));
        read_file(&bytes, topic, marker_topic, &mut bag).map_err(|m| invalid(file, m))?;
    }
    bag.hash = crate::math::sha256_hex(hashes.as_bytes());
    if bag.joint_states.is_empty() {
        let seen: Vec<String> = (bag.topics.iter())
            .map(|(t, ty)| format!("{t} ({ty})"))
            .collect();
        return Err(invalid(
            path,
            format!(
                "no sensor_msgs/msg/JointState messages on {topic} (the bag has: {}): set teaching.import.topic",
                if seen.is_empty() {
                    "no messages".into()
                } else {
                    seen.join(", ")
                }
            ),
        ));
    }
    Ok(bag)
}

/// The MCAP files of a bag: those `metadata.yaml` lists, else every `.mcap` in the folder
/// (in name order); a file given directly is the bag.
fn bag_files(path: &Path) -> Result<Vec<PathBuf>, DemoError> {
    let invalid = |p: &Path, message: String| DemoError::Invalid {
        path: p.to_path_buf(),
        message,
    };
    let read_err = |p: &Path, cause| DemoError::Read {
        path: p.to_path_buf(),
        cause,
    };
    if !path.is_dir() {
        std::fs::metadata(path).map_err(|e| read_err(path, e))?;
        return Ok(vec![path.to_path_buf()]);
    }
    let meta_path = path.join("metadata.yaml");
    if meta_path.is_file() {
        let text = crate::input::read_text_bounded(&meta_path, crate::input::cap::SETTINGS)
            .map_err(|e| read_err(&meta_path, e))?;
        let meta: Metadata = serde_saphyr::from_str(&text)
            .map_err(|e| invalid(&meta_path, format!("not a rosbag2 metadata file: {e}")))?;
        let info = meta.rosbag2_bagfile_information;
        if info.storage_identifier != "mcap" {
            return Err(invalid(
                &meta_path,
                format!(
                    "storage_identifier is {:?}: simrig reads MCAP bags (convert with `ros2 bag convert`, or record with `--storage mcap`)",
                    info.storage_identifier
                ),
            ));
        }
        if !info.compression_format.is_empty() {
            return Err(invalid(
                &meta_path,
                format!(
                    "the bag is compressed as a whole ({:?}): decompress it with `ros2 bag decompress`, or record with MCAP chunk compression instead",
                    info.compression_format
                ),
            ));
        }
        if !info.relative_file_paths.is_empty() {
            return Ok((info.relative_file_paths.iter())
                .map(|f| path.join(f))
                .collect());
        }
    }
    let mut mcaps: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| read_err(path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    mcaps.sort();
    if mcaps.is_empty() {
        return Err(invalid(
            path,
            "no metadata.yaml and no .mcap file: not a rosbag2 bag".into(),
        ));
    }
    Ok(mcaps)
}

/// The stamp of a message: its header's, or its log time where the header's is zero.
fn stamp_ns(header: &Header, log_time: u64) -> i64 {
    let s = header.stamp;
    if s.sec == 0 && s.nanosec == 0 {
        log_time.min(i64::MAX as u64) as i64
    } else {
        s.sec as i64 * 1_000_000_000 + s.nanosec as i64
    }
}

/// Adds one MCAP file's joint states and markers to `bag` (a marker's stamp is its log time:
/// `std_msgs/msg/String` has no header).
fn read_file(
    bytes: &[u8],
    topic: &str,
    marker_topic: Option<&str>,
    bag: &mut BagDemo,
) -> Result<(), String> {
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("not readable MCAP: {e}"))?;
    for msg in stream {
        let msg = msg.map_err(|e| format!("not readable MCAP: {e}"))?;
        let ch = &msg.channel;
        let ty = ch
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        if !bag.topics.iter().any(|(t, _)| *t == ch.topic) {
            bag.topics.push((ch.topic.clone(), ty.clone()));
        }
        let wanted = ch.topic == topic || marker_topic == Some(ch.topic.as_str());
        if !wanted {
            continue;
        }
        let expected = match ch.topic == topic {
            true => "sensor_msgs/msg/JointState",
            false => "std_msgs/msg/String",
        };
        if ty != expected || ch.message_encoding != "cdr" {
            return Err(format!(
                "{} carries {ty:?} encoded as {:?}: expected {expected} in CDR",
                ch.topic, ch.message_encoding
            ));
        }
        let at = |e: String| format!("{} message {}: {e}", ch.topic, msg.sequence);
        if ch.topic == topic {
            let js: JointStateIn = from_cdr(&msg.data).map_err(at)?;
            if js.position.len() != js.name.len() {
                return Err(at(format!(
                    "{} names but {} positions",
                    js.name.len(),
                    js.position.len()
                )));
            }
            bag.joint_states.push(BagJointState {
                stamp_ns: stamp_ns(&js.header, msg.log_time),
                name: js.name,
                position: js.position,
            });
        } else {
            let m: StringMsg = from_cdr(&msg.data).map_err(at)?;
            bag.markers
                .push((msg.log_time.min(i64::MAX as u64) as i64, m.data));
        }
    }
    Ok(())
}
