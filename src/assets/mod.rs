//! Robot and part models shared by the world (and later the camera): URDF checking and an
//! independent kinematic model, mesh loading with mass properties, and the part description.

mod kinematics;
mod mesh;
mod part;
mod robot;

pub use kinematics::IkError;
pub use mesh::{MeshError, TriMeshData, load_mesh, weld_key};
pub use part::{CollisionShape, GraspFrame, PartError, PartModel, Symmetry};
pub use robot::{JointKind, RobotJoint, RobotModel, UrdfError};
