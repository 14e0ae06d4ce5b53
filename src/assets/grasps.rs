//! Grasps from the mesh: antipodal top-down grasps for a parallel-jaw gripper, synthesised when
//! `part.yaml` declares no `grasp_frames`.
//!
//! A candidate is a tool pose pointing down (z) with the jaws closing along its y axis, at a
//! yaw, a height and a sideways offset from the centre of mass. Each finger pad is swept in from
//! outside along the closing axis as a grid of rays over the pad's face; the first surface each
//! ray meets is where that part of the pad would touch, and the pad stops at the outermost one
//! (its contact patch). A candidate is kept when:
//! - both pads touch along two rows of rays or more (a line or a face, not a corner);
//! - the part fits the open jaws with clearance and is wider than the closed ones;
//! - every contact normal lies inside the friction cone about the closing axis, and each pad
//!   meets a face turned towards it (within 5°), not only an edge or a corner;
//! - the finger tips stay above the surface the part rests on, and the palm above its top; for
//!   3 mm below the tips the part reaches out no further than where the pads touch it (a
//!   finger must not land on a flange or a base plate);
//! - the centre of mass lies within half the contact's height of the tool point, across the
//!   jaws and along them (further, and the part turns in the fingers as it rises).
//!
//! Kept grasps are ranked by friction margin, contact patch, the centre of mass's two levers and
//! whether the contact reaches down to the centre of mass's height (pads pressing above it tip
//! the part over as they push it); thinned (one per place and yaw) and reduced by the part's
//! symmetry about z. Clearance from the support surface is a bound, not a score.

use super::mesh::TriMeshData;
use super::part::Symmetry;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::query::{Ray, RayCast};
use rapier3d::parry::shape::TriMesh;
use serde::Serialize;
use std::f64::consts::PI;

/// A parallel-jaw gripper seen from its tool centre point (TCP): the tool's z axis points from
/// the palm towards the finger tips, the fingers close along its y axis. Lengths in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GripperGeometry {
    /// The distance between the pads when closed and when open.
    pub opening_m: [f64; 2],
    /// The pads' extent along the tool's x axis (across the jaws).
    pub pad_x_m: [f64; 2],
    /// The pads' extent along the tool's z axis: from the palm side to the tips.
    pub pad_z_m: [f64; 2],
    /// Where the palm's face towards the part is, along the tool's z axis (negative: above
    /// the TCP).
    pub palm_z_m: f64,
}

/// How good a synthesised grasp is, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspQuality {
    /// The overall score in [0, 1] the grasps are ranked by.
    pub score: f64,
    /// The part's width between the pads (m).
    pub width_m: f64,
    /// The worst angle between a contact normal and the closing axis (rad); the friction cone's
    /// half angle is atan(μ).
    pub worst_normal_angle_rad: f64,
    /// The smaller of the two pads' contact patches, as a fraction of the pad's rays.
    pub contact_fraction: f64,
    /// The centre of mass's distance from the jaws' axis, across the jaws (m): gravity's lever.
    pub com_lever_m: f64,
    /// The finger tips' height above the surface the part rests on (m).
    pub tip_clearance_m: f64,
    /// The palm's height above the part's top (m).
    pub palm_clearance_m: f64,
    /// The centre of each pad's contact patch, in the part frame (+y finger first).
    pub contacts: [[f64; 3]; 2],
}

/// A synthesised grasp: the TCP in the part frame, and its quality.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthesisedGrasp {
    /// `part_from_tcp`.
    pub part_from_tcp: Isometry3<f64>,
    /// Its quality.
    pub quality: GraspQuality,
}

