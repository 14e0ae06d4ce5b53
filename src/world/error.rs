//! World errors.

use crate::assets::{PartError, UrdfError};

/// What can go wrong building or stepping the world.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The URDF is bad.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The part description or mesh is bad.
    #[error(transparent)]
    Part(#[from] PartError),
    /// An asset the scenario names cannot be loaded.
    #[error("{scenario}: {key}: {error}")]
    Asset {
        /// The scenario file.
        scenario: std::path::PathBuf,
        /// The scenario key that names the asset.
        key: String,
        /// The asset's error.
        error: Box<WorldError>,
    },
    /// A configuration error, with the scenario file it is in.
    #[error("{scenario}: {error}")]
    InScenario {
        /// The scenario file.
        scenario: std::path::PathBuf,
        /// The error (a [`WorldError::Config`]).
        error: Box<WorldError>,
    },
    /// The scenario names something the robot does not have, or sizes disagree.
    #[error("{key}: {message}")]
    Config {
        /// The scenario key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The simulation blew up (non-finite state, a joint torn past its limits, runaway speed).
    #[error("physics blow-up at t = {time:.4} s: {message}")]
    BlowUp {
        /// Simulation time.
        time: f64,
        /// What was detected.
        message: String,
    },
}
