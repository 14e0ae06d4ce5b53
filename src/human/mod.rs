//! The scripted human operator of kinesthetic teaching: a virtual hand, attached to the tool by a
//! spring-damper, that moves through task-space waypoints with a minimum-jerk timing law, pushes
//! no harder than a person can, trembles on request, presses the gripper button, and marks
//! sub-tasks. It acts on the robot only through the wrench it applies.

mod hand;
mod script;

pub use hand::{HandWrench, hand_wrench};
pub use script::{HumanAction, MarkerEvent, ResolvedWaypoint, ScriptedHuman, resolve_waypoints};
