//! Penetration depth between two convex shapes by the Expanding Polytope Algorithm, in buffers of fixed capacity,
//! so that a penetrating query never allocates, whatever the shapes and however many of them overlap the arm.
//!
//! The algorithm is van den Bergen's (G. van den Bergen, "Proximity Queries and Penetration Depth Computation on
//! 3D Game Objects", Game Developers Conference, 2001). GJK ends, for shapes that overlap, with a simplex of the
//! Minkowski difference g1 − g2 (the CSO) that holds the origin. That simplex is grown to a tetrahedron if it has
//! fewer than four points (support points off its line or plane; the origin then lies on the tetrahedron's
//! boundary, which is enough). Then, step by step, the polytope's face whose plane is closest to the origin is
//! taken, and the CSO's support point along its outward normal found: if that point is no farther along the
//! normal than the face's plane (within a tolerance relative to the polytope's size), the face's plane is the
//! CSO's boundary and its distance the penetration depth. Otherwise every face that sees the new point is removed
//! and the rim of the hole they leave (the silhouette, a cycle of edges) is joined to the point by new faces. The
//! closest points are the origin's projection on the face, in the face's barycentric coordinates, applied to the
//! points on each shape its corners came from.
//!
//! Why fixed capacity: parry's `query::epa::EPA` keeps its buffers between queries, but they grow on demand, so a
//! query that expands the polytope further than any before it allocates (issue 11: several obstacles overlapping
//! the arm made `wa_tick` allocate after warm-up), and no warm-up can rule that out. Here every buffer is
//! allocated once, in [`Epa::new`], with room for [`MAX_FACES`] faces; a step that would need more room, or whose
//! geometry is too degenerate to join safely (a silhouette that is not one cycle, a sliver face, a face that would
//! leave the origin outside), is not taken, and the best face so far is the answer, as it is after
//! `MAX_ITERATIONS` steps. A query never panics and never answers NaN: it answers `None` instead.

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::gjk::{CsoPoint, VoronoiSimplex};
use parry3d_f64::shape::SupportMap;

/// Expansion steps before the best face so far is the answer.
const MAX_ITERATIONS: usize = 100;
/// Corners of the polytope: the starting tetrahedron plus one per step.
const MAX_POINTS: usize = 4 + MAX_ITERATIONS;
/// Faces (live and removed) one query may create. A capsule against a box or hull needs tens, against a cylinder
/// a few hundred; a step that would need more is not taken.
pub const MAX_FACES: usize = 4096;
/// Termination: the support point is at most this far (relative to the polytope's size) beyond the face's plane.
const REL_TOLERANCE: f64 = 1e-10;
/// Below this (relative) a face, a line or a tetrahedron is taken as degenerate.
const REL_DEGENERATE: f64 = 1e-10;

/// A triangle of the polytope, corners counter-clockwise seen from outside.
#[derive(Copy, Clone)]
struct Facet {
    corners: [usize; 3],
    /// `neighbours[i]` shares the edge from `corners[i]` to `corners[(i + 1) % 3]`.
    neighbours: [usize; 3],
    /// Outward unit normal.
    normal: Vector,
    /// Signed distance of the face's plane from the origin along `normal`.
    offset: f64,
    live: bool,
    /// The step that found this face to see the new point (so it is to be removed).
    doomed_at: u32,
}

/// An edge of the silhouette, as the removed face that owned it ran it, with the face kept on its other side.
#[derive(Copy, Clone)]
struct RimEdge {
    from: usize,
    to: usize,
    kept: usize,
    /// The edge's index in `kept`.
    kept_edge: usize,
    /// The rim edge that starts where this one ends, and the one that ends where this one starts.
    next: usize,
    prev: usize,
    normal: Vector,
    offset: f64,
}

/// The EPA's buffers, allocated once; [`Epa::closest_points`] never grows them.
pub struct Epa {
    points: Vec<CsoPoint>,
    facets: Vec<Facet>,
    rim: Vec<RimEdge>,
    /// Faces still to look across, in the search for the faces that see a new point.
    stack: Vec<usize>,
    /// Faces that see the new point.
    doomed: Vec<usize>,
    step: u32,
    /// Set when a step was not taken for want of room (tests read it).
    out_of_room: bool,
}

impl Default for Epa {
    fn default() -> Self {
        Self::new()
    }
}

