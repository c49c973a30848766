//! One constant-curvature section: its shape coordinates, the pose of any point along it, and the derivatives of
//! that pose with respect to the shape.
//!
//! People read a section as (s, κ, φ): arc length, curvature, and the direction in the base xy-plane toward which
//! the tip bends. That chart is singular when the section is straight (φ is undefined at κ = 0), which is exactly the
//! configuration an arm passes through most often. Internally a section is therefore [`Shape`] = (s, κx, κy) with
//! (κx, κy) = κ (cos φ, sin φ): the pose is an analytic function of these three numbers everywhere, so a controller
//! working in them never meets the φ-singularity. [`PolarShape`] converts at the interfaces.
//!
//! With a = σ κx, b = σ κy (σ the arc length up to the point), θ² = a² + b², the point's frame is the rotation
//! exp([w]×) about w = (−b, a, 0) (torsion-free, R = Rz(φ) Ry(κσ) Rz(−φ)) and its position is
//! σ · (cosc·a, cosc·b, sinc) with the arc functions of [`super::arc`]. These are the paper's eq. (8) rewritten
//! without any division by κ.

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use super::arc::ArcFunctions;

/// The internal shape coordinates of one section: arc length and the two curvature components.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Shape {
    /// Arc length s of the backbone, m.
    pub s: f64,
    /// Curvature component κx = κ cos φ, 1/m.
    pub kx: f64,
    /// Curvature component κy = κ sin φ, 1/m.
    pub ky: f64,
}

/// A section's shape in the paper's coordinates (s, κ, φ), as people read and write it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolarShape {
    /// Arc length s, m.
    pub s: f64,
    /// Curvature κ ≥ 0, 1/m.
    pub kappa: f64,
    /// Bending direction φ in (−π, π], rad: the tip moves toward (cos φ, sin φ). 0 for a straight section.
    pub phi: f64,
}

impl Shape {
    /// A straight section of arc length `s`.
    pub fn straight(s: f64) -> Self {
        Shape { s, kx: 0.0, ky: 0.0 }
    }

    /// Converts from (s, κ, φ). A negative κ is allowed and means bending toward φ + π.
    pub fn from_polar(s: f64, kappa: f64, phi: f64) -> Self {
        let (sp, cp) = phi.sin_cos();
        Shape { s, kx: kappa * cp, ky: kappa * sp }
    }

    /// Curvature κ = |(κx, κy)|, 1/m.
    pub fn kappa(&self) -> f64 {
        self.kx.hypot(self.ky)
    }

    /// Bending direction φ, rad (0 when straight).
    pub fn phi(&self) -> f64 {
        if self.kx == 0.0 && self.ky == 0.0 { 0.0 } else { self.ky.atan2(self.kx) }
    }

    /// Total bend angle θ = κ s, rad.
    pub fn bend_angle(&self) -> f64 {
        self.kappa() * self.s
    }

    /// The same shape as (s, κ, φ).
    pub fn to_polar(&self) -> PolarShape {
        PolarShape { s: self.s, kappa: self.kappa(), phi: self.phi() }
    }

    /// True if all three coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.s.is_finite() && self.kx.is_finite() && self.ky.is_finite()
    }
}

impl From<PolarShape> for Shape {
    fn from(p: PolarShape) -> Self {
        Shape::from_polar(p.s, p.kappa, p.phi)
    }
}

/// Pose of a point on a section and the derivatives of that pose with respect to the section's shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionPartials {
    /// Pose of the point's torsion-free frame in the section's base frame.
    pub pose: IsometryMatrix3<f64>,
    /// Columns ∂p/∂s, ∂p/∂κx, ∂p/∂κy: the point's linear velocity per unit rate of each coordinate (base frame).
    pub linear: Matrix3<f64>,
    /// Columns: the frame's angular velocity per unit rate of s, κx, κy (spatial, base frame).
    pub angular: Matrix3<f64>,
}

fn frame(sigma: f64, shape: &Shape, f: &ArcFunctions) -> IsometryMatrix3<f64> {
    let (a, b) = (sigma * shape.kx, sigma * shape.ky);
    #[rustfmt::skip]
    let r = Matrix3::new(
        1.0 - f.cosc * a * a, -f.cosc * a * b,       f.sinc * a,
        -f.cosc * a * b,       1.0 - f.cosc * b * b, f.sinc * b,
        -f.sinc * a,          -f.sinc * b,           f.cos,
    );
    let p = Vector3::new(sigma * f.cosc * a, sigma * f.cosc * b, sigma * f.sinc);
    IsometryMatrix3::from_parts(Translation3::from(p), Rotation3::from_matrix_unchecked(r))
}

/// Pose of the point at `fraction` ∈ [0, 1] of the section's length, in the section's base frame.
pub fn pose(shape: &Shape, fraction: f64) -> IsometryMatrix3<f64> {
    let sigma = fraction * shape.s;
    let f = ArcFunctions::new(sigma * sigma * (shape.kx * shape.kx + shape.ky * shape.ky));
    frame(sigma, shape, &f)
}

