//! A tunnel obstacle as one exact shape in rapier's narrow phase.
//!
//! Why: as a mesh (the block's faces as triangles, the passage's wall as thin convex pieces, 32 around each ring
//! and rings every 3 cm: `mesh::tunnel_parts`), a tunnel put most of a run's physics time into the narrow phase: an
//! arm capsule inside the passage overlapped the boxes of dozens of pieces, one crossing the mouth the long thin
//! triangles fanning from the rim, and on the compliant arm every touching piece was another contact for the
//! multibody solver. Here the whole obstacle is one collider whose contacts with a capsule or a ball (the bodies of
//! both arms) come from the tunnel's own geometry: the signed distance of the block less the tube of radius R
//! around the centreline (`Tunnel::signed_distance_rounded`, the controller's with the mouths' rims rounded).
//! Along a capsule's axis that distance less the radius is sampled, and contacts are made at both ends of the axis
//! and at each interior minimum (refined by golden section), one manifold each with the distance's gradient as its
//! normal: a capsule lying along the wall rests on two contacts, one bent into a curve's outside on the middle one.
//!
//! Inside the passage the distance is exact in the straight runs and on the outside of a bend, where an arm
//! touches, and never more than the true distance elsewhere (the distance to a polyline is 1-Lipschitz); the
//! block's distance is exact outside it. So a body that scrapes the wall is not missed: the collide-blind tests
//! (`tests/integration/`) check this. Shapes other than capsules and balls (graspable objects) are not handled
//! here: they meet the tunnel's mesh instead, which only they collide with (see `groups` in the scene module).

use nalgebra::Vector3;
use rapier3d_f64::parry::bounding_volume::{Aabb, BoundingSphere};
use rapier3d_f64::parry::mass_properties::MassProperties;
use rapier3d_f64::parry::math::{Pose, Real, Vector};
use rapier3d_f64::parry::query::details::NormalConstraints;
use rapier3d_f64::parry::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, NonlinearRigidMotion,
    PersistentQueryDispatcher, PointProjection, PointQuery, QueryDispatcher, Ray, RayCast, RayIntersection,
    ShapeCastHit, ShapeCastOptions, ShapeDistance, ShapeIntersection, TrackedContact, Unsupported,
};
use rapier3d_f64::parry::shape::{FeatureId, PackedFeatureId, Shape, ShapeType, TypedShape};
use wholearm_core::world::Tunnel;
use wholearm_core::world::convert::{from_glam, to_glam};
use wholearm_core::world::proximity::perpendicular;

/// Points sampled along a capsule's axis, ends included, before the interior minima are refined.
const SAMPLES: usize = 9;
/// Golden-section steps refining an interior minimum (the bracket, two samples wide, shrinks by 0.618 a step).
const REFINE: usize = 16;
/// At most this many contacts per capsule: both ends and interior minima.
const MAX_CONTACTS: usize = 4;
/// Steps of the sphere tracing of a ray.
const RAY_STEPS: usize = 200;

/// A tunnel obstacle's solid, in the obstacle's frame: the block less the tube around the centreline.
#[derive(Clone, Debug)]
pub(super) struct TunnelSolid {
    tunnel: Tunnel,
}

/// A point of a body's axis against the solid, in the solid's frame.
#[derive(Clone, Copy, Debug, Default)]
struct Touch {
    /// Where along the axis, 0 at its first end.
    t: f64,
    /// Signed gap between the body's surface and the solid, m (negative: in it).
    gap: f64,
    /// The body's surface point nearest the solid.
    on_body: Vector3<f64>,
    /// The solid's point facing it.
    on_wall: Vector3<f64>,
    /// Unit normal from the body toward the solid (against the distance's gradient).
    normal: Vector3<f64>,
}

impl TunnelSolid {
    pub(super) fn new(tunnel: Tunnel) -> TunnelSolid {
        TunnelSolid { tunnel }
    }

    /// The solid against a ball of radius `r` at `p`, `t` along its axis.
    fn touch(&self, p: &Vector3<f64>, r: f64, t: f64) -> Touch {
        let (d, g) = self.signed_distance(p);
        // On the centreline the gradient has no direction across the passage: any will do (the gap is then R − r).
        let g = if g.norm() > 0.5 { g } else { -perpendicular(&self.tunnel.direction_at(p)) };
        Touch { t, gap: d - r, on_body: p - g * r, on_wall: p - g * d, normal: -g }
    }