/// Unit normal and offset of the plane through `a`, `b`, `c` (counter-clockwise), if it is not a sliver.
fn plane(a: Vector, b: Vector, c: Vector) -> Option<(Vector, f64)> {
    let (e1, e2) = (b - a, c - a);
    let cross = e1.cross(e2);
    let len = cross.length();
    let scale = e1.length() * e2.length();
    if !(len.is_finite() && scale.is_finite()) || len <= REL_DEGENERATE * scale || len == 0.0 {
        return None;
    }
    let normal = cross / len;
    Some((normal, normal.dot(a)))
}

impl Epa {
    /// Buffers with room for the largest query (this allocates; once).
    pub fn new() -> Self {
        Epa {
            points: Vec::with_capacity(MAX_POINTS),
            facets: Vec::with_capacity(MAX_FACES),
            rim: Vec::with_capacity(MAX_FACES),
            stack: Vec::with_capacity(MAX_FACES),
            doomed: Vec::with_capacity(MAX_FACES),
            step: 0,
            out_of_room: false,
        }
    }

    /// Closest points on `g1` and `g2` (`g2` at `pos12` in `g1`'s frame) and the unit normal, all in `g1`'s frame,
    /// for shapes that penetrate, from the GJK simplex that encloses the origin. The normal is the outward normal
    /// of the Minkowski difference g1 − g2 at its boundary point closest to the origin, so `(p2 − p1) · n` is
    /// minus the penetration depth (as parry's `EPA::closest_points` answers). `None` if the simplex or the
    /// shapes are too degenerate for an answer. Allocates nothing.
    pub fn closest_points<G1, G2>(
        &mut self,
        pos12: &Pose,
        g1: &G1,
        g2: &G2,
        simplex: &VoronoiSimplex,
    ) -> Option<(Vector, Vector, Vector)>
    where
        G1: ?Sized + SupportMap,
        G2: ?Sized + SupportMap,
    {
        self.points.clear();
        self.facets.clear();
        self.step = 0;
        self.out_of_room = false;
        let support = |dir: Vector| CsoPoint::from_shapes(pos12, g1, g2, dir);

        for i in 0..(simplex.dimension() + 1).min(4) {
            let p = *simplex.point(i);
            if !(p.point.is_finite() && p.orig1.is_finite() && p.orig2.is_finite()) {
                return None;
            }
            self.points.push(p);
        }
        while self.points.len() < 4 {
            let grown = match self.points.len() {
                1 => self.grow_from_point(support),
                2 => self.grow_from_line(support),
                _ => self.grow_from_plane(support),
            };
            if !grown {
                return None;
            }
        }
        let scale = self.points.iter().map(|p| p.point.length()).fold(0.0, f64::max);
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let tolerance = REL_TOLERANCE * scale;
        if !self.tetrahedron(REL_DEGENERATE * scale) {
            return None;
        }

        let mut best = self.closest_facet()?;
        for _ in 0..MAX_ITERATIONS {
            let facet = self.facets[best];
            let w = support(facet.normal);
            if !(w.point.is_finite() && w.orig1.is_finite() && w.orig2.is_finite()) {
                break;
            }
            if w.point.dot(facet.normal) - facet.offset <= tolerance {
                break;
            }
            if self.points.len() == MAX_POINTS {
                self.out_of_room = true;
                break;
            }
            self.points.push(w);
            if !self.expand(self.points.len() - 1, best, tolerance) {
                break;
            }
            // The closest plane only recedes as the polytope grows; if it came nearer, rounding has bent the
            // polytope, and the face before is the answer.
            let next = self.closest_facet()?;
            if self.facets[next].offset < facet.offset - tolerance {
                break;
            }
            best = next;
        }
        self.answer(best)
    }

    /// A second point, the support point farthest from the first among the six axis directions.
    fn grow_from_point(&mut self, support: impl Fn(Vector) -> CsoPoint) -> bool {
        let a = self.points[0].point;
        let mut far: Option<(f64, CsoPoint)> = None;
        for dir in [Vector::X, -Vector::X, Vector::Y, -Vector::Y, Vector::Z, -Vector::Z] {
            let p = support(dir);
            let d = (p.point - a).length();
            if d.is_finite() && p.point.is_finite() && far.is_none_or(|(best, _)| d > best) {
                far = Some((d, p));
            }
        }
        match far {
            Some((d, p)) if d > REL_DEGENERATE * (a.length() + d) => {
                self.points.push(p);
                true
            }
            _ => false,
        }
    }

