//! Triangle meshes of obstacles that have no primitive: the surface of a tunnel's block with its passage, for the
//! physics scene's colliders and the log's 3-D view (the controller uses the exact signed distance instead).
//!
//! The passage is a prism of `SIDES` faces around the centreline whose faces lie at the radius (the polygon is
//! circumscribed: the mesh wall is never nearer the centreline than the true wall, and at most R (1/cos(π/SIDES) − 1)
//! = 0.5 % of R farther, at its edges). Rings at the centreline's vertices are mitred (tilted to the bisecting plane)
//! and framed by parallel transport so the prism does not twist. The passage is clipped to the block; where it crosses
//! a face, its ring is cut by the face's plane and the face is triangulated around that hole.

use nalgebra::{UnitQuaternion, Vector3};

use super::tunnel::{Tunnel, clip_segment as clip};

/// The triangulated convex hull of a point set (the surface a convex-mesh obstacle has for the controller and the
/// physics scene), or `None` for a degenerate set (fewer than four points, all in a plane).
pub fn convex_hull(points: &[Vector3<f64>]) -> Option<Mesh> {
    let pts: Vec<_> = points.iter().map(super::convert::to_glam).collect();
    let hull = parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&pts)?;
    let (v, t) = hull.to_trimesh();
    Some(Mesh { vertices: v.into_iter().map(super::convert::from_glam).collect(), triangles: t })
}

/// Faces of the passage's prism.
pub const SIDES: usize = 32;

/// Largest distance between the passage's rings, m.
pub const RING_SPACING: f64 = 0.03;

/// Thickness of the wall pieces behind the passage's faces, m.
pub const WALL_THICKNESS: f64 = 0.01;

/// A tunnel as the physics scene builds it: the block's faces (around the holes) as one mesh, and the passage's
/// wall as thin convex pieces, each the extrusion of one face of the prism between two rings (8 corners).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TunnelParts {
    /// The block's faces, with the holes, and the bottom of a blind hole.
    pub faces: Mesh,
    /// The wall pieces' corners.
    pub wall: Vec<[Vector3<f64>; 8]>,
}

/// A triangle mesh: vertices and triangles of vertex indices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertices, m.
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    fn vertex(&mut self, v: Vector3<f64>) -> u32 {
        self.vertices.push(v);
        (self.vertices.len() - 1) as u32
    }

    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32) {
        self.triangles.push([a, b, c]);
        self.triangles.push([a, c, d]);
    }
}

/// Which face of the box a surface point is on: (axis, sign).
fn face_of(p: &Vector3<f64>, half: &Vector3<f64>) -> (usize, f64) {
    let k = (0..3).max_by(|&i, &j| (p[i].abs() - half[i]).total_cmp(&(p[j].abs() - half[j]))).unwrap_or(0);
    (k, p[k].signum())
}

/// Corners of face (axis, sign) in counter-clockwise order seen from outside.
fn face_corners(axis: usize, sign: f64, half: &Vector3<f64>) -> [Vector3<f64>; 4] {
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let corner = |a: f64, b: f64| {
        let mut c = Vector3::zeros();
        c[axis] = sign * half[axis];
        c[u] = a * half[u];
        c[v] = b * half[v];
        c
    };
    let cs = [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)];
    if sign > 0.0 { cs } else { [cs[0], cs[3], cs[2], cs[1]] }
}