    /// The contacts of the capsule with axis [a, b] and radius `r` (solid frame) closer than `prediction`, in order
    /// along the axis, into `out`; their count.
    fn capsule_contacts(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        r: f64,
        prediction: f64,
        out: &mut [Touch; MAX_CONTACTS],
    ) -> usize {
        let at = |t: f64| self.touch(&(a + (b - a) * t), r, t);
        let mut samples = [Touch::default(); SAMPLES];
        let step = 1.0 / (SAMPLES - 1) as f64;
        for (k, s) in samples.iter_mut().enumerate() {
            *s = at(step * k as f64);
        }
        // Candidates: the ends, and each minimum between samples (also beside an end, where the gap still falls).
        let mut found = [Touch::default(); SAMPLES + 2];
        let mut m = 0;
        let mut keep = |touch: Touch| {
            if touch.gap < prediction {
                found[m] = touch;
                m += 1;
            }
        };
        keep(samples[0]);
        let length = (b - a).norm();
        if length > 0.0 {
            // Between two samples the gap falls at most by the axis's length times their spacing.
            let reachable = |g: f64| g - length * step < prediction;
            if samples[0].gap < samples[1].gap && reachable(samples[0].gap) {
                keep(refine(&at, 0.0, samples[1].t));
            }
            for k in 1..SAMPLES - 1 {
                let (prev, here, next) = (samples[k - 1].gap, samples[k].gap, samples[k + 1].gap);
                if here < prev && here <= next && reachable(here) {
                    keep(refine(&at, samples[k - 1].t, samples[k + 1].t));
                }
            }
            let last = SAMPLES - 1;
            if samples[last].gap < samples[last - 1].gap && reachable(samples[last].gap) {
                keep(refine(&at, samples[last - 1].t, 1.0));
            }
            keep(samples[last]);
        }
        let found = &mut found[..m];
        // The deepest MAX_CONTACTS, in order along the axis.
        found.sort_unstable_by(|x, y| x.gap.total_cmp(&y.gap));
        let n = m.min(MAX_CONTACTS);
        found[..n].sort_unstable_by(|x, y| x.t.total_cmp(&y.t));
        out[..n].copy_from_slice(&found[..n]);
        n
    }

    /// The signed distance from `p` to the solid (the block less the tube) and the direction it grows in.
    fn signed_distance(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        self.tunnel.signed_distance_rounded(p)
    }
}

/// The smallest gap of `at` on [lo, hi], by golden section (the gap along a capsule's axis is unimodal between two
/// samples around a strict minimum, at the samples' spacing).
fn refine(at: &impl Fn(f64) -> Touch, mut lo: f64, mut hi: f64) -> Touch {
    const INV_PHI: f64 = 0.618_033_988_749_894_9;
    let (mut x1, mut x2) = (hi - INV_PHI * (hi - lo), lo + INV_PHI * (hi - lo));
    let (mut f1, mut f2) = (at(x1), at(x2));
    for _ in 0..REFINE {
        if f1.gap <= f2.gap {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - INV_PHI * (hi - lo);
            f1 = at(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + INV_PHI * (hi - lo);
            f2 = at(x2);
        }
    }
    if f1.gap <= f2.gap { f1 } else { f2 }
}

impl PointQuery for TunnelSolid {
    fn project_local_point(&self, pt: Vector, solid: bool) -> PointProjection {
        let p = from_glam(pt);
        let (d, g) = self.signed_distance(&p);
        if d <= 0.0 && solid {
            return PointProjection::new(true, pt);
        }
        PointProjection::new(d <= 0.0, to_glam(&(p - g * d)))
    }

    fn project_local_point_and_get_feature(&self, pt: Vector) -> (PointProjection, FeatureId) {
        (self.project_local_point(pt, false), FeatureId::Unknown)
    }
}

impl RayCast for TunnelSolid {
    /// Sphere tracing with the signed distance (a lower bound of the true one, so no surface is stepped over).
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        let (origin, dir) = (from_glam(ray.origin), from_glam(ray.dir));
        let speed = dir.norm();
        if speed <= 0.0 {
            return None;
        }
        let (d0, g0) = self.signed_distance(&origin);
        if d0 <= 0.0 && solid {
            return Some(RayIntersection::new(0.0, to_glam(&g0), FeatureId::Unknown));
        }
        let mut toi = 0.0;
        // From inside the solid (not `solid`), the way out is where the distance comes back to zero.
        let inside = d0 <= 0.0;
        for _ in 0..RAY_STEPS {
            let p = origin + dir * toi;
            let (d, g) = self.signed_distance(&p);
            let d = if inside { -d } else { d };
            if d <= 1e-7 {
                let normal = if inside { -g } else { g };
                return Some(RayIntersection::new(toi, to_glam(&normal), FeatureId::Unknown));
            }
            toi += d / speed;
            if toi > max_time_of_impact {
                return None;
            }
        }
        None
    }
}

