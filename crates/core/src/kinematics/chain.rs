//! A chain of sections: poses of every section end and of any backbone point, and their Jacobians.
//!
//! Sections compose by multiplying their transforms, each section's (κx, κy) measured in its own base frame (the
//! previous section's torsion-free tip frame). [`ChainState`] evaluates a configuration once (the frames and, per
//! section, its end's velocity columns in the arm's base frame) so that the pose and the 6 × 3n Jacobian of many
//! backbone points (the tip, the points where collision constraints act) cost only a few cross products each.
//!
//! Jacobian convention everywhere in wholearm: rows 0–2 are the point's linear velocity, rows 3–5 the angular
//! velocity of its frame, both in the arm's base frame; columns are the shape coordinates (s, κx, κy) of section 0,
//! then section 1, and so on.

use nalgebra::{IsometryMatrix3, Matrix3, Matrix6xX, Vector3};

use super::section::{self, Shape};

/// A material point of the backbone: a section and a fraction of that section's arc length.
///
/// The point moves with the section as it extends (it stays at the same fraction), which is what a sensor, a
/// collision sample or a guide disc on the real arm does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackbonePoint {
    /// Index of the section, from the base.
    pub section: usize,
    /// Fraction of the section's length from its base, in [0, 1].
    pub fraction: f64,
}

impl BackbonePoint {
    /// The tip of an arm with `sections` sections.
    pub fn tip(sections: usize) -> Self {
        BackbonePoint { section: sections.saturating_sub(1), fraction: 1.0 }
    }

    /// The end of section `section`.
    pub fn section_end(section: usize) -> Self {
        BackbonePoint { section, fraction: 1.0 }
    }

    /// The point at arc length `sigma` from the arm's base, for the given shapes. Arc lengths beyond the ends are
    /// clamped to the base or the tip; `None` only if there are no sections or `sigma` is not finite.
    pub fn at_arc_length(shapes: &[Shape], sigma: f64) -> Option<Self> {
        if shapes.is_empty() || !sigma.is_finite() {
            return None;
        }
        let mut rest = sigma.max(0.0);
        for (i, sh) in shapes.iter().enumerate() {
            if rest <= sh.s || i + 1 == shapes.len() {
                let fraction = if sh.s > 0.0 { (rest / sh.s).min(1.0) } else { 1.0 };
                return Some(BackbonePoint { section: i, fraction });
            }
            rest -= sh.s;
        }
        None
    }
}

/// Pose of the frame at a backbone point for `shapes`, in the arm's base frame, composing only the sections up to
/// it: what [`ChainState::point`] returns, without the velocity parts a [`ChainState`] keeps for Jacobians (for
/// batched forward kinematics over many states). Out-of-range points are clamped to the arm; identity for no
/// sections.
pub fn point_pose(shapes: &[Shape], at: BackbonePoint) -> IsometryMatrix3<f64> {
    let Some(last) = shapes.len().checked_sub(1) else {
        return IsometryMatrix3::identity();
    };
    let i = at.section.min(last);
    let mut pose = IsometryMatrix3::identity();
    for sh in &shapes[..i] {
        pose *= section::pose(sh, 1.0);
    }
    pose * section::pose(&shapes[i], at.fraction.clamp(0.0, 1.0))
}

/// Kinematics of a chain of sections evaluated at one configuration, with buffers reused by [`ChainState::update`].
#[derive(Clone, Debug)]
pub struct ChainState {
    shapes: Vec<Shape>,
    /// `frames[i]` is the base frame of section i; `frames[n]` is the tip.
    frames: Vec<IsometryMatrix3<f64>>,
    /// Per section: linear velocity of its end per unit rate of (s, κx, κy), base-frame components.
    linear: Vec<Matrix3<f64>>,
    /// Per section: angular velocity of its end frame per unit rate of (s, κx, κy), base-frame components.
    angular: Vec<Matrix3<f64>>,
}

impl ChainState {
    /// Evaluates the chain at `shapes`.
    pub fn new(shapes: &[Shape]) -> Self {
        let mut state = ChainState { shapes: Vec::new(), frames: Vec::new(), linear: Vec::new(), angular: Vec::new() };
        state.update(shapes);
        state
    }

    /// Re-evaluates at `shapes`. Allocates nothing unless the number of sections changed.
    pub fn update(&mut self, shapes: &[Shape]) {
        let n = shapes.len();
        if self.shapes.len() != n {
            self.shapes.resize(n, Shape::default());
            self.frames.resize(n + 1, IsometryMatrix3::identity());
            self.linear.resize(n, Matrix3::zeros());
            self.angular.resize(n, Matrix3::zeros());
        }
        self.shapes.copy_from_slice(shapes);
        self.frames[0] = IsometryMatrix3::identity();
        for (i, sh) in shapes.iter().enumerate() {
            let part = section::partials(sh, 1.0);
            let base = self.frames[i];
            let rot = base.rotation.matrix();
            self.linear[i] = rot * part.linear;
            self.angular[i] = rot * part.angular;
            self.frames[i + 1] = base * part.pose;
        }
    }

    /// Number of sections.
    pub fn sections(&self) -> usize {
        self.shapes.len()
    }

