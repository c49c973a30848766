//! Sampling the backbone into points and capsules: the arm's geometry as collision queries and the physics scene
//! see it.
//!
//! Each section is cut into `pieces` equal arcs; each arc becomes a capsule around its chord. A chord cuts the
//! corner of the arc by the sagitta (1 − cos(κℓ/2))/κ for an arc of length ℓ, so every capsule's radius is the body
//! radius plus that sagitta: the capsules contain the whole body tube, and collision clearances computed from them
//! are conservative.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::arc::ArcFunctions;
use super::chain::{BackbonePoint, ChainState};

/// One capsule of the sampled backbone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// Section this capsule belongs to.
    pub section: usize,
    /// Backbone point at the capsule's first end.
    pub start: BackbonePoint,
    /// Backbone point at the capsule's second end.
    pub end: BackbonePoint,
    /// First end, base frame, m.
    pub a: Vector3<f64>,
    /// Second end, base frame, m.
    pub b: Vector3<f64>,
    /// Radius: the body radius plus the sagitta of the arc between the ends, m.
    pub radius: f64,
}

/// Sagitta (largest distance between arc and chord) of an arc of length `len` and curvature `kappa`, m.
pub fn sagitta(kappa: f64, len: f64) -> f64 {
    // (1 − cos x)/κ with x = κ ℓ / 2, written as κ ℓ²/4 · cosc(x²).
    let x2 = 0.25 * kappa * kappa * len * len;
    0.25 * kappa.abs() * len * len * ArcFunctions::new(x2).cosc
}

/// Appends `pieces + 1` points per section (fractions 0, 1/pieces, …, 1; shared section ends listed once) to `out`,
/// after clearing it: the backbone polyline from base to tip.
pub fn sample_points(state: &ChainState, pieces: usize, out: &mut Vec<(BackbonePoint, Vector3<f64>)>) {
    out.clear();
    let pieces = pieces.max(1);
    for section in 0..state.sections() {
        let first = if section == 0 { 0 } else { 1 };
        for k in first..=pieces {
            let at = BackbonePoint { section, fraction: k as f64 / pieces as f64 };
            out.push((at, state.point(at).translation.vector));
        }
    }
}

/// The pose of a segment from `a` to `b`: at its midpoint, local z along a → b (identity rotation for a point);
/// and its half length. How a capsule's frame is placed, in the physics scene and in the log.
pub fn segment_pose(a: &Vector3<f64>, b: &Vector3<f64>) -> (Isometry3<f64>, f64) {
    let axis = b - a;
    let len = axis.norm();
    let rotation = if len > 0.0 {
        UnitQuaternion::rotation_between(&Vector3::z(), &(axis / len))
            .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
    } else {
        UnitQuaternion::identity()
    };
    (Isometry3::from_parts(Translation3::from(0.5 * (a + b)), rotation), 0.5 * len)
}

/// Fills `out` (cleared first) with `pieces` capsules per section; `body_radius[i]` is section i's body radius.
/// Sections without a radius entry use the last one given (or 0).
pub fn capsules(state: &ChainState, body_radius: &[f64], pieces: usize, out: &mut Vec<Capsule>) {
    out.clear();
    let pieces = pieces.max(1);
    for (section, shape) in state.shapes().iter().enumerate() {
        let r = body_radius.get(section).or(body_radius.last()).copied().unwrap_or(0.0);
        let extra = sagitta(shape.kappa(), shape.s / pieces as f64);
        let mut start = BackbonePoint { section, fraction: 0.0 };
        let mut a = state.point(start).translation.vector;
        for k in 1..=pieces {
            let end = BackbonePoint { section, fraction: k as f64 / pieces as f64 };
            let b = state.point(end).translation.vector;
            out.push(Capsule { section, start, end, a, b, radius: r + extra });
            start = end;
            a = b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Shape;

    #[test]
    fn sagitta_matches_geometry() {
        let (kappa, len) = (4.0_f64, 0.2_f64);
        let exact = (1.0 - (kappa * len / 2.0).cos()) / kappa;
        assert!((sagitta(kappa, len) - exact).abs() < 1e-16);
        assert_eq!(sagitta(0.0, 0.3), 0.0);
    }

    /// Every point of the arc lies within the capsule radius of some capsule axis.
    #[test]
    fn capsules_contain_the_backbone() {
        let state = ChainState::new(&[Shape::from_polar(0.3, 6.0, 0.5), Shape::from_polar(0.3, 8.0, -2.0)]);
        let mut caps = Vec::new();
        capsules(&state, &[0.0, 0.0], 4, &mut caps);
        assert_eq!(caps.len(), 8);
        for k in 0..=400 {
            let at = BackbonePoint { section: k / 201, fraction: (k % 201) as f64 / 200.0 };
            let p = state.point(at).translation.vector;
            let inside = caps.iter().any(|c| {
                let ab = c.b - c.a;
                let t = ((p - c.a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (c.a + t * ab - p).norm() <= c.radius + 1e-12
            });
            assert!(inside, "point {at:?} outside every capsule");
        }
        let mut pts = Vec::new();
        sample_points(&state, 4, &mut pts);
        assert_eq!(pts.len(), 9);
        assert_eq!(pts[8].1, state.tip().translation.vector);
    }
}
