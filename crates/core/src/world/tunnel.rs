//! Tunnels and holes: a solid block with a round passage along a polyline centreline.
//!
//! An open triangle mesh has no inside, so a hole is described by its geometry instead: the solid is the block
//! minus the tube of radius R around the centreline. Its signed distance is taken as
//!
//! ```text
//! sd(p) = max(sd_block(p), R − dist(p, centreline))
//! ```
//!
//! (the intersection of the block with the outside of the tube). Outside the solid this never exceeds the true
//! distance, so clearances computed from it are conservative; its gradient is the active term's (the block's
//! outward normal, or the direction toward the centreline inside the passage). A centreline that ends inside the
//! block makes a blind hole with a round bottom. "Inside the tunnel" is well defined: within R of the centreline and
//! inside the block's extent.

use nalgebra::Vector3;

/// Geometry of a tunnel in its own frame (the obstacle's pose places it in the world).
#[derive(Clone, Debug, PartialEq)]
pub struct Tunnel {
    /// Half extents of the block the passage is cut through, m.
    pub block_half_extents: Vector3<f64>,
    /// Centreline of the passage, at least two points, in the tunnel's frame, m.
    pub centreline: Vec<Vector3<f64>>,
    /// Radius of the passage, m.
    pub radius: f64,
}

/// A signed distance and the direction it grows in.
type Term = (f64, Vector3<f64>);

/// Closest point on segment [a, b] to p, and its parameter in [0, 1].
pub fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a + t * ab, t)
}

/// Signed distance from p to an axis-aligned box centred at the origin, and its gradient.
pub fn box_signed_distance(p: &Vector3<f64>, half: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let q = p.abs() - half;
    let outside = q.map(|v| v.max(0.0));
    let out_norm = outside.norm();
    if out_norm > 0.0 {
        let g = outside.component_mul(&p.map(|v| if v < 0.0 { -1.0 } else { 1.0 })) / out_norm;
        return (out_norm, g);
    }
    // Inside: the nearest face.
    let (axis, depth) = (0..3).map(|i| (i, q[i])).fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let mut g = Vector3::zeros();
    g[axis] = if p[axis] < 0.0 { -1.0 } else { 1.0 };
    (depth, g)
}