impl Shape for TunnelSolid {
    fn compute_local_aabb(&self) -> Aabb {
        let h = to_glam(&self.tunnel.block_half_extents);
        Aabb::new(-h, h)
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        BoundingSphere::new(Vector::ZERO, self.tunnel.block_half_extents.norm())
    }

    fn clone_dyn(&self) -> Box<dyn Shape> {
        Box::new(self.clone())
    }

    fn scale_dyn(&self, _scale: Vector, _num_subdivisions: u32) -> Option<Box<dyn Shape>> {
        None
    }

    /// The solid is fixed to its obstacle's body: no mass.
    fn mass_properties(&self, _density: Real) -> MassProperties {
        MassProperties::new(Vector::ZERO, 0.0, Vector::ZERO)
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.tunnel.block_half_extents.min()
    }

    fn ccd_angular_thickness(&self) -> Real {
        std::f64::consts::FRAC_PI_2
    }
}

/// The narrow phase's contacts between a [`TunnelSolid`] and a capsule or ball; everything else is left to the
/// dispatcher chained after it (parry's default).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct TunnelDispatcher;

impl QueryDispatcher for TunnelDispatcher {
    fn intersection_test(&self, _: &Pose, _: &dyn Shape, _: &dyn Shape) -> Result<ShapeIntersection, Unsupported> {
        Err(Unsupported)
    }

    fn distance(&self, _: &Pose, _: &dyn Shape, _: &dyn Shape) -> Result<ShapeDistance, Unsupported> {
        Err(Unsupported)
    }

    fn contact(&self, _: &Pose, _: &dyn Shape, _: &dyn Shape, _: Real) -> Result<Option<Contact>, Unsupported> {
        Err(Unsupported)
    }

