//! Culling of passage-wall pairs before rapier's narrow phase.
//!
//! A tunnel's mesh (what graspable objects meet, and the arm with `TunnelModel::Mesh`; the arm otherwise meets the
//! exact shape of `solid.rs`) has its wall as many thin convex pieces (see `mesh::tunnel_parts`), and rapier's broad
//! phase pairs a body inside the passage with every piece whose box overlaps the body's box: in a tilted or bent passage
//! that is most of the pieces of the rings around it, on the far side of the passage as much as on the near one.
//! Each such pair then costs the narrow phase a convex–capsule query every step, and that was most of a tunnel
//! run's time. This hook (rapier's `filter_contact_pair`, called for every broad-phase pair every step) drops a
//! pair whose exact gap (the capsule's axis segment against the piece's bounding sphere) is wider than
//! [`MARGIN`]: such a pair has no contact and no speculative one (rapier predicts contacts only within its
//! prediction distance, millimetres), so dropping it changes nothing the physics would have computed. The pairs
//! near the wall go through the narrow phase as before, so a plan that scrapes the wall is caught as before. On the
//! ideal arm the results are the same bit for bit; on the compliant arm the solver meets the remaining contacts in
//! another order, and over thousands of steps the two bodies drift apart by micrometres
//! (measured with the example `wall_cull` before the exact shape, results/scene-speed.md).

use rapier3d_f64::prelude::*;

/// Pairs whose gap is wider than this are not handed to the narrow phase, m: well beyond rapier's prediction
/// distance (2 mm at the default length unit) plus what an arm body moves in one physics step (< 1 mm).
pub(super) const MARGIN: f64 = 0.01;

/// The wall pieces' bounding spheres, by collider index.
#[derive(Debug, Default)]
pub(super) struct WallCull {
    /// A wall piece's bounding sphere: centre in its collider's frame, radius; `None` for other colliders.
    pieces: Vec<Option<(Vector, f64)>>,
    /// Wall pairs offered by the broad phase, and those dropped (tests only).
    #[cfg(test)]
    pub(super) counts: [std::sync::atomic::AtomicU64; 2],
}

impl WallCull {
    /// Marks collider `c` as a wall piece whose points, in its collider's frame, are `points`.
    pub(super) fn add(&mut self, c: ColliderHandle, points: &[Vector]) {
        let centre = points.iter().copied().sum::<Vector>() / points.len().max(1) as f64;
        let radius = points.iter().map(|p| p.distance(centre)).fold(0.0, f64::max);
        let i = c.into_raw_parts().0 as usize;
        if self.pieces.len() <= i {
            self.pieces.resize(i + 1, None);
        }
        self.pieces[i] = Some((centre, radius));
    }

    /// Whether there are wall pieces to cull.
    pub(super) fn is_empty(&self) -> bool {
        self.pieces.iter().all(Option::is_none)
    }

    fn piece(&self, c: ColliderHandle) -> Option<(Vector, f64)> {
        self.pieces.get(c.into_raw_parts().0 as usize).copied().flatten()
    }
}

/// Distance from `p` to the segment [a, b].
fn to_segment(p: Vector, a: Vector, b: Vector) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}

/// The gap between a wall piece's bounding sphere (world centre `centre`, radius `radius`) and collider `other`:
/// exact against a capsule's axis, against its bounding sphere for any other shape. Never more than the true gap.
pub(super) fn gap(centre: Vector, radius: f64, other: &Collider) -> f64 {
    let pose = other.position();
    let (reach, r) = match other.shape().as_capsule() {
        Some(c) => {
            let (a, b) = (pose.transform_point(c.segment.a), pose.transform_point(c.segment.b));
            (to_segment(centre, a, b), c.radius)
        }
        None => {
            let s = other.shape().compute_local_bounding_sphere();
            (centre.distance(pose.transform_point(s.center)), s.radius)
        }
    };
    reach - r - radius
}

impl PhysicsHooks for WallCull {
    fn filter_contact_pair(&self, context: &PairFilterContext) -> Option<SolverFlags> {
        let keep = Some(SolverFlags::default());
        let (wall, (centre, radius), other) = match (self.piece(context.collider1), self.piece(context.collider2)) {
            (Some(p), None) => (context.collider1, p, context.collider2),
            (None, Some(p)) => (context.collider2, p, context.collider1),
            _ => return keep,
        };
        let (Some(wall), Some(other)) = (context.colliders.get(wall), context.colliders.get(other)) else {
            return keep;
        };
        let far = gap(wall.position().transform_point(centre), radius, other) > MARGIN;
        #[cfg(test)]
        {
            use std::sync::atomic::Ordering::Relaxed;
            self.counts[0].fetch_add(1, Relaxed);
            self.counts[1].fetch_add(u64::from(far), Relaxed);
        }
        if far { None } else { keep }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gap is a lower bound of the true distance between a capsule and a box of points, and exact for a
    /// capsule against a sphere of points: checked against parry's distance query on a grid of placements.
    #[test]
    fn the_gap_never_exceeds_the_true_distance() {
        let points: Vec<Vector> = [-1.0, 1.0]
            .into_iter()
            .flat_map(|x| [-1.0, 1.0].into_iter().flat_map(move |y| [-1.0, 1.0].map(|z| Vector::new(x, y, z))))
            .map(|p| p * Vector::new(0.015, 0.006, 0.002))
            .collect();
        let mut cull = WallCull::default();
        let mut colliders = ColliderSet::new();
        let wall = colliders.insert(ColliderBuilder::convex_hull(&points).unwrap());
        cull.add(wall, &points);
        let (centre, radius) = cull.piece(wall).unwrap();
        assert!(centre.length() < 1e-12 && (radius - points[0].length()).abs() < 1e-12);
        let hull = colliders[wall].shape();
        let mut checked = 0;
        for k in 0..400 {
            let f = k as f64;
            let at = Vector::new(0.1 * (f * 0.37).sin(), 0.08 * (f * 0.11).cos(), 0.06 * (f * 0.23).sin());
            let turn = Rotation::from_scaled_axis(Vector::new((f * 0.7).sin(), (f * 0.3).cos(), 0.5 * f.sin()));
            let capsule = ColliderBuilder::capsule_z(0.03, 0.01).position(Pose::from_parts(at, turn)).build();
            let truth =
                rapier3d_f64::parry::query::distance(&Pose::IDENTITY, hull, capsule.position(), capsule.shape())
                    .unwrap()
                    .distance;
            let g = gap(centre, radius, &capsule);
            assert!(g <= truth + 1e-12, "placement {k}: gap {g} > distance {truth}");
            // Apart, the bound is within the piece's size of the truth: far placements are told from near ones.
            assert!(truth == 0.0 || truth - g <= 2.0 * radius + 1e-12, "placement {k}: gap {g}, distance {truth}");
            checked += usize::from(g > MARGIN);
        }
        assert!(checked > 50, "enough placements are culled to test it ({checked})");
    }
}
