//! The part model: `part.yaml` (material, density, symmetry, grasp frames) and its mesh.

use super::material::{MaterialFile, PartMaterial};
use super::mesh::{MeshError, TriMeshData, load_mesh};
use crate::math::rot_from_rpy;
use nalgebra::{Isometry3, Translation3, Unit, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A part error names `part.yaml` or its mesh.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    /// `part.yaml` cannot be read.
    #[error("{path}: cannot read part description: {cause}")]
    Read {
        /// The path.
        path: PathBuf,
        /// The IO error.
        cause: std::io::Error,
    },
    /// `part.yaml` does not match the expected fields.
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The path.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Column.
        column: u64,
        /// Message.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The path.
        path: PathBuf,
        /// The key.
        key: String,
        /// Message.
        message: String,
    },
    /// The mesh cannot be loaded.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    name: String,
    mesh: PathBuf,
    /// The length unit of the mesh file's coordinates.
    #[serde(default)]
    units: MeshUnits,
    /// A uniform scale applied after the unit (default 1).
    #[serde(default = "one")]
    scale: f64,
    /// Where the part frame is in the mesh (default: the mesh's own origin).
    #[serde(default)]
    origin: Option<OriginFile>,
    material: MaterialFile,
    density: f64,
    /// Default: the material's.
    #[serde(default)]
    friction: Option<f64>,
    /// Default: found from the mesh (about the part frame's z, then x, then y axis).
    #[serde(default)]
    symmetry: Option<SymmetryFile>,
    /// Default: synthesised from the mesh for the scenario's gripper.
    #[serde(default)]
    grasp_frames: Vec<GraspFile>,
    #[serde(default)]
    collision: Vec<CollisionFile>,
}

/// The part frame in the mesh: `bottom_center` (the centre of the mesh's bounding box in x and
/// y, its lowest z: the point that rests on the tray floor, z up), or the frame's pose in the
/// mesh's coordinates (position in the mesh file's units, as the CAD tool shows it).
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum OriginFile {
    /// `origin: bottom_center`
    Named(String),
    /// `origin: {position: [x, y, z], rpy: [r, p, y]}`
    Pose {
        position: [f64; 3],
        #[serde(default)]
        rpy: [f64; 3],
    },
}

/// The one named origin.
const BOTTOM_CENTER: &str = "bottom_center";

impl OriginFile {
    /// What is wrong with it, for the `origin` key.
    fn check(&self) -> Result<(), (String, String)> {
        match self {
            Self::Named(n) if n != BOTTOM_CENTER => Err((
                "origin".into(),
                format!(
                    "unknown origin {n:?}: expected {BOTTOM_CENTER} or {{position: [x, y, z], \
                     rpy: [roll, pitch, yaw]}} (the part frame in the mesh, in its units)"
                ),
            )),
            Self::Pose { position, rpy } if position.iter().chain(rpy).any(|v| !v.is_finite()) => {
                Err(("origin".into(), "position and rpy must be finite".into()))
            }
            _ => Ok(()),
        }
    }

    /// The part frame's pose in the mesh frame (metres), for a mesh already in metres.
    fn mesh_from_part(&self, mesh: &TriMeshData, to_metres: f64) -> nalgebra::Isometry3<f64> {
        match self {
            Self::Named(_) => {
                let (lo, hi) = mesh.bounds();
                nalgebra::Isometry3::translation(
                    0.5 * (lo[0] + hi[0]),
                    0.5 * (lo[1] + hi[1]),
                    lo[2],
                )
            }
            Self::Pose { position: p, rpy } => nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(p[0] * to_metres, p[1] * to_metres, p[2] * to_metres),
                nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            ),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "shape", rename_all = "snake_case")]
enum CollisionFile {
    Cylinder {
        radius: f64,
        height: f64,
        center: [f64; 3],
        #[serde(default)]
        segments: u32,
    },
    Box {
        size: [f64; 3],
        center: [f64; 3],
    },
}
/// The length unit a CAD export writes its coordinates in.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MeshUnits {
    /// Metres (the default, and simrig's unit).
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres (most CAD exports).
    Mm,
    /// Inches.
    Inch,
}