    /// A third point, the support point farthest from the line of the two, among directions across it.
    fn grow_from_line(&mut self, support: impl Fn(Vector) -> CsoPoint) -> bool {
        let (a, b) = (self.points[0].point, self.points[1].point);
        let Some(axis) = (b - a).try_normalize() else { return false };
        let least = if axis.x.abs() <= axis.y.abs() && axis.x.abs() <= axis.z.abs() {
            Vector::X
        } else if axis.y.abs() <= axis.z.abs() {
            Vector::Y
        } else {
            Vector::Z
        };
        let Some(u) = axis.cross(least).try_normalize() else { return false };
        let v = axis.cross(u);
        let mut far: Option<(f64, CsoPoint)> = None;
        for dir in [u, -u, v, -v, u + v, -u - v, u - v, v - u] {
            let p = support(dir);
            let d = (p.point - a).cross(axis).length();
            if d.is_finite() && p.point.is_finite() && far.is_none_or(|(best, _)| d > best) {
                far = Some((d, p));
            }
        }
        match far {
            Some((d, p)) if d > REL_DEGENERATE * (a.length() + b.length() + d) => {
                self.points.push(p);
                true
            }
            _ => false,
        }
    }

    /// A fourth point, the support point farther from the plane of the three, on either side.
    fn grow_from_plane(&mut self, support: impl Fn(Vector) -> CsoPoint) -> bool {
        let (a, b, c) = (self.points[0].point, self.points[1].point, self.points[2].point);
        let Some(n) = (b - a).cross(c - a).try_normalize() else { return false };
        let (p, q) = (support(n), support(-n));
        let (dp, dq) = (n.dot(p.point - a).abs(), n.dot(q.point - a).abs());
        let (far, d) = if dp >= dq { (p, dp) } else { (q, dq) };
        let size = a.length() + b.length() + c.length();
        if far.point.is_finite() && d.is_finite() && d > REL_DEGENERATE * (size + d) {
            self.points.push(far);
            true
        } else {
            false
        }
    }

    /// The four faces of the tetrahedron of the four points, outward and linked; false if it is flat or leaves
    /// the origin outside.
    fn tetrahedron(&mut self, slack: f64) -> bool {
        let p = |i: usize| self.points[i].point;
        let volume = (p(1) - p(0)).cross(p(2) - p(0)).dot(p(3) - p(0));
        let size = (p(1) - p(0)).length() * (p(2) - p(0)).length() * (p(3) - p(0)).length();
        if !(volume.is_finite() && volume.abs() > REL_DEGENERATE * size) {
            return false;
        }
        for (i, j, k, opposite) in [(0, 1, 2, 3), (0, 3, 1, 2), (1, 3, 2, 0), (2, 3, 0, 1)] {
            let (mut j, mut k) = (j, k);
            if (p(j) - p(i)).cross(p(k) - p(i)).dot(p(opposite) - p(i)) > 0.0 {
                std::mem::swap(&mut j, &mut k);
            }
            let Some((normal, offset)) = plane(p(i), p(j), p(k)) else { return false };
            if offset < -slack {
                return false;
            }
            self.facets.push(Facet {
                corners: [i, j, k],
                neighbours: [usize::MAX; 3],
                normal,
                offset,
                live: true,
                doomed_at: 0,
            });
        }
        // Each edge of a face is shared, reversed, by one other face.
        for f in 0..4 {
            for e in 0..3 {
                let (from, to) = (self.facets[f].corners[e], self.facets[f].corners[(e + 1) % 3]);
                let Some(g) = (0..4).find(|&g| g != f && self.edge_index(g, to, from).is_some()) else {
                    return false;
                };
                self.facets[f].neighbours[e] = g;
            }
        }
        true
    }

    /// The index of the edge from `from` to `to` in face `f`.
    fn edge_index(&self, f: usize, from: usize, to: usize) -> Option<usize> {
        let c = self.facets[f].corners;
        (0..3).find(|&e| c[e] == from && c[(e + 1) % 3] == to)
    }

