//! Checked scalar types for scenario values. Each rejects out-of-range input during
//! deserialisation, so the YAML error carries the line and column of the bad value.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A number as a person would write it in YAML: `0.001`, `-2.5`, `1e308` (not 309 digits).
pub fn fmt_num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

macro_rules! checked_f64 {
    ($(#[$doc:meta])* $name:ident, $check:expr, $expected:literal, $schema_min:expr, $excl:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
        #[serde(try_from = "f64", into = "f64")]
        pub struct $name(f64);

        impl $name {
            /// The value (SI units).
            pub fn get(self) -> f64 {
                self.0
            }
            /// Builds a checked value, with the same rule as deserialisation.
            pub fn new(v: f64) -> Result<Self, String> {
                Self::try_from(v)
            }
        }

        impl TryFrom<f64> for $name {
            type Error = String;
            fn try_from(v: f64) -> Result<Self, String> {
                let ok: fn(f64) -> bool = $check;
                if v.is_finite() && ok(v) {
                    Ok(Self(v))
                } else {
                    Err(format!("invalid value {}: expected {}", fmt_num(v), $expected))
                }
            }
        }

        impl From<$name> for f64 {
            fn from(v: $name) -> f64 {
                v.0
            }
        }

        impl JsonSchema for $name {
            fn schema_name() -> std::borrow::Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
                let min: Option<f64> = $schema_min;
                let mut s = schemars::json_schema!({ "type": "number", "description": $expected });
                if let Some(m) = min {
                    let key = if $excl { "exclusiveMinimum" } else { "minimum" };
                    s.insert(key.into(), m.into());
                }
                s
            }
        }
    };
}

/// The largest magnitude a general scenario number may take: far beyond any physical value of
/// this domain in SI units, small enough that squares and products of two stay finite.
pub const MAX_MAGNITUDE: f64 = 1e9;

checked_f64!(
    /// A strictly positive finite number (a mass, a scale) up to 1e9.
    Positive, |v| v > 0.0 && v <= MAX_MAGNITUDE, "a number in (0, 1e9]", Some(0.0), true
);
checked_f64!(
    /// A finite number ≥ 0 (a damping, a noise amplitude) up to 1e9.
    NonNegative, |v| (0.0..=MAX_MAGNITUDE).contains(&v), "a number in [0, 1e9]", Some(0.0), false
);
checked_f64!(
    /// A fraction in [0, 1] (a rate, a probability).
    Fraction, |v| (0.0..=1.0).contains(&v), "a number in [0, 1]", Some(0.0), false
);
checked_f64!(
    /// The share of a dataset held out for validation: [0, 0.9] (1 would leave nothing to train on).
    SplitFraction, |v| (0.0..=0.9).contains(&v), "a fraction in [0, 0.9] (the rest is trained on)", Some(0.0), false
);
checked_f64!(
    /// A confidence level for a one-sided bound: strictly between 0.5 and 1 (below 0.5 the
    /// "lower" bound lies above the estimate).
    Confidence, |v| v > 0.5 && v < 1.0, "a confidence level in (0.5, 1), e.g. 0.9 or 0.95", Some(0.5), true
);
checked_f64!(
    /// A physics time step: 1e-5 s ≤ dt ≤ 0.02 s.
    TimeStep, |v| (1e-5..=0.02).contains(&v), "a time step in [1e-5, 0.02] s", Some(1e-5), false
);
checked_f64!(
    /// A duration in (0, 3600] s.
    Seconds, |v| v > 0.0 && v <= 3600.0, "a duration in (0, 3600] s", Some(0.0), true
);
checked_f64!(
    /// A duration in [0, 3600] s (a dwell, a settling time).
    SecondsOrZero, |v| (0.0..=3600.0).contains(&v), "a duration in [0, 3600] s", Some(0.0), false
);
checked_f64!(
    /// A length in (0, 100] m (a size, a radius, a tolerance).
    Length, |v| v > 0.0 && v <= 100.0, "a length in (0, 100] m", Some(0.0), true
);
checked_f64!(
    /// A distance in [0, 100] m (an offset range, a noise amplitude).
    Distance, |v| (0.0..=100.0).contains(&v), "a distance in [0, 100] m", Some(0.0), false
);
checked_f64!(
    /// A stiffness or gain in (0, 1e6] (N/m, Nm/rad, or 1/s² for a DMP's alpha).
    Gain, |v| v > 0.0 && v <= 1e6, "a gain in (0, 1e6]", Some(0.0), true
);
checked_f64!(
    /// A damping in [0, 1e6] (N·s/m, Nm·s/rad).
    Damping, |v| (0.0..=1e6).contains(&v), "a damping in [0, 1e6]", Some(0.0), false
);
checked_f64!(
    /// A force or torque limit in (0, 1e5] (N, Nm).
    Force, |v| v > 0.0 && v <= 1e5, "a force in (0, 1e5] N (or a torque in Nm)", Some(0.0), true
);
checked_f64!(
    /// A frequency in (0, 1e5] Hz.
    Frequency, |v| v > 0.0 && v <= 1e5, "a frequency in (0, 1e5] Hz", Some(0.0), true
);
checked_f64!(
    /// A focal length in pixels: (0, 1e6].
    FocalLength, |v| v > 0.0 && v <= 1e6, "a focal length in (0, 1e6] px", Some(0.0), true
);
checked_f64!(
    /// A finite number of any sign, |v| ≤ 1e9.
    Finite, |v| v.abs() <= MAX_MAGNITUDE, "a finite number with |v| <= 1e9", None, false
);

