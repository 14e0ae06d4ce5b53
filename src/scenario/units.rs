//! Checked scalar types for scenario values. Each rejects out-of-range input during
//! deserialisation, so the YAML error carries the line and column of the bad value.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
                    Err(format!("invalid value {v}: expected {}", $expected))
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

checked_f64!(
    /// A strictly positive finite number (a duration, a mass, a stiffness, a length).
    Positive, |v| v > 0.0, "a finite number > 0", Some(0.0), true
);
checked_f64!(
    /// A finite number ≥ 0 (a damping, a noise amplitude).
    NonNegative, |v| v >= 0.0, "a finite number >= 0", Some(0.0), false
);
checked_f64!(
    /// A fraction in [0, 1] (a rate, a probability).
    Fraction, |v| (0.0..=1.0).contains(&v), "a number in [0, 1]", Some(0.0), false
);
checked_f64!(
    /// A physics time step: 1e-5 s ≤ dt ≤ 0.02 s.
    TimeStep, |v| (1e-5..=0.02).contains(&v), "a time step in [1e-5, 0.02] s", Some(1e-5), false
);
checked_f64!(
    /// A finite number of any sign.
    Finite, |_| true, "a finite number", None, false
);
