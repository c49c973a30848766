//! Actuation: the map between actuator values and section shapes (the paper's f2 and its Jacobian J_f2).
//!
//! The paper's modularity lives here: the kinematics downstream only ever see [`Shape`]s, and each hardware design
//! is one implementation of [`Actuation`]: [`TendonDrive`] (three cables per section, guided, distal cables routed
//! through proximal sections; the paper's f2b) and [`PneumaticDrive`] (three McKibben actuators per section with a
//! pressure ↔ length polynomial; f2c). Both share the line geometry of [`geometry`].
//!
//! Actuator vectors are section-major: actuators 3i, 3i+1, 3i+2 belong to section i and sit at 90°, 210°, 330°
//! (plus the section's offset) from its base x axis. Every map checks that its input describes a physical state and
//! returns an [`ActuationError`] otherwise, never a NaN.

pub mod geometry;
pub mod pneumatic;
pub mod polynomial;
pub mod tendon;

use nalgebra::{DMatrix, Matrix3};

use crate::kinematics::Shape;
pub use pneumatic::{PneumaticDrive, PneumaticSection};
pub use polynomial::LengthPolynomial;
pub use tendon::{TendonDrive, TendonSection};

/// What the actuator values of a drive are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActuatorKind {
    /// Motor-side cable lengths, m (rates in m/s).
    Lengths,
    /// Actuator pressures, Pa (rates in Pa/s).
    Pressures,
}

impl ActuatorKind {
    /// The name used in files and JSON output: `"lengths"` or `"pressures"`.
    pub fn name(self) -> &'static str {
        match self {
            ActuatorKind::Lengths => "lengths",
            ActuatorKind::Pressures => "pressures",
        }
    }

    /// SI unit of the values.
    pub fn unit(self) -> &'static str {
        match self {
            ActuatorKind::Lengths => "m",
            ActuatorKind::Pressures => "Pa",
        }
    }
}

/// Why actuator values or shapes do not describe a physical state. Sections and actuators are counted from 0.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ActuationError {
    /// The slice does not have one value per actuator (or one shape per section).
    #[error("expected {expected} values, got {got}")]
    WrongCount {
        /// Values the drive needs.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// An actuator value is NaN or infinite.
    #[error("actuator {index} is not finite ({value})")]
    NonFinite {
        /// Actuator index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A shape coordinate is NaN or infinite.
    #[error("section {section}: shape is not finite")]
    NonFiniteShape {
        /// Section index.
        section: usize,
    },
    /// The three lengths through a section have a non-positive mean.
    #[error("section {section}: lengths {lengths:?} m match no physical shape (their mean is not positive)")]
    NoShape {
        /// Section index.
        section: usize,
        /// The three line lengths through the section, m.
        lengths: [f64; 3],
    },
    /// A section's arc length is zero or negative.
    #[error("section {section}: arc length {s} m must be positive")]
    NonPositiveLength {
        /// Section index.
        section: usize,
        /// The arc length, m.
        s: f64,
    },
    /// κ d ≥ 1: a line would lie on the far side of the centre of curvature.
    #[error(
        "section {section}: curvature {kappa} 1/m at line radius {radius} m gives κd = {}, which must be below 1",
        kappa * radius
    )]
    CurvatureTooLarge {
        /// Section index.
        section: usize,
        /// The curvature, 1/m.
        kappa: f64,
        /// The line radius d, m.
        radius: f64,
    },
    /// The asin argument of the paper's eq. (19) reaches 1: each cable segment would bend a half circle or more.
    #[error(
        "section {section}: asin argument {argument} must be below 1 (each of the {guides} segments would bend a half circle or more)"
    )]
    SegmentsOverbent {
        /// Section index.
        section: usize,
        /// κ l̄ / 2n (or κ s / 2n relative to π/2 for a shape).
        argument: f64,
        /// Number of segments (cable guides) in the section.
        guides: u32,
    },
    /// A pressure lies outside the range where its length polynomial holds.
    #[error(
        "section {section} actuator {actuator}: pressure {pressure} Pa is outside the polynomial's range [{min}, {max}] Pa"
    )]
    PressureOutOfRange {
        /// Section index.
        section: usize,
        /// Actuator index within the section.
        actuator: usize,
        /// The pressure, Pa.
        pressure: f64,
        /// Lowest pressure of the range, Pa.
        min: f64,
        /// Highest pressure of the range, Pa.
        max: f64,
    },
    /// A shape needs an actuator length that no pressure in the polynomial's range gives.
    #[error(
        "section {section} actuator {actuator}: length {length} m is outside the range [{min}, {max}] m its pressures reach"
    )]
    LengthOutOfRange {
        /// Section index.
        section: usize,
        /// Actuator index within the section.
        actuator: usize,
        /// The needed length, m.
        length: f64,
        /// Shortest reachable length, m.
        min: f64,
        /// Longest reachable length, m.
        max: f64,
    },
    /// The local map between a section's actuators and its shape is singular (a state at the edge of validity).
    #[error("section {section}: the actuator-to-shape map is singular here")]
    Singular {
        /// Section index.
        section: usize,
    },
}

/// A hardware design's map between actuator values and section shapes (the paper's f2), with its derivatives.
///
/// Implementations have three actuators per section. All slices are section-major.
pub trait Actuation {
    /// What the actuator values are.
    fn kind(&self) -> ActuatorKind;

    /// Number of sections driven.
    fn sections(&self) -> usize;

    /// Number of actuators (three per section).
    fn actuator_count(&self) -> usize {
        3 * self.sections()
    }

