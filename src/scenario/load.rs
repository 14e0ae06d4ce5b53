//! Loading a scenario file: YAML → typed model, with errors that name file:line:column.

use super::model::ScenarioFile;
use crate::math::sha256_hex;
use std::path::{Path, PathBuf};

/// A scenario error: always names the file, and the line/column or key that is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file cannot be read.
    #[error("{path}: cannot read scenario: {cause}")]
    Read {
        /// The scenario path.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// The YAML does not match the scenario model (syntax, type, unknown key, range).
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The scenario path.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: u64,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A value is well-typed but inconsistent with the rest of the scenario.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The scenario path.
        path: PathBuf,
        /// Dotted key of the bad value.
        key: String,
        /// What was wrong and what was expected.
        message: String,
    },
}

/// A loaded scenario: the typed model plus where it came from.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The scenario file path as given.
    pub path: PathBuf,
    /// The typed content.
    pub file: ScenarioFile,
    /// SHA-256 of the file's bytes (recorded in every artefact's manifest).
    pub hash: String,
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref().to_path_buf();
        let bytes =
            crate::input::read_bounded(&path, crate::input::cap::SETTINGS).map_err(|source| {
                ScenarioError::Read {
                    path: path.clone(),
                    cause: source,
                }
            })?;
        Self::from_bytes(&path, &bytes)
    }

    /// Parses scenario bytes that came from `path` (used for relative paths and messages).
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, ScenarioError> {
        let text = std::str::from_utf8(bytes).map_err(|e| ScenarioError::Syntax {
            path: path.to_path_buf(),
            line: 1 + bytes[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count() as u64,
            column: 1,
            message: "the file is not UTF-8 text (is it a binary file?)".into(),
        })?;
        if text.trim().is_empty() {
            return Err(ScenarioError::Syntax {
                path: path.to_path_buf(),
                line: 1,
                column: 1,
                message: "the scenario file is empty: expected a YAML mapping with `name`, `robot`, `part` and `teaching`".into(),
            });
        }
        let file: ScenarioFile =
            serde_saphyr::from_str(text).map_err(|e| syntax_error(path, &e))?;
        let scenario = Self {
            path: path.to_path_buf(),
            file,
            hash: sha256_hex(bytes),
        };
        scenario.check()?;
        Ok(scenario)
    }

    /// Resolves a path from the scenario relative to the scenario file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    /// Resolves an asset path from the scenario: a `package://` URI through the package search
    /// path (`SIMRIG_PACKAGE_PATH`, `ROS_PACKAGE_PATH`, `AMENT_PREFIX_PATH`), anything else as
    /// [`Scenario::resolve`]. Err says what was searched.
    pub fn resolve_asset(&self, p: &Path) -> Result<PathBuf, String> {
        crate::assets::packages::resolve_asset_path(self.path.parent().unwrap_or(Path::new(".")), p)
    }

    /// The keypoint-subset poses the pose net refines per image (`trials.pose_hypotheses`; the
    /// default without a `trials:` section): `simrig run`, `eval` and `gap` all use it.
    pub fn pose_hypotheses(&self) -> usize {
        self.file
            .trials
            .as_ref()
            .map_or(crate::pose::REFINED_HYPOTHESES, |t| t.pose_hypotheses)
    }

    /// `recordings/<name>/` under the given root.
    pub fn recordings_dir(&self, root: &Path) -> PathBuf {
        root.join(&self.file.name)
    }

    /// The error of a bad value at `key` in this scenario.
    pub fn invalid(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.path.clone(),
            key: key.into(),
            message: message.into(),
        }
    }

    /// Cross-field rules that a single value's type cannot express.
    fn check(&self) -> Result<(), ScenarioError> {
        let f = &self.file;
        if !is_safe_name(&f.name) {
            return Err(self.invalid("name", format!("{:?}: expected 1-64 letters, digits, '-', '_' or '.', starting with a letter or digit (it names the recordings folder)", f.name)));
        }
        if f.robot.home.iter().any(|q| !q.is_finite()) {
            return Err(self.invalid("robot.home", "expected finite joint positions"));
        }
        if let Some(g) = &f.robot.gripper
            && g.joints.is_empty()
        {
            return Err(self.invalid("robot.gripper.joints", "expected at least one finger joint"));
        }
        self.check_waypoints()?;
        if let Some(t) = &f.training
            && t.input_size % 8 != 0
        {
            return Err(self.invalid(
                "training.input_size",
                format!(
                    "{}: expected a multiple of 8 (the net's stride)",
                    t.input_size
                ),
            ));
        }
        if let Some(d) = &f.dataset {
            self.check_dataset(d)?;
        }
        if let Some(p) = &f.pass_criteria
            && p.success_rate.is_none()
            && p.grasp_success_rate.is_none()
            && p.place_success_rate.is_none()
            && p.max_mean_cycle_time_s.is_none()
            && p.max_collision_rate.is_none()
        {
            return Err(self.invalid(
                "pass_criteria",
                "no criterion: expected at least one of success_rate, grasp_success_rate, \
                 place_success_rate, max_mean_cycle_time_s, max_collision_rate",
            ));
        }
        Ok(())
    }

    /// The demonstration's waypoints: at least one, named, gripper actions only with a gripper.
    fn check_waypoints(&self) -> Result<(), ScenarioError> {
        let f = &self.file;
        if f.teaching.waypoints.is_empty() {
            return Err(self.invalid(
                "teaching.waypoints",
                "empty: expected at least one waypoint",
            ));
        }
        for (i, w) in f.teaching.waypoints.iter().enumerate() {
            if w.subtask.trim().is_empty() {
                return Err(self.invalid(
                    &format!("teaching.waypoints[{i}].subtask"),
                    "expected a sub-task name",
                ));
            }
            if w.gripper.is_some() && f.robot.gripper.is_none() {
                return Err(self.invalid(
                    &format!("teaching.waypoints[{i}].gripper"),
                    "a gripper action needs `robot.gripper`",
                ));
            }
        }
        Ok(())
    }

    /// The dataset's ranges: elevation within ±π/2, ordered ranges.
    fn check_dataset(&self, d: &super::model::DatasetConfig) -> Result<(), ScenarioError> {
        if !(d.elevation[0] < d.elevation[1]) {
            return Err(self.invalid(
                "dataset.elevation",
                format!("{:?}: expected [min, max] with min < max", d.elevation),
            ));
        }
        if d.elevation[0] < -std::f64::consts::FRAC_PI_2
            || d.elevation[1] > std::f64::consts::FRAC_PI_2
        {
            return Err(self.invalid(
                "dataset.elevation",
                format!(
                    "{:?}: expected angles within [-pi/2, pi/2] rad",
                    d.elevation
                ),
            ));
        }
        if d.radius[0] > d.radius[1] {
            return Err(self.invalid("dataset.radius", "expected [min, max] with min <= max"));
        }
        Ok(())
    }
}

