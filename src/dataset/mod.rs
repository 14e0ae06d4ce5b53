//! Synthetic datasets: viewpoint sampling, symmetry-aware labels, the geometry checks between
//! labels and masks, what each frame shows ([`scene`]), image augmentation ([`augment`]), and
//! the two layouts, each with its writer and reader ([`pvnet`], [`bop`]).

pub mod augment;
pub mod bop;
pub mod geometry;
pub mod jpeg;
pub mod pvnet;
pub mod sampling;
pub mod scene;

use std::path::PathBuf;

/// Why a dataset file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The file cannot be read.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Its content is not what the layout says.
    #[error("{}: {message}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What was expected.
        message: String,
    },
}
