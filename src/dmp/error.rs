//! DMP errors.

/// Why a DMP cannot be fitted or run.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum DmpError {
    /// Too few samples to fit.
    #[error("{got} samples: expected at least {min} to fit a DMP")]
    TooFewSamples {
        /// Samples given.
        got: usize,
        /// Minimum.
        min: usize,
    },
    /// Time is not strictly increasing.
    #[error("time is not strictly increasing at sample {index} ({t0} s then {t1} s)")]
    NonMonotoneTime {
        /// Sample index.
        index: usize,
        /// Previous time.
        t0: f64,
        /// This time.
        t1: f64,
    },
    /// NaN or infinity in the data.
    #[error("non-finite value at sample {index}, DoF {dof}")]
    NonFinite {
        /// Sample index.
        index: usize,
        /// DoF.
        dof: usize,
    },
    /// Sizes disagree.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    Parameter(String),
}