/// A name that becomes one path component (the recordings folder): 1 to 64 characters of
/// letters, digits, '-', '_' and '.', starting with a letter or digit (so never `.`, `..` or a
/// hidden folder).
pub fn is_safe_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphanumeric())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
}

fn syntax_error(path: &Path, e: &serde_saphyr::Error) -> ScenarioError {
    let (line, column, message) = yaml_error_parts(e);
    ScenarioError::Syntax {
        path: path.to_path_buf(),
        line,
        column,
        message,
    }
}

/// Line, column and a one-line message of a serde-saphyr error (it renders a snippet over
/// several lines, starting with "line L column C: ", which simrig prints as `file:L:C:`).
pub(crate) fn yaml_error_parts(e: &serde_saphyr::Error) -> (u64, u64, String) {
    let (line, column) = e
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    let rendered = e.to_string();
    let first = rendered
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("invalid YAML");
    let rest = first.trim_start_matches("error: ");
    let message = match rest
        .strip_prefix("line ")
        .and_then(|after| after.find(": ").map(|pos| (after, pos)))
    {
        Some((after, pos)) if after[..pos].contains(" column ") => &after[pos + 2..],
        _ => rest,
    };
    (line, column, message.to_string())
}

/// The JSON Schema of the scenario file.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(ScenarioFile);
    serde_json::to_string_pretty(&schema).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pose_hypotheses_are_the_scenarios_or_the_estimators_default() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/brass_bushing.yaml");
        let text = std::fs::read_to_string(&path).expect("default scenario");
        let with = |line: &str| {
            let t = text.replace("  pose_hypotheses: 8", line);
            Scenario::from_bytes(&path, t.as_bytes()).expect("loads")
        };
        assert_eq!(with("  pose_hypotheses: 0").pose_hypotheses(), 0);
        assert_eq!(with("  pose_hypotheses: 45").pose_hypotheses(), 45);
        assert_eq!(
            with("").pose_hypotheses(),
            crate::pose::REFINED_HYPOTHESES,
            "unset"
        );
        let untried = text.replace("\ntrials:", "\nunused_trials:");
        let cut = untried.find("\nunused_trials:").expect("trials");
        let end = untried[cut + 1..]
            .find("\n\n")
            .map_or(untried.len(), |e| cut + 1 + e);
        let no_trials = format!("{}{}", &untried[..cut], &untried[end..]);
        let s = Scenario::from_bytes(&path, no_trials.as_bytes()).expect("loads without trials");
        assert!(s.file.trials.is_none());
        assert_eq!(s.pose_hypotheses(), crate::pose::REFINED_HYPOTHESES);
    }
}