    /// The shapes this state was evaluated at.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// Pose of the tip frame in the arm's base frame.
    pub fn tip(&self) -> &IsometryMatrix3<f64> {
        &self.frames[self.sections()]
    }

    /// Pose of section `i`'s base frame (the end of section i − 1; identity for i = 0). `i` may be `sections()`,
    /// which is the tip.
    pub fn frame(&self, i: usize) -> &IsometryMatrix3<f64> {
        &self.frames[i.min(self.sections())]
    }

    /// Total arc length of the backbone, m.
    pub fn length(&self) -> f64 {
        self.shapes.iter().map(|s| s.s).sum()
    }

    fn clamp(&self, at: BackbonePoint) -> BackbonePoint {
        debug_assert!(at.section < self.sections(), "backbone point beyond the last section");
        BackbonePoint {
            section: at.section.min(self.sections().saturating_sub(1)),
            fraction: at.fraction.clamp(0.0, 1.0),
        }
    }

    /// Pose of the frame at a backbone point, in the arm's base frame. Out-of-range points are clamped to the arm.
    pub fn point(&self, at: BackbonePoint) -> IsometryMatrix3<f64> {
        if self.sections() == 0 {
            return IsometryMatrix3::identity();
        }
        let at = self.clamp(at);
        if at.fraction == 1.0 {
            return self.frames[at.section + 1];
        }
        self.frames[at.section] * section::pose(&self.shapes[at.section], at.fraction)
    }

    /// Pose of a backbone point and its 6 × 3n Jacobian with respect to the shape coordinates (rows: linear then
    /// angular velocity, base frame). `jacobian` is resized if it does not have 3n columns.
    pub fn point_jacobian(&self, at: BackbonePoint, jacobian: &mut Matrix6xX<f64>) -> IsometryMatrix3<f64> {
        let n = self.sections();
        if jacobian.ncols() != 3 * n {
            *jacobian = Matrix6xX::zeros(3 * n);
        }
        if n == 0 {
            return IsometryMatrix3::identity();
        }
        let at = self.clamp(at);
        let i = at.section;
        let part = section::partials(&self.shapes[i], at.fraction);
        let base = self.frames[i];
        let pose = base * part.pose;
        let p = pose.translation.vector;
        for j in 0..i {
            let lever = p - self.frames[j + 1].translation.vector;
            for c in 0..3 {
                let w: Vector3<f64> = self.angular[j].column(c).into();
                let v = self.linear[j].column(c) + w.cross(&lever);
                jacobian.fixed_view_mut::<3, 1>(0, 3 * j + c).copy_from(&v);
                jacobian.fixed_view_mut::<3, 1>(3, 3 * j + c).copy_from(&w);
            }
        }
        let rot = base.rotation.matrix();
        jacobian.fixed_view_mut::<3, 3>(0, 3 * i).copy_from(&(rot * part.linear));
        jacobian.fixed_view_mut::<3, 3>(3, 3 * i).copy_from(&(rot * part.angular));
        jacobian.columns_mut(3 * (i + 1), 3 * (n - i - 1)).fill(0.0);
        pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_length_to_point() {
        let shapes = [Shape::straight(0.3), Shape::from_polar(0.2, 3.0, 1.0)];
        let at = BackbonePoint::at_arc_length(&shapes, 0.4).unwrap();
        assert_eq!(at.section, 1);
        assert!((at.fraction - 0.5).abs() < 1e-12);
        assert_eq!(BackbonePoint::at_arc_length(&shapes, 9.0).unwrap(), BackbonePoint::tip(2));
        assert_eq!(BackbonePoint::at_arc_length(&shapes, -1.0).unwrap().fraction, 0.0);
        assert!(BackbonePoint::at_arc_length(&shapes, f64::NAN).is_none());
    }

    /// The lean pose of a point is the chain's, at every section and fraction, straight sections included.
    #[test]
    fn point_pose_is_the_chains() {
        let shapes = [Shape::from_polar(0.3, 2.0, 0.4), Shape::straight(0.2), Shape::from_polar(0.25, 5.0, -2.0)];
        let state = ChainState::new(&shapes);
        for section in 0..3 {
            for fraction in [0.0, 0.3, 1.0] {
                let at = BackbonePoint { section, fraction };
                let (a, b) = (point_pose(&shapes, at), state.point(at));
                assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-14, "{at:?}");
            }
        }
        assert_eq!(point_pose(&[], BackbonePoint::tip(0)), IsometryMatrix3::identity());
    }

    #[test]
    fn straight_chain_tip() {
        let state = ChainState::new(&[Shape::straight(0.3), Shape::straight(0.2)]);
        assert!((state.tip().translation.vector - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
        assert!((state.length() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn point_at_section_end_equals_frame() {
        let shapes = [Shape::from_polar(0.3, 2.0, 0.3), Shape::from_polar(0.25, 4.0, 2.0)];
        let state = ChainState::new(&shapes);
        let mut j = Matrix6xX::zeros(0);
        let a = state.point_jacobian(BackbonePoint::section_end(0), &mut j);
        assert!((a.to_homogeneous() - state.frame(1).to_homogeneous()).abs().max() < 1e-15);
        assert_eq!(j.ncols(), 6);
        // Section 1's coordinates do not move the end of section 0.
        assert_eq!(j.columns(3, 3).abs().max(), 0.0);
    }
}
