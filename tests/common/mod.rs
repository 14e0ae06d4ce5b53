//! Helpers shared by the integration tests.
#![allow(dead_code)]

use simrig::scenario::Scenario;
use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The default scenario.
pub fn default_scenario() -> Scenario {
    Scenario::load(root().join("scenarios/brass_bushing.yaml")).expect("the default scenario loads")
}

/// A scenario from YAML text written beside the bundled ones (so relative paths resolve).
pub fn scenario_from_text(
    dir: &Path,
    name: &str,
    text: &str,
) -> Result<Scenario, simrig::scenario::ScenarioError> {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write scenario");
    Scenario::load(&path)
}

/// The default scenario's text with `from` replaced by `to` (must occur).
pub fn default_text_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(root().join("scenarios/brass_bushing.yaml"))
        .expect("read default scenario");
    assert!(text.contains(from), "default scenario has no {from:?}");
    text.replacen(from, to, 1)
}