    fn closest_points(&self, _: &Pose, _: &dyn Shape, _: &dyn Shape, _: Real) -> Result<ClosestPoints, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes(
        &self,
        _: &Pose,
        _: Vector,
        _: &dyn Shape,
        _: &dyn Shape,
        _: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes_nonlinear(
        &self,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: Real,
        _: Real,
        _: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }
}

impl<M, C> PersistentQueryDispatcher<M, C> for TunnelDispatcher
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
        _workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        let (wall, body, flipped) = match (g1.as_shape::<TunnelSolid>(), g2.as_shape::<TunnelSolid>()) {
            (None, Some(wall)) => (wall, g1, false),
            (Some(wall), None) => (wall, g2, true),
            _ => return Err(Unsupported),
        };
        let (a, b, r) = if let Some(c) = body.as_capsule() {
            (c.segment.a, c.segment.b, c.radius)
        } else if let Some(ball) = body.as_ball() {
            (Vector::ZERO, Vector::ZERO, ball.radius)
        } else {
            return Err(Unsupported);
        };
        // pos12 places shape 2 in shape 1's frame.
        let body_to_wall = if flipped { *pos12 } else { pos12.inverse() };
        let wall_to_body = body_to_wall.inverse();
        let (a, b) = (from_glam(body_to_wall.transform_point(a)), from_glam(body_to_wall.transform_point(b)));
        let mut touches = [Touch::default(); MAX_CONTACTS];
        let n = wall.capsule_contacts(&a, &b, r, prediction, &mut touches);
        // Always MAX_CONTACTS manifolds, the unused ones empty: rapier's solver graph refers to a pair's manifolds
        // by their place in the list, and a list that shrank under it would leave it a stale one (a panic in its
        // manifold store), while an empty manifold just leaves the graph.
        if manifolds.len() < MAX_CONTACTS {
            manifolds.resize_with(MAX_CONTACTS, || ContactManifold::with_data(0, 0, M::default()));
        }
        for m in &mut manifolds[n..] {
            m.points.clear();
        }
        for (k, touch) in touches[..n].iter().enumerate() {
            let normal = to_glam(&touch.normal);
            let on_wall = to_glam(&touch.on_wall);
            let on_body = wall_to_body.transform_point(to_glam(&touch.on_body));
            let body_normal = wall_to_body.rotation * normal;
            let (p1, p2, n1, n2) = if flipped {
                (on_wall, on_body, -normal, body_normal)
            } else {
                (on_body, on_wall, body_normal, -normal)
            };
            let m = &mut manifolds[k];
            m.local_n1 = n1;
            m.local_n2 = n2;
            let id = PackedFeatureId::UNKNOWN;
            let contact = TrackedContact::new(p1, p2, id, id, touch.gap);
            // The contact's solver data (warm-start impulses) stays with its place in the list.
            if m.points.len() == 1 {
                m.points[0].copy_geometry_from(contact);
            } else {
                m.points.clear();
                m.points.push(contact);
            }
        }
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Option<&dyn NormalConstraints>,
        _: Option<&dyn NormalConstraints>,
        _: Real,
        _: &mut ContactManifold<M, C>,
    ) -> Result<(), Unsupported> {
        Err(Unsupported)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bent() -> Tunnel {
        Tunnel::bent(
            Vector3::new(0.3, 0.25, 0.16),
            0.05,
            &wholearm_core::world::Bend {
                angle: 50f64.to_radians(),
                radius: 0.3,
                direction: 0.0,
                before: 0.04,
                after: 0.2,
            },
        )
    }

    /// Every contact's gap is the solid's distance at a point of the axis less the radius, and no point of the axis
    /// comes closer than the deepest contact: the minimum is found, on capsules in, across and outside the mouth of a
    /// bent passage.
    #[test]
    fn contacts_are_the_axis_closest_approaches_to_the_solid() {
        let t = bent();
        let solid = TunnelSolid::new(t.clone());
        let mut out = [Touch::default(); MAX_CONTACTS];
        let mut touched = 0;
        for k in 0..400 {
            let f = k as f64;
            // Along the centreline from 4 cm before the mouth to 25 cm in.
            let (s, _) = t.point_at(0.01 + 0.29 * ((f * 0.37).sin() * 0.5 + 0.5));
            let offset = Vector3::new((f * 0.71).sin(), (f * 0.13).cos(), (f * 0.29).sin()) * 0.035;
            let along = Vector3::new((f * 0.5).cos(), (f * 0.9).sin(), 1.0).normalize() * 0.06;
            let (a, b, r) = (s + offset - along, s + offset + along, 0.02);
            let n = solid.capsule_contacts(&a, &b, r, 0.002, &mut out);
            let truth = (0..=2000)
                .map(|j| t.signed_distance_rounded(&(a + (b - a) * (j as f64 / 2000.0))).0 - r)
                .fold(f64::INFINITY, f64::min);
            let found = out[..n].iter().map(|c| c.gap).fold(f64::INFINITY, f64::min);
            if truth < 0.002 {
                touched += 1;
                assert!(n > 0, "capsule {k}: gap {truth} but no contact");
                // Never shallower than the dense sampling's minimum, and no deeper than its spacing allows (the
                // refined minimum can lie between its samples, at a kink of the distance inside the solid).
                assert!(found <= truth + 1e-6 && truth - found < 1e-4, "capsule {k}: deepest {found}, axis {truth}");
            } else {
                assert_eq!(n, 0, "capsule {k}: gap {truth}, yet {n} contacts");
            }
            for c in &out[..n] {
                let p = a + (b - a) * c.t;
                assert!((c.gap - (t.signed_distance_rounded(&p).0 - r)).abs() < 1e-12, "capsule {k}: {c:?}");
                assert!(((c.on_wall - c.on_body).dot(&c.normal) - c.gap).abs() < 1e-12, "capsule {k}: {c:?}");
            }
        }
        assert!(touched > 40, "enough capsules touch the solid to test it ({touched})");
    }

    /// A capsule lying along the wall of a straight run rests on two contacts (its ends), with the normal from the
    /// centreline; one well below the block touches nothing, a ball on the face under the block touches it.
    #[test]
    fn a_capsule_along_the_wall_rests_on_both_ends() {
        let t = bent();
        let solid = TunnelSolid::new(t.clone());
        let mut out = [Touch::default(); MAX_CONTACTS];
        // In the straight run after the entrance (z from −0.16 to −0.12), 1 mm from the wall.
        let (a, b) = (Vector3::new(0.029, 0.0, -0.155), Vector3::new(0.029, 0.0, -0.125));
        assert_eq!(solid.capsule_contacts(&a, &b, 0.02, 0.002, &mut out), 2);
        for c in &out[..2] {
            assert!((c.gap - 0.001).abs() < 1e-12 && (c.normal - Vector3::x()).norm() < 1e-12, "{c:?}");
        }
        let below = (a - Vector3::z() * 0.1, b - Vector3::z() * 0.1);
        assert_eq!(solid.capsule_contacts(&below.0, &below.1, 0.02, 0.002, &mut out), 0);
        let ball = Vector3::new(0.15, 0.1, -0.161 - 0.02);
        assert_eq!(solid.capsule_contacts(&ball, &ball, 0.02, 0.002, &mut out), 1);
        assert!((out[0].gap - 0.001).abs() < 1e-12 && (out[0].normal - Vector3::z()).norm() < 1e-12, "{:?}", out[0]);
    }
}
