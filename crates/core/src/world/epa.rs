//! Penetration depth between two convex shapes (the Expanding Polytope Algorithm) in buffers of fixed capacity, so
//! that a penetrating query never allocates, whatever the shapes and however many of them overlap the arm.
//!
//! parry's `query::epa::EPA` keeps its buffers between queries, but they are private and grow on demand: a query
//! that expands the polytope further than any before it reallocates (issue 11: several obstacles overlapping the
//! arm made `wa_tick` allocate after warm-up), and no warm-up can rule that out. This is the same algorithm, step
//! for step and operation for operation (parry3d 0.31.1, `src/query/epa/epa3.rs`, Apache-2.0, by Sébastien Crozet
//! and the dimforge contributors), so its answers are bit for bit parry's; the one change is that every buffer is
//! allocated once, in [`Epa::new`], with room for [`MAX_FACES`] faces, and an expansion that would need more stops
//! and returns its best face so far, as parry's does after its 100 iterations.

use std::collections::BinaryHeap;

use parry3d_f64::math::{DEFAULT_EPSILON, Pose, Vector, orthonormal_subspace_basis};
use parry3d_f64::query::PointQueryWithLocation;
use parry3d_f64::query::gjk::{self, CsoPoint, VoronoiSimplex};
use parry3d_f64::shape::{SupportMap, Triangle, TrianglePointLocation};
use parry3d_f64::utils::ccw_face_normal;

/// Expansion steps before the best face so far is taken (parry's limit).
const MAX_ITERATIONS: usize = 100;
/// Vertices of the polytope: the GJK simplex (at most 4) plus one per step.
const MAX_VERTICES: usize = 4 + MAX_ITERATIONS + 2;
/// Faces (live and deleted) one query may create. A capsule against a box or hull needs tens, against a cylinder
/// a few hundred; beyond this the expansion stops with its best face.
pub const MAX_FACES: usize = 4096;
/// Silhouette edges of one step: at most three per live face.
const MAX_SILHOUETTE: usize = 3 * (2 * MAX_VERTICES);

#[derive(Copy, Clone, PartialEq)]
struct FaceId {
    id: usize,
    neg_dist: f64,
}

impl FaceId {
    fn new(id: usize, neg_dist: f64, tol: f64) -> Option<Self> {
        if neg_dist > tol { None } else { Some(FaceId { id, neg_dist }) }
    }
}

impl Eq for FaceId {}

impl PartialOrd for FaceId {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for FaceId {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        if self.neg_dist < other.neg_dist {
            std::cmp::Ordering::Less
        } else if self.neg_dist > other.neg_dist {
            std::cmp::Ordering::Greater
        } else {
            std::cmp::Ordering::Equal
        }
    }
}

#[derive(Clone)]
struct Face {
    pts: [usize; 3],
    adj: [usize; 3],
    normal: Vector,
    bcoords: [f64; 3],
    deleted: bool,
}

impl Face {
    fn new_with_proj(vertices: &[CsoPoint], bcoords: [f64; 3], pts: [usize; 3], adj: [usize; 3]) -> Self {
        let normal = ccw_face_normal([vertices[pts[0]].point, vertices[pts[1]].point, vertices[pts[2]].point])
            .unwrap_or(Vector::ZERO);
        Face { pts, bcoords, adj, normal, deleted: false }
    }

    fn new(vertices: &[CsoPoint], pts: [usize; 3], adj: [usize; 3]) -> (Self, bool) {
        let tri = Triangle::new(vertices[pts[0]].point, vertices[pts[1]].point, vertices[pts[2]].point);
        let (proj, loc) = tri.project_local_point_and_get_location(Vector::ZERO, true);
        match loc {
            TrianglePointLocation::OnVertex(_) | TrianglePointLocation::OnEdge(_, _) => {
                let eps_tol = DEFAULT_EPSILON * 100.0;
                let bcoords = loc.barycentric_coordinates().unwrap_or([0.0; 3]);
                (Self::new_with_proj(vertices, bcoords, pts, adj), proj.is_inside_eps(Vector::ZERO, eps_tol))
            }
            TrianglePointLocation::OnFace(_, bcoords) => (Self::new_with_proj(vertices, bcoords, pts, adj), true),
            _ => (Self::new_with_proj(vertices, [0.0; 3], pts, adj), false),
        }
    }