impl MeshUnits {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Self::M => 1.0,
            Self::Cm => 0.01,
            Self::Mm => 0.001,
            Self::Inch => 0.0254,
        }
    }

    /// The unit in which a mesh `size` units across is a part that fits a gripper, if any.
    fn suggest(size: f64) -> Option<&'static str> {
        [(Self::Mm, "mm"), (Self::Inch, "inch"), (Self::Cm, "cm")]
            .into_iter()
            .find(|(u, _)| (0.002..=0.5).contains(&(size * u.metres())))
            .map(|(_, n)| n)
    }
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
enum SymmetryFile {
    None,
    Continuous { axis: [f64; 3] },
    Discrete { axis: [f64; 3], order: u32 },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GraspFile {
    name: String,
    position: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

/// The part's symmetry about an axis through its frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Symmetry {
    /// No symmetry.
    None,
    /// Invariant under any rotation about the axis (a turned part).
    Continuous {
        /// The axis in the part frame.
        axis: Unit<Vector3<f64>>,
    },
    /// Invariant under rotations by 2π/order about the axis.
    Discrete {
        /// The axis in the part frame.
        axis: Unit<Vector3<f64>>,
        /// The order of the symmetry (≥ 2).
        order: u32,
    },
}

/// A grasp: the tool centre point's pose in the part frame when the part is held.
#[derive(Debug, Clone)]
pub struct GraspFrame {
    /// Name.
    pub name: String,
    /// `part_from_tcp`.
    pub part_from_tcp: Isometry3<f64>,
    /// How good it is, for a grasp synthesised from the mesh (None: declared in `part.yaml`).
    pub quality: Option<super::grasps::GraspQuality>,
}

/// A collision primitive in the part frame (axis-aligned, cylinders along z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CollisionShape {
    /// A cylinder along the part's z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Height (m).
        height: f64,
        /// Centre in the part frame.
        center: [f64; 3],
        /// 0: an analytic cylinder; n ≥ 3: the convex hull of an n-gon prism.
        segments: u32,
    },
    /// A box.
    Box {
        /// Full size (m).
        size: [f64; 3],
        /// Centre in the part frame.
        center: [f64; 3],
    },
}

/// A loaded part.
#[derive(Debug, Clone)]
pub struct PartModel {
    /// Name.
    pub name: String,
    /// Mesh path.
    pub mesh_path: PathBuf,
    /// The mesh (part frame, metres).
    pub mesh: TriMeshData,
    /// Material name (e.g. `brass`).
    pub material: PartMaterial,
    /// Density in kg/m³.
    pub density: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Mass in kg, from the mesh volume and density.
    pub mass: f64,
    /// Symmetry.
    pub symmetry: Symmetry,
    /// Grasp frames: those `part.yaml` declares, else (once the world knows its gripper)
    /// those synthesised from the mesh, best first.
    pub grasps: Vec<GraspFrame>,
    /// Collision primitives; empty means the convex hull of the mesh. rapier's polyhedral
    /// contacts make a small turned part rock and creep on a flat floor, so round parts declare
    /// cylinders (mass properties always come from the mesh).
    pub collision: Vec<CollisionShape>,
}

