//! Process-wide choices that the command line makes once, before any stage runs (today from its
//! environment: `SIMRIG_PRECISION`, `SIMRIG_JPEG`). The library never reads the environment
//! itself; a program that embeds simrig sets these, or keeps the defaults.

use crate::pose::infer::Precision;
use std::sync::OnceLock;

/// Which JPEG encoder the dataset writer uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JpegChoice {
    /// libjpeg-turbo when the system has it, else the pure-Rust encoder.
    #[default]
    Auto,
    /// The pure-Rust encoder always.
    Rust,
}

/// The process-wide settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Settings {
    /// The pose net's inference precision; None: chosen per device ([`Precision::auto`]).
    pub precision: Option<Precision>,
    /// The dataset's JPEG encoder.
    pub jpeg: JpegChoice,
}

static SETTINGS: OnceLock<Settings> = OnceLock::new();

/// Sets the settings for the rest of the process; false when they were already set (or read).
pub fn set(settings: Settings) -> bool {
    SETTINGS.set(settings).is_ok()
}

/// The settings: those [`set`] gave, else the defaults.
pub fn get() -> &'static Settings {
    SETTINGS.get_or_init(Settings::default)
}

impl Settings {
    /// Parses the environment's names for these settings (`SIMRIG_PRECISION=f32|bf16`,
    /// `SIMRIG_JPEG=rust`); an unknown value is an error naming the variable and the choices.
    pub fn from_env_values(precision: Option<&str>, jpeg: Option<&str>) -> Result<Self, String> {
        let precision = match precision {
            None | Some("") => None,
            Some("f32") => Some(Precision::F32),
            Some("bf16") => Some(Precision::Bf16),
            Some(other) => {
                return Err(format!(
                    "SIMRIG_PRECISION={other:?}: expected `f32` or `bf16` (or unset: chosen per device)"
                ));
            }
        };
        let jpeg = match jpeg {
            None | Some("") => JpegChoice::Auto,
            Some("rust") => JpegChoice::Rust,
            Some(other) => {
                return Err(format!(
                    "SIMRIG_JPEG={other:?}: expected `rust` (or unset: libjpeg-turbo when present)"
                ));
            }
        };
        Ok(Self { precision, jpeg })
    }
}

/// Keeps the memory that libtorch frees in the process's heap instead of handing it back to the
/// kernel at every free (glibc's default trims the heap top and maps large blocks afresh): a
/// training step frees and allocates the same activations and gradients, and each return cost
/// page faults on the next step (6x fewer minor faults, the weights byte for byte
/// the same; BENCHMARKS.md). The heap stays at its peak, which a training run reaches anyway.
/// Leaves glibc alone where the environment tunes it (`GLIBC_TUNABLES`); a no-op off glibc.
pub fn keep_freed_heap(glibc_tunables: Option<&str>) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if glibc_tunables.is_none_or(|t| !t.contains("glibc.malloc.")) {
        unsafe extern "C" {
            fn mallopt(param: std::ffi::c_int, value: std::ffi::c_int) -> std::ffi::c_int;
        }
        const M_TRIM_THRESHOLD: std::ffi::c_int = -1;
        const M_MMAP_THRESHOLD: std::ffi::c_int = -3;
        // SAFETY: mallopt only sets glibc's allocator parameters; called before any thread
        // that allocates from libtorch exists. 32 MiB is the largest mmap threshold glibc takes.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, i32::MAX);
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let _ = glibc_tunables;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn environment_values_parse_or_name_the_variable() {
        assert_eq!(
            Settings::from_env_values(None, None),
            Ok(Settings::default())
        );
        let s = Settings::from_env_values(Some("bf16"), Some("rust")).expect("valid");
        assert_eq!(s.precision, Some(Precision::Bf16));
        assert_eq!(s.jpeg, JpegChoice::Rust);
        let e = Settings::from_env_values(Some("fp16"), None).expect_err("fp16");
        assert!(e.contains("SIMRIG_PRECISION") && e.contains("bf16"), "{e}");
        let e = Settings::from_env_values(None, Some("turbo")).expect_err("turbo");
        assert!(e.contains("SIMRIG_JPEG"), "{e}");
    }
}
