//! Synthetic datasets: viewpoint sampling, symmetry-aware labels, and the geometry checks
//! between labels and masks.

pub mod augment;
pub mod geometry;
pub mod jpeg;
pub mod sampling;
pub mod scene;
pub mod writer;