    fn closest_points(&self, vertices: &[CsoPoint]) -> (Vector, Vector) {
        let [a, b, c] = self.pts.map(|i| vertices[i]);
        (
            a.orig1 * self.bcoords[0] + b.orig1 * self.bcoords[1] + c.orig1 * self.bcoords[2],
            a.orig2 * self.bcoords[0] + b.orig2 * self.bcoords[1] + c.orig2 * self.bcoords[2],
        )
    }

    fn next_ccw_pt_id(&self, id: usize) -> usize {
        if self.pts[0] == id {
            1
        } else if self.pts[1] == id {
            2
        } else {
            0
        }
    }

    fn can_be_seen_by(&self, vertices: &[CsoPoint], point: usize, opp_pt_id: usize) -> bool {
        let p0 = &vertices[self.pts[opp_pt_id]].point;
        let p1 = &vertices[self.pts[(opp_pt_id + 1) % 3]].point;
        let p2 = &vertices[self.pts[(opp_pt_id + 2) % 3]].point;
        let pt = &vertices[point].point;
        (*pt - *p0).dot(self.normal) >= -gjk::eps_tol() || Triangle::new(*p1, *p2, *pt).is_affinely_dependent()
    }
}

struct SilhouetteEdge {
    face_id: usize,
    opp_pt_id: usize,
}

/// The EPA's buffers, allocated once; [`Epa::closest_points`] never grows them.
pub struct Epa {
    vertices: Vec<CsoPoint>,
    faces: Vec<Face>,
    silhouette: Vec<SilhouetteEdge>,
    heap: BinaryHeap<FaceId>,
    /// Set when a step's silhouette would not fit: the step is abandoned.
    overflow: bool,
}

impl Default for Epa {
    fn default() -> Self {
        Self::new()
    }
}

impl Epa {
    /// Buffers with room for the largest query (this allocates; once).
    pub fn new() -> Self {
        Epa {
            vertices: Vec::with_capacity(MAX_VERTICES),
            faces: Vec::with_capacity(MAX_FACES),
            silhouette: Vec::with_capacity(MAX_SILHOUETTE),
            heap: BinaryHeap::with_capacity(MAX_FACES),
            overflow: false,
        }
    }

    fn reset(&mut self) {
        self.vertices.clear();
        self.faces.clear();
        self.heap.clear();
        self.silhouette.clear();
        self.overflow = false;
    }

    /// The best face's closest points and normal: the answer when the expansion stops.
    fn answer(&self, best: FaceId) -> Option<(Vector, Vector, Vector)> {
        let face = &self.faces[best.id];
        let (p1, p2) = face.closest_points(&self.vertices);
        Some((p1, p2, face.normal))
    }

    /// Closest points on `g1` and `g2` (`g2` at `pos12` in `g1`'s frame) and the normal, for shapes that
    /// penetrate, from the GJK simplex that encloses the origin; as parry's `EPA::closest_points`. Allocates
    /// nothing.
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
        let eps = DEFAULT_EPSILON;
        let eps_tol = eps * 100.0;
        self.reset();
        for i in 0..simplex.dimension() + 1 {
            self.vertices.push(*simplex.point(i));
        }
        if simplex.dimension() == 0 {
            // A single point on the CSO boundary (exact touching): a second vertex from an axis direction.
            let candidates = [Vector::X, Vector::Y, Vector::Z, -Vector::X, -Vector::Y, -Vector::Z];
            let sep_tol = gjk::eps_tol();
            let first = self.vertices[0].point;
            let bootstrap = candidates.iter().find_map(|dir| {
                let pt = CsoPoint::from_shapes(pos12, g1, g2, *dir);
                ((pt.point - first).length_squared() > sep_tol * sep_tol).then_some(pt)
            });
            match bootstrap {
                Some(pt) => self.vertices.push(pt),
                None => {
                    let v = self.vertices[0];
                    return Some((v.orig1, v.orig2, Vector::Y));
                }
            }
        }
        // Tolerance for degenerate faces, relative to the coordinates' magnitude (parry issue 415).
        let dist_tol = {
            let scale = self.vertices.iter().map(|v| v.point.length()).fold(0.0, f64::max);
            gjk::eps_tol() * scale.max(1.0)
        };