/// The declared symmetry, checked against the mesh (a warning, once per process, mesh and
/// declaration, when they disagree), or the mesh's own when none is declared.
fn symmetry_of(mesh: &TriMeshData, path: &Path, declared: Option<Symmetry>) -> Symmetry {
    use super::symmetry::{agrees, detect_symmetry};
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static SEEN: OnceLock<Mutex<HashMap<String, Symmetry>>> = OnceLock::new();
    // Keyed on the mesh as loaded (after units and scale), not its path.
    let key = format!("{}|{declared:?}", mesh.content_hash());
    let seen = SEEN.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(s) = seen
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .get(&key)
    {
        return *s;
    }
    let origin = nalgebra::Point3::origin();
    let chosen = match declared {
        Some(d) => {
            let axis = match d {
                Symmetry::Continuous { axis } | Symmetry::Discrete { axis, .. } => axis,
                Symmetry::None => Vector3::z_axis(),
            };
            if let Some(found) = detect_symmetry(mesh, &origin, &axis)
                && !agrees(&d, &found)
            {
                let a = axis.into_inner();
                tracing::warn!(
                    "{}: symmetry: declared {} but the mesh is {} about [{:.2}, {:.2}, {:.2}]; the declared one is used",
                    path.display(),
                    describe(&d),
                    describe(&found),
                    a.x,
                    a.y,
                    a.z
                );
            }
            d
        }
        None => [Vector3::z_axis(), Vector3::x_axis(), Vector3::y_axis()]
            .iter()
            .filter_map(|axis| detect_symmetry(mesh, &origin, axis))
            .find(|s| *s != Symmetry::None)
            .unwrap_or(Symmetry::None),
    };
    seen.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .insert(key, chosen);
    chosen
}

/// A symmetry in the words of `part.yaml`.
fn describe(s: &Symmetry) -> String {
    match s {
        Symmetry::None => "without symmetry".into(),
        Symmetry::Continuous { .. } => "continuous (turned)".into(),
        Symmetry::Discrete { order, .. } => format!("{order}-fold"),
    }
}

/// The largest share of defective edges a part mesh may have (see
/// [`TriMeshData::defective_edge_fraction`]).
pub const MAX_DEFECTIVE_EDGES: f64 = 0.01;

/// The most segments a cylinder collision primitive may have.
pub const MAX_SEGMENTS: u32 = 256;

/// A part for a robot cell is between 1 mm and 2 m across; outside that the units are wrong.
fn check_part_size(mesh: &TriMeshData, units: MeshUnits, scale: f64) -> Result<(), String> {
    let (lo, hi) = mesh.bounds();
    let size = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    if size.is_finite() && (1e-3..=2.0).contains(&size) {
        return Ok(());
    }
    let as_given = units == MeshUnits::M && scale == 1.0;
    let hint = match MeshUnits::suggest(size / (units.metres() * scale)) {
        Some(u) if as_given => format!(": is the mesh in {u}? set `units: {u}`"),
        _ => ": expected a part 1 mm to 2 m across; check `units` and `scale`".into(),
    };
    let shown = if size.is_finite() && (1e-4..1e6).contains(&size) {
        format!("{size:.4}")
    } else {
        crate::scenario::units::fmt_num(size)
    };
    Err(format!("the part is {shown} m across{hint}"))
}

impl PartModel {
    /// The grasp that `frame: grasp` waypoints are relative to: the first of `grasps` (a part
    /// in a world has at least one).
    pub fn part_from_grasp(&self) -> Isometry3<f64> {
        self.grasps
            .first()
            .map(|g| g.part_from_tcp)
            .unwrap_or_else(Isometry3::identity)
    }
}

