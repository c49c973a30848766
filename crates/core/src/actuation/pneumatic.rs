//! Pneumatic drive: three McKibben actuators per section between two end plates (the OctArm design; the paper's
//! f2c).
//!
//! Each actuator's length follows from its pressure through a [`LengthPolynomial`]; the section shape follows from
//! the three lengths by the continuous-limit line geometry (ℓ = s (1 − d κα), the paper's eq. (24)). Sections are
//! independent: each actuator spans only its own section, so ∂q/∂shape is block diagonal.

use nalgebra::DMatrix;

use super::geometry::{self, Segments};
use super::{Actuation, ActuationError, ActuatorKind, LengthPolynomial, check_forward, check_inverse};
use crate::kinematics::Shape;

/// Geometry and pressure maps of one pneumatic section.
#[derive(Clone, Debug, PartialEq)]
pub struct PneumaticSection {
    /// Radius d of the actuators' axes from the backbone, m.
    pub actuator_radius: f64,
    /// Angular offset of the actuators from 90°/210°/330°, rad.
    pub offset: f64,
    /// Pressure → length map of each of the three actuators.
    pub polynomials: [LengthPolynomial; 3],
}

/// A pneumatic arm's actuation.
#[derive(Clone, Debug, PartialEq)]
pub struct PneumaticDrive {
    sections: Vec<PneumaticSection>,
    dirs: Vec<[(f64, f64); 3]>,
}

impl PneumaticDrive {
    /// A drive with the given sections, base first.
    pub fn new(sections: Vec<PneumaticSection>) -> Self {
        let dirs = sections.iter().map(|s| geometry::line_directions(s.offset)).collect();
        PneumaticDrive { sections, dirs }
    }

    /// The sections' geometry and polynomials.
    pub fn section_geometry(&self) -> &[PneumaticSection] {
        &self.sections
    }
}

impl Actuation for PneumaticDrive {
    fn kind(&self) -> ActuatorKind {
        ActuatorKind::Pressures
    }

    fn sections(&self) -> usize {
        self.sections.len()
    }

    fn shapes(&self, actuators: &[f64], shapes: &mut [Shape]) -> Result<(), ActuationError> {
        let n = self.sections.len();
        check_forward(actuators, shapes, n)?;
        for (j, sec) in self.sections.iter().enumerate() {
            let mut lengths = [0.0; 3];
            for (i, (l, poly)) in lengths.iter_mut().zip(&sec.polynomials).enumerate() {
                let pressure = actuators[3 * j + i];
                if !poly.contains(pressure) {
                    let (min, max) = poly.pressure_range();
                    return Err(ActuationError::PressureOutOfRange { section: j, actuator: i, pressure, min, max });
                }
                *l = poly.length(pressure);
            }
            shapes[j] =
                geometry::shape_from_lengths(j, lengths, Segments::Continuous, sec.actuator_radius, sec.offset)?;
        }
        Ok(())
    }

    fn actuators(&self, shapes: &[Shape], actuators: &mut [f64]) -> Result<(), ActuationError> {
        let n = self.sections.len();
        check_inverse(shapes, actuators, n)?;
        for (j, (sec, sh)) in self.sections.iter().zip(shapes).enumerate() {
            geometry::check_shape(j, sh, Segments::Continuous, sec.actuator_radius)?;
            for (i, poly) in sec.polynomials.iter().enumerate() {
                let length = geometry::line_length(sh, Segments::Continuous, sec.actuator_radius, self.dirs[j][i]);
                actuators[3 * j + i] = poly.pressure(length).ok_or_else(|| {
                    let (min, max) = poly.length_range();
                    ActuationError::LengthOutOfRange { section: j, actuator: i, length, min, max }
                })?;
            }
        }
        Ok(())
    }

    fn actuator_partials(&self, shapes: &[Shape], actuators: &[f64], out: &mut DMatrix<f64>) {
        out.fill(0.0);
        for (j, (sec, sh)) in self.sections.iter().zip(shapes).enumerate() {
            for (i, poly) in sec.polynomials.iter().enumerate() {
                let (_, g) =
                    geometry::line_length_partials(sh, Segments::Continuous, sec.actuator_radius, self.dirs[j][i]);
                // dp/dshape = (dl/dp)⁻¹ dl/dshape; the slope is bounded away from 0 (checked monotonic).
                let slope = poly.slope(actuators[3 * j + i]);
                out.fixed_view_mut::<1, 3>(3 * j + i, 3 * j).copy_from(&(g.transpose() / slope));
            }
        }
    }
}
