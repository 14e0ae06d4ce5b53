//! A URDF robot, checked before anything is built from it, with an independent kinematic model
//! (joint origins and axes from the URDF, f64) that the world's rapier multibody is tested against
//! and that model-based gravity compensation uses.

use super::mesh::{MeshError, load_mesh};
use super::packages::PackagePath;
use super::tool::{ToolMount, mount_tool};
use super::urdf_text::read_urdf;
use crate::math::rot_from_rpy;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// A URDF error names the file and the link, joint or mesh that is wrong.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file cannot be read.
    #[error("{path}: cannot read URDF: {cause}")]
    Read {
        /// The URDF path.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// The XML is not a URDF robot.
    #[error("{path}: not a valid URDF: {message}")]
    Parse {
        /// The URDF path.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The robot's structure or values are wrong.
    #[error("{path}: {element}: {message}")]
    Invalid {
        /// The URDF path.
        path: PathBuf,
        /// `link "name"` or `joint "name"`.
        element: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A referenced mesh cannot be loaded.
    #[error("{path}: {element}: {cause}")]
    Mesh {
        /// The URDF path.
        path: PathBuf,
        /// The link that references the mesh.
        element: String,
        /// The mesh error.
        cause: MeshError,
    },
}

impl UrdfError {
    /// The file the error is in.
    pub fn path(&self) -> &Path {
        match self {
            Self::Read { path, .. }
            | Self::Parse { path, .. }
            | Self::Invalid { path, .. }
            | Self::Mesh { path, .. } => path,
        }
    }
}

/// The kind of a URDF joint simrig supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid.
    Fixed,
    /// Rotation about the axis, with limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis, with limits.
    Prismatic,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_movable(self) -> bool {
        self != JointKind::Fixed
    }
}

/// One joint of the model.
#[derive(Debug, Clone)]
pub struct RobotJoint {
    /// Joint name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// `parent_from_joint` at q = 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower and upper limit (rad or m); ±∞ for continuous joints.
    pub limits: [f64; 2],
    /// Effort limit (N·m or N).
    pub effort: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Viscous damping from `<dynamics damping>` (0 if absent).
    pub damping: f64,
    /// `<mimic>`: this joint follows another one.
    pub mimic: Option<Mimic>,
}

/// A `<mimic>` coupling: `q = multiplier · q_leader + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// The joint followed (index into the model's joints; never itself a follower).
    pub leader: usize,
    /// Multiplier (URDF default 1).
    pub multiplier: f64,
    /// Offset in rad or m (URDF default 0).
    pub offset: f64,
}

/// Inertial data of one link.
#[derive(Debug, Clone, Copy)]
pub struct LinkInertial {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the link frame.
    pub com: Point3<f64>,
}

/// A checked URDF robot.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The URDF path.
    pub path: PathBuf,
    /// The mounted tool's URDF path, if a tool description was mounted on the arm's.
    pub tool_path: Option<PathBuf>,
    /// The parsed URDF (with the tool's links and joints, if one is mounted), with mesh file
    /// names resolved to absolute paths.
    pub urdf: urdf_rs::Robot,
    /// Link names, in URDF order.
    pub links: Vec<String>,
    /// Link inertials, in URDF order.
    pub inertials: Vec<LinkInertial>,
    /// Joints, in URDF order.
    pub joints: Vec<RobotJoint>,
    /// The root link.
    pub root: usize,
    /// For each link, the joint whose child it is (`None` for the root).
    pub parent_joint: Vec<Option<usize>>,
}