/// Where a segment p + t (q − p), t ∈ [0, 1], is inside an axis-aligned box of half extents `half`: (t_in, t_out).
pub fn clip_segment(p: &Vector3<f64>, q: &Vector3<f64>, half: &Vector3<f64>) -> Option<(f64, f64)> {
    let d = q - p;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if p[k].abs() > half[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((-half[k] - p[k]) / d[k], (half[k] - p[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 < t1).then_some((t0, t1))
}

/// A passage that enters its block straight along the block's local +z, then bends by `angle` on a circle of
/// radius `radius` toward `direction`, then runs straight on: the centreline of [`Tunnel::bent`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bend {
    /// How far the passage turns, rad (0: a straight hole).
    pub angle: f64,
    /// Radius of the bend's centreline, m.
    pub radius: f64,
    /// Which way it turns: the angle of the turn's direction in the block's local x–y plane from +x, rad.
    pub direction: f64,
    /// Straight run from the entrance face to the start of the bend, m.
    pub before: f64,
    /// Straight run after the bend, m (the passage goes on to the block's face or ends there, blind).
    pub after: f64,
}

/// The bend's arc is drawn in pieces of at most this angle, rad (the centreline is a polyline).
const BEND_STEP: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// How far before the entrance face the centreline starts, m (the passage's mouth is cut cleanly).
const LEAD_IN: f64 = 0.05;

impl Tunnel {
    /// A block of half extents `block_half_extents` with a passage of radius `radius` entering the face at local
    /// z = −h_z at its centre and following `bend`.
    pub fn bent(block_half_extents: Vector3<f64>, radius: f64, bend: &Bend) -> Tunnel {
        let (sin_d, cos_d) = bend.direction.sin_cos();
        let turn = Vector3::new(cos_d, sin_d, 0.0);
        let start = Vector3::new(0.0, 0.0, -block_half_extents.z);
        let mut centreline = vec![start - Vector3::z() * LEAD_IN, start + Vector3::z() * bend.before];
        let pieces = (bend.angle.abs() / BEND_STEP).ceil() as usize;
        let origin = centreline[1];
        for k in 1..=pieces {
            let a = bend.angle * k as f64 / pieces as f64;
            // Along the circle: z forward by R sin a, sideways (toward `turn`) by R (1 − cos a).
            centreline.push(origin + Vector3::z() * (bend.radius * a.sin()) + turn * (bend.radius * (1.0 - a.cos())));
        }
        let end = *centreline.last().unwrap_or(&origin);
        let tangent = Vector3::z() * bend.angle.cos() + turn * bend.angle.sin();
        if bend.after > 0.0 {
            centreline.push(end + tangent * bend.after);
        }
        Tunnel { block_half_extents, centreline, radius }
    }

    /// Arc length along the centreline (from its first point) at which it enters the block, if it does.
    pub fn entrance_arc_length(&self) -> Option<f64> {
        let mut walked = 0.0;
        for w in self.centreline.windows(2) {
            let len = (w[1] - w[0]).norm();
            if let Some((t0, _)) = clip_segment(&w[0], &w[1], &self.block_half_extents) {
                return Some(walked + t0 * len);
            }
            walked += len;
        }
        None
    }

    /// The point and unit tangent of the centreline at arc length `s` from its first point (extended straight
    /// beyond both ends).
    pub fn point_at(&self, s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.centreline;
        let mut walked = 0.0;
        for (i, w) in c.windows(2).enumerate() {
            let len = (w[1] - w[0]).norm();
            let dir = (w[1] - w[0]) / len;
            let last = i + 2 == c.len();
            if s <= walked + len || last {
                let t = if i == 0 { s - walked } else { (s - walked).max(0.0) };
                return (w[0] + dir * t, dir);
            }
            walked += len;
        }
        (c[0], Vector3::z())
    }

    /// Total arc length of the centreline.
    pub fn length(&self) -> f64 {
        self.centreline.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Closest point of the centreline to p and the distance to it.
    pub fn closest_on_centreline(&self, p: &Vector3<f64>) -> (Vector3<f64>, f64) {
        let (_, c, _, d2) = self.nearest_segment(p);
        (c, d2.sqrt())
    }

    /// The centreline's segment nearest p: its index, the closest point on it and that point's parameter, and the
    /// squared distance (∞ if the centreline has no segment). Squared distances are compared, one root taken by
    /// the caller: every signed distance of a tunnel runs through here, many times a tick.
    fn nearest_segment(&self, p: &Vector3<f64>) -> (usize, Vector3<f64>, f64, f64) {
        let mut best = (0, self.centreline[0], 0.0, f64::INFINITY);
        for (i, w) in self.centreline.windows(2).enumerate() {
            let (c, t) = closest_on_segment(p, &w[0], &w[1]);
            let d2 = (p - c).norm_squared();
            if d2 < best.3 {
                best = (i, c, t, d2);
            }
        }
        best
    }

    /// The solid's two terms at p, each a signed distance and the direction it grows in: the block's, and the
    /// tube's (R less the distance to the centreline, toward the centreline); and the nearest segment's index.
    fn terms(&self, p: &Vector3<f64>) -> (Term, Term, usize) {
        let block = box_signed_distance(p, &self.block_half_extents);
        let (i, c, _, d2) = self.nearest_segment(p);
        let dist = d2.sqrt();
        let g = if dist > 0.0 { (c - p) / dist } else { Vector3::zeros() };
        (block, (self.radius - dist, g), i)
    }

    /// Signed distance from p (tunnel frame) to the solid and the direction in which it grows.
    pub fn signed_distance(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (block, tube, _) = self.terms(p);
        if block.0 >= tube.0 { block } else { tube }
    }

    /// [`Tunnel::signed_distance`] with the rim of a mouth rounded: in front of a mouth (outside the block and
    /// within R of the centreline) both terms are positive, and where the passage meets its face square on (its
    /// tangent within 2.6° of the face's normal) the distance to the rim, a circle in the face, is their root sum of
    /// squares, not their maximum. Elsewhere, and at an oblique mouth, the same as `signed_distance`; never less.
    /// The physics check's contacts use it (`wholearm-sim`'s exact wall); the controller keeps the conservative one.
    pub fn signed_distance_rounded(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let ((sd_box, g_box), (sd_tube, g_tube), i) = self.terms(p);
        if sd_box > 0.0 && sd_tube > 0.0 && self.segment_direction(i).dot(&g_box).abs() > 0.999 {
            let d = sd_box.hypot(sd_tube);
            return (d, (g_box * sd_box + g_tube * sd_tube) / d);
        }
        if sd_box >= sd_tube { (sd_box, g_box) } else { (sd_tube, g_tube) }
    }

    /// True if p (tunnel frame) lies inside the passage: within the radius of the centreline and within the block.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        let (sd_box, _) = box_signed_distance(p, &self.block_half_extents);
        sd_box <= 0.0 && self.closest_on_centreline(p).1 <= self.radius
    }

    /// Depth of p along the passage: arc length along the centreline from its first point to p's closest point.
    pub fn depth_along(&self, p: &Vector3<f64>) -> f64 {
        let (i, _, t, d2) = self.nearest_segment(p);
        if !d2.is_finite() {
            return 0.0;
        }
        let length = |w: &[Vector3<f64>]| (w[1] - w[0]).norm();
        let walked: f64 = self.centreline.windows(2).take(i).map(length).sum();
        walked + t * length(&self.centreline[i..i + 2])
    }

    /// Unit direction of the centreline at the point closest to p.
    pub fn direction_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (i, _, _, d2) = self.nearest_segment(p);
        if d2.is_finite() { self.segment_direction(i) } else { Vector3::z() }
    }

    /// Unit direction of the centreline's segment `i`.
    fn segment_direction(&self, i: usize) -> Vector3<f64> {
        (self.centreline[i + 1] - self.centreline[i]).normalize()
    }
}

#[cfg(test)]
impl Tunnel {
    /// The tests' tunnel: a straight passage of radius 0.05 m along z through a 0.4 × 0.4 × 0.2 m block, its
    /// centreline from z = −`half` to `half`.
    pub(crate) fn straight(half: f64) -> Tunnel {
        Tunnel {
            block_half_extents: Vector3::new(0.2, 0.2, 0.1),
            centreline: vec![Vector3::new(0.0, 0.0, -half), Vector3::new(0.0, 0.0, half)],
            radius: 0.05,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bent passage enters straight at the entrance face's centre, turns by its angle toward its direction on
    /// its radius (every centreline point of the arc that far from the circle's centre), and leaves along the
    /// turned tangent for its straight run.
    #[test]
    fn a_bent_passage_turns_by_its_angle_on_its_radius() {
        let half = Vector3::new(0.3, 0.25, 0.16);
        let bend = Bend { angle: 50f64.to_radians(), radius: 0.3, direction: 2.0, before: 0.04, after: 0.1 };
        let t = Tunnel::bent(half, 0.06, &bend);
        assert!((t.entrance_arc_length().unwrap() - LEAD_IN).abs() < 1e-12);
        let turn = Vector3::new(2f64.cos(), 2f64.sin(), 0.0);
        let centre = Vector3::new(0.0, 0.0, -half.z + bend.before) + turn * bend.radius;
        let arc = &t.centreline[1..t.centreline.len() - 1];
        assert_eq!(arc.len(), 1 + 10, "5° pieces");
        for p in arc {
            assert!(((p - centre).norm() - bend.radius).abs() < 1e-12);
        }
        let n = t.centreline.len();
        let out = (t.centreline[n - 1] - t.centreline[n - 2]) / bend.after;
        assert!((out.angle(&Vector3::z()) - bend.angle).abs() < 1e-12 && out.dot(&turn) > 0.0, "{out}");
        let expected = LEAD_IN + bend.before + bend.radius * bend.angle + bend.after;
        assert!((t.length() - expected).abs() < 2e-4 * expected, "the chords are a little shorter than the arc");
        // No bend: a straight hole along z.
        let straight = Tunnel::bent(half, 0.06, &Bend { angle: 0.0, ..bend });
        assert!(straight.centreline.iter().all(|p| p.x == 0.0 && p.y == 0.0));
    }

    #[test]
    fn in_front_of_a_mouth_the_rounded_distance_is_to_the_rim() {
        let t = Tunnel::straight(0.15);
        // Below the entrance face (z = −0.1) and inside the mouth's circle: the rim is the nearest solid.
        for (x, below) in [(0.001, 0.01), (0.03, 0.004), (0.045, 0.02), (0.049, 0.001)] {
            let p = Vector3::new(x, 0.0, -0.1 - below);
            let rim = (0..3600)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 3600.0;
                    (p - Vector3::new(0.05 * a.cos(), 0.05 * a.sin(), -0.1)).norm()
                })
                .fold(f64::INFINITY, f64::min);
            let (d, g) = t.signed_distance_rounded(&p);
            assert!((d - rim).abs() < 1e-6, "at x {x}, {below} below: {d} against the rim's {rim}");
            assert!(d >= t.signed_distance(&p).0 && (g.norm() - 1.0).abs() < 1e-12);
        }
        // Inside the passage and outside the mouth's circle it is the conservative distance.
        for p in [Vector3::new(0.03, 0.0, 0.0), Vector3::new(0.1, 0.0, -0.12), Vector3::new(0.0, 0.0, -0.5)] {
            assert_eq!(t.signed_distance_rounded(&p), t.signed_distance(&p));
        }
    }

    #[test]
    fn distances_inside_outside_and_in_the_wall() {
        let t = Tunnel::straight(0.2);
        // On the axis inside the passage: the wall is R away, gradient zero only exactly on the axis.
        let (d, _) = t.signed_distance(&Vector3::new(0.0, 0.0, 0.0));
        assert!((d - 0.05).abs() < 1e-15);
        let (d, g) = t.signed_distance(&Vector3::new(0.03, 0.0, 0.0));
        assert!((d - 0.02).abs() < 1e-15 && (g - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        // In front of the block away from the hole: distance to the face.
        let (d, g) = t.signed_distance(&Vector3::new(0.15, 0.0, 0.13));
        assert!((d - 0.03).abs() < 1e-15 && (g - Vector3::z()).norm() < 1e-15);
        // Inside the solid wall: negative.
        let (d, _) = t.signed_distance(&Vector3::new(0.1, 0.0, 0.0));
        assert!(d < 0.0);
        assert!(t.contains(&Vector3::new(0.01, 0.01, 0.05)) && !t.contains(&Vector3::new(0.0, 0.0, 0.15)));
        assert!((t.depth_along(&Vector3::new(0.0, 0.01, 0.05)) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn box_distance() {
        let (d, g) = box_signed_distance(&Vector3::new(2.0, 2.0, 0.0), &Vector3::new(1.0, 1.0, 1.0));
        assert!((d - 2f64.sqrt()).abs() < 1e-15 && (g.norm() - 1.0).abs() < 1e-15);
        let (d, g) = box_signed_distance(&Vector3::new(0.0, 0.0, 0.9), &Vector3::new(1.0, 1.0, 1.0));
        assert!((d + 0.1).abs() < 1e-15 && g == Vector3::z());
    }
}
