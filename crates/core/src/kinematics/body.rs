//! The arm's true shape as a polyline with a tip frame: what a physics plant reports and what the checks of a run
//! (tip error, depth, staying inside a passage) measure. The constant-curvature [`ChainState`] is one way to have a
//! body (the ideal plant's); a compliant plant's segments are another, which no [`ChainState`] describes.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use super::{BackbonePoint, ChainState};

/// A backbone polyline from base to tip (base frame) and the tip's frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Body {
    /// Backbone points, base first, the base of the arm at index 0.
    pub points: Vec<Vector3<f64>>,
    /// Index in `points` of each section's distal end (the last is the tip).
    pub section_ends: Vec<usize>,
    /// The tip's frame (base frame): z along the backbone, torsion-free from the base.
    pub tip: Isometry3<f64>,
}

impl Body {
    /// Sets `self` to the body of `chain`, `pieces` chords per section.
    pub fn set_from_chain(&mut self, chain: &ChainState, pieces: usize) {
        let pieces = pieces.max(1);
        self.points.clear();
        self.section_ends.clear();
        self.points.push(Vector3::zeros());
        for section in 0..chain.sections() {
            for k in 1..=pieces {
                let at = BackbonePoint { section, fraction: k as f64 / pieces as f64 };
                self.points.push(chain.point(at).translation.vector);
            }
            self.section_ends.push(self.points.len() - 1);
        }
        let tip = chain.tip();
        self.tip = Isometry3::from_parts(tip.translation, UnitQuaternion::from_rotation_matrix(&tip.rotation));
    }

    /// The body of `chain`, `pieces` chords per section.
    pub fn of_chain(chain: &ChainState, pieces: usize) -> Body {
        let mut b = Body::default();
        b.set_from_chain(chain, pieces);
        b
    }

    /// The point at `fraction` ∈ [0, 1] of section `section`'s length along the polyline (clamped), base frame.
    pub fn point(&self, section: usize, fraction: f64) -> Vector3<f64> {
        match self.locate(section, fraction) {
            None => self.tip.translation.vector,
            Some((i, w)) if w > 0.0 => self.points[i] + (self.points[i + 1] - self.points[i]) * w,
            Some((i, _)) => self.points[i],
        }
    }

    /// Where [`Body::point`] lies on the polyline: `(i, w)`, the point `points[i] + w (points[i + 1] − points[i])`
    /// with w ∈ [0, 1] (w = 0 at the section's last point). `None` for a section the body does not have. Values
    /// kept per polyline point (a sensor's error along the arm) are interpolated the same way.
    pub fn locate(&self, section: usize, fraction: f64) -> Option<(usize, f64)> {
        let &end = self.section_ends.get(section)?;
        let start = if section == 0 { 0 } else { self.section_ends[section - 1] };
        let pts = &self.points[start..=end];
        let lengths: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let mut left = fraction.clamp(0.0, 1.0) * lengths;
        for (k, w) in pts.windows(2).enumerate() {
            let l = (w[1] - w[0]).norm();
            if left <= l && l > 0.0 {
                return Some((start + k, left / l));
            }
            left -= l;
        }
        Some((end, 0.0))
    }

    /// The polyline's chords, base first: (section, first end, second end), base frame. A chord belongs to the
    /// section its second end lies in.
    pub fn chords(&self) -> impl Iterator<Item = (usize, Vector3<f64>, Vector3<f64>)> + '_ {
        let mut section = 0;
        self.points.windows(2).enumerate().map(move |(k, w)| {
            while self.section_ends.get(section).is_some_and(|&end| end <= k) {
                section += 1;
            }
            (section.min(self.section_ends.len().saturating_sub(1)), w[0], w[1])
        })
    }

    /// The tip position in the world for a base at `base`.
    pub fn tip_in(&self, base: &Isometry3<f64>) -> Point3<f64> {
        base * Point3::from(self.tip.translation.vector)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Shape;

    /// A bent chain's body has its section ends and tip where the chain has them, and points along the polyline
    /// lie between its chord ends.
    #[test]
    fn a_chain_body_matches_the_chain() {
        let shapes = [Shape::from_polar(0.4, 3.0, 0.5), Shape::from_polar(0.3, 2.0, 1.9)];
        let chain = ChainState::new(&shapes);
        let body = Body::of_chain(&chain, 8);
        assert_eq!(body.section_ends, vec![8, 16]);
        for s in 0..2 {
            let end = chain.point(BackbonePoint::section_end(s)).translation.vector;
            assert!((body.points[body.section_ends[s]] - end).norm() < 1e-12);
            assert!((body.point(s, 1.0) - end).norm() < 1e-12);
        }
        assert!((body.tip.translation.vector - chain.tip().translation.vector).norm() < 1e-12);
        let mid = body.point(1, 0.5);
        let exact = chain.point(BackbonePoint { section: 1, fraction: 0.5 }).translation.vector;
        assert!((mid - exact).norm() < 1e-3, "{mid:?} vs {exact:?}");
    }

    /// Each chord belongs to the section its far end lies in, and the chords join the points in order.
    #[test]
    fn chords_run_base_to_tip_with_their_sections() {
        let shapes = [Shape::from_polar(0.4, 3.0, 0.5), Shape::from_polar(0.3, 2.0, 1.9), Shape::straight(0.2)];
        let body = Body::of_chain(&ChainState::new(&shapes), 4);
        let chords: Vec<_> = body.chords().collect();
        assert_eq!(chords.len(), 12);
        let sections: Vec<usize> = chords.iter().map(|c| c.0).collect();
        assert_eq!(sections, [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2]);
        for (k, (_, a, b)) in chords.iter().enumerate() {
            assert_eq!((*a, *b), (body.points[k], body.points[k + 1]));
        }
    }
}