impl RobotModel {
    /// Reads and checks a URDF: every joint names existing links, the links form one tree,
    /// masses and inertias are physical, limits are ordered, and every mesh loads.
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        Self::load_with_tool(path, None)
    }

    /// [`RobotModel::load`] of an arm with a tool description mounted on one of its links
    /// (both files as their packages ship them); the tool is checked on its own first, so its
    /// errors name its file.
    pub fn load_with_tool(path: &Path, tool: Option<&ToolMount>) -> Result<Self, UrdfError> {
        let mut urdf = read_urdf(path)?;
        if let Some(tool) = tool {
            let mut tool_urdf = read_urdf(&tool.urdf)?;
            let tool_root = check_structure(&tool.urdf, &tool_urdf)?.root;
            let dir = tool.urdf.parent().unwrap_or(Path::new("."));
            let packages = PackagePath::from_env();
            for_each_mesh(&mut tool_urdf, |_, filename| {
                *filename = resolve_mesh_path(&packages, dir, filename)
                    .to_string_lossy()
                    .into_owned();
                Ok(())
            })?;
            let root_name = tool_urdf.links[tool_root].name.clone();
            mount_tool(path, &mut urdf, tool_urdf, &root_name, tool)?;
        }
        let s = check_structure(path, &urdf)?;
        // Resolve and load every mesh now: rapier3d-urdf skips meshes it cannot load silently.
        resolve_meshes(path, &mut urdf)?;
        Ok(Self {
            path: path.to_path_buf(),
            tool_path: tool.map(|t| t.urdf.clone()),
            links: urdf.links.iter().map(|l| l.name.clone()).collect(),
            urdf,
            inertials: s.inertials,
            joints: s.joints,
            root: s.root,
            parent_joint: s.parent_joint,
        })
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l == name)
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joints from the root down to `link`, root first.
    pub fn chain_to(&self, link: usize) -> Vec<usize> {
        let mut chain = Vec::new();
        let mut cur = link;
        while let Some(j) = self.parent_joint[cur] {
            chain.push(j);
            cur = self.joints[j].parent;
        }
        chain.reverse();
        chain
    }

    /// `parent_from_child` of joint `j` at position `q`.
    pub fn joint_transform(&self, j: usize, q: f64) -> Isometry3<f64> {
        let joint = &self.joints[j];
        let motion = match joint.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&joint.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(joint.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        };
        joint.origin * motion
    }

    /// Sets every `<mimic>` joint's entry from its leader's (`q_by_joint` by joint index).
    pub fn apply_mimics(&self, q_by_joint: &mut [f64]) {
        for (j, joint) in self.joints.iter().enumerate() {
            if let Some(m) = joint.mimic
                && let Some(&lead) = q_by_joint.get(m.leader)
                && j < q_by_joint.len()
            {
                q_by_joint[j] = m.multiplier * lead + m.offset;
            }
        }
    }

    /// Forward kinematics: `root_from_link` for every link, with joint positions by joint index
    /// (entries of fixed joints are ignored; `<mimic>` joints follow their leader's entry).
    pub fn forward_kinematics(&self, q_by_joint: &[f64]) -> Vec<Isometry3<f64>> {
        let mut q_by_joint = q_by_joint.to_vec();
        q_by_joint.resize(self.joints.len(), 0.0);
        self.apply_mimics(&mut q_by_joint);
        let mut poses: Vec<Option<Isometry3<f64>>> = vec![None; self.links.len()];
        poses[self.root] = Some(Isometry3::identity());
        // Links are visited parent-first by walking each one's chain.
        for l in 0..self.links.len() {
            if poses[l].is_some() {
                continue;
            }
            let chain = self.chain_to(l);
            let mut pose = Isometry3::identity();
            for &j in &chain {
                pose *= self.joint_transform(j, q_by_joint.get(j).copied().unwrap_or(0.0));
                poses[self.joints[j].child] = Some(pose);
            }
        }
        poses
            .into_iter()
            .map(|p| p.unwrap_or_else(Isometry3::identity))
            .collect()
    }
}

/// What [`check_structure`] derives from a URDF.
struct Structure {
    inertials: Vec<LinkInertial>,
    joints: Vec<RobotJoint>,
    root: usize,
    parent_joint: Vec<Option<usize>>,
}