/// Each open finger stays this far from the part as it comes down (m).
pub const OPEN_CLEARANCE_M: f64 = 0.002;
/// The finger tips stay this far above the surface the part rests on (m): the motion check
/// keeps every link [`crate::world::SWEEP_FLOOR_MARGIN_M`] (2 mm) from the tray floor, a
/// skill's plan dips up to about 2 mm below its taught grasp as it arrives, and a finger
/// closing within 5 mm of the floor squeezes the M12 nut out instead of lifting it.
pub const TIP_CLEARANCE_M: f64 = 0.006;
/// The palm stays this far above the part's top (m).
pub const PALM_CLEARANCE_M: f64 = 0.003;
/// The part must be this much wider than the closed jaws, so they squeeze it (m).
const SQUEEZE_M: f64 = 0.001;
/// A ray hit within this of a pad's outermost one is part of its contact patch (m).
const PATCH_TOLERANCE_M: f64 = 0.0003;
/// Rays across each pad (x) and along it (z).
const PAD_RAYS: (usize, usize) = (5, 13);
/// How far below the finger tips the part must not reach out past the pads (m): the skill's
/// plan dips about 2 mm as it arrives, and the fingers must not land on the part.
const BELOW_TIP_M: f64 = 0.003;
const BELOW_TIP_ROWS: usize = 2;
/// A pad must touch along at least this many rows of rays (a line or a face, not an edge).
const MIN_CONTACT_ROWS: usize = 2;
/// Each pad must meet a face whose normal is within this of its own (rad): a turned part's
/// facets are, a hexagon's flats are when the jaws are square to them.
const PAD_ALIGNMENT: f64 = 5.0 * PI / 180.0;
/// The centre of mass may lie at most this fraction of the contact's height off the tool
/// point, across the jaws or along them: further, and gravity turns the part in the fingers as
/// it is lifted (the pads' friction and normal forces act over the contact's height).
const MAX_LEVER_RATIO: f64 = 0.5;
/// Candidate steps: height and sideways offset (m), yaw (rad).
const STEP_M: f64 = 0.002;
const YAW_STEP: f64 = PI / 12.0;
/// At most this many grasps are kept.
pub const MAX_GRASPS: usize = 12;
/// Two grasps closer than this in position and yaw are the same grasp (m, rad).
const SAME_POSITION_M: f64 = 0.003;
const SAME_YAW: f64 = 10.0 * PI / 180.0;

/// The part as the synthesis sees it.
struct Part {
    surface: TriMesh,
    com: Point3<f64>,
    z_range: [f64; 2],
    /// How far out along the closing axis the rays start: beyond the part and the open jaws.
    reach: f64,
    /// The friction cone's half angle.
    cone: f64,
}

