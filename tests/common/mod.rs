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

/// The Python with the test references (numpy, scipy, mcap, movement_primitives) that
/// `scripts/setup-test-refs.sh` installs; `make test` sets SIMRIG_TEST_PYTHON.
pub fn reference_python() -> PathBuf {
    if let Some(p) = std::env::var_os("SIMRIG_TEST_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = std::env::var_os("SIMRIG_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv"));
    venv.join("bin/python")
}

/// Runs a reference script from `tests/refs` and parses its JSON output; panics with the
/// script's error and how to install the references when it fails.
pub fn run_reference(script: &str, args: &[&Path]) -> serde_json::Value {
    let python = reference_python();
    let out = std::process::Command::new(&python)
        .arg(root().join("tests/refs").join(script))
        .args(args)
        .current_dir(root().join("tests/refs"))
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (run scripts/setup-test-refs.sh)", python.display()));
    assert!(
        out.status.success(),
        "{script} failed (references installed? scripts/setup-test-refs.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("reference output is JSON")
}
