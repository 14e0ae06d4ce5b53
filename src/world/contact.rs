//! Contact generation that holds at the size of the parts simrig handles.
//!
//! parry 0.31's GJK (used by rapier for every convex pair without a dedicated algorithm:
//! convex polyhedra, cylinders, cones, triangles against anything but a box) compares squared
//! lengths and squared areas with an absolute tolerance of 10 f32 epsilons (1.2e-6): support
//! points less than 1.1 mm apart count as one, and a simplex triangle under ~33 mm × 33 mm counts
//! as degenerate. At robot-cell scale that is most of them: between a finger box and a 5–9 mm
//! convex piece of a hex nut's decomposition, rapier's contact manifolds were wrong in 10–20 %
//! of the configurations tried, by up to 24 mm (phantom contacts before the finger arrives,
//! none when it is inside), so a nut was pushed out of the jaws instead of squeezed. The same
//! pairs scaled by 128 are exact (`tests/contact.rs`).
//!
//! [`ScaledContacts`] is the narrow phase's dispatcher: it computes those pairs' manifolds in a
//! frame scaled by [`CONTACT_SCALE`] (a power of two, so scaling there and back is exact) and
//! leaves every pair that rapier handles without GJK (box–box, ball–anything, capsule–capsule,
//! box–triangle, half-spaces) and every non-persistent query to parry's default dispatcher.

use rapier3d::math::{Pose, Real, Vector};
use rapier3d::parry::query::details::{
    ContactManifoldsWorkspace, NormalConstraints, contact_manifold_pfm_pfm,
    contact_manifolds_composite_shape_composite_shape, contact_manifolds_composite_shape_shape,
    contact_manifolds_trimesh_shape_shapes,
};
use rapier3d::parry::query::{
    ClosestPoints, Contact, ContactManifold, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit, ShapeCastOptions, ShapeDistance,
    ShapeIntersection, Unsupported,
};
use rapier3d::parry::shape::{PolygonalFeature, PolygonalFeatureMap, Shape, ShapeType, SupportMap};

/// The factor GJK's pairs are scaled by: a 2 mm feature becomes 0.26 (well above parry's
/// tolerances), a 1.2 m table 154 (well inside f32's range). A power of two: exact both ways.
pub const CONTACT_SCALE: Real = 128.0;

/// The narrow-phase dispatcher: parry's default, with GJK's pairs computed at [`CONTACT_SCALE`].
#[derive(Clone, Copy, Debug, Default)]
pub struct ScaledContacts;

/// A polygonal feature map seen `k` times larger.
struct Scaled<'a> {
    inner: &'a dyn PolygonalFeatureMap,
    k: Real,
}

impl SupportMap for Scaled<'_> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.inner.local_support_point(dir) * self.k
    }
}

impl PolygonalFeatureMap for Scaled<'_> {
    fn local_support_feature(&self, dir: Vector, out: &mut PolygonalFeature) {
        self.inner.local_support_feature(dir, out);
        scale_feature(out, self.k);
    }

    fn local_support_feature_toward(&self, dir: Vector, hint: Vector, out: &mut PolygonalFeature) {
        self.inner
            .local_support_feature_toward(dir, hint / self.k, out);
        scale_feature(out, self.k);
    }

    fn is_convex_polyhedron(&self) -> bool {
        self.inner.is_convex_polyhedron()
    }
}

fn scale_feature(f: &mut PolygonalFeature, k: Real) {
    for v in f.vertices.iter_mut().take(f.num_vertices) {
        *v *= k;
    }
}

/// Whether parry's default dispatcher sends this convex pair to GJK (`contact_manifold_pfm_pfm`).
fn uses_gjk(t1: ShapeType, t2: ShapeType) -> bool {
    use ShapeType::{Ball, Capsule, Cuboid, HalfSpace, Triangle};
    !matches!(
        (t1, t2),
        (Ball, _)
            | (_, Ball)
            | (HalfSpace, _)
            | (_, HalfSpace)
            | (Cuboid, Cuboid)
            | (Capsule, Capsule)
            | (Triangle, Cuboid)
            | (Cuboid, Triangle)
    )
}