/// Triangulates a box face with a star-shaped polygonal hole (vertex indices `hole`, around `centre`): each hole
/// vertex is joined to the point of the face's border straight out from the centre, and the border's corners are
/// filled in.
fn face_with_hole(mesh: &mut Mesh, axis: usize, sign: f64, half: &Vector3<f64>, hole: &[u32], centre: Vector3<f64>) {
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let border = |p: Vector3<f64>| {
        let d = p - centre;
        let mut t = f64::INFINITY;
        for k in [u, v] {
            if d[k].abs() > 1e-15 {
                t = t.min(((half[k] * d[k].signum()) - centre[k]) / d[k]);
            }
        }
        let mut b = centre + t * d;
        b[axis] = sign * half[axis];
        b
    };
    // Angle of a point around the face normal, for finding the corners between two border points.
    let angle = |p: &Vector3<f64>| (p[v] - centre[v]).atan2(p[u] - centre[u]);
    let corners = face_corners(axis, sign, half);
    let points: Vec<Vector3<f64>> = hole.iter().map(|&i| border(mesh.vertices[i as usize])).collect();
    let outer: Vec<u32> = points.into_iter().map(|b| mesh.vertex(b)).collect();
    let k = hole.len();
    for i in 0..k {
        let j = (i + 1) % k;
        let (a0, a1) = (angle(&mesh.vertices[outer[i] as usize]), angle(&mesh.vertices[outer[j] as usize]));
        let mut sweep = a1 - a0;
        if sweep.abs() > std::f64::consts::PI {
            sweep -= sweep.signum() * std::f64::consts::TAU;
        }
        // Corners strictly between the two border points, in sweep order.
        let mut between: Vec<(f64, Vector3<f64>)> = corners
            .iter()
            .filter_map(|c| {
                let mut d = angle(c) - a0;
                if sweep > 0.0 {
                    d = d.rem_euclid(std::f64::consts::TAU);
                    (d > 0.0 && d < sweep).then_some((d, *c))
                } else {
                    d = (-d).rem_euclid(std::f64::consts::TAU);
                    (d > 0.0 && d < -sweep).then_some((d, *c))
                }
            })
            .collect();
        between.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut last = outer[i];
        for (_, c) in between {
            let ci = mesh.vertex(c);
            mesh.triangles.push([hole[i], last, ci]);
            last = ci;
        }
        mesh.quad(hole[i], last, outer[j], hole[j]);
    }
}

/// The surface of a tunnel's block with its passage, in the tunnel's frame.
pub fn tunnel(t: &Tunnel) -> Mesh {
    let (mut mesh, wall) = build(t);
    for (quad, _) in wall {
        let ids: Vec<u32> = quad.iter().map(|&p| mesh.vertex(p)).collect();
        mesh.quad(ids[0], ids[1], ids[2], ids[3]);
    }
    mesh
}

/// The tunnel as the physics scene builds it.
pub fn tunnel_parts(t: &Tunnel) -> TunnelParts {
    let (faces, quads) = build(t);
    let wall = quads
        .into_iter()
        .map(|(q, out)| std::array::from_fn(|i| if i < 4 { q[i] } else { q[i - 4] + out * WALL_THICKNESS }))
        .collect();
    TunnelParts { faces, wall }
}