/// The grasps for `gripper` on a part (`mesh` in its frame, resting on its lowest point, centre
/// of mass `com`, friction coefficient `friction`), best first; empty when none holds.
pub fn synthesise_grasps(
    mesh: &TriMeshData,
    com: &Point3<f64>,
    symmetry: &Symmetry,
    friction: f64,
    gripper: &GripperGeometry,
) -> Vec<SynthesisedGrasp> {
    let vertices: Vec<rapier3d::math::Vector> = (mesh.vertices.iter())
        .map(|v| rapier3d::math::Vector::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    let Ok(surface) = TriMesh::new(vertices, mesh.triangles.clone()) else {
        return Vec::new();
    };
    let z = |f: fn(f64, f64) -> f64, init: f64| mesh.vertices.iter().map(|v| v.z).fold(init, f);
    let part = Part {
        surface,
        com: *com,
        z_range: [z(f64::min, f64::INFINITY), z(f64::max, f64::NEG_INFINITY)],
        reach: mesh.diameter() + gripper.opening_m[1],
        cone: friction.max(0.0).atan(),
    };
    let period = yaw_period(symmetry);
    let mut found = Vec::new();
    let lateral = (0.5 * mesh.diameter() / STEP_M).ceil() as i64;
    let (h_lo, h_hi) = (
        // A micrometre up, so the lowest candidate is not lost to rounding.
        part.z_range[0] + TIP_CLEARANCE_M + gripper.pad_z_m[1] + 1e-6,
        part.z_range[1] + gripper.pad_z_m[1],
    );
    let yaws = (period / YAW_STEP).round().max(1.0) as usize;
    for k in 0..yaws {
        let yaw = k as f64 * period / yaws as f64;
        let mut h = h_lo;
        while h <= h_hi {
            for u in -lateral..=lateral {
                found.extend(candidate(&part, gripper, yaw, u as f64 * STEP_M, h));
            }
            h += STEP_M;
        }
    }
    found.sort_by(|a, b| b.quality.score.total_cmp(&a.quality.score));
    thin(found, period)
}

/// The yaws a grasp repeats after: π for two parallel jaws, less for a part symmetric about z
/// (0 for a turned part: one yaw stands for all).
fn yaw_period(symmetry: &Symmetry) -> f64 {
    let about_z = |a: &nalgebra::Unit<Vector3<f64>>| a.z.abs() > 0.999;
    match symmetry {
        Symmetry::Continuous { axis } if about_z(axis) => 0.0,
        // Turns by 2π/n and by π generate turns by their greatest common divisor.
        Symmetry::Discrete { axis, order } if about_z(axis) => match order % 2 {
            0 => 2.0 * PI / *order as f64,
            _ => PI / *order as f64,
        },
        _ => PI,
    }
}

/// One pad swept in along the closing axis: the outermost surface coordinate along `side`
/// (the signed axis it closes from), the patch's rays' normals and hit points.
struct PadContact {
    extreme: f64,
    normals: Vec<Vector3<f64>>,
    points: Vec<Point3<f64>>,
    /// The rows (along the pad, palm to tip) that touch.
    rows: usize,
    rays: usize,
}

/// The grasp at `yaw`, sideways offset `u` and height `h`, if it holds.
fn candidate(
    part: &Part,
    g: &GripperGeometry,
    yaw: f64,
    u: f64,
    h: f64,
) -> Option<SynthesisedGrasp> {
    let rotation = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
        * UnitQuaternion::from_euler_angles(PI, 0.0, 0.0);
    let (ax, ay, az) = (
        rotation * Vector3::x(),
        rotation * Vector3::y(),
        rotation * Vector3::z(),
    );
    let line = Point3::new(part.com.x, part.com.y, h) + u * ax;
    let plus = pad_contact(part, g, &line, (&ax, &ay, &az))?;
    let minus = pad_contact(part, g, &line, (&ax, &(-ay), &az))?;
    let width = plus.extreme + minus.extreme;
    if plus.rows.min(minus.rows) < MIN_CONTACT_ROWS {
        return None;
    }
    if width > g.opening_m[1] - 2.0 * OPEN_CLEARANCE_M || width < g.opening_m[0] + SQUEEZE_M {
        return None;
    }
    let worst = antipodal(part, &plus, &minus, &ay)?;
    let tcp = line + 0.5 * (plus.extreme - minus.extreme) * ay;
    let tip_clearance = tcp.z - g.pad_z_m[1] - part.z_range[0];
    let palm_clearance = tcp.z - g.palm_z_m - part.z_range[1];
    if tip_clearance < TIP_CLEARANCE_M || palm_clearance < PALM_CLEARANCE_M {
        return None;
    }
    let contact = (plus.normals.len().min(minus.normals.len()) as f64) / plus.rays as f64;
    // Gravity turns the part about the jaws' axis with the centre of mass's offset across the
    // jaws (held by the pads' friction alone), and tips it towards a jaw with its offset along
    // them (held by the pads' normal forces over the contact's height).
    let (lever, tilt) = (
        (part.com - tcp).dot(&ax).abs(),
        (part.com - tcp).dot(&ay).abs(),
    );
    let height = contact_height(&plus, &minus, g);
    let most = MAX_LEVER_RATIO * height;
    if lever > most || tilt > most {
        return None;
    }
    // Pads that press above the centre of mass tip the part over as they push it; pads level
    // with it do not.
    let (lo, hi) = contact_span(&plus, &minus);
    let below = (lo - part.com.z).max(0.0) + (part.com.z - hi).max(0.0);
    let score = 0.3 * (1.0 - worst / part.cone.max(1e-6))
        + 0.3 * contact
        + 0.2 * (1.0 - lever / most)
        + 0.1 * (1.0 - tilt / most)
        + 0.1 * (1.0 - below / (part.z_range[1] - part.z_range[0]).max(1e-6)).max(0.0);
    Some(SynthesisedGrasp {
        part_from_tcp: Isometry3::from_parts(Translation3::from(tcp.coords), rotation),
        quality: GraspQuality {
            score,
            width_m: width,
            worst_normal_angle_rad: worst,
            contact_fraction: contact,
            com_lever_m: lever,
            tip_clearance_m: tip_clearance,
            palm_clearance_m: palm_clearance,
            contacts: [plus, minus].map(|p| centre(&p.points).into()),
        },
    })
}

/// The worst angle between the closing axis `ay` and a contact normal or the line between the
/// patches' centres (the force the pads squeeze with runs along it); None when it is outside
/// the friction cone, or a pad does not rest on a face turned towards it (a corner or an edge
/// against a flat pad spins the part as the jaws close).
fn antipodal(part: &Part, plus: &PadContact, minus: &PadContact, ay: &Vector3<f64>) -> Option<f64> {
    let between = centre(&plus.points) - centre(&minus.points);
    let worst = (plus.normals.iter().map(|n| n.dot(ay)))
        .chain(minus.normals.iter().map(|n| -n.dot(ay)))
        .chain(between.try_normalize(1e-9).map(|b| b.dot(ay)))
        .fold(1.0f64, f64::min)
        .clamp(-1.0, 1.0)
        .acos();
    let facing = |normals: &[Vector3<f64>], axis: Vector3<f64>| {
        normals.iter().any(|n| n.dot(&axis) >= PAD_ALIGNMENT.cos())
    };
    (worst <= part.cone && facing(&plus.normals, *ay) && facing(&minus.normals, -ay))
        .then_some(worst)
}

/// The centre of a contact patch.
fn centre(points: &[Point3<f64>]) -> Vector3<f64> {
    points.iter().fold(Vector3::zeros(), |s, q| s + q.coords) / points.len().max(1) as f64
}

/// The lowest and highest contact (m, part frame) of both patches.
fn contact_span(plus: &PadContact, minus: &PadContact) -> (f64, f64) {
    let z = plus.points.iter().chain(&minus.points).map(|p| p.z);
    z.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), z| {
        (l.min(z), h.max(z))
    })
}

