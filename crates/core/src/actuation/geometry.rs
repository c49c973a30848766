//! The geometry that cables and McKibben actuators share: the length of a line that runs parallel to the backbone
//! at a fixed radius and angle, and the section shape that three such lengths imply.
//!
//! A line at radius d and angle α (from the section's base x axis) through a section of shape (s, κx, κy) with n
//! straight segments between guides has length
//!
//! ```text
//! ℓ = s · c · (1 − d κα),   κα = κx cos α + κy sin α,   c = sinc(κ s / 2n)
//! ```
//!
//! which is the paper's eqs. (21)–(23) (ℓ = 2n sin(κs/2n) (1/κ − d cos(α − φ))) with the division by κ removed, and
//! its eq. (24) in the continuous limit n → ∞ where c = 1. Given the three lengths of lines at 120° spacing, their
//! mean is s·c (the cos α terms cancel), each line's own curvature component follows from its length, and s follows
//! from c (the paper's eq. (19) with the asin): [`shape_from_lengths`].

use std::f64::consts::{FRAC_PI_2, TAU};

use nalgebra::Vector3;

use super::ActuationError;
use crate::kinematics::Shape;
use crate::kinematics::arc::{asinc, sinc_with_derivative};

/// How a line runs through a section.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Segments {
    /// Straight between `n` equally spaced guides: n segments (a cable).
    Guides(u32),
    /// Along the arc itself (a McKibben actuator bonded to the body; the paper's n → ∞ limit).
    Continuous,
}

/// Angle of line `i` (0, 1, 2) of a set with angular offset `offset`: 90°, 210°, 330° plus the offset, rad.
pub fn line_angle(i: usize, offset: f64) -> f64 {
    FRAC_PI_2 + i as f64 * TAU / 3.0 + offset
}

/// (cos, sin) of the three line angles of a set.
pub fn line_directions(offset: f64) -> [(f64, f64); 3] {
    std::array::from_fn(|i| {
        let (s, c) = line_angle(i, offset).sin_cos();
        (c, s)
    })
}

/// Chord factor c and dc/dt, t = (κ s)², for the segment model.
fn chord(seg: Segments, t: f64) -> (f64, f64) {
    match seg {
        Segments::Continuous => (1.0, 0.0),
        Segments::Guides(n) => {
            let scale = 1.0 / (4.0 * f64::from(n) * f64::from(n));
            let (c, dc) = sinc_with_derivative(t * scale);
            (c, dc * scale)
        }
    }
}

/// Length of the line at radius `d` in direction `dir` = (cos α, sin α) through a section of shape `sh`, m.
pub fn line_length(sh: &Shape, seg: Segments, d: f64, dir: (f64, f64)) -> f64 {
    let t = sh.s * sh.s * (sh.kx * sh.kx + sh.ky * sh.ky);
    let (c, _) = chord(seg, t);
    sh.s * c * (1.0 - d * (sh.kx * dir.0 + sh.ky * dir.1))
}

/// Length of the line and its partial derivatives with respect to (s, κx, κy).
pub fn line_length_partials(sh: &Shape, seg: Segments, d: f64, dir: (f64, f64)) -> (f64, Vector3<f64>) {
    let (s, kx, ky) = (sh.s, sh.kx, sh.ky);
    let t = s * s * (kx * kx + ky * ky);
    let (c, dc) = chord(seg, t);
    let lever = 1.0 - d * (kx * dir.0 + ky * dir.1);
    let len = s * c * lever;
    let grad = Vector3::new(
        lever * (c + 2.0 * t * dc),
        2.0 * s * s * s * kx * dc * lever - s * c * d * dir.0,
        2.0 * s * s * s * ky * dc * lever - s * c * d * dir.1,
    );
    (len, grad)
}

/// Checks that `sh` is a shape a section with lines at radius `d` can take: positive finite length, κ d < 1
/// (no line crosses the centre of curvature) and, for guided lines, κ s / 2n < π/2 (no segment bends a half circle).
pub fn check_shape(section: usize, sh: &Shape, seg: Segments, d: f64) -> Result<(), ActuationError> {
    if !sh.is_finite() {
        return Err(ActuationError::NonFiniteShape { section });
    }
    if sh.s <= 0.0 {
        return Err(ActuationError::NonPositiveLength { section, s: sh.s });
    }
    let kappa = sh.kappa();
    if kappa * d >= 1.0 {
        return Err(ActuationError::CurvatureTooLarge { section, kappa, radius: d });
    }
    if let Segments::Guides(n) = seg {
        let half = kappa * sh.s / (2.0 * f64::from(n));
        if half >= FRAC_PI_2 {
            return Err(ActuationError::SegmentsOverbent { section, argument: half / FRAC_PI_2, guides: n });
        }
    }
    Ok(())
}