/// The largest coordinate (m) or angle (rad) a scenario position, offset or orientation may
/// take: a cell is metres across, and poses beyond this are a typo, not a cell.
pub const MAX_COORDINATE: f64 = 1000.0;

/// `deserialize_with` for a fixed-size array of coordinates (positions, rpy, gravity, xy):
/// every element finite and within ±[`MAX_COORDINATE`], so the YAML error names its line.
pub fn coords<'de, D, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    D: serde::Deserializer<'de>,
{
    let v = Vec::<f64>::deserialize(d)?;
    let n = v.len();
    let v: [f64; N] = v
        .try_into()
        .map_err(|_| serde::de::Error::custom(format!("{n} numbers: expected {N}")))?;
    for x in v {
        check_coord(x).map_err(serde::de::Error::custom)?;
    }
    Ok(v)
}

/// `deserialize_with` for a single coordinate or angle (see [`coords`]).
pub fn coord<'de, D>(d: D) -> Result<f64, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let v = f64::deserialize(d)?;
    check_coord(v).map_err(serde::de::Error::custom)
}

fn check_coord(v: f64) -> Result<f64, String> {
    if v.is_finite() && v.abs() <= MAX_COORDINATE {
        Ok(v)
    } else {
        Err(format!(
            "invalid value {}: expected finite numbers within ±{MAX_COORDINATE} (m or rad)",
            fmt_num(v)
        ))
    }
}

/// `deserialize_with` for a count in `LO..=HI` (a number of images, trials, basis functions),
/// so a typo such as 4000000000 is an error at its line, not an hour of work or memory.
pub fn count<'de, D, const LO: u64, const HI: u64>(d: D) -> Result<usize, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let v = u64::deserialize(d)?;
    if (LO..=HI).contains(&v) {
        Ok(v as usize)
    } else {
        Err(serde::de::Error::custom(format!(
            "invalid value {v}: expected a whole number in [{LO}, {HI}]"
        )))
    }
}

/// [`count`] for `u32` fields.
pub fn count32<'de, D, const LO: u64, const HI: u64>(d: D) -> Result<u32, D::Error>
where
    D: serde::Deserializer<'de>,
{
    count::<D, LO, HI>(d).map(|v| v as u32)
}
