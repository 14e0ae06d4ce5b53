//! Shared by the bench harnesses: run a Python peer from the project's virtualenv and read its
//! `key=value` output line.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

/// The interpreter with the peers installed (`SIMRIG_PYTHON`, else `.venv/bin/python`).
pub fn python() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("SIMRIG_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    venv.exists().then_some(venv)
}

/// Runs a peer script; returns its `key=value` pairs, or why it could not run.
pub fn run_peer(script: &str, args: &[String]) -> Result<HashMap<String, f64>, String> {
    let py = python()
        .ok_or("no Python peer environment: run `scripts/setup-python.sh` (or `make bench`)")?;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("benches/peers")
        .join(script);
    let out = Command::new(&py)
        .arg(&path)
        .args(args)
        .output()
        .map_err(|e| format!("{}: {e}", py.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{script} failed: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("");
    Ok(line
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .filter_map(|(k, v)| v.parse().ok().map(|v| (k.to_string(), v)))
        .collect())
}

/// Median of a sample.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
