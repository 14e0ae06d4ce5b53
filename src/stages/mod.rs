//! The pipeline stages behind the CLI verbs. Each reads the artefacts of the stages before it
//! only through their files.

mod dataset;
mod error;
mod eval;
mod fit;
mod progress;
mod run;
mod teach;
mod train;

pub use dataset::dataset_inputs_hash;
pub use dataset::{DatasetOptions, DatasetOutcome, dataset};
pub use error::StageError;
pub use eval::{EvalItem, EvalOptions, EvalOutcome, EvalSummary, eval};
pub use fit::{FitOptions, FitOutcome, SkillFile, fit};
pub use progress::progress_bar;
pub use run::{
    RunOptions, RunOutcome, artefact_lock, ensure_artefacts, parse_shard, run, run_id, write_report,
};
pub use teach::{TeachOptions, TeachOutcome, teach};
pub use train::{
    TrainOptions, TrainOutcome, dataset_dir, manifest_sha, model_dir, model_inputs_hash, train,
    training_config,
};
