//! Stage errors: every one names the file or key at fault.

use crate::dmp::DmpError;
use crate::record::{DemoError, RecordError};
use crate::scenario::ScenarioError;
use crate::world::WorldError;
use std::path::PathBuf;

/// Why a stage failed.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// The scenario is bad.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The world cannot be built or blew up.
    #[error(transparent)]
    World(#[from] WorldError),
    /// A recording cannot be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The demonstration cannot be used.
    #[error(transparent)]
    Demo(#[from] DemoError),
    /// DMP fitting failed.
    #[error("{path}: {cause}")]
    Dmp {
        /// The demonstration.
        path: PathBuf,
        /// The DMP error.
        cause: DmpError,
    },
    /// A file cannot be written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// The camera cannot render.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// The demonstration did not go as scripted.
    #[error("teaching failed: {0}")]
    Teaching(String),
    /// A command's input that cannot be used (the message says which and why).
    #[error("{0}")]
    Input(String),
    /// `skill.json` cannot be read.
    #[error(transparent)]
    Skill(#[from] crate::artefact::SkillFileError),
    /// The pose net failed (bad dataset or model file, libtorch).
    #[error(transparent)]
    Pose(#[from] crate::pose::PoseError),
    /// Ctrl-C.
    #[error("interrupted: no partial output was kept")]
    Interrupted,
    /// Ctrl-C during the trials of a run.
    #[error("interrupted after {finished} trials: their recordings are in {}, no report was written", dir.display())]
    RunInterrupted {
        /// Trials finished.
        finished: usize,
        /// The run folder.
        dir: PathBuf,
    },
}
