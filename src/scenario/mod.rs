//! The scenario file: one YAML document that describes the whole pipeline (cell, robot, part,
//! camera, teaching, dataset, training, trials, pass criteria).
//!
//! Loading is "parse, don't validate": units and ranges are checked by the value types themselves
//! ([`units`]) while serde-saphyr deserialises, so an out-of-range value is reported with the same
//! file:line:column as a type error, and no later code re-checks.

mod load;
mod model;
pub mod units;

pub(crate) use load::yaml_error_parts;
pub use load::{Scenario, ScenarioError, json_schema};
pub use model::*;