/// Checks a URDF's structure (meshes aside): unique names, joints between existing links, one
/// tree, physical inertias, ordered limits, mimics of actuated joints.
fn check_structure(path: &Path, urdf: &urdf_rs::Robot) -> Result<Structure, UrdfError> {
    let invalid = |element: String, message: String| UrdfError::Invalid {
        path: path.to_path_buf(),
        element,
        message,
    };
    if urdf.links.is_empty() {
        return Err(invalid("robot".into(), "no <link> elements".into()));
    }
    let mut index = HashMap::new();
    for (i, l) in urdf.links.iter().enumerate() {
        if index.insert(l.name.clone(), i).is_some() {
            return Err(invalid(
                format!("link {:?}", l.name),
                "defined twice".into(),
            ));
        }
    }
    let inertials = urdf
        .links
        .iter()
        .map(|l| link_inertial(l).map_err(|m| invalid(format!("link {:?}", l.name), m)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut joints = Vec::with_capacity(urdf.joints.len());
    let mut parent_joint: Vec<Option<usize>> = vec![None; urdf.links.len()];
    let mut joint_names = HashSet::new();
    for (ji, j) in urdf.joints.iter().enumerate() {
        let el = format!("joint {:?}", j.name);
        if !joint_names.insert(j.name.clone()) {
            return Err(invalid(el, "defined twice".into()));
        }
        let joint = robot_joint(j, &index).map_err(|m| invalid(el.clone(), m))?;
        if let Some(other) = parent_joint[joint.child] {
            return Err(invalid(
                el,
                format!(
                    "link {:?} already has parent joint {:?}: a URDF must be a tree",
                    j.child.link, urdf.joints[other].name
                ),
            ));
        }
        parent_joint[joint.child] = Some(ji);
        joints.push(joint);
    }
    let root = tree_root(urdf, &joints, &parent_joint).map_err(|(el, m)| invalid(el, m))?;
    resolve_mimics(urdf, &mut joints).map_err(|(el, m)| invalid(el, m))?;
    Ok(Structure {
        inertials,
        joints,
        root,
        parent_joint,
    })
}

/// A link's mass and centre of mass, after checking that its inertia is a physical body's.
fn link_inertial(l: &urdf_rs::Link) -> Result<LinkInertial, String> {
    let m = l.inertial.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(format!("mass {m}: expected a finite mass >= 0 kg"));
    }
    let i = &l.inertial.inertia;
    let diag = [i.ixx, i.iyy, i.izz];
    if [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz]
        .iter()
        .any(|v| !v.is_finite())
        || diag.iter().any(|&d| d < 0.0)
    {
        return Err("inertia: expected finite values with ixx, iyy, izz >= 0".into());
    }
    if m > 0.0 && diag.iter().all(|&d| d == 0.0) {
        return Err(format!(
            "mass {m} kg with a zero inertia tensor: expected ixx, iyy, izz > 0"
        ));
    }
    // Triangle inequality of principal moments (checked on the diagonal, as URDF tools do).
    if m > 0.0
        && (diag[0] + diag[1] < diag[2] * (1.0 - 1e-6)
            || diag[0] + diag[2] < diag[1] * (1.0 - 1e-6)
            || diag[1] + diag[2] < diag[0] * (1.0 - 1e-6))
    {
        return Err(
            "inertia violates the triangle inequality (ixx + iyy >= izz …): not a physical body"
                .into(),
        );
    }
    let o = &l.inertial.origin.xyz.0;
    Ok(LinkInertial {
        mass: m,
        com: Point3::new(o[0], o[1], o[2]),
    })
}

/// A joint with its links looked up and its type, axis, limits and origin checked.
fn robot_joint(j: &urdf_rs::Joint, index: &HashMap<String, usize>) -> Result<RobotJoint, String> {
    let link = |name: &str, role: &str| {
        index
            .get(name)
            .copied()
            .ok_or_else(|| format!("{role} link {name:?} does not exist"))
    };
    let parent = link(&j.parent.link, "parent")?;
    let child = link(&j.child.link, "child")?;
    if parent == child {
        return Err(format!("link {:?} is its own parent", j.parent.link));
    }
    let kind = match &j.joint_type {
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        other => {
            return Err(format!(
                "type {other:?} is not supported: expected fixed, revolute, continuous or prismatic"
            ));
        }
    };
    let a = Vector3::from(j.axis.xyz.0);
    if kind.is_movable() && !(a.norm() > 1e-9 && a.iter().all(|v| v.is_finite())) {
        return Err("axis: expected a non-zero finite vector".into());
    }
    let limits = match kind {
        JointKind::Continuous => [f64::NEG_INFINITY, f64::INFINITY],
        _ => [j.limit.lower, j.limit.upper],
    };
    if matches!(kind, JointKind::Revolute | JointKind::Prismatic) && !(limits[0] <= limits[1]) {
        return Err(format!(
            "limit lower {} > upper {}: expected lower <= upper",
            limits[0], limits[1]
        ));
    }
    if kind.is_movable() && !(j.limit.effort >= 0.0 && j.limit.effort.is_finite()) {
        return Err(format!(
            "limit effort {}: expected a finite effort >= 0",
            j.limit.effort
        ));
    }
    let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
    if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
        return Err("origin: expected finite xyz and rpy".into());
    }
    Ok(RobotJoint {
        name: j.name.clone(),
        kind,
        parent,
        child,
        origin: Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rot_from_rpy(rpy)),
        axis: Unit::new_normalize(if a.norm() > 1e-9 { a } else { Vector3::x() }),
        limits,
        effort: j.limit.effort,
        velocity: j.limit.velocity,
        damping: j.dynamics.as_ref().map(|d| d.damping).unwrap_or(0.0),
        mimic: None,
    })
}