/// How tall the contact is along the pads (m): the span of both patches' rows, plus a row.
fn contact_height(plus: &PadContact, minus: &PadContact, g: &GripperGeometry) -> f64 {
    let (lo, hi) = contact_span(plus, minus);
    (hi - lo).max(0.0) + (g.pad_z_m[1] - g.pad_z_m[0]) / (PAD_RAYS.1 - 1) as f64
}

/// The pad on the `side` of the jaws' `line` swept in towards it: rays over the pad's face from
/// outside the part, along `-side`. None when no ray meets the part.
fn pad_contact(
    part: &Part,
    g: &GripperGeometry,
    line: &Point3<f64>,
    (ax, side, az): (&Vector3<f64>, &Vector3<f64>, &Vector3<f64>),
) -> Option<PadContact> {
    let (nx, nz) = PAD_RAYS;
    let at = |r: [f64; 2], i: usize, n: usize| r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64;
    let mut hits = Vec::with_capacity(nx * nz);
    // Below the tips, rows that only find where the part reaches out: a finger that comes down
    // on a flange or a base plate under its pad does not close (nor clear it on the way).
    let below =
        (1..=BELOW_TIP_ROWS).map(|k| g.pad_z_m[1] + k as f64 * BELOW_TIP_M / BELOW_TIP_ROWS as f64);
    let depths: Vec<(usize, f64)> = (0..nz)
        .map(|j| (j, at(g.pad_z_m, j, nz)))
        .chain(below.map(|z| (usize::MAX, z)))
        .collect();
    let mut reach_below = f64::NEG_INFINITY;
    for i in 0..nx {
        for &(j, depth) in &depths {
            let start = line + at(g.pad_x_m, i, nx) * ax + depth * az;
            let origin = start + part.reach * side;
            let ray = Ray::new(
                rapier3d::math::Vector::new(origin.x as f32, origin.y as f32, origin.z as f32),
                rapier3d::math::Vector::new(-side.x as f32, -side.y as f32, -side.z as f32),
            );
            let Some(hit) =
                part.surface
                    .cast_local_ray_and_get_normal(&ray, 2.0 * part.reach as f32, false)
            else {
                continue;
            };
            let t = hit.time_of_impact as f64;
            // The first surface a ray from outside a closed mesh meets faces it: the outward
            // normal points back along the ray.
            let n: Vector3<f64> = Vector3::new(hit.normal.x, hit.normal.y, hit.normal.z).cast();
            let normal = if n.dot(side) < 0.0 { -n } else { n };
            if j == usize::MAX {
                reach_below = reach_below.max(part.reach - t);
                continue;
            }
            hits.push((part.reach - t, normal, origin - t * side, j));
        }
    }
    let extreme = hits.iter().map(|h| h.0).fold(f64::NEG_INFINITY, f64::max);
    if hits.is_empty() || reach_below > extreme + PATCH_TOLERANCE_M {
        return None;
    }
    let patch: Vec<_> = (hits.iter())
        .filter(|h| h.0 >= extreme - PATCH_TOLERANCE_M)
        .collect();
    let mut rows: Vec<usize> = patch.iter().map(|h| h.3).collect();
    rows.sort_unstable();
    rows.dedup();
    Some(PadContact {
        extreme,
        normals: patch.iter().map(|h| h.1).collect(),
        points: patch.iter().map(|h| h.2).collect(),
        rows: rows.len(),
        rays: nx * nz,
    })
}

/// The best grasps, one per place and yaw (yaws compared modulo `period`), at most
/// [`MAX_GRASPS`].
fn thin(sorted: Vec<SynthesisedGrasp>, period: f64) -> Vec<SynthesisedGrasp> {
    let yaw_of = |g: &SynthesisedGrasp| {
        (g.part_from_tcp.rotation * Vector3::x())
            .y
            .atan2((g.part_from_tcp.rotation * Vector3::x()).x)
    };
    let mut kept: Vec<SynthesisedGrasp> = Vec::new();
    for g in sorted {
        let same = kept.iter().any(|k| {
            let d =
                (k.part_from_tcp.translation.vector - g.part_from_tcp.translation.vector).norm();
            let mut dy = (yaw_of(k) - yaw_of(&g)).abs();
            if period > 0.0 {
                dy %= period;
                dy = dy.min(period - dy);
            } else {
                dy = 0.0;
            }
            d < SAME_POSITION_M && dy < SAME_YAW
        });
        if !same {
            kept.push(g);
            if kept.len() == MAX_GRASPS {
                break;
            }
        }
    }
    kept
}
