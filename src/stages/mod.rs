//! The pipeline stages behind the CLI verbs. Each reads the artefacts of the stages before it
//! only through their files, found and checked by [`crate::artefact`].

mod dataset;
mod ensure;
mod error;
mod eval;
mod fit;
mod gap;
mod gap_side;
mod progress;
mod replay;
mod run;
mod teach;
mod train;
mod trials;

pub use dataset::{DatasetOptions, DatasetOutcome, dataset};
pub use ensure::{artefact_lock, ensure_artefacts};
pub use error::StageError;
pub use eval::{EvalItem, EvalOptions, EvalOutcome, EvalSummary, eval};
pub use fit::{FitOptions, FitOutcome, SkillFile, dmp_params, fit, segment_demo};
pub use gap::{ELEVATION_BINS, GapOptions, GapOutcome, GapRow, gap, markdown as gap_markdown};
pub use progress::progress_bar;
pub use replay::{
    IMPORT_METADATA, ImportOptions, ImportOutcome, ReplayReport, import_demo, imported_from,
};
pub use run::{RunOptions, RunOutcome, parse_shard, replay_command, run, run_id, write_report};
pub use teach::{TeachOptions, TeachOutcome, teach};
pub use train::{TrainOptions, TrainOutcome, train, training_config};