/// Links each `<mimic>` to its leader; Err (element, message) for an unknown or fixed leader, or
/// a chain of mimics (the leader must be an actuated joint).
fn resolve_mimics(
    urdf: &urdf_rs::Robot,
    joints: &mut [RobotJoint],
) -> Result<(), (String, String)> {
    let index: HashMap<&str, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();
    let mut mimics = Vec::new();
    for (i, j) in urdf.joints.iter().enumerate() {
        let Some(m) = &j.mimic else { continue };
        let el = format!("joint {:?}", j.name);
        let leader = *index.get(m.joint.as_str()).ok_or_else(|| {
            (
                el.clone(),
                format!("mimic joint {:?} does not exist", m.joint),
            )
        })?;
        let (multiplier, offset) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
        if !(multiplier.is_finite() && offset.is_finite()) {
            return Err((el, "mimic: expected finite multiplier and offset".into()));
        }
        if leader == i || !joints[leader].kind.is_movable() || !joints[i].kind.is_movable() {
            return Err((
                el,
                format!(
                    "mimic joint {:?}: expected a movable joint other than itself, mimicked by a movable joint",
                    m.joint
                ),
            ));
        }
        mimics.push((
            i,
            Mimic {
                leader,
                multiplier,
                offset,
            },
        ));
    }
    for &(i, m) in &mimics {
        if mimics.iter().any(|&(f, _)| f == m.leader) {
            return Err((
                format!("joint {:?}", joints[i].name),
                format!(
                    "mimics {:?}, which mimics another joint: expected the actuated joint",
                    joints[m.leader].name
                ),
            ));
        }
        joints[i].mimic = Some(m);
    }
    Ok(())
}

/// The one root link of the tree; Err: (element, message) for a cycle or a forest.
fn tree_root(
    urdf: &urdf_rs::Robot,
    joints: &[RobotJoint],
    parent_joint: &[Option<usize>],
) -> Result<usize, (String, String)> {
    let roots: Vec<usize> = (0..urdf.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err((
                "robot".into(),
                "every link has a parent: the joints form a cycle".into(),
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&i| urdf.links[i].name.as_str()).collect();
            return Err((
                "robot".into(),
                format!(
                    "{} root links {names:?}: expected one tree (a cycle or a disconnected link)",
                    many.len()
                ),
            ));
        }
    };
    // With one root and one parent per link, a cycle leaves links unreachable from the root.
    for l in 0..urdf.links.len() {
        let (mut seen, mut cur) = (0, l);
        while let Some(j) = parent_joint[cur] {
            cur = joints[j].parent;
            seen += 1;
            if seen > urdf.links.len() {
                return Err((
                    format!("link {:?}", urdf.links[l].name),
                    "lies on a kinematic cycle".into(),
                ));
            }
        }
    }
    Ok(root)
}

/// Resolves every mesh file name (relative or `package://`) and loads it once, so that a
/// missing or broken mesh is an error here and not a link without a shape later.
fn resolve_meshes(path: &Path, urdf: &mut urdf_rs::Robot) -> Result<(), UrdfError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let packages = PackagePath::from_env();
    for_each_mesh(urdf, |link, filename| {
        let resolved = resolve_mesh_path(&packages, dir, filename);
        load_mesh(&resolved).map_err(|source| UrdfError::Mesh {
            path: path.to_path_buf(),
            element: format!("link {link:?}"),
            cause: source,
        })?;
        *filename = resolved.to_string_lossy().into_owned();
        Ok(())
    })
}

/// Calls `f(link name, mesh file name)` for every visual and collision mesh.
fn for_each_mesh(
    urdf: &mut urdf_rs::Robot,
    mut f: impl FnMut(&str, &mut String) -> Result<(), UrdfError>,
) -> Result<(), UrdfError> {
    for link in &mut urdf.links {
        let geoms = link
            .visual
            .iter_mut()
            .map(|v| &mut v.geometry)
            .chain(link.collision.iter_mut().map(|c| &mut c.geometry));
        for g in geoms {
            if let urdf_rs::Geometry::Mesh { filename, .. } = g {
                f(&link.name, filename)?;
            }
        }
    }
    Ok(())
}

/// Resolves a URDF mesh reference: `package://pkg/rest` in a folder named `pkg` among the URDF's
/// ancestors (the URDF's own package), else through the package search path, else `rest`
/// relative to the URDF; `file://` is stripped; anything else is relative to the URDF's folder.
fn resolve_mesh_path(packages: &PackagePath, urdf_dir: &Path, filename: &str) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
        let mut dir = Some(urdf_dir);
        while let Some(d) = dir {
            if d.file_name().and_then(|n| n.to_str()) == Some(pkg) {
                return d.join(tail);
            }
            let candidate = d.join(pkg).join(tail);
            if candidate.is_file() {
                return candidate;
            }
            dir = d.parent();
        }
        if let Some(found) = packages.find(pkg) {
            return found.join(tail);
        }
        return urdf_dir.join(tail);
    }
    let f = filename.strip_prefix("file://").unwrap_or(filename);
    urdf_dir.join(f)
}