impl PartModel {
    /// Loads `part.yaml` and its mesh (relative to the yaml).
    pub fn load(path: &Path) -> Result<Self, PartError> {
        let text = crate::input::read_text_bounded(path, crate::input::cap::SETTINGS).map_err(
            |source| PartError::Read {
                path: path.to_path_buf(),
                cause: source,
            },
        )?;
        let f: PartFile = serde_saphyr::from_str(&text).map_err(|e| {
            let (line, column, message) = crate::scenario::yaml_error_parts(&e);
            PartError::Syntax {
                path: path.to_path_buf(),
                line,
                column,
                message,
            }
        })?;
        let invalid = |(key, message): (String, String)| PartError::Invalid {
            path: path.to_path_buf(),
            key,
            message,
        };
        let (material, friction) = physical(&f).map_err(invalid)?;
        let declared = declared_symmetry(f.symmetry.as_ref()).map_err(invalid)?;
        f.origin
            .as_ref()
            .map_or(Ok(()), OriginFile::check)
            .map_err(invalid)?;
        let grasps = grasp_frames(&f.grasp_frames).map_err(invalid)?;
        let collision = f
            .collision
            .iter()
            .enumerate()
            .map(|(i, c)| collision_shape(c).map_err(|m| (format!("collision[{i}]"), m)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(invalid)?;
        let mesh_path = path.parent().unwrap_or(Path::new(".")).join(&f.mesh);
        let mesh = part_mesh(&mesh_path, &f).map_err(|e| match e {
            MeshOrKey::Mesh(e) => e,
            MeshOrKey::Key(m) => invalid(("mesh".into(), format!("{}: {m}", mesh_path.display()))),
        })?;
        let symmetry = symmetry_of(&mesh, &mesh_path, declared);
        let props = mesh.mass_properties(f.density).ok_or_else(|| {
            invalid(("mesh".into(), format!("{}: the mesh is not a closed, outward-facing surface (its volume is not positive)", mesh_path.display())))
        })?;
        Ok(Self {
            name: f.name,
            mesh_path,
            mesh,
            material,
            density: f.density,
            friction,
            mass: props.mass,
            symmetry,
            grasps,
            collision,
        })
    }
}

/// A check that failed: the key and what was expected.
type KeyError = (String, String);

fn key_error(key: &str, message: String) -> KeyError {
    (key.into(), message)
}

/// The material (a preset or explicit) and the friction (the material's unless given), with
/// the density and scale checked.
fn physical(f: &PartFile) -> Result<(PartMaterial, f64), KeyError> {
    // Osmium, the densest element, is 22,590 kg/m³.
    if !(f.density > 0.0 && f.density <= 30_000.0) {
        return Err(key_error(
            "density",
            format!("{}: expected a density in (0, 30000] kg/m³", f.density),
        ));
    }
    let material = f.material.resolve().map_err(|m| key_error("material", m))?;
    let friction = f.friction.unwrap_or(material.friction);
    if !(0.0..=10.0).contains(&friction) {
        return Err(key_error(
            "friction",
            format!("{friction}: expected a friction coefficient in [0, 10]"),
        ));
    }
    if !(f.scale > 0.0 && f.scale <= 1e6) {
        return Err(key_error(
            "scale",
            format!("{}: expected a uniform scale in (0, 1e6]", f.scale),
        ));
    }
    Ok((material, friction))
}

/// The symmetry `part.yaml` declares (None: detect it from the mesh).
fn declared_symmetry(s: Option<&SymmetryFile>) -> Result<Option<Symmetry>, KeyError> {
    let unit_axis = |a: [f64; 3]| {
        let v = Vector3::from(a);
        if v.norm() > 1e-9 && v.iter().all(|c| c.is_finite()) {
            Ok(Unit::new_normalize(v))
        } else {
            Err(key_error(
                "symmetry.axis",
                "expected a non-zero axis".into(),
            ))
        }
    };
    Ok(match s {
        None => None,
        Some(SymmetryFile::None) => Some(Symmetry::None),
        Some(SymmetryFile::Continuous { axis }) => Some(Symmetry::Continuous {
            axis: unit_axis(*axis)?,
        }),
        Some(&SymmetryFile::Discrete { axis, order }) => {
            if order < 2 {
                return Err(key_error(
                    "symmetry.order",
                    format!("{order}: expected an order >= 2"),
                ));
            }
            Some(Symmetry::Discrete {
                axis: unit_axis(axis)?,
                order,
            })
        }
    })
}

/// The declared grasp frames, checked: finite, every tool z axis pointing down (none: the world
/// synthesises them for its gripper).
fn grasp_frames(frames: &[GraspFile]) -> Result<Vec<GraspFrame>, KeyError> {
    let mut grasps = Vec::with_capacity(frames.len());
    for (i, g) in frames.iter().enumerate() {
        if g.position
            .iter()
            .chain(&g.rpy)
            .any(|v| !v.is_finite() || v.abs() > 100.0)
        {
            return Err(key_error(
                &format!("grasp_frames[{i}]"),
                "expected finite position (m) and rpy (rad) within ±100".into(),
            ));
        }
        // The tool reaches every grasp from above (the hand, the waypoints and IK assume it).
        if (rot_from_rpy(g.rpy) * Vector3::z()).z > -(30f64.to_radians().cos()) {
            return Err(key_error(
                &format!("grasp_frames[{i}].rpy"),
                "the tool's z axis must point down (within 30°): simrig's grasps approach from above, e.g. rpy [3.14159, 0, 0]".into(),
            ));
        }
        grasps.push(GraspFrame {
            name: g.name.clone(),
            part_from_tcp: Isometry3::from_parts(
                Translation3::new(g.position[0], g.position[1], g.position[2]),
                rot_from_rpy(g.rpy),
            ),
            quality: None,
        });
    }
    Ok(grasps)
}

/// One collision primitive, checked.
fn collision_shape(c: &CollisionFile) -> Result<CollisionShape, String> {
    let shape = match *c {
        CollisionFile::Cylinder {
            radius,
            height,
            center,
            segments,
        } => {
            if !(radius > 0.0 && height > 0.0 && radius.is_finite() && height.is_finite()) {
                return Err(format!(
                    "cylinder radius {radius}, height {height}: expected both > 0"
                ));
            }
            if segments == 1 || segments == 2 || segments > MAX_SEGMENTS {
                return Err(format!(
                    "segments {segments}: expected 0 (analytic) or 3 to {MAX_SEGMENTS}"
                ));
            }
            CollisionShape::Cylinder {
                radius,
                height,
                center,
                segments,
            }
        }
        CollisionFile::Box { size, center } => {
            if !size.iter().all(|v| *v > 0.0 && v.is_finite()) {
                return Err(format!("box size {size:?}: expected three sizes > 0"));
            }
            CollisionShape::Box { size, center }
        }
    };
    if let CollisionShape::Cylinder { center, .. } | CollisionShape::Box { center, .. } = shape
        && !center.iter().all(|v| v.is_finite())
    {
        return Err("center: expected finite coordinates".into());
    }
    Ok(shape)
}

/// Why the part's mesh cannot be used: the mesh file, or a check on the `mesh` key.
enum MeshOrKey {
    Mesh(PartError),
    Key(String),
}

/// The part's mesh in metres, its size and closedness checked.
fn part_mesh(mesh_path: &Path, f: &PartFile) -> Result<TriMeshData, MeshOrKey> {
    let mut mesh = load_mesh(mesh_path).map_err(|e| MeshOrKey::Mesh(e.into()))?;
    let to_metres = f.units.metres() * f.scale;
    for v in &mut mesh.vertices {
        v.coords *= to_metres;
    }
    if let Some(origin) = &f.origin {
        let part_from_mesh = origin.mesh_from_part(&mesh, to_metres).inverse();
        for v in &mut mesh.vertices {
            *v = part_from_mesh * *v;
        }
    }
    check_part_size(&mesh, f.units, f.scale).map_err(MeshOrKey::Key)?;
    // A few defective edges (T-junctions, doubled faces: common in public and CAD meshes)
    // barely change the volume the mass comes from: a warning. An open shell is an error.
    let defective = mesh.defective_edge_fraction();
    if defective > MAX_DEFECTIVE_EDGES {
        return Err(MeshOrKey::Key(format!(
            "the mesh is not a closed, outward-facing surface ({:.1} % of its edges are \
             open, flipped or shared by more than two triangles): the physics needs its \
             volume and the renderer its outside; repair it (e.g. make it watertight in \
             the CAD export)",
            100.0 * defective
        )));
    }
    if defective > 0.0 && first_time(&mesh) {
        tracing::warn!(
            "{}: {:.2} % of the mesh's edges are open or shared by more than two triangles: \
             its mass and inertia are approximate",
            mesh_path.display(),
            100.0 * defective
        );
    }
    Ok(mesh)
}

/// Whether this mesh (as loaded) is seen for the first time in this process: its warnings are
/// given once, not once per trial.
fn first_time(mesh: &TriMeshData) -> bool {
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static SEEN: OnceLock<Mutex<HashSet<String>>> = OnceLock::new();
    let seen = SEEN.get_or_init(|| Mutex::new(HashSet::new()));
    seen.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .insert(mesh.content_hash())
}
