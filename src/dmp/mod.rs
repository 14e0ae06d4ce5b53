//! Dynamic Movement Primitives (Ijspeert et al. 2013), pure maths, no IO.
//!
//! - [`CanonicalSystem`]: τẋ = −α_x x, optionally slowed by tracking error (phase stopping).
//! - [`Dmp`]: one multi-DoF discrete DMP with final velocity (Mülling et al. 2013),
//!   τ²ÿ = α_z(β_z(p − y) + τ(ṗ − ẏ)) + τ²p̈ + s·f(x), where the moving goal p is a quintic from
//!   the start's state to the goal's (with the demonstration's final velocity) at t = τ, and the
//!   forcing term f(x) = (Σψᵢwᵢ / Σψᵢ)·x, learned by locally weighted or ridge regression, is
//!   the demonstrated shape beyond it, off after τ.
//! - [`DmpRollout`]: stepping a DMP in closed loop with goal changes and phase stopping.
//! - [`Skill`]: a sequence of sub-task DMPs replanned from the robot's actual state.
//! - [`CartesianDmp`]: position + unit-quaternion orientation (Ude et al. 2014).
//! - [`smooth_derivatives`]: local cubic regression for y, ẏ, ÿ from noisy samples.

mod basis;
mod canonical;
mod cartesian;
mod error;
mod quintic;
mod regress;
mod rollout;
mod skill;
mod smooth;
mod system;
mod trajfit;

pub use basis::Basis;
pub use canonical::CanonicalSystem;
pub use cartesian::{CartesianDmp, CartesianState};
pub use error::DmpError;
pub use quintic::Quintic;
pub use rollout::DmpRollout;
pub use skill::{Skill, SkillPlan, SkillSegment};
pub use smooth::smooth_derivatives;
pub use system::{Dmp, DmpParams, Regression, Scaling, Trajectory};