        if simplex.dimension() == 3 {
            let dp1 = self.vertices[1] - self.vertices[0];
            let dp2 = self.vertices[2] - self.vertices[0];
            let dp3 = self.vertices[3] - self.vertices[0];
            if dp1.cross(dp2).dot(dp3) > 0.0 {
                self.vertices.swap(1, 2)
            }
            let pts = [[0, 1, 2], [1, 3, 2], [0, 2, 3], [0, 3, 1]];
            let adj = [[3, 1, 2], [3, 2, 0], [0, 1, 3], [2, 1, 0]];
            let mut any_inside = false;
            for k in 0..4 {
                let (face, inside) = Face::new(&self.vertices, pts[k], adj[k]);
                self.faces.push(face);
                if inside {
                    // As parry: face k's distance taken at vertex k.
                    let dist = self.faces[k].normal.dot(self.vertices[k].point);
                    self.heap.push(FaceId::new(k, -dist, dist_tol)?);
                    any_inside = true;
                }
            }
            if !any_inside {
                return None;
            }
        } else {
            if self.vertices.len() == 2 {
                let dpt = self.vertices[1] - self.vertices[0];
                orthonormal_subspace_basis(&[dpt], |dir| {
                    self.vertices.push(CsoPoint::from_shapes(pos12, g1, g2, dir));
                    false
                });
            }
            let (face1, _) = Face::new(&self.vertices, [0, 1, 2], [1, 1, 1]);
            let (face2, _) = Face::new(&self.vertices, [0, 2, 1], [0, 0, 0]);
            self.faces.push(face1);
            self.faces.push(face2);
            self.heap.push(FaceId::new(0, 0.0, dist_tol)?);
            self.heap.push(FaceId::new(1, 0.0, dist_tol)?);
        }

        let mut niter = 0;
        let mut max_dist = f64::MAX;
        let mut best_face_id = *self.heap.peek()?;
        let mut old_dist = 0.0;

