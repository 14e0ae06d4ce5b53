//! Robot and part models shared by the world (and later the camera): URDF checking and an
//! independent kinematic model, mesh loading with mass properties, and the part description.

pub mod grasps;
mod kinematics;
pub mod material;
mod mesh;
pub mod packages;
mod part;
pub mod ply;
mod robot;
pub mod symmetry;
mod tool;
mod urdf_text;

pub use kinematics::IkError;
pub use material::PartMaterial;
pub use mesh::{MeshError, TriMeshData, load_mesh, weld_key};
pub use part::{
    CollisionShape, GraspFrame, MAX_DEFECTIVE_EDGES, MeshUnits, PartError, PartModel, Symmetry,
};
pub use robot::{JointKind, Mimic, RobotJoint, RobotModel, UrdfError};
pub use tool::ToolMount;