    /// Forward map f2: actuator values → section shapes.
    fn shapes(&self, actuators: &[f64], shapes: &mut [Shape]) -> Result<(), ActuationError>;

    /// Inverse map f2⁻¹: section shapes → actuator values.
    fn actuators(&self, shapes: &[Shape], actuators: &mut [f64]) -> Result<(), ActuationError>;

    /// ∂(actuator values)/∂(shape coordinates) at a state (`shapes` and the `actuators` they correspond to):
    /// m × 3n, block lower-triangular in 3 × 3 blocks (section j's actuators depend on sections 0..=j only).
    fn actuator_partials(&self, shapes: &[Shape], actuators: &[f64], out: &mut DMatrix<f64>);
}

/// Checks a slice's length and that every value is finite.
pub(crate) fn check_values(values: &[f64], expected: usize) -> Result<(), ActuationError> {
    if values.len() != expected {
        return Err(ActuationError::WrongCount { expected, got: values.len() });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ActuationError::NonFinite { index, value: values[index] }),
        None => Ok(()),
    }
}

/// Checks the number of shapes.
pub(crate) fn check_shapes(shapes: &[Shape], expected: usize) -> Result<(), ActuationError> {
    if shapes.len() != expected {
        return Err(ActuationError::WrongCount { expected, got: shapes.len() });
    }
    Ok(())
}

/// Checks the arguments of [`Actuation::shapes`] for `n` sections: 3n finite actuator values and n shapes.
pub(crate) fn check_forward(actuators: &[f64], shapes: &[Shape], n: usize) -> Result<(), ActuationError> {
    check_values(actuators, 3 * n)?;
    check_shapes(shapes, n)
}

/// Checks the arguments of [`Actuation::actuators`] for `n` sections: n shapes and room for 3n actuator values.
pub(crate) fn check_inverse(shapes: &[Shape], actuators: &[f64], n: usize) -> Result<(), ActuationError> {
    check_shapes(shapes, n)?;
    if actuators.len() != 3 * n {
        return Err(ActuationError::WrongCount { expected: 3 * n, got: actuators.len() });
    }
    Ok(())
}

/// The actuator Jacobians of a drive at one state, in buffers reused from tick to tick.
#[derive(Clone, Debug)]
pub struct ActuationJacobians {
    /// ∂q/∂shape, m × 3n.
    pub partials: DMatrix<f64>,
    /// ∂shape/∂q = J_f2, 3n × m: multiplies a shape-coordinate Jacobian into an actuator-coordinate one.
    pub shape_jacobian: DMatrix<f64>,
}

impl ActuationJacobians {
    /// Buffers for a drive with `sections` sections.
    pub fn new(sections: usize) -> Self {
        let m = 3 * sections;
        ActuationJacobians { partials: DMatrix::zeros(m, m), shape_jacobian: DMatrix::zeros(m, m) }
    }

    /// Evaluates both Jacobians at a state. Allocates nothing when the buffers already have the drive's size.
    pub fn update(
        &mut self,
        drive: &(impl Actuation + ?Sized),
        shapes: &[Shape],
        actuators: &[f64],
    ) -> Result<(), ActuationError> {
        let m = drive.actuator_count();
        if self.partials.nrows() != m || self.partials.ncols() != m {
            *self = ActuationJacobians::new(drive.sections());
        }
        drive.actuator_partials(shapes, actuators, &mut self.partials);
        invert_block_lower_triangular(&self.partials, &mut self.shape_jacobian)
    }
}

/// Inverts a block lower-triangular matrix of 3 × 3 blocks by block forward substitution:
/// X_kk = M_kk⁻¹, X_jk = −M_jj⁻¹ Σ_{k ≤ l < j} M_jl X_lk.
fn invert_block_lower_triangular(m: &DMatrix<f64>, x: &mut DMatrix<f64>) -> Result<(), ActuationError> {
    let n = m.nrows() / 3;
    x.fill(0.0);
    for j in 0..n {
        let mjj: Matrix3<f64> = m.fixed_view::<3, 3>(3 * j, 3 * j).into_owned();
        let inv = mjj.try_inverse().ok_or(ActuationError::Singular { section: j })?;
        if !inv.iter().all(|v| v.is_finite()) {
            return Err(ActuationError::Singular { section: j });
        }
        x.fixed_view_mut::<3, 3>(3 * j, 3 * j).copy_from(&inv);
        for k in 0..j {
            let mut acc = Matrix3::zeros();
            for l in k..j {
                acc += m.fixed_view::<3, 3>(3 * j, 3 * l) * x.fixed_view::<3, 3>(3 * l, 3 * k);
            }
            x.fixed_view_mut::<3, 3>(3 * j, 3 * k).copy_from(&(-inv * acc));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_inverse_is_inverse() {
        let mut m = DMatrix::<f64>::zeros(9, 9);
        for r in 0..9 {
            for c in 0..=r / 3 * 3 + 2 {
                m[(r, c)] = ((r * 7 + c * 3) % 5) as f64 * 0.1 + if r == c { 2.0 } else { 0.0 };
            }
        }
        let mut x = DMatrix::zeros(9, 9);
        invert_block_lower_triangular(&m, &mut x).unwrap();
        assert!((&m * &x - DMatrix::<f64>::identity(9, 9)).abs().max() < 1e-12);
    }

    #[test]
    fn check_values_reports_index() {
        assert!(matches!(check_values(&[1.0, f64::NAN], 2), Err(ActuationError::NonFinite { index: 1, .. })));
        assert!(matches!(check_values(&[1.0], 2), Err(ActuationError::WrongCount { expected: 2, got: 1 })));
    }
}
