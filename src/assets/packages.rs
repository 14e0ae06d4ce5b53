//! `package://` URIs, resolved the ROS way: through a search path of package folders, so that a
//! scenario names a robot description installed as a package (`package://example-robot-data/
//! robots/panda_description/urdf/panda.urdf`) instead of a path on one machine.
//!
//! The search path, first match wins:
//! 1. `SIMRIG_PACKAGE_PATH` and 2. `ROS_PACKAGE_PATH`: folders that are a package (named like
//!    it), hold it (`<folder>/<package>`) or are an install prefix (`<folder>/share/<package>`);
//! 3. `AMENT_PREFIX_PATH`: install prefixes (`<prefix>/share/<package>`), as ROS 2 and cmeel
//!    wheels (`site-packages/cmeel.prefix`) lay them out.

use std::path::{Path, PathBuf};

/// The environment variables of the search path, in search order.
pub const PACKAGE_PATH_VARS: [&str; 3] = [
    "SIMRIG_PACKAGE_PATH",
    "ROS_PACKAGE_PATH",
    "AMENT_PREFIX_PATH",
];

/// The `package://` prefix.
pub const PACKAGE_SCHEME: &str = "package://";

/// Where packages are looked for.
#[derive(Debug, Clone, Default)]
pub struct PackagePath {
    /// (variable, folder) in search order.
    entries: Vec<(&'static str, PathBuf)>,
}

impl PackagePath {
    /// The search path of this process's environment.
    pub fn from_env() -> Self {
        Self::from_vars(|v| std::env::var_os(v))
    }

    /// The search path from a variable lookup (tests pass their own).
    pub fn from_vars(get: impl Fn(&str) -> Option<std::ffi::OsString>) -> Self {
        let entries = PACKAGE_PATH_VARS
            .iter()
            .flat_map(|&var| {
                get(var)
                    .map(|v| std::env::split_paths(&v).collect::<Vec<_>>())
                    .unwrap_or_default()
                    .into_iter()
                    .filter(|p| !p.as_os_str().is_empty())
                    .map(move |p| (var, p))
            })
            .collect();
        Self { entries }
    }

    /// The folder of package `name`, if the search path has it.
    pub fn find(&self, name: &str) -> Option<PathBuf> {
        if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
            return None;
        }
        self.entries.iter().find_map(|(var, dir)| {
            let mut candidates = vec![dir.join("share").join(name)];
            if *var != "AMENT_PREFIX_PATH" {
                if dir.file_name().is_some_and(|n| n == name) {
                    candidates.insert(0, dir.clone());
                }
                candidates.insert(candidates.len() - 1, dir.join(name));
            }
            candidates.into_iter().find(|c| c.is_dir())
        })
    }

    /// Resolves `package://<package>/<rest>` to a file path; Err says what was searched and how
    /// to make the package visible.
    pub fn resolve(&self, uri: &str) -> Result<PathBuf, String> {
        let rest = uri
            .strip_prefix(PACKAGE_SCHEME)
            .ok_or_else(|| format!("{uri:?}: expected a package://<package>/<path> URI"))?;
        let (name, tail) = rest.split_once('/').unwrap_or((rest, ""));
        if tail.split('/').any(|c| c == "..") {
            return Err(format!(
                "{uri}: `..` in a package path: expected a path inside package {name:?}"
            ));
        }
        let dir = self.find(name).ok_or_else(|| {
            format!(
                "{uri}: package {name:?} not found in {}: install it (`make robots` installs \
                 the example-robot-data descriptions into the project virtualenv) or add the \
                 folder that holds it to SIMRIG_PACKAGE_PATH",
                self.describe()
            )
        })?;
        Ok(dir.join(tail))
    }

    /// The search path as a message names it: each variable and its folders, or "unset".
    pub fn describe(&self) -> String {
        PACKAGE_PATH_VARS
            .iter()
            .map(|var| {
                let dirs: Vec<String> = self
                    .entries
                    .iter()
                    .filter(|(v, _)| v == var)
                    .map(|(_, d)| d.display().to_string())
                    .collect();
                if dirs.is_empty() {
                    format!("{var} (unset)")
                } else {
                    format!("{var} ({})", dirs.join(":"))
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Resolves a path from a scenario: a `package://` URI through the environment's search path,
/// anything else relative to `base` (the scenario's folder) unless absolute.
pub fn resolve_asset_path(base: &Path, p: &Path) -> Result<PathBuf, String> {
    match p.to_str() {
        Some(s) if s.starts_with(PACKAGE_SCHEME) => PackagePath::from_env().resolve(s),
        _ if p.is_absolute() => Ok(p.to_path_buf()),
        _ => Ok(base.join(p)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsString;

    fn tree() -> tempfile::TempDir {
        let t = tempfile::tempdir().unwrap();
        for d in [
            "ros/src/my_arm/urdf",
            "prefix/share/ament_arm/urdf",
            "simrig/holder/held_arm",
        ] {
            std::fs::create_dir_all(t.path().join(d)).unwrap();
        }
        t
    }

    fn path(t: &Path, vars: &[(&str, &str)]) -> PackagePath {
        let vars: Vec<(String, OsString)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), OsString::from(t.join(v))))
            .collect();
        PackagePath::from_vars(|k| vars.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone()))
    }

    #[test]
    fn each_variable_resolves_its_layout() {
        let t = tree();
        let p = path(
            t.path(),
            &[
                ("ROS_PACKAGE_PATH", "ros/src"),
                ("AMENT_PREFIX_PATH", "prefix"),
                ("SIMRIG_PACKAGE_PATH", "simrig/holder/held_arm"),
            ],
        );
        assert_eq!(
            p.resolve("package://my_arm/urdf/a.urdf").unwrap(),
            t.path().join("ros/src/my_arm/urdf/a.urdf")
        );
        assert_eq!(
            p.resolve("package://ament_arm/urdf/b.urdf").unwrap(),
            t.path().join("prefix/share/ament_arm/urdf/b.urdf")
        );
        // A SIMRIG_PACKAGE_PATH folder that is the package itself.
        assert_eq!(
            p.find("held_arm").unwrap(),
            t.path().join("simrig/holder/held_arm")
        );
    }

    #[test]
    fn an_ament_prefix_is_not_searched_for_bare_package_folders() {
        let t = tree();
        let p = path(t.path(), &[("AMENT_PREFIX_PATH", "ros/src")]);
        assert!(p.find("my_arm").is_none());
    }

    #[test]
    fn a_missing_package_names_every_variable_and_the_fix() {
        let t = tree();
        let p = path(t.path(), &[("ROS_PACKAGE_PATH", "ros/src")]);
        let e = p
            .resolve("package://panda_description/urdf/panda.urdf")
            .unwrap_err();
        assert!(e.contains("\"panda_description\" not found"), "{e}");
        assert!(e.contains("SIMRIG_PACKAGE_PATH (unset)"), "{e}");
        assert!(e.contains("ros/src"), "{e}");
        assert!(e.contains("make robots"), "{e}");
        assert!(e.lines().count() == 1, "{e}");
    }

    #[test]
    fn paths_that_leave_the_package_are_refused() {
        let t = tree();
        let p = path(t.path(), &[("ROS_PACKAGE_PATH", "ros/src")]);
        assert!(p.resolve("package://my_arm/../../etc/passwd").is_err());
        assert!(p.find("..").is_none());
        assert!(p.resolve("file:///x").is_err());
    }
}