        while let Some(face_id) = self.heap.pop() {
            let face = self.faces[face_id.id].clone();
            if face.deleted {
                continue;
            }
            if self.vertices.len() == MAX_VERTICES {
                break;
            }
            let cso_point = CsoPoint::from_shapes(pos12, g1, g2, face.normal);
            let support_point_id = self.vertices.len();
            self.vertices.push(cso_point);

            let candidate_max_dist = cso_point.point.dot(face.normal);
            if candidate_max_dist < max_dist {
                best_face_id = face_id;
                max_dist = candidate_max_dist;
            }
            let curr_dist = -face_id.neg_dist;
            if max_dist - curr_dist < eps_tol
                // Stuck (no new points will be found): accept.
                || ((curr_dist - old_dist).abs() < eps && candidate_max_dist < max_dist)
            {
                return self.answer(best_face_id);
            }
            old_dist = curr_dist;
            self.faces[face_id.id].deleted = true;

            let adj_opp_pt_id1 = self.faces[face.adj[0]].next_ccw_pt_id(face.pts[0]);
            let adj_opp_pt_id2 = self.faces[face.adj[1]].next_ccw_pt_id(face.pts[1]);
            let adj_opp_pt_id3 = self.faces[face.adj[2]].next_ccw_pt_id(face.pts[2]);
            self.compute_silhouette(support_point_id, face.adj[0], adj_opp_pt_id1);
            self.compute_silhouette(support_point_id, face.adj[1], adj_opp_pt_id2);
            self.compute_silhouette(support_point_id, face.adj[2], adj_opp_pt_id3);

            let first_new_face_id = self.faces.len();
            if self.silhouette.is_empty() {
                return None;
            }
            // The one departure from parry: a step whose faces would not fit stops the expansion.
            if self.overflow
                || self.faces.len() + self.silhouette.len() > MAX_FACES
                || self.heap.len() + self.silhouette.len() > MAX_FACES
            {
                return self.answer(best_face_id);
            }
            for k in 0..self.silhouette.len() {
                let (edge_face, edge_opp) = (self.silhouette[k].face_id, self.silhouette[k].opp_pt_id);
                if !self.faces[edge_face].deleted {
                    let new_face_id = self.faces.len();
                    let face_adj = &mut self.faces[edge_face];
                    let pt_id1 = face_adj.pts[(edge_opp + 2) % 3];
                    let pt_id2 = face_adj.pts[(edge_opp + 1) % 3];
                    let pts = [pt_id1, pt_id2, support_point_id];
                    let adj = [edge_face, new_face_id + 1, new_face_id - 1];
                    let new_face = Face::new(&self.vertices, pts, adj);
                    face_adj.adj[(edge_opp + 1) % 3] = new_face_id;
                    self.faces.push(new_face.0);
                    if new_face.1 {
                        let pt = self.vertices[self.faces[new_face_id].pts[0]].point;
                        let dist = self.faces[new_face_id].normal.dot(pt);
                        if dist < curr_dist {
                            // Numerical trouble: the popped face is the answer.
                            let points = face.closest_points(&self.vertices);
                            return Some((points.0, points.1, face.normal));
                        }
                        self.heap.push(FaceId::new(new_face_id, -dist, dist_tol)?);
                    }
                }
            }
            if first_new_face_id == self.faces.len() {
                return None;
            }
            self.faces[first_new_face_id].adj[2] = self.faces.len() - 1;
            let last = self.faces.len() - 1;
            self.faces[last].adj[1] = first_new_face_id;
            self.silhouette.clear();
            niter += 1;
            if niter > MAX_ITERATIONS {
                break;
            }
        }
        self.answer(best_face_id)
    }

    fn compute_silhouette(&mut self, point: usize, id: usize, opp_pt_id: usize) {
        if self.faces[id].deleted || self.overflow {
            return;
        }
        if !self.faces[id].can_be_seen_by(&self.vertices, point, opp_pt_id) {
            if self.silhouette.len() == MAX_SILHOUETTE {
                self.overflow = true;
                return;
            }
            self.silhouette.push(SilhouetteEdge { face_id: id, opp_pt_id });
        } else {
            self.faces[id].deleted = true;
            let adj_pt_id1 = (opp_pt_id + 2) % 3;
            let adj_pt_id2 = opp_pt_id;
            let adj1 = self.faces[id].adj[adj_pt_id1];
            let adj2 = self.faces[id].adj[adj_pt_id2];
            let adj_opp_pt_id1 = self.faces[adj1].next_ccw_pt_id(self.faces[id].pts[adj_pt_id1]);
            let adj_opp_pt_id2 = self.faces[adj2].next_ccw_pt_id(self.faces[id].pts[adj_pt_id2]);
            self.compute_silhouette(point, adj1, adj_opp_pt_id1);
            self.compute_silhouette(point, adj2, adj_opp_pt_id2);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::query::gjk::GJKResult;
    use parry3d_f64::shape::{Cuboid, Cylinder, Segment};

    /// The port answers exactly as parry's EPA (bit for bit) on penetrating segment–box and segment–cylinder
    /// pairs from many starting simplices, and reaches no capacity on them.
    #[test]
    fn answers_as_parry_does() {
        let (cuboid, cylinder) = (Cuboid::new(Vector::new(0.03, 0.04, 0.05)), Cylinder::new(0.05, 0.03));
        let (mut simplex, mut ours, mut theirs) =
            (VoronoiSimplex::new(), Epa::new(), parry3d_f64::query::epa::EPA::new());
        let mut compared = 0;
        for k in 0..400 {
            let t = k as f64 * 0.173;
            let seg = Segment::new(
                Vector::new(0.01 * t.sin(), 0.01 * t.cos(), -0.05),
                Vector::new(0.02 * (2.0 * t).cos(), 0.015 * t.sin(), 0.06),
            );
            let pose = Pose::from_parts(
                Vector::new(0.005 * (3.0 * t).sin(), 0.0, 0.01 * t.cos()),
                parry3d_f64::math::Rotation::from_axis_angle(Vector::new(0.3, 0.2 * t.cos(), 0.1).normalize(), 0.3 * t),
            );
            compare(&seg, &cuboid, &pose, &mut simplex, &mut ours, &mut theirs);
            compare(&seg, &cylinder, &pose, &mut simplex, &mut ours, &mut theirs);
            compared += 2;
        }
        assert_eq!(compared, 800);
    }

    fn compare<G: SupportMap>(
        seg: &Segment,
        shape: &G,
        pose: &Pose,
        simplex: &mut VoronoiSimplex,
        ours: &mut Epa,
        theirs: &mut parry3d_f64::query::epa::EPA,
    ) {
        simplex.reset(CsoPoint::from_shapes(pose, seg, shape, Vector::X));
        let gjk = gjk::closest_points(pose, seg, shape, 1.0, true, simplex);
        assert!(matches!(gjk, GJKResult::Intersection), "the pair should penetrate");
        let a = ours.closest_points(pose, seg, shape, simplex);
        let b = theirs.closest_points(pose, seg, shape, simplex);
        assert_eq!(a.map(|(p, q, n)| [p, q, n]), b.map(|(p, q, n)| [p, q, n]));
        assert!(!ours.overflow);
    }
}
