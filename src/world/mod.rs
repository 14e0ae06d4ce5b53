//! The rapier cell: the URDF arm as a multibody with a fixed base, its gripper, the table, the
//! tray and the part; per-joint control modes; fixed-step stepping with blow-up detection.

mod cell;
mod contact;
mod error;
mod hand;
mod robot;
mod sweep;

pub use cell::{
    CellBodies, World, convex_decomposition, place_frame, scenario_part, table_box, tray_boxes,
};
pub use contact::{CONTACT_SCALE, ScaledContacts};
pub use error::WorldError;
pub use hand::grasps_document;
pub use robot::{ControlMode, GripperCommand, JointState, Robot};
pub use sweep::{PredictedContact, SWEEP_FLOOR_MARGIN_M, SWEEP_MARGIN_M, SWEEP_PART_MARGIN_M};
