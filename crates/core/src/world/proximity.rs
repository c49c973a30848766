//! Signed distance between a capsule of the arm and an obstacle: the number, closest point and direction that a
//! collision constraint linearises.
//!
//! The arm capsule is its axis segment plus a radius; balls and capsule obstacles are a core plus a radius too, so
//! those distances are exact closed forms. Boxes, cylinders and convex meshes go through parry's GJK (separated)
//! and our EPA (penetrating, [`super::epa`], written from van den Bergen's description), whose buffers have fixed
//! capacity, allocated once in [`ProximityQuery`], so that no query allocates, however deep or many the penetrations. Triangle meshes are searched through their BVH and treated triangle by triangle (as surfaces).
//! Tunnels use their own signed distance ([`super::tunnel`]), sampled along the capsule axis.

use nalgebra::Vector3;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Segment, SupportMap};

use super::convert::{from_glam, pose_from_glam, to_glam};
use super::epa::Epa;
use super::obstacle::{Geometry, ObstacleEntry};
use super::tunnel::closest_on_segment;

/// How close an arm capsule is to an obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// Signed distance between the surfaces, m (negative: penetration depth).
    pub distance: f64,
    /// Closest point on the capsule's axis, world frame.
    pub arm_point: Vector3<f64>,
    /// Parameter of that point along the axis, 0 at the first end, 1 at the second.
    pub t: f64,
    /// Unit direction, world frame, in which moving the arm point increases the distance.
    pub normal: Vector3<f64>,
}

/// Points sampled along a capsule axis for tunnel distances.
const TUNNEL_SAMPLES: usize = 5;

/// Scratch for proximity queries (GJK simplex, EPA buffers), owned by whoever queries every tick.
pub struct ProximityQuery {
    simplex: VoronoiSimplex,
    epa: Epa,
}

impl Default for ProximityQuery {
    fn default() -> Self {
        Self::new()
    }
}

/// A unit vector perpendicular to `v` (any, deterministic), for degenerate normals.
pub fn perpendicular(v: &Vector3<f64>) -> Vector3<f64> {
    let other = if v.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let p = v.cross(&other);
    if p.norm() > 0.0 { p.normalize() } else { Vector3::z() }
}