    /// The live face whose plane is closest to the origin.
    fn closest_facet(&self) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, f) in self.facets.iter().enumerate() {
            if f.live && best.is_none_or(|(_, d)| f.offset < d) {
                best = Some((i, f.offset));
            }
        }
        best.map(|(i, _)| i)
    }

    /// Removes the faces that see point `w` (starting from `seen`, which does) and joins the silhouette to `w`.
    /// Checks everything before changing anything: false (and the polytope as it was) if the step cannot be
    /// taken.
    fn expand(&mut self, w: usize, seen: usize, slack: f64) -> bool {
        self.step += 1;
        let (step, wp) = (self.step, self.points[w].point);
        self.rim.clear();
        self.stack.clear();
        self.doomed.clear();
        self.facets[seen].doomed_at = step;
        self.doomed.push(seen);
        self.stack.push(seen);
        while let Some(f) = self.stack.pop() {
            for e in 0..3 {
                let g = self.facets[f].neighbours[e];
                if self.facets[g].doomed_at == step {
                    continue;
                }
                let (from, to) = (self.facets[f].corners[e], self.facets[f].corners[(e + 1) % 3]);
                if self.facets[g].normal.dot(wp) - self.facets[g].offset > 0.0 {
                    if self.doomed.len() == self.doomed.capacity() || self.stack.len() == self.stack.capacity() {
                        self.out_of_room = true;
                        return self.undo(step);
                    }
                    self.facets[g].doomed_at = step;
                    self.doomed.push(g);
                    self.stack.push(g);
                } else {
                    let Some(kept_edge) = self.edge_index(g, to, from) else { return self.undo(step) };
                    if self.rim.len() == self.rim.capacity() {
                        self.out_of_room = true;
                        return self.undo(step);
                    }
                    let Some((normal, offset)) = plane(self.points[from].point, self.points[to].point, wp) else {
                        return self.undo(step);
                    };
                    if offset < -slack {
                        return self.undo(step);
                    }
                    let edge =
                        RimEdge { from, to, kept: g, kept_edge, next: usize::MAX, prev: usize::MAX, normal, offset };
                    self.rim.push(edge);
                }
            }
        }
        let n = self.rim.len();
        if n < 3 {
            return self.undo(step);
        }
        if self.facets.len() + n > MAX_FACES {
            self.out_of_room = true;
            return self.undo(step);
        }
        // The silhouette must be one cycle through distinct corners.
        for k in 0..n {
            let (from, to) = (self.rim[k].from, self.rim[k].to);
            if self.rim.iter().filter(|r| r.from == from).count() != 1 {
                return self.undo(step);
            }
            match self.rim.iter().position(|r| r.from == to) {
                Some(next) => {
                    self.rim[k].next = next;
                    self.rim[next].prev = k;
                }
                None => return self.undo(step),
            }
        }
        let (mut k, mut walked) = (0, 0);
        loop {
            k = self.rim[k].next;
            walked += 1;
            if k == 0 || walked > n {
                break;
            }
        }
        if walked != n {
            return self.undo(step);
        }
        // Commit: the doomed faces go, one new face per silhouette edge.
        for &f in &self.doomed {
            self.facets[f].live = false;
        }
        let base = self.facets.len();
        for k in 0..n {
            let r = self.rim[k];
            self.facets[r.kept].neighbours[r.kept_edge] = base + k;
            self.facets.push(Facet {
                corners: [r.from, r.to, w],
                neighbours: [r.kept, base + r.next, base + r.prev],
                normal: r.normal,
                offset: r.offset,
                live: true,
                doomed_at: 0,
            });
        }
        true
    }

    /// Abandons a step: the faces marked as seeing the new point are unmarked (they stay).
    fn undo(&mut self, step: u32) -> bool {
        for &f in &self.doomed {
            if self.facets[f].doomed_at == step {
                self.facets[f].doomed_at = 0;
            }
        }
        false
    }

    /// The closest points and normal that face `f` gives: the origin's projection on it, in barycentric
    /// coordinates (clamped into the triangle), applied to the shapes' points.
    fn answer(&self, f: usize) -> Option<(Vector, Vector, Vector)> {
        let facet = &self.facets[f];
        let [a, b, c] = facet.corners.map(|i| self.points[i]);
        let q = facet.normal * facet.offset;
        let (v0, v1, v2) = (b.point - a.point, c.point - a.point, q - a.point);
        let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
        let (d20, d21) = (v2.dot(v0), v2.dot(v1));
        let denom = d00 * d11 - d01 * d01;
        if !(denom.is_finite() && denom > 0.0) {
            return None;
        }
        let lb = (d11 * d20 - d01 * d21) / denom;
        let lc = (d00 * d21 - d01 * d20) / denom;
        let mut l = [1.0 - lb - lc, lb, lc].map(|x: f64| x.max(0.0));
        let sum = l[0] + l[1] + l[2];
        if !(sum.is_finite() && sum > 0.0) {
            return None;
        }
        l = l.map(|x| x / sum);
        let p1 = a.orig1 * l[0] + b.orig1 * l[1] + c.orig1 * l[2];
        let p2 = a.orig2 * l[0] + b.orig2 * l[1] + c.orig2 * l[2];
        let n = facet.normal;
        (p1.is_finite() && p2.is_finite() && n.is_finite()).then_some((p1, p2, n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Rotation;
    use parry3d_f64::query::gjk::{self, GJKResult};
    use parry3d_f64::shape::{Ball, Capsule, Cone, ConvexPolyhedron, Cuboid, Cylinder, Segment};

    /// A deterministic stream of numbers in [-1, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
        fn vector(&mut self, scale: f64) -> Vector {
            Vector::new(self.next(), self.next(), self.next()) * scale
        }
        fn pose(&mut self, offset: f64) -> Pose {
            let axis = self.vector(1.0).try_normalize().unwrap_or(Vector::Z);
            Pose::from_parts(self.vector(offset), Rotation::from_axis_angle(axis, 3.0 * self.next()))
        }
    }

    #[derive(Default)]
    struct Worst {
        depth: f64,
        /// Where both expansions converged.
        converged_depth: f64,
        angle: f64,
        compared: usize,
        ties: usize,
        unconverged: usize,
        /// Against the exact depth of a segment in a ball: ours, parry's.
        exact: (f64, f64),
    }

    /// The CSO's extent along unit `n`: the depth of the pair if `n` were the normal.
    fn extent<G1: ?Sized + SupportMap, G2: ?Sized + SupportMap>(pose: &Pose, g1: &G1, g2: &G2, n: Vector) -> f64 {
        CsoPoint::from_shapes(pose, g1, g2, n).point.dot(n)
    }

    /// Our answer against parry's EPA (a black box) for one pair, if GJK finds it penetrating and parry answers.
    fn compare<G1: ?Sized + SupportMap, G2: ?Sized + SupportMap>(
        g1: &G1,
        g2: &G2,
        pose: &Pose,
        ours: &mut Epa,
        theirs: &mut parry3d_f64::query::epa::EPA,
        worst: &mut Worst,
    ) {
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CsoPoint::from_shapes(pose, g1, g2, Vector::X));
        if !matches!(gjk::closest_points(pose, g1, g2, 1.0, true, &mut simplex), GJKResult::Intersection) {
            return;
        }
        let theirs =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| theirs.closest_points(pose, g1, g2, &simplex)));
        let Ok(Some((q1, q2, m))) = theirs else { return };
        if !(q1.is_finite() && q2.is_finite() && m.is_finite()) {
            return;
        }
        let (p1, p2, n) = ours.closest_points(pose, g1, g2, &simplex).expect("an answer where parry has one");
        assert!(!ours.out_of_room);
        assert!((n.length() - 1.0).abs() < 1e-12);
        let (depth, their_depth) = ((p1 - p2).dot(n), (q1 - q2).dot(m));
        assert!(depth >= -1e-12, "a penetration has a positive depth, not {depth}");
        // Our face lies on the CSO's boundary: its extent along our normal is the depth.
        worst.depth = worst.depth.max((depth - their_depth).abs());
        worst.compared += 1;
        // Each face's distance is a lower bound of the depth, its extent along its normal an upper one; where both
        // are within 1e-9 m the expansion converged and its normal is the depth's.
        let (gap, their_gap) = (extent(pose, g1, g2, n) - depth, extent(pose, g1, g2, m) - their_depth);
        assert!(gap < 1e-5, "our face is {gap} m inside the boundary");
        if gap > 1e-9 || their_gap > 1e-9 {
            worst.unconverged += 1;
            return;
        }
        worst.converged_depth = worst.converged_depth.max((depth - their_depth).abs());
        let angle = n.angle_between(m);
        if angle > 1e-3 {
            // A tie: both normals reach the same (least) depth.
            let (ours_reach, theirs_reach) = (extent(pose, g1, g2, n), extent(pose, g1, g2, m));
            assert!(
                (ours_reach - theirs_reach).abs() < 1e-6,
                "normals {n:?} and parry's {m:?} differ by {angle} rad, depths {ours_reach} and {theirs_reach}"
            );
            worst.ties += 1;
        } else {
            worst.angle = worst.angle.max(angle);
        }
    }

    /// Both EPAs against the closed form for a segment in a ball: the ball's radius less its centre's distance
    /// from the segment.
    fn exact_ball(
        seg: &Segment,
        ball: &Ball,
        pose: &Pose,
        ours: &mut Epa,
        theirs: &mut parry3d_f64::query::epa::EPA,
        worst: &mut Worst,
    ) {
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CsoPoint::from_shapes(pose, seg, ball, Vector::X));
        if !matches!(gjk::closest_points(pose, seg, ball, 1.0, true, &mut simplex), GJKResult::Intersection) {
            return;
        }
        let c = pose.translation;
        let t = ((c - seg.a).dot(seg.b - seg.a) / (seg.b - seg.a).length_squared()).clamp(0.0, 1.0);
        let exact = ball.radius - (seg.a + (seg.b - seg.a) * t - c).length();
        let (p1, p2, n) = ours.closest_points(pose, seg, ball, &simplex).expect("an answer");
        worst.exact.0 = worst.exact.0.max(((p1 - p2).dot(n) - exact).abs());
        if let Some((q1, q2, m)) = theirs.closest_points(pose, seg, ball, &simplex) {
            worst.exact.1 = worst.exact.1.max(((q1 - q2).dot(m) - exact).abs());
        }
    }

    /// Depths within 1e-6 m of parry's EPA (1e-9 m, and normals within 1e-3 rad unless both normals reach the
    /// depth, where both expansions converge within their step limits) on penetrating pairs of the arm's segment
    /// and every convex obstacle kind, of a box and a hull, and of a cylinder and a box; and within 1e-6 m of the
    /// exact depth of a segment in a ball.
    #[test]
    fn agrees_with_parry() {
        let mut rng = Lcg(17);
        let hull_points: Vec<Vector> = (0..40).map(|_| rng.vector(0.04)).collect();
        let hull = ConvexPolyhedron::from_convex_hull(&hull_points).expect("a hull");
        let cuboid = Cuboid::new(Vector::new(0.03, 0.04, 0.05));
        let cylinder = Cylinder::new(0.05, 0.03);
        let cone = Cone::new(0.04, 0.03);
        let capsule = Capsule::new(Vector::new(0.0, 0.0, -0.03), Vector::new(0.0, 0.0, 0.03), 0.02);
        let ball = Ball::new(0.035);
        let (mut ours, mut theirs) = (Epa::new(), parry3d_f64::query::epa::EPA::new());
        let mut worst = Worst::default();
        for _ in 0..500 {
            let seg = Segment::new(rng.vector(0.05), rng.vector(0.05));
            let pose = rng.pose(0.02);
            compare(&seg, &cuboid, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&seg, &cylinder, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&seg, &cone, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&seg, &hull, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&seg, &capsule, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&seg, &ball, &pose, &mut ours, &mut theirs, &mut worst);
            exact_ball(&seg, &ball, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&cuboid, &hull, &pose, &mut ours, &mut theirs, &mut worst);
            compare(&cylinder, &cuboid, &pose, &mut ours, &mut theirs, &mut worst);
        }
        eprintln!(
            "compared {}: worst depth difference {:e} m ({:e} m where both converged), worst normal angle {:e} rad \
             ({} ties, {} not converged in the step limit by one or both); segment in ball, worst error against the \
             exact depth: ours {:e} m, parry's {:e} m",
            worst.compared,
            worst.depth,
            worst.converged_depth,
            worst.angle,
            worst.ties,
            worst.unconverged,
            worst.exact.0,
            worst.exact.1
        );
        assert!(worst.exact.0 < 1e-6);
        assert!(worst.compared > 2000, "only {} pairs compared", worst.compared);
        assert!(worst.depth < 1e-6);
        assert!(worst.converged_depth < 1e-9);
        assert!(worst.angle < 1e-3);
    }

    /// Deep penetrations of round and many-faced shapes run to the step limit without growing a buffer, and
    /// every answer is finite.
    #[test]
    fn deep_queries_stay_in_their_buffers() {
        let mut rng = Lcg(3);
        let sphere: Vec<Vector> = (0..600).filter_map(|_| rng.vector(1.0).try_normalize()).map(|v| v * 0.3).collect();
        let hull = ConvexPolyhedron::from_convex_hull(&sphere).expect("a hull");
        let (ball, cylinder) = (Ball::new(0.3), Cylinder::new(0.3, 0.3));
        let mut epa = Epa::new();
        let before = [
            (epa.points.as_ptr() as usize, epa.points.capacity()),
            (epa.facets.as_ptr() as usize, epa.facets.capacity()),
            (epa.rim.as_ptr() as usize, epa.rim.capacity()),
            (epa.stack.as_ptr() as usize, epa.stack.capacity()),
            (epa.doomed.as_ptr() as usize, epa.doomed.capacity()),
        ];
        let (mut answered, mut most_faces) = (0, 0);
        for _ in 0..100 {
            let seg = Segment::new(rng.vector(0.01), rng.vector(0.01));
            let pose = rng.pose(0.01);
            let shapes: [&dyn SupportMap; 3] = [&ball, &cylinder, &hull];
            for shape in shapes {
                let mut simplex = VoronoiSimplex::new();
                simplex.reset(CsoPoint::from_shapes(&pose, &seg, shape, Vector::X));
                if !matches!(gjk::closest_points(&pose, &seg, shape, 1.0, true, &mut simplex), GJKResult::Intersection)
                {
                    continue;
                }
                if let Some((p1, p2, n)) = epa.closest_points(&pose, &seg, shape, &simplex) {
                    assert!(p1.is_finite() && p2.is_finite() && n.is_finite());
                    assert!((p1 - p2).dot(n) > 0.25, "deep inside, the depth is about 0.3");
                    answered += 1;
                }
                most_faces = most_faces.max(epa.facets.len());
            }
        }
        let after = [
            (epa.points.as_ptr() as usize, epa.points.capacity()),
            (epa.facets.as_ptr() as usize, epa.facets.capacity()),
            (epa.rim.as_ptr() as usize, epa.rim.capacity()),
            (epa.stack.as_ptr() as usize, epa.stack.capacity()),
            (epa.doomed.as_ptr() as usize, epa.doomed.capacity()),
        ];
        assert_eq!(before, after, "a buffer grew");
        assert!(answered > 250, "{answered} answers");
        assert!(most_faces > 100, "the expansions stayed shallow ({most_faces} faces)");
        assert!(epa.step as usize >= 10);
    }

    /// Degenerate simplices and shapes (all points at the origin, a flat box, NaN) give `None` or a finite
    /// answer, never a panic.
    #[test]
    fn degenerate_input_never_panics_or_answers_nan() {
        let mut epa = Epa::new();
        let flat = Cuboid::new(Vector::new(0.05, 0.0, 0.05));
        let seg = Segment::new(Vector::new(0.0, 0.0, -0.01), Vector::new(0.0, 0.0, 0.01));
        let point = Segment::new(Vector::ZERO, Vector::ZERO);
        let huge = Cuboid::new(Vector::new(1.9032074393355394e176, 4.367078292963381e-306, 0.1734375));
        let nan = Segment::new(Vector::splat(f64::NAN), Vector::ZERO);
        let shapes: [&dyn SupportMap; 4] = [&flat, &point, &huge, &nan];
        for shape in shapes {
            for pose in [Pose::IDENTITY, Pose::from_translation(Vector::new(5.4e-312, 0.0, 0.0))] {
                for g1 in [&seg, &point] {
                    for start in [Vector::X, Vector::Y, Vector::Z] {
                        let mut simplex = VoronoiSimplex::new();
                        simplex.reset(CsoPoint::from_shapes(&pose, g1, shape, start));
                        let _ = gjk::closest_points(&pose, g1, shape, 1.0, true, &mut simplex);
                        if let Some((p1, p2, n)) = epa.closest_points(&pose, g1, shape, &simplex) {
                            assert!(p1.is_finite() && p2.is_finite() && n.is_finite());
                        }
                    }
                }
            }
        }
    }
}