/// Scales a manifold's contact points (kept between steps in the pair's frames) by `k`.
fn scale_manifold<M, C>(m: &mut ContactManifold<M, C>, k: Real) {
    for p in &mut m.points {
        p.local_p1 *= k;
        p.local_p2 *= k;
        p.dist *= k;
    }
}

impl<M, C> PersistentQueryDispatcher<M, C> for ScaledContacts
where
    M: Default + Clone + Send + Sync,
    C: Default + Copy + Send + Sync,
{
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold<M, C>>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        // parry's routing, with this dispatcher handed down so a compound's pieces and a mesh's
        // triangles come back to `contact_manifold_convex_convex` below.
        let (c1, c2) = (g1.as_composite_shape(), g2.as_composite_shape());
        let (t1, t2) = (g1.shape_type(), g2.shape_type());
        let fallback = || {
            matches!(t1, ShapeType::HeightField | ShapeType::Voxels)
                || matches!(t2, ShapeType::HeightField | ShapeType::Voxels)
        };
        match (c1, c2) {
            (Some(c1), Some(c2)) => contact_manifolds_composite_shape_composite_shape(
                self, pos12, c1, c2, prediction, manifolds, workspace,
            ),
            _ if fallback() => {
                return DefaultQueryDispatcher
                    .contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace);
            }
            _ if t1 == ShapeType::TriMesh || t2 == ShapeType::TriMesh => {
                contact_manifolds_trimesh_shape_shapes(
                    self, pos12, g1, g2, prediction, manifolds, workspace,
                )
            }
            (Some(c1), None) => contact_manifolds_composite_shape_shape(
                self, pos12, c1, g2, prediction, manifolds, workspace, false,
            ),
            (None, Some(c2)) => contact_manifolds_composite_shape_shape(
                self,
                &pos12.inverse(),
                c2,
                g1,
                prediction,
                manifolds,
                workspace,
                true,
            ),
            (None, None) => {
                if manifolds.is_empty() {
                    manifolds.push(ContactManifold::new());
                }
                return self.contact_manifold_convex_convex(
                    pos12,
                    g1,
                    g2,
                    None,
                    None,
                    prediction,
                    &mut manifolds[0],
                );
            }
        }
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        nc1: Option<&dyn NormalConstraints>,
        nc2: Option<&dyn NormalConstraints>,
        prediction: Real,
        manifold: &mut ContactManifold<M, C>,
    ) -> Result<(), Unsupported> {
        let pfms = (g1.as_polygonal_feature_map(), g2.as_polygonal_feature_map());
        let (Some((pfm1, r1)), Some((pfm2, r2))) = pfms else {
            return DefaultQueryDispatcher
                .contact_manifold_convex_convex(pos12, g1, g2, nc1, nc2, prediction, manifold);
        };
        if !uses_gjk(g1.shape_type(), g2.shape_type()) {
            return DefaultQueryDispatcher
                .contact_manifold_convex_convex(pos12, g1, g2, nc1, nc2, prediction, manifold);
        }
        let k = CONTACT_SCALE;
        let scaled_pos12 = Pose::from_parts(pos12.translation * k, pos12.rotation);
        scale_manifold(manifold, k);
        contact_manifold_pfm_pfm(
            &scaled_pos12,
            &Scaled { inner: pfm1, k },
            r1 * k,
            nc1,
            &Scaled { inner: pfm2, k },
            r2 * k,
            nc2,
            prediction * k,
            manifold,
        );
        scale_manifold(manifold, 1.0 / k);
        Ok(())
    }
}

/// Every non-persistent query goes to parry's default dispatcher (simrig's own scene queries
/// use parry's `contact`, which this bug does not reach; see `sweep.rs`).
impl QueryDispatcher for ScaledContacts {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        vel12: Vector,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: Real,
        end_time: Real,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

/// A narrow phase using [`ScaledContacts`] (rapier's physics world type expects this type).
pub fn narrow_phase() -> rapier3d::geometry::NarrowPhase {
    rapier3d::geometry::NarrowPhase::with_query_dispatcher(ScaledContacts)
}
