//! rerun `.rrd` recordings (rerun 0.36, file sink), written under a partial name and renamed
//! when flushed. The robot as its URDF tree is in `rrd_robot.rs`, the cell and the layouts in
//! `rrd_scene.rs` and `blueprints.rs`.

use super::atomic::AtomicFile;
use super::mcap_file::RecordError;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// A rerun recording written to a file.
pub struct RrdRecorder {
    rec: Option<rerun::RecordingStream>,
    path: PathBuf,
    sink: Arc<Mutex<SinkState>>,
    /// The robot's kinematic tree as entity paths, once its visuals are logged.
    pub(super) robot: std::sync::OnceLock<super::rrd_robot::RobotTree>,
}

use rerun::external::re_log_encoding::{CrateVersion, Encoder, EncodingOptions};
use std::sync::{Arc, Mutex};

/// What the file sink has written, or the first error that stopped it.
struct SinkState {
    /// Writes into the recording's partial file; dropped (and the partial file with it) at the
    /// first failed write.
    encoder: Option<Encoder<AtomicFile>>,
    error: Option<String>,
}

impl SinkState {
    fn lock(state: &Mutex<SinkState>) -> std::sync::MutexGuard<'_, SinkState> {
        state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn fail(&mut self, e: impl std::fmt::Display) {
        if self.error.is_none() {
            self.error = Some(e.to_string());
        }
        // Nothing more is written once a write failed (a full disk stays full).
        self.encoder = None;
    }
}

/// rerun's own file sink writes on a thread of its own and, when a write fails (a full disk),
/// that thread ends and a blocking flush waits for it forever. This sink encodes on the
/// caller's thread into the recording's [`AtomicFile`] and keeps the first I/O error for the
/// recorder to report.
struct SyncFileSink(Arc<Mutex<SinkState>>);

impl rerun::sink::LogSink for SyncFileSink {
    fn send(&self, msg: rerun::log::LogMsg) {
        let mut st = SinkState::lock(&self.0);
        if let Some(enc) = st.encoder.as_mut()
            && let Err(e) = enc.append(&msg)
        {
            st.fail(e);
        }
    }

    fn flush_blocking(
        &self,
        _timeout: std::time::Duration,
    ) -> Result<(), rerun::sink::SinkFlushError> {
        let mut st = SinkState::lock(&self.0);
        if let Some(enc) = st.encoder.as_mut()
            && let Err(e) = enc.flush_blocking()
        {
            st.fail(e);
        }
        match &st.error {
            Some(e) => Err(rerun::sink::SinkFlushError::failed(e.clone())),
            None => Ok(()),
        }
    }
}

impl RrdRecorder {
    /// Starts a recording with the given application id.
    pub fn create(path: &Path, app_id: &'static str) -> Result<Self, RecordError> {
        let file = AtomicFile::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            cause: source,
        })?;
        let rerun_err = |e: &dyn std::fmt::Display| RecordError::Rerun {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            file,
        )
        .map_err(|e| rerun_err(&e))?;
        let sink = Arc::new(Mutex::new(SinkState {
            encoder: Some(encoder),
            error: None,
        }));
        let rec = rerun::RecordingStreamBuilder::new(app_id)
            .buffered()
            .map_err(|e| rerun_err(&e))?;
        rec.set_sink(Box::new(SyncFileSink(sink.clone())));
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(|e| RecordError::Rerun {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(Self {
            rec: Some(rec),
            path: path.to_path_buf(),
            sink,
            robot: std::sync::OnceLock::new(),
        })
    }

    /// The stream (always present until finished).
    pub fn rec(&self) -> &rerun::RecordingStream {
        self.rec.as_ref().unwrap_or_else(|| {
            unreachable!("the stream lives until finish() consumes the recorder")
        })
    }

    /// Maps a rerun error to a recording error for this file.
    pub fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Rerun {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// Sets the simulation-time timeline.
    pub fn set_time(&self, t: f64) {
        self.rec().set_duration_secs("sim_time", t);
    }

    /// The first write error of the recording so far, if any (a full disk): the caller stops
    /// there instead of computing what it can no longer record.
    pub fn check(&self) -> Result<(), RecordError> {
        match &SinkState::lock(&self.sink).error {
            Some(e) => Err(self.err(e)),
            None => Ok(()),
        }
    }

    /// Flushes and ends the recording and renames it into place; the first write error of the
    /// recording, if any, instead.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        if let Some(rec) = self.rec.take() {
            let flushed = rec.flush_with_timeout(std::time::Duration::from_secs(60));
            rec.disconnect();
            drop(rec);
            flushed.map_err(|e| self.err(e))?;
        }
        let mut st = SinkState::lock(&self.sink);
        let Some(mut enc) = st.encoder.take() else {
            // The encoder went at the first failed write: that error is the result.
            return Err(self.err(
                st.error
                    .as_deref()
                    .unwrap_or("the recording was not written"),
            ));
        };
        let file = enc
            .finish()
            .and_then(|()| enc.into_inner())
            .map_err(|e| self.err(e))?;
        file.commit().map_err(|cause| RecordError::Io {
            path: self.path.clone(),
            cause,
        })
    }
}

/// A rerun transform from an isometry.
pub fn transform(p: &Isometry3<f64>) -> rerun::Transform3D {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}