/// The section shape implied by the lengths of its three lines (radius `d`, angular offset `offset`) through it.
pub fn shape_from_lengths(
    section: usize,
    lengths: [f64; 3],
    seg: Segments,
    d: f64,
    offset: f64,
) -> Result<Shape, ActuationError> {
    if lengths.iter().any(|l| !l.is_finite()) {
        return Err(ActuationError::NonFiniteShape { section });
    }
    let mean = (lengths[0] + lengths[1] + lengths[2]) / 3.0;
    if mean <= 0.0 {
        return Err(ActuationError::NoShape { section, lengths });
    }
    // Each line's curvature component κα = (1 − ℓ/mean)/d; fit (κx, κy) to the three (exact: they sum to zero).
    let (mut kx, mut ky) = (0.0, 0.0);
    for (l, dir) in lengths.iter().zip(line_directions(offset)) {
        let k = (1.0 - l / mean) / d;
        kx += k * dir.0;
        ky += k * dir.1;
    }
    kx *= 2.0 / 3.0;
    ky *= 2.0 / 3.0;
    let kappa = kx.hypot(ky);
    if kappa * d >= 1.0 {
        return Err(ActuationError::CurvatureTooLarge { section, kappa, radius: d });
    }
    let s = match seg {
        Segments::Continuous => mean,
        Segments::Guides(n) => {
            let y = kappa * mean / (2.0 * f64::from(n));
            if y >= 1.0 {
                return Err(ActuationError::SegmentsOverbent { section, argument: y, guides: n });
            }
            mean * asinc(y)
        }
    };
    Ok(Shape { s, kx, ky })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's eqs. (21)–(23) as printed (with φ measured from the x axis and cable 1 at 90°).
    #[test]
    fn matches_paper_cable_lengths() {
        let (s, kappa, phi, d, n) = (0.35_f64, 4.0_f64, 0.8_f64, 0.03_f64, 8_u32);
        let sh = Shape::from_polar(s, kappa, phi);
        for (i, dir) in line_directions(0.0).into_iter().enumerate() {
            let theta = line_angle(i, 0.0);
            let nf = f64::from(n);
            let paper = 2.0 * nf * (kappa * s / (2.0 * nf)).sin() * (1.0 / kappa - d * (theta - phi).cos());
            assert!((line_length(&sh, Segments::Guides(n), d, dir) - paper).abs() < 1e-15);
        }
    }

    #[test]
    fn straight_lines_equal_arc_length() {
        for seg in [Segments::Guides(3), Segments::Continuous] {
            for dir in line_directions(0.3) {
                assert_eq!(line_length(&Shape::straight(0.4), seg, 0.05, dir), 0.4);
            }
        }
    }

    #[test]
    fn inverse_rejects_impossible_lengths() {
        let e = shape_from_lengths(2, [-0.1, -0.2, -0.1], Segments::Continuous, 0.02, 0.0).unwrap_err();
        assert!(matches!(e, ActuationError::NoShape { section: 2, .. }));
        let e = shape_from_lengths(0, [-0.05, 0.5, 0.5], Segments::Continuous, 0.05, 0.0).unwrap_err();
        assert!(matches!(e, ActuationError::CurvatureTooLarge { .. }), "{e}");
        // Short cables on a coarse section: the asin argument exceeds 1.
        let e = shape_from_lengths(0, [0.15, 0.375, 0.375], Segments::Guides(1), 0.05, 0.0).unwrap_err();
        assert!(matches!(e, ActuationError::SegmentsOverbent { .. }), "{e}");
        let e = check_shape(1, &Shape::from_polar(0.3, 30.0, 0.0), Segments::Continuous, 0.05).unwrap_err();
        assert!(matches!(e, ActuationError::CurvatureTooLarge { section: 1, .. }));
    }
}