/// Closest points between segments [p0, p1] and [q0, q1]: (s, t) parameters (Ericson, Real-Time Collision
/// Detection, 5.1.9).
pub fn segment_segment(p0: &Vector3<f64>, p1: &Vector3<f64>, q0: &Vector3<f64>, q1: &Vector3<f64>) -> (f64, f64) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    if a <= f64::EPSILON && e <= f64::EPSILON {
        return (0.0, 0.0);
    }
    if a <= f64::EPSILON {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= f64::EPSILON {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

impl ProximityQuery {
    /// Scratch with the EPA's buffers at their full capacity (this allocates; queries do not).
    pub fn new() -> Self {
        ProximityQuery { simplex: VoronoiSimplex::new(), epa: Epa::new() }
    }

    /// GJK (and EPA if the core penetrates) between the arm segment (world frame, identity pose) and a convex shape
    /// at `pose`. Returns (signed core distance, point on segment, unit normal out of the obstacle), world frame.
    fn support_map<G: SupportMap + ?Sized>(
        &mut self,
        seg: &Segment,
        shape: &G,
        pose: &Pose,
        max_dist: f64,
    ) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        let dir = (pose.translation - 0.5 * (seg.a + seg.b)).try_normalize().unwrap_or(parry3d_f64::math::Vector::X);
        self.simplex.reset(CsoPoint::from_shapes(pose, seg, shape, dir));
        // GJK and EPA can fail on degenerate geometry (found by fuzzing: parry's EPA panicked, GJK returns NaN; our
        // EPA answers None there); a failure here must not take the control tick down. Then the pair is taken as
        // touching, the normal away from the shape's centre: a row that demands separation.
        let touching = || {
            let mid = 0.5 * from_glam(seg.a + seg.b);
            let normal = (mid - from_glam(pose.translation)).try_normalize(1e-12).unwrap_or_else(Vector3::z);
            Some((0.0, mid, normal))
        };
        let found = match gjk::closest_points(pose, seg, shape, max_dist, true, &mut self.simplex) {
            GJKResult::ClosestPoints(p1, p2, n) => {
                let (p1, p2) = (from_glam(p1), from_glam(p2));
                let d = (p1 - p2).norm();
                let normal = if d > 0.0 { (p1 - p2) / d } else { -from_glam(n) };
                Some((d, p1, normal))
            }
            GJKResult::Intersection => {
                let epa = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    self.epa.closest_points(pose, seg, shape, &self.simplex)
                }));
                match epa {
                    Ok(Some((p1, p2, n))) => {
                        let n = from_glam(n);
                        Some(((from_glam(p2) - from_glam(p1)).dot(&n), from_glam(p1), -n))
                    }
                    // GJK found the pair penetrating but the EPA has no answer (degenerate geometry).
                    Ok(None) | Err(_) => return touching(),
                }
            }
            GJKResult::Proximity(_) | GJKResult::NoIntersection(_) => None,
        };
        match found {
            Some((d, p, n)) if !(d.is_finite() && p.iter().chain(n.iter()).all(|v| v.is_finite())) => touching(),
            other => other,
        }
    }

    /// Signed distance between the capsule with axis [a, b] and radius `r` (world frame) and an obstacle, if it is
    /// below `max_dist`.
    pub fn capsule(
        &mut self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        r: f64,
        entry: &ObstacleEntry,
        max_dist: f64,
    ) -> Option<Proximity> {
        let param = |p: &Vector3<f64>| closest_on_segment(p, a, b).1;
        let pose = &entry.query_pose;
        let found = match &entry.geometry {
            Geometry::Ball { radius } => {
                let c = from_glam(pose.translation);
                let (p, t) = closest_on_segment(&c, a, b);
                let d = (p - c).norm();
                let n = if d > 0.0 { (p - c) / d } else { perpendicular(&(b - a)) };
                Some((d - radius, p, t, n))
            }
            Geometry::Capsule { half_length, radius } => {
                let iso = pose_from_glam(pose);
                let q0 = (iso * nalgebra::Point3::new(0.0, 0.0, -half_length)).coords;
                let q1 = (iso * nalgebra::Point3::new(0.0, 0.0, *half_length)).coords;
                let (s, t) = segment_segment(a, b, &q0, &q1);
                let (p, q) = (a + s * (b - a), q0 + t * (q1 - q0));
                let d = (p - q).norm();
                let n = if d > 0.0 { (p - q) / d } else { perpendicular(&(b - a).cross(&(q1 - q0))) };
                Some((d - radius, p, s, n))
            }
            Geometry::Cuboid(s) => self.convex(a, b, r, s, pose, max_dist, &param),
            Geometry::Cylinder(s) => self.convex(a, b, r, s, pose, max_dist, &param),
            Geometry::Convex(s) => self.convex(a, b, r, s.as_ref(), pose, max_dist, &param),
            Geometry::Mesh(mesh) => {
                // Work in the mesh's frame: the segment moves there, triangles stay put.
                let la = pose.inverse_transform_point(to_glam(a));
                let lb = pose.inverse_transform_point(to_glam(b));
                let reach = max_dist + r;
                let margin = parry3d_f64::math::Vector::splat(reach);
                let query = Aabb::new(la.min(lb) - margin, la.max(lb) + margin);
                let seg = Segment::new(la, lb);
                let mut best: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
                for i in mesh.bvh().intersect_aabb(&query) {
                    let tri = mesh.triangle(i);
                    if let Some(hit) = self.support_map(&seg, &tri, &Pose::identity(), reach)
                        && best.is_none_or(|b| hit.0 < b.0)
                    {
                        best = Some(hit);
                    }
                }
                best.map(|(d, p, n)| {
                    let p = from_glam(pose.transform_point(to_glam(&p)));
                    let n = from_glam(pose.transform_vector(to_glam(&n)));
                    (d, p, param(&p), n)
                })
            }
            Geometry::Tunnel(tunnel) => {
                let iso = pose_from_glam(pose);
                let inv = iso.inverse();
                let (la, lb) = ((inv * nalgebra::Point3::from(*a)).coords, (inv * nalgebra::Point3::from(*b)).coords);
                let mut best = (f64::INFINITY, la, 0.0, Vector3::z());
                for k in 0..TUNNEL_SAMPLES {
                    let t = k as f64 / (TUNNEL_SAMPLES - 1) as f64;
                    let p = la + t * (lb - la);
                    let (d, g) = tunnel.signed_distance(&p);
                    if d < best.0 {
                        best = (d, p, t, g);
                    }
                }
                let (d, p, t, g) = best;
                let n = if g.norm() > 0.0 { iso.rotation * g } else { perpendicular(&(b - a)) };
                Some((d, (iso * nalgebra::Point3::from(p)).coords, t, n))
            }
        };
        let (core, point, t, normal) = found?;
        let distance = core - r;
        (distance <= max_dist).then_some(Proximity { distance, arm_point: point, t, normal })
    }

    #[allow(clippy::too_many_arguments)]
    fn convex<G: SupportMap>(
        &mut self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        r: f64,
        shape: &G,
        pose: &Pose,
        max_dist: f64,
        param: &dyn Fn(&Vector3<f64>) -> f64,
    ) -> Option<(f64, Vector3<f64>, f64, Vector3<f64>)> {
        let seg = Segment::new(to_glam(a), to_glam(b));
        let (d, p, n) = self.support_map(&seg, shape, pose, max_dist + r)?;
        Some((d, p, param(&p), n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::ObstacleSet;
    use crate::world::obstacle::{Obstacle, ObstacleShape, at};
    use crate::world::tunnel::Tunnel;

    fn set(shape: ObstacleShape) -> ObstacleSet {
        ObstacleSet::from_obstacles([Obstacle { name: "o".into(), shape, pose: at(0.0, 0.0, 0.0) }]).unwrap()
    }

    /// The degenerate box the tick fuzzer found (1.9e176 × 4.4e-306 × 0.17 m, now refused by the obstacle set)
    /// broke parry's EPA both ways: from one starting simplex it panicked, from another it returned NaN. Our EPA
    /// does neither, and the query answers both times: touching, with a finite unit normal (a row that demands
    /// separation).
    #[test]
    fn degenerate_geometry_gives_a_touching_answer() {
        use parry3d_f64::shape::Cuboid;
        let cuboid = Cuboid::new(to_glam(&Vector3::new(1.9032074393355394e176, 4.367078292963381e-306, 0.1734375)));
        let centre = Vector3::new(5.43230890175e-312, 0.0, 0.0);
        let pose = Pose::from_translation(to_glam(&centre));
        let mut q = ProximityQuery::new();
        // What the EPA does on the simplex `support_map` starts from for `seg`: None, or a finite answer.
        let mut raw_epa = |seg: &Segment| {
            let dir =
                (pose.translation - 0.5 * (seg.a + seg.b)).try_normalize().unwrap_or(parry3d_f64::math::Vector::X);
            q.simplex.reset(CsoPoint::from_shapes(&pose, seg, &cuboid, dir));
            let gjk = gjk::closest_points(&pose, seg, &cuboid, 1.0, true, &mut q.simplex);
            assert!(matches!(gjk, GJKResult::Intersection));
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                q.epa
                    .closest_points(&pose, seg, &cuboid, &q.simplex)
                    .map(|(p1, p2, n)| p1.is_finite() && p2.is_finite() && n.is_finite())
            }))
        };
        // A segment centred on the box (parry's EPA panicked), and one from the box's centre upwards (NaN).
        let centred =
            Segment::new(to_glam(&(centre - Vector3::z() * 0.025)), to_glam(&(centre + Vector3::z() * 0.025)));
        let upwards = Segment::new(to_glam(&Vector3::zeros()), to_glam(&Vector3::new(0.0, 0.0, 0.05)));
        for seg in [&centred, &upwards] {
            assert!(matches!(raw_epa(seg), Ok(None | Some(true))), "the EPA panicked or answered NaN");
        }

        for seg in [centred, upwards] {
            let (d, point, normal) = q.support_map(&seg, &cuboid, &pose, 1.0).expect("an intersection is an answer");
            assert_eq!(d, 0.0);
            assert!(point.iter().chain(normal.iter()).all(|v| v.is_finite()));
            assert!((normal.norm() - 1.0).abs() < 1e-12);
        }
    }

    /// A vertical capsule of radius 0.01 at x = 0.2 near each obstacle kind, whose surface is 0.1 from x = 0.2.
    #[test]
    fn distances_to_each_shape() {
        let (a, b) = (Vector3::new(0.2, 0.0, -0.05), Vector3::new(0.2, 0.0, 0.05));
        let shapes = [
            ObstacleShape::Sphere { radius: 0.1 },
            ObstacleShape::Box { half_extents: Vector3::new(0.1, 0.3, 0.3) },
            ObstacleShape::Cylinder { radius: 0.1, half_length: 0.3 },
            ObstacleShape::Capsule { radius: 0.1, half_length: 0.3 },
            ObstacleShape::ConvexMesh {
                points: vec![
                    Vector3::new(0.1, -0.3, -0.3),
                    Vector3::new(0.1, 0.3, -0.3),
                    Vector3::new(0.1, 0.0, 0.3),
                    Vector3::new(-0.2, 0.0, 0.0),
                ],
            },
            ObstacleShape::TriMesh {
                vertices: vec![
                    Vector3::new(0.1, -1.0, -1.0),
                    Vector3::new(0.1, 1.0, -1.0),
                    Vector3::new(0.1, 0.0, 1.0),
                ],
                triangles: vec![[0, 1, 2]],
            },
        ];
        let mut q = ProximityQuery::new();
        for shape in shapes {
            let kind = shape.kind();
            let s = set(shape);
            let p = q.capsule(&a, &b, 0.01, &s.entries()[0], 0.5).unwrap_or_else(|| panic!("{kind}: none"));
            assert!((p.distance - 0.09).abs() < 1e-6, "{kind}: {}", p.distance);
            assert!((p.normal - Vector3::x()).norm() < 1e-6, "{kind}: {}", p.normal);
            assert!(q.capsule(&a, &b, 0.01, &s.entries()[0], 0.05).is_none(), "{kind}: beyond max_dist");
        }
    }

    #[test]
    fn penetration_is_negative_with_outward_normal() {
        let s = set(ObstacleShape::Box { half_extents: Vector3::new(0.1, 0.3, 0.3) });
        let mut q = ProximityQuery::new();
        let p = q.capsule(&Vector3::new(0.08, 0.0, -0.05), &Vector3::new(0.08, 0.0, 0.05), 0.01, &s.entries()[0], 0.1);
        let p = p.unwrap();
        assert!((p.distance + 0.03).abs() < 1e-6, "{}", p.distance);
        assert!((p.normal - Vector3::x()).norm() < 1e-6, "{}", p.normal);
        let s = set(ObstacleShape::Sphere { radius: 0.1 });
        let p = q.capsule(&Vector3::new(0.05, 0.0, 0.0), &Vector3::new(0.05, 0.0, 0.1), 0.01, &s.entries()[0], 0.1);
        assert!((p.unwrap().distance + 0.06).abs() < 1e-12);
    }

    #[test]
    fn inside_a_tunnel_the_wall_is_around() {
        let s = set(ObstacleShape::Tunnel(Tunnel {
            block_half_extents: Vector3::new(0.3, 0.3, 0.2),
            centreline: vec![Vector3::new(0.0, 0.0, -0.3), Vector3::new(0.0, 0.0, 0.3)],
            radius: 0.06,
        }));
        let mut q = ProximityQuery::new();
        let p = q.capsule(&Vector3::new(0.02, 0.0, -0.1), &Vector3::new(0.02, 0.0, 0.1), 0.01, &s.entries()[0], 0.1);
        let p = p.unwrap();
        assert!((p.distance - 0.03).abs() < 1e-12, "{}", p.distance);
        assert!((p.normal + Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn segments() {
        let (s, t) = segment_segment(
            &Vector3::new(0.0, 0.0, 0.0),
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(0.5, -1.0, 1.0),
            &Vector3::new(0.5, 1.0, 1.0),
        );
        assert!((s - 0.5).abs() < 1e-15 && (t - 0.5).abs() < 1e-15);
    }
}
