//! Moves between whole-arm shapes: straight lines in shape space (every section's length and curvature
//! interpolated), eased in time, checked for clearance at [`PATH_SAMPLES`] points with the controller's own
//! proximity queries, and routed through other shapes where the straight move is blocked.
//!
//! The grasp plan's moves and the explore plan's approach are both made of these; a move the check passes keeps
//! the required clearance at every sample, so the tick's collision rows, which keep the same clearance, do not
//! stop the arm on its way (a stop there is a stall: the tick's QP is local and does not go round an obstacle).

use nalgebra::Vector3;
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};

use crate::arm::{Clearances, PIECES};

/// Points at which each straight move in shape space is checked for clearance.
pub const PATH_SAMPLES: usize = 16;

/// The lerp of two shape lists.
pub(crate) fn lerp(a: &[Shape], b: &[Shape], t: f64, out: &mut Vec<Shape>) {
    out.clear();
    out.extend(a.iter().zip(b).map(|(a, b)| Shape {
        s: a.s + t * (b.s - a.s),
        kx: a.kx + t * (b.kx - a.kx),
        ky: a.ky + t * (b.ky - a.ky),
    }));
}

/// Eases a move: 0 → 1 with zero speed at both ends.
pub(crate) fn ease(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Duration of the move from `a` to `b` with every sampled backbone point of section i at most `speed(i)`, s (at
/// least 0.5): along the straight line in shape space, measured over `steps` pieces of it (1: the points' straight
/// distance).
pub(crate) fn duration(a: &[Shape], b: &[Shape], speed: impl Fn(usize) -> f64, steps: usize) -> f64 {
    let steps = steps.max(1);
    let mut chains = (ChainState::new(a), ChainState::new(a));
    let mut between = Vec::with_capacity(a.len());
    let mut path = vec![0.0_f64; 5 * a.len()];
    for step in 1..=steps {
        lerp(a, b, step as f64 / steps as f64, &mut between);
        chains.1.update(&between);
        for (j, d) in path.iter_mut().enumerate() {
            let at = BackbonePoint { section: j / 5, fraction: (j % 5) as f64 / 4.0 };
            *d += (chains.0.point(at).translation.vector - chains.1.point(at).translation.vector).norm();
        }
        std::mem::swap(&mut chains.0, &mut chains.1);
    }
    let d = path.iter().enumerate().map(|(j, d)| d / speed(j / 5)).fold(0.0_f64, f64::max);
    // The eased profile's peak speed is 1.5 × the mean.
    (1.5 * d).max(0.5)
}

/// How a move is checked: the clearances it must keep and from what.
pub(crate) struct MoveCheck<'a> {
    /// The obstacles (and object) with their required distances.
    pub clear: &'a Clearances,
    /// The body's radius per section, m.
    pub radii: &'a [f64],
    /// Per section, the clearance it keeps from the object (`None`: the object is not checked for it).
    pub object_clear: &'a dyn Fn(usize) -> Option<f64>,
    /// How far below the required distances a sample may come, m (0, or where the move starts nearer than required,
    /// that shortfall: an arm may move away from where it already is).
    pub floor: f64,
}

impl MoveCheck<'_> {
    /// Checks the straight move `a` → `b` in shape space (not `b` itself if `skip_last`); `Err` names the closest
    /// pair where a sample comes nearer than required, and by how much (negative, m).
    pub(crate) fn check(&self, a: &[Shape], b: &[Shape], skip_last: bool) -> Result<(), (f64, String)> {
        let mut shapes = Vec::new();
        let last = if skip_last { PATH_SAMPLES - 1 } else { PATH_SAMPLES };
        // The first sample is where the move starts: the arm is there already.
        for k in 1..=last {
            lerp(a, b, k as f64 / PATH_SAMPLES as f64, &mut shapes);
            let (d, what) = self.clear.worst(&ChainState::new(&shapes), self.radii, self.object_clear);
            if d < self.floor - 1e-4 {
                return Err((d, what));
            }
        }
        Ok(())
    }

    /// The move `a` → `b` with every sampled backbone point (the base, then [`PIECES`] per section) on its own
    /// straight line in space, as point and pose tasks ask for it (not a shape-space move: the body between the
    /// points is taken as straight pieces of the section's radius): the smallest clearance at [`PATH_SAMPLES`]
    /// samples from the obstacles, less the required distances, m.
    pub(crate) fn straight_in_space(&self, a: &[Shape], b: &[Shape]) -> f64 {
        let points = |shapes: &[Shape]| {
            let chain = ChainState::new(shapes);
            let along = (0..shapes.len()).flat_map(|i| {
                (1..=PIECES).map(move |k| BackbonePoint { section: i, fraction: k as f64 / PIECES as f64 })
            });
            std::iter::once(Vector3::zeros()).chain(along.map(|at| chain.point(at).translation.vector)).collect()
        };
        let (from, to): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = (points(a), points(b));
        let radii: Vec<f64> = (0..from.len() - 1).map(|k| self.radii[k / PIECES]).collect();
        let mut between = Vec::with_capacity(from.len());
        (1..=PATH_SAMPLES)
            .map(|k| {
                let t = k as f64 / PATH_SAMPLES as f64;
                between.clear();
                between.extend(from.iter().zip(&to).map(|(p, q)| p.lerp(q, t)));
                self.clear.worst_polyline(&between, &radii)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The ways from `start` to `goal` (whose straight move is blocked) that keep clear, as indices into `vias`:
    /// through one of them with both legs clear (in the order of `vias`), then, if `most` is 2, through an
    /// ordered pair of them with all three legs clear.
    pub(crate) fn routes(&self, start: &[Shape], goal: &[Shape], vias: &[Vec<Shape>], most: usize) -> Vec<Vec<usize>> {
        // Each leg is checked once however many routes share it.
        let from_start: Vec<bool> = vias.iter().map(|v| self.check(start, v, false).is_ok()).collect();
        let to_goal: Vec<bool> = vias.iter().map(|v| self.check(v, goal, false).is_ok()).collect();
        let mut found: Vec<Vec<usize>> =
            (0..vias.len()).filter(|&i| from_start[i] && to_goal[i]).map(|i| vec![i]).collect();
        if most >= 2 {
            for i in (0..vias.len()).filter(|&i| from_start[i]) {
                for j in (0..vias.len()).filter(|&j| j != i && to_goal[j]) {
                    if self.check(&vias[i], &vias[j], false).is_ok() {
                        found.push(vec![i, j]);
                    }
                }
            }
        }
        found
    }
}

/// The section ends of `shapes`, base frame.
pub(crate) fn section_ends(shapes: &[Shape]) -> Vec<Vector3<f64>> {
    let chain = ChainState::new(shapes);
    (0..shapes.len()).map(|i| chain.frame(i + 1).translation.vector).collect()
}