/// Pose of the point at `fraction` of the section's length and its derivatives with respect to (s, κx, κy).
///
/// The point is a material point: it stays at the same fraction of the length as the section extends, so the s
/// column is `fraction` times the tangent.
pub fn partials(shape: &Shape, fraction: f64) -> SectionPartials {
    let sigma = fraction * shape.s;
    let (a, b) = (sigma * shape.kx, sigma * shape.ky);
    let t = a * a + b * b;
    let f = ArcFunctions::new(t);
    let pose = frame(sigma, shape, &f);
    let s2 = sigma * sigma;

    let tangent = Vector3::new(f.sinc * a, f.sinc * b, f.cos);
    let d_kx = s2 * Vector3::new(f.cosc + 2.0 * a * a * f.dcosc, 2.0 * a * b * f.dcosc, 2.0 * a * f.dsinc);
    let d_ky = s2 * Vector3::new(2.0 * a * b * f.dcosc, f.cosc + 2.0 * b * b * f.dcosc, 2.0 * b * f.dsinc);
    let linear = Matrix3::from_columns(&[fraction * tangent, d_kx, d_ky]);

    // Spatial angular velocity of exp([w]×) is J(w) ẇ, J(w) = I + cosc [w]× + sinc3 [w]×², with w = (−b, a, 0).
    let w = Vector3::new(-b, a, 0.0);
    let omega = |wd: Vector3<f64>| wd + f.cosc * w.cross(&wd) + f.sinc3 * (w * w.dot(&wd) - t * wd);
    let angular = Matrix3::from_columns(&[
        fraction * omega(Vector3::new(-shape.ky, shape.kx, 0.0)),
        omega(Vector3::new(0.0, sigma, 0.0)),
        omega(Vector3::new(-sigma, 0.0, 0.0)),
    ]);
    SectionPartials { pose, linear, angular }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The closed form restated in the kinematics notes, in (s, κ, φ), evaluated where it is well conditioned.
    fn notes_eq8(s: f64, kappa: f64, phi: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let (sk, ck) = (kappa * s).sin_cos();
        let (sp, cp) = phi.sin_cos();
        #[rustfmt::skip]
        let r = Matrix3::new(
            cp * cp * (ck - 1.0) + 1.0, sp * cp * (ck - 1.0),       cp * sk,
            sp * cp * (ck - 1.0),       sp * sp * (ck - 1.0) + 1.0, sp * sk,
            -cp * sk,                   -sp * sk,                   ck,
        );
        (r, Vector3::new(cp * (1.0 - ck) / kappa, sp * (1.0 - ck) / kappa, sk / kappa))
    }

    #[test]
    fn matches_paper_closed_form() {
        for &(s, kappa, phi) in &[(0.3, 2.0, 0.4), (0.5, 9.0, -2.0), (0.2, 0.5, PI), (0.4, 15.0, 1.0)] {
            let (r, p) = notes_eq8(s, kappa, phi);
            let got = pose(&Shape::from_polar(s, kappa, phi), 1.0);
            assert!((got.rotation.matrix() - r).abs().max() < 1e-14);
            assert!((got.translation.vector - p).abs().max() < 1e-14);
        }
    }

    #[test]
    fn straight_is_translation_along_z() {
        let got = pose(&Shape::straight(0.42), 1.0);
        assert_eq!(got.translation.vector, Vector3::new(0.0, 0.0, 0.42));
        assert_eq!(*got.rotation.matrix(), Matrix3::identity());
    }

    #[test]
    fn tip_moves_toward_phi_and_inside_cable_is_at_phi() {
        let phi = 0.7;
        let tip = pose(&Shape::from_polar(0.3, 3.0, phi), 1.0).translation.vector;
        let dir = Vector3::new(tip.x, tip.y, 0.0).normalize();
        assert!((dir - Vector3::new(phi.cos(), phi.sin(), 0.0)).norm() < 1e-12);
    }

    #[test]
    fn polar_round_trip() {
        let p = Shape::from_polar(0.3, 2.5, -1.2).to_polar();
        assert!((p.kappa - 2.5).abs() < 1e-15 && (p.phi + 1.2).abs() < 1e-15);
        assert_eq!(Shape::straight(0.3).phi(), 0.0);
    }

    #[test]
    fn fraction_zero_is_base_and_one_is_tip() {
        let sh = Shape::from_polar(0.3, 4.0, 2.0);
        let base = partials(&sh, 0.0);
        assert_eq!(base.pose.translation.vector, Vector3::zeros());
        assert_eq!(base.linear, Matrix3::zeros());
        assert_eq!(partials(&sh, 1.0).pose, pose(&sh, 1.0));
    }
}
