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

/// A copy of the default scenario in `dir` (so relative paths resolve from the repo) with
/// replacements applied.
pub fn scenario(dir: &Path, name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(root().join("scenarios/brass_bushing.yaml"))
        .expect("default scenario");
    for (a, b) in replace {
        assert!(text.contains(a), "default scenario has no {a:?}");
        text = text.replacen(a, b, 1);
    }
    let text = text.replace("../sim/", &format!("{}/sim/", root().display()));
    let path = dir.join(format!("{name}.yaml"));
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// Runs the simrig binary: exit code, standard output, standard error.
pub fn simrig(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_simrig"))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .expect("run simrig");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `simrig --recordings REC --no-rrd COMMAND SCENARIO EXTRA…`.
pub fn simrig_on(
    rec: &Path,
    command: &str,
    scenario: &Path,
    extra: &[&str],
) -> (i32, String, String) {
    let mut args = vec![
        "--recordings",
        rec.to_str().unwrap(),
        "--no-rrd",
        command,
        scenario.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    simrig(&args)
}

/// `simrig --recordings REC teach SCENARIO` on a scenario it must refuse: its one line of
/// standard error (exit 2 and a single line asserted).
pub fn teach_refused(recordings: &Path, scenario: &Path) -> String {
    let (code, _, stderr) = simrig(&[
        "--recordings",
        recordings.to_str().unwrap(),
        "teach",
        scenario.to_str().unwrap(),
    ]);
    let line = stderr.trim().to_string();
    assert_eq!(code, 2, "{line}");
    assert_eq!(line.lines().count(), 1, "{line}");
    line
}

/// `rerun rrd verify FILE` with the pinned rerun-sdk.
pub fn rrd_verify(rrd: &Path) {
    let out = std::process::Command::new(reference_python())
        .args(["-m", "rerun", "rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("run rerun");
    assert!(
        out.status.success(),
        "rerun rrd verify {}: {}",
        rrd.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}