/// The block's faces as a mesh, and the passage's faces as quads (corners in ring order) with their outward normals.
#[allow(clippy::type_complexity)]
fn build(t: &Tunnel) -> (Mesh, Vec<([Vector3<f64>; 4], Vector3<f64>)>) {
    let half = t.block_half_extents;
    let mut mesh = Mesh::default();
    let mut quads = Vec::new();
    // The part of the centreline inside the block, as a polyline with its crossing points.
    let mut inside: Vec<Vector3<f64>> = Vec::new();
    let mut crossings: Vec<usize> = Vec::new(); // indices in `inside` where the passage crosses a face
    for w in t.centreline.windows(2) {
        let Some((t0, t1)) = clip(&w[0], &w[1], &half) else { continue };
        let (a, b) = (w[0] + t0 * (w[1] - w[0]), w[0] + t1 * (w[1] - w[0]));
        if inside.last().is_none_or(|l| (l - a).norm() > 1e-12) {
            if t0 > 0.0 {
                crossings.push(inside.len());
            }
            inside.push(a);
        }
        inside.push(b);
        if t1 < 1.0 {
            crossings.push(inside.len() - 1);
        }
    }
    // Rings at most `RING_SPACING` apart, so that each wall piece is small and the physics scene's broad phase pairs
    // an arm capsule only with the pieces near it.
    let mut dense = Vec::with_capacity(inside.len());
    let mut dense_crossings = Vec::new();
    for (i, p) in inside.iter().enumerate() {
        if i > 0 {
            let prev = inside[i - 1];
            let pieces = ((p - prev).norm() / RING_SPACING).ceil().max(1.0) as usize;
            for k in 1..pieces {
                dense.push(prev + (p - prev) * (k as f64 / pieces as f64));
            }
        }
        if crossings.contains(&i) {
            dense_crossings.push(dense.len());
        }
        dense.push(*p);
    }
    // Where the passage crosses a face, a hole is cut.
    let (inside, holes) = (dense, dense_crossings);
    if inside.len() < 2 {
        // The passage misses the block: a plain box.
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let c = face_corners(axis, sign, &half);
                let ids: Vec<u32> = c.iter().map(|&p| mesh.vertex(p)).collect();
                mesh.quad(ids[0], ids[1], ids[2], ids[3]);
            }
        }
        return (mesh, quads);
    }
    // Rings. Segment j runs from inside[j] to inside[j + 1] with a frame carried along by parallel transport. The
    // ring at a vertex is the segment's prism cut by a plane: the face's plane where the passage crosses a face, the
    // bisecting plane at an interior vertex (a mitre: both segments' prisms meet there in the same polygon, vertex
    // for vertex), the perpendicular plane at a blind end.
    let radius = t.radius / (std::f64::consts::PI / SIDES as f64).cos();
    let n = inside.len();
    let dirs: Vec<Vector3<f64>> = inside.windows(2).map(|w| (w[1] - w[0]).normalize()).collect();
    let mut normals = Vec::with_capacity(dirs.len());
    let mut normal = super::proximity::perpendicular(&dirs[0]);
    for (j, d) in dirs.iter().enumerate() {
        if j > 0
            && let Some(rot) = UnitQuaternion::rotation_between(&dirs[j - 1], d)
        {
            normal = rot * normal;
        }
        normal = (normal - d * normal.dot(d)).normalize();
        normals.push(normal);
    }
    let mut rings: Vec<Vec<u32>> = Vec::with_capacity(n);
    for i in 0..n {
        let j = if i == 0 { 0 } else { i - 1 };
        let (d, nrm) = (dirs[j], normals[j]);
        let bin = d.cross(&nrm);
        // The cutting plane through inside[i]: its normal.
        let cut = if holes.contains(&i) {
            let (axis, _) = face_of(&inside[i], &half);
            let mut f = Vector3::zeros();
            f[axis] = 1.0;
            f
        } else if i > 0 && i + 1 < n {
            (dirs[i - 1] + dirs[i]).normalize()
        } else {
            d
        };
        let ring: Vec<u32> = (0..SIDES)
            .map(|k| {
                let phi = std::f64::consts::TAU * (k as f64 + 0.5) / SIDES as f64;
                let offset = radius * (phi.cos() * nrm + phi.sin() * bin);
                // Slide along the prism's axis onto the cutting plane.
                let p = inside[i] + offset - d * (offset.dot(&cut) / d.dot(&cut));
                mesh.vertex(p)
            })
            .collect();
        rings.push(ring);
    }
    for i in 0..n - 1 {
        for k in 0..SIDES {
            let l = (k + 1) % SIDES;
            let corners =
                [rings[i][k], rings[i][l], rings[i + 1][l], rings[i + 1][k]].map(|v| mesh.vertices[v as usize]);
            let mid = corners.iter().sum::<Vector3<f64>>() / 4.0;
            let (axis, _) = super::tunnel::closest_on_segment(&mid, &inside[i], &inside[i + 1]);
            quads.push((corners, (mid - axis).normalize()));
        }
    }
    // A blind end: close the last ring with a fan.
    if !holes.contains(&(n - 1)) {
        let c = mesh.vertex(inside[n - 1]);
        for k in 0..SIDES {
            mesh.triangles.push([rings[n - 1][k], rings[n - 1][(k + 1) % SIDES], c]);
        }
    }
    // Faces: with a hole where the passage crosses, plain otherwise.
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            match holes.iter().find(|&&i| face_of(&inside[i], &half) == (axis, sign)) {
                Some(&i) => face_with_hole(&mut mesh, axis, sign, &half, &rings[i], inside[i]),
                None => {
                    let c = face_corners(axis, sign, &half);
                    let ids: Vec<u32> = c.iter().map(|&p| mesh.vertex(p)).collect();
                    mesh.quad(ids[0], ids[1], ids[2], ids[3]);
                }
            }
        }
    }
    (mesh, quads)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every vertex lies on the block's surface or on the passage's prism (distance R … R/cos(π/SIDES) from the
    /// centreline, inside the block).
    fn check(t: &Tunnel) -> Mesh {
        let mesh = tunnel(t);
        let outer = t.radius / (std::f64::consts::PI / SIDES as f64).cos();
        for v in &mesh.vertices {
            let (sd, _) = crate::world::tunnel::box_signed_distance(v, &t.block_half_extents);
            let (_, dist) = t.closest_on_centreline(v);
            let on_face = sd.abs() < 1e-9;
            let on_wall = sd <= 1e-9 && dist >= t.radius - 1e-9 && dist <= outer * 1.5;
            // The flat bottom of a blind hole.
            let [.., before, end] = t.centreline[..] else { unreachable!() };
            let on_cap = ((v - end).dot(&(end - before).normalize())).abs() < 1e-9 && (v - end).norm() <= outer + 1e-9;
            assert!(
                on_face || on_wall || on_cap,
                "vertex {v} is neither on the block nor on the wall (sd {sd}, dist {dist})"
            );
        }
        assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < mesh.vertices.len()));
        mesh
    }

    /// The mesh is watertight: every edge is shared by exactly two triangles, except along the block's edges,
    /// where a face around a hole meets a plain face in a T-junction (its border is subdivided, the plain face's
    /// is not) without a gap.
    fn closed(mesh: &Mesh, half: &Vector3<f64>) {
        let mut edges = std::collections::HashMap::new();
        let key = |i: u32| {
            let v = mesh.vertices[i as usize];
            ((v.x * 1e9).round() as i64, (v.y * 1e9).round() as i64, (v.z * 1e9).round() as i64)
        };
        for t in &mesh.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (ka, kb) = (key(a), key(b));
                edges.entry(if ka < kb { (ka, kb) } else { (kb, ka) }).or_insert((0, a, b)).0 += 1;
            }
        }
        let on_block_edge = |i: u32| {
            let v = mesh.vertices[i as usize];
            (0..3).filter(|&k| (v[k].abs() - half[k]).abs() < 1e-9).count() >= 2
        };
        for (count, a, b) in edges.values() {
            assert!(*count == 2 || (on_block_edge(*a) && on_block_edge(*b)), "open edge {a}-{b} ({count} triangles)");
        }
    }

    #[test]
    fn straight_tunnel_is_a_closed_block_with_a_hole() {
        let t = Tunnel::straight(0.3);
        closed(&check(&t), &t.block_half_extents);
    }

    #[test]
    fn parts_are_thin_convex_pieces_behind_the_wall() {
        let t = Tunnel::straight(0.3);
        let parts = tunnel_parts(&t);
        // 0.2 m of passage in rings at most 3 cm apart: 7 rings of pieces.
        assert_eq!(parts.wall.len(), 7 * SIDES);
        for piece in &parts.wall {
            for (i, p) in piece.iter().enumerate() {
                let (_, dist) = t.closest_on_centreline(p);
                let (lo, hi) =
                    if i < 4 { (t.radius, t.radius * 1.01) } else { (t.radius, t.radius * 1.01 + WALL_THICKNESS) };
                assert!(dist >= lo - 1e-9 && dist <= hi + 1e-9, "corner {i} at {dist}");
            }
        }
        assert!(!parts.faces.triangles.is_empty());
    }

    #[test]
    fn bent_and_blind_tunnels() {
        let bent = Tunnel {
            block_half_extents: Vector3::new(0.3, 0.3, 0.2),
            centreline: vec![
                Vector3::new(0.0, 0.0, -0.4),
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(0.05, 0.0, 0.1),
                Vector3::new(0.15, 0.0, 0.4),
            ],
            radius: 0.04,
        };
        closed(&check(&bent), &bent.block_half_extents);
        let blind = Tunnel {
            centreline: vec![Vector3::new(0.0, 0.0, -0.3), Vector3::new(0.0, 0.0, 0.0)],
            ..Tunnel::straight(0.3)
        };
        closed(&check(&blind), &blind.block_half_extents);
    }
}
