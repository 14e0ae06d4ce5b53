//! Reading a demonstration (`demo.mcap`) back: joint-state samples and sub-task spans.

use super::messages::{GripperMsg, SubtaskMsg, topics};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A demonstration that cannot be used, with the reason.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The file cannot be read.
    #[error("{path}: cannot read demonstration: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// Not a readable MCAP.
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// Readable, but not a usable demonstration.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// One joint-state sample.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSample {
    /// Time in seconds.
    pub t: f64,
    /// Positions, in `Demo::joint_names` order.
    pub q: Vec<f64>,
}

/// A sub-task between two markers.
#[derive(Debug, Clone, PartialEq)]
pub struct SubtaskSpan {
    /// Name.
    pub name: String,
    /// Start time (s).
    pub start: f64,
    /// End time (s).
    pub end: f64,
}

/// A demonstration read from MCAP.
#[derive(Debug, Clone)]
pub struct Demo {
    /// The file.
    pub path: PathBuf,
    /// SHA-256 of the file.
    pub hash: String,
    /// Joint names of the samples.
    pub joint_names: Vec<String>,
    /// Joint-state samples in time order.
    pub samples: Vec<DemoSample>,
    /// Sub-tasks in time order.
    pub subtasks: Vec<SubtaskSpan>,
    /// Gripper command changes: (time, command).
    pub gripper_events: Vec<(f64, String)>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
}

/// A joint state as read: NaN and infinity are written as JSON `null`, so positions are
/// optional here and reported as non-finite instead of as a JSON type error.
#[derive(serde::Deserialize)]
struct JointStateRead {
    name: Vec<String>,
    position: Vec<Option<f64>>,
}

/// Minimum number of joint-state samples a demonstration must have.
pub const MIN_SAMPLES: usize = 10;

/// Reads and checks a demonstration: joint states with finite values and strictly increasing
/// time, at least [`MIN_SAMPLES`] samples, and sub-task markers that pair up.
pub fn read_demo(path: &Path) -> Result<Demo, DemoError> {
    let bytes =
        crate::input::read_bounded(path, crate::input::cap::RECORDING).map_err(|source| {
            DemoError::Read {
                path: path.to_path_buf(),
                cause: source,
            }
        })?;
    parse_demo(path, &bytes)
}

fn parse_demo(path: &Path, bytes: &[u8]) -> Result<Demo, DemoError> {
    let invalid = |message: String| DemoError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let m = read_messages(path, bytes)?;
    let joint_names = m.joint_names.ok_or_else(|| {
        invalid(format!(
            "no {} messages: not a demonstration",
            topics::JOINT_STATES
        ))
    })?;
    if m.samples.len() < MIN_SAMPLES {
        return Err(invalid(format!(
            "only {} joint-state samples: expected at least {MIN_SAMPLES}",
            m.samples.len()
        )));
    }
    for w in m.samples.windows(2) {
        if !(w[1].t > w[0].t) {
            return Err(invalid(format!(
                "time is not strictly increasing: {:.6} s follows {:.6} s",
                w[1].t, w[0].t
            )));
        }
    }
    let subtasks = pair_markers(m.markers).map_err(invalid)?;
    // Metadata records.
    let mut metadata = BTreeMap::new();
    if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
        for idx in &summary.metadata_indexes {
            if let Ok(m) = mcap::read::metadata(bytes, idx) {
                metadata.insert(m.name.clone(), m.metadata.clone());
            }
        }
    }
    Ok(Demo {
        path: path.to_path_buf(),
        hash: crate::math::sha256_hex(bytes),
        joint_names,
        samples: m.samples,
        subtasks,
        gripper_events: m.gripper_events,
        metadata,
    })
}

/// What a demonstration's messages hold, in time order.
struct Messages {
    joint_names: Option<Vec<String>>,
    samples: Vec<DemoSample>,
    markers: Vec<(f64, SubtaskMsg)>,
    gripper_events: Vec<(f64, String)>,
}

/// Reads the joint states, sub-task markers and gripper command changes.
fn read_messages(path: &Path, bytes: &[u8]) -> Result<Messages, DemoError> {
    let invalid = |message: String| DemoError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let mcap_err = |e: mcap::McapError| DemoError::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut m = Messages {
        joint_names: None,
        samples: Vec::new(),
        markers: Vec::new(),
        gripper_events: Vec::new(),
    };
    for msg in mcap::MessageStream::new(bytes).map_err(mcap_err)? {
        let msg = msg.map_err(mcap_err)?;
        let t = msg.log_time as f64 * 1e-9;
        match msg.channel.topic.as_str() {
            topics::JOINT_STATES => {
                let sample = joint_sample(&msg.data, msg.sequence, t, &mut m.joint_names);
                m.samples.push(sample.map_err(invalid)?);
            }
            topics::SUBTASK => {
                let marker: SubtaskMsg = serde_json::from_slice(&msg.data)
                    .map_err(|e| invalid(format!("{} message: {e}", topics::SUBTASK)))?;
                m.markers.push((t, marker));
            }
            topics::GRIPPER => {
                let g: GripperMsg = serde_json::from_slice(&msg.data)
                    .map_err(|e| invalid(format!("{} message: {e}", topics::GRIPPER)))?;
                if m.gripper_events
                    .last()
                    .map(|(_, c)| c != &g.command)
                    .unwrap_or(true)
                {
                    m.gripper_events.push((t, g.command));
                }
            }
            _ => {}
        }
    }
    Ok(m)
}

/// One joint-state message as a sample, its names the same as the first message's.
fn joint_sample(
    data: &[u8],
    sequence: u32,
    t: f64,
    joint_names: &mut Option<Vec<String>>,
) -> Result<DemoSample, String> {
    let js: JointStateRead = serde_json::from_slice(data)
        .map_err(|e| format!("{} message {sequence}: {e}", topics::JOINT_STATES))?;
    let names = joint_names.get_or_insert_with(|| js.name.clone());
    if *names != js.name || js.position.len() != js.name.len() {
        return Err(format!(
            "{} message {sequence}: joint names or sizes change within the demonstration",
            topics::JOINT_STATES
        ));
    }
    if let Some(bad) = js
        .position
        .iter()
        .position(|v| !v.is_some_and(f64::is_finite))
    {
        return Err(format!(
            "joint {:?} is not finite at t = {t:.3} s (NaN or infinity in the recording)",
            js.name[bad]
        ));
    }
    Ok(DemoSample {
        t,
        q: js.position.into_iter().flatten().collect(),
    })
}

/// The sub-task spans from their begin and end markers, which must pair up in order.
fn pair_markers(markers: Vec<(f64, SubtaskMsg)>) -> Result<Vec<SubtaskSpan>, String> {
    if markers.is_empty() {
        return Err(format!(
            "no sub-task markers on {}: cannot segment the demonstration into sub-tasks",
            topics::SUBTASK
        ));
    }
    let mut subtasks = Vec::new();
    let mut open: Option<(String, f64)> = None;
    for (t, m) in markers {
        match (m.event.as_str(), &open) {
            ("begin", None) => open = Some((m.subtask, t)),
            ("end", Some((name, start))) if *name == m.subtask => {
                subtasks.push(SubtaskSpan {
                    name: name.clone(),
                    start: *start,
                    end: t,
                });
                open = None;
            }
            _ => {
                return Err(format!(
                    "sub-task marker {} {:?} at {t:.3} s does not pair with the previous marker",
                    m.event, m.subtask
                ));
            }
        }
    }
    if let Some((name, _)) = open {
        return Err(format!("sub-task {name:?} begins but never ends"));
    }
    Ok(subtasks)
}
