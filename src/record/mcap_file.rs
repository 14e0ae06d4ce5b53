//! An MCAP writer for JSON channels, written atomically and finished on every exit path.

use super::atomic::AtomicFile;
use super::messages::{nanos, schema_for};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Recording errors name the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Filesystem error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// MCAP encoding error.
    #[error("{path}: MCAP: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP library's message.
        message: String,
    },
    /// rerun error.
    #[error("{path}: rerun: {message}")]
    Rerun {
        /// The file.
        path: PathBuf,
        /// rerun's message.
        message: String,
    },
}

/// Writes JSON-encoded messages on named channels. [`McapRecorder::finish`] completes the file
/// (summary, footer) and renames it into place; dropping the recorder without finishing removes
/// the partial file, so an MCAP on disk is always complete.
pub struct McapRecorder {
    writer: Option<mcap::Writer<AtomicFile>>,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
}

impl McapRecorder {
    /// Creates the recording (zstd-compressed chunks).
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: path.to_path_buf(),
            cause: source,
        };
        let file = AtomicFile::create(path).map_err(io)?;
        let writer = mcap::WriteOptions::new()
            .profile("")
            .library(format!("simrig {}", crate::VERSION))
            .create(file)
            .map_err(|e| RecordError::Mcap {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(Self {
            writer: Some(writer),
            path: path.to_path_buf(),
            channels: HashMap::new(),
            sequence: HashMap::new(),
        })
    }

    fn mcap_err(&self, e: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// Registers a JSON channel with a schema (see [`super::messages::schema_for`]).
    pub fn add_channel(&mut self, topic: &str, schema_name: &str) -> Result<u16, RecordError> {
        let schema = schema_for(schema_name);
        let w = self.writer.as_mut().ok_or_else(|| RecordError::Mcap {
            path: self.path.clone(),
            message: "already finished".into(),
        })?;
        let sid = w.add_schema(schema_name, "jsonschema", schema.as_bytes());
        let sid = match sid {
            Ok(s) => s,
            Err(e) => return Err(self.mcap_err(e)),
        };
        let w = self.writer.as_mut().ok_or_else(|| RecordError::Mcap {
            path: self.path.clone(),
            message: "already finished".into(),
        })?;
        let cid = match w.add_channel(sid, topic, "json", &BTreeMap::new()) {
            Ok(c) => c,
            Err(e) => return Err(self.mcap_err(e)),
        };
        self.channels.insert(topic.to_string(), cid);
        Ok(cid)
    }

    /// Writes one message at simulation time `t` on a registered topic.
    pub fn write<T: Serialize>(&mut self, topic: &str, t: f64, msg: &T) -> Result<(), RecordError> {
        let cid = *self.channels.get(topic).ok_or_else(|| RecordError::Mcap {
            path: self.path.clone(),
            message: format!("topic {topic} not registered"),
        })?;
        let data = serde_json::to_vec(msg).map_err(|e| RecordError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        let seq = self.sequence.entry(cid).or_insert(0);
        *seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: *seq,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        let w = self.writer.as_mut().ok_or_else(|| RecordError::Mcap {
            path: self.path.clone(),
            message: "already finished".into(),
        })?;
        let r = w.write_to_known_channel(&header, &data);
        r.map_err(|e| RecordError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Writes a metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let w = self.writer.as_mut().ok_or_else(|| RecordError::Mcap {
            path: self.path.clone(),
            message: "already finished".into(),
        })?;
        let r = w.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata: entries,
        });
        r.map_err(|e| RecordError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Completes the file and renames it into place.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(self.path.clone());
        };
        w.finish().map_err(|e| RecordError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        let file = w.into_inner();
        file.commit().map_err(|source| RecordError::Io {
            path: self.path.clone(),
            cause: source,
        })
    }
}
