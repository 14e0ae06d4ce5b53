//! The pipeline stages behind the CLI verbs. Each reads the artefacts of the stages before it
//! only through their files.

mod dataset;
mod error;
mod fit;
mod progress;
mod teach;

pub use dataset::{DatasetOptions, DatasetOutcome, dataset};
pub use error::StageError;
pub use fit::{FitOptions, FitOutcome, SkillFile, fit};
pub use progress::progress_bar;
pub use teach::{TeachOptions, TeachOutcome, teach};
