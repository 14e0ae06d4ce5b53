//! Dynamic Movement Primitives (Ijspeert et al. 2013), pure maths, no IO.
//!
//! - [`CanonicalSystem`]: τẋ = −α_x x, optionally slowed by tracking error (phase stopping).
//! - [`Dmp`]: one multi-DoF discrete DMP, τ²ÿ = α_z(β_z(g − y) − τẏ) + f(x), with the forcing
//!   term f(x) = (Σψᵢwᵢ / Σψᵢ)·x·s learned by locally weighted or ridge regression.
//! - [`DmpRollout`]: stepping a DMP in closed loop with goal changes and phase stopping.
//! - [`Skill`]: a sequence of sub-task DMPs replanned from the robot's actual state.
//! - [`CartesianDmp`]: position + unit-quaternion orientation (Ude et al. 2014).
//! - [`smooth_derivatives`]: local cubic regression for y, ẏ, ÿ from noisy samples.

mod basis;
mod canonical;
mod cartesian;
mod error;
mod skill;
mod smooth;
mod system;

pub use basis::Basis;
pub use canonical::CanonicalSystem;
pub use cartesian::{CartesianDmp, CartesianState};
pub use error::DmpError;
pub use skill::{Skill, SkillPlan, SkillSegment};
pub use smooth::smooth_derivatives;
pub use system::{Dmp, DmpParams, DmpRollout, Regression, Scaling, Trajectory};
