//! Contacts between a finger and the small convex pieces a part is decomposed into: the narrow
//! phase's dispatcher gives the true gap, at the sizes of real parts.

use rapier3d::math::{Pose, Real, Rotation, Vector};
use rapier3d::parry::query::{ContactManifold, PersistentQueryDispatcher};
use rapier3d::parry::shape::{Compound, ConvexPolyhedron, Cuboid, SharedShape};
use simrig::world::ScaledContacts;

/// A small deterministic generator (no test depends on a crate's stream).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> Real {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as Real) / ((1u64 << 24) as Real)
    }
    fn range(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * self.next()
    }
}

/// A random convex piece 2–9 mm across, somewhere within 10 mm of the origin.
fn piece(rng: &mut Lcg) -> (ConvexPolyhedron, Vec<Vector>) {
    let centre = Vector::new(
        rng.range(-0.01, 0.01),
        rng.range(-0.01, 0.01),
        rng.range(0.0, 0.01),
    );
    let size = rng.range(0.002, 0.009);
    let pts: Vec<Vector> = (0..10)
        .map(|_| {
            centre
                + Vector::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ) * size
                    / 2.0
        })
        .collect();
    (ConvexPolyhedron::from_convex_hull(&pts).unwrap(), pts)
}

/// The bundled finger pad (20 × 12 × 30 mm), its face square to `dir` at signed gap `gap` from
/// the piece's support in that direction, centred on the piece's support point across it.
fn finger_pose(pts: &[Vector], dir: Vector, gap: Real) -> Pose {
    let support = pts
        .iter()
        .copied()
        .max_by(|a, b| a.dot(dir).total_cmp(&b.dot(dir)))
        .unwrap();
    let half = 0.006;
    let centre = support + dir * (gap + half);
    let yaw = dir.y.atan2(dir.x) - std::f32::consts::FRAC_PI_2;
    Pose::from_parts(centre, Rotation::from_rotation_z(yaw))
}

fn deepest(points: &[rapier3d::parry::query::TrackedContact<()>]) -> Option<Real> {
    points.iter().map(|p| p.dist).reduce(Real::min)
}

#[test]
fn a_finger_against_a_small_convex_piece_gets_the_true_gap() {
    let finger = Cuboid::new(Vector::new(0.010, 0.006, 0.015));
    let mut rng = Lcg(7);
    let mut checked = 0;
    for _ in 0..60 {
        let (hull, pts) = piece(&mut rng);
        for k in 0..12 {
            let th = k as Real * std::f32::consts::TAU / 12.0;
            let dir = Vector::new(th.cos(), th.sin(), 0.0);
            for gap in [-0.0005, -0.0001, 0.0003, 0.0015] {
                let pos12 = finger_pose(&pts, dir, gap);
                let mut m: ContactManifold<(), ()> = ContactManifold::default();
                PersistentQueryDispatcher::<(), ()>::contact_manifold_convex_convex(
                    &ScaledContacts,
                    &pos12,
                    &hull,
                    &finger,
                    None,
                    None,
                    0.002,
                    &mut m,
                )
                .unwrap();
                // The face is square to `dir` and spans the support point: the signed gap
                // is `gap` (a piece's other vertices can only be farther).
                let found = deepest(&m.points);
                assert!(
                    found.is_some_and(|d| (d - gap).abs() < 1e-4),
                    "piece {pts:?}, direction {th:.2} rad, gap {:.2} mm: manifold {:?}",
                    gap * 1e3,
                    found.map(|d| d * 1e3)
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 60 * 12 * 4);
}

#[test]
fn a_compounds_pieces_go_through_the_same_contacts() {
    // A compound (as a part's convex decomposition is) reaches its pieces through the
    // dispatcher it was called with, so they get the true gap too.
    let finger = Cuboid::new(Vector::new(0.010, 0.006, 0.015));
    let mut rng = Lcg(11);
    for _ in 0..40 {
        let (hull, pts) = piece(&mut rng);
        let compound = Compound::new(vec![(Pose::IDENTITY, SharedShape::new(hull))]);
        for k in 0..8 {
            let th = k as Real * std::f32::consts::TAU / 8.0;
            let dir = Vector::new(th.cos(), th.sin(), 0.0);
            for gap in [-0.0003, 0.0008] {
                let pos12 = finger_pose(&pts, dir, gap);
                let mut manifolds: Vec<ContactManifold<(), ()>> = Vec::new();
                let mut workspace = None;
                PersistentQueryDispatcher::<(), ()>::contact_manifolds(
                    &ScaledContacts,
                    &pos12,
                    &compound,
                    &finger,
                    0.002,
                    &mut manifolds,
                    &mut workspace,
                )
                .unwrap();
                let found = manifolds
                    .iter()
                    .filter_map(|m| deepest(&m.points))
                    .reduce(Real::min);
                assert!(
                    found.is_some_and(|d| (d - gap).abs() < 1e-4),
                    "piece {pts:?}, direction {th:.2} rad, gap {:.2} mm: manifold {:?}",
                    gap * 1e3,
                    found.map(|d| d * 1e3)
                );
            }
        }
    }
}
