//! Tendon (cable) drive: three cables per section, guided through n guides, distal cables routed through every
//! proximal section (the Air-OCTOR design; the paper's f2b extended with the routing it leaves out).
//!
//! The actuator value of a cable is its motor-side length: what the motor has paid out between the base and the
//! cable's termination at the end of its own section. A cable of section j at angle α runs through sections
//! 0..=j, each at its own radius d_j and the same angle α (frames are torsion-free, so angles carry over), so
//!
//! ```text
//! q(j, i) = Σ_{k ≤ j} ℓ(shape_k; n_k, d_j, α_ji)
//! ```
//!
//! with ℓ the line length of [`super::geometry`]. Forward kinematics peel the sections off from the base: section
//! j's own path lengths are its motor lengths minus their paths through the (already known) proximal sections.

use nalgebra::DMatrix;

use super::geometry::{self, Segments};
use super::{Actuation, ActuationError, ActuatorKind, check_forward, check_inverse};
use crate::kinematics::Shape;

/// Geometry of one tendon-driven section's cable set.
#[derive(Clone, Debug, PartialEq)]
pub struct TendonSection {
    /// Radius d at which this section's three cables run (here and through every proximal section), m.
    pub cable_radius: f64,
    /// Number of cable guides in this section (n segments of straight cable).
    pub guides: u32,
    /// Angular offset of this section's cables from 90°/210°/330°, rad.
    pub offset: f64,
}

/// A tendon-driven arm's actuation.
#[derive(Clone, Debug, PartialEq)]
pub struct TendonDrive {
    sections: Vec<TendonSection>,
    dirs: Vec<[(f64, f64); 3]>,
}

impl TendonDrive {
    /// A drive with the given sections, base first. Dimensions are validated by the robot file loader.
    pub fn new(sections: Vec<TendonSection>) -> Self {
        let dirs = sections.iter().map(|s| geometry::line_directions(s.offset)).collect();
        TendonDrive { sections, dirs }
    }

    /// The sections' cable geometry.
    pub fn section_geometry(&self) -> &[TendonSection] {
        &self.sections
    }

    fn segments(&self, k: usize) -> Segments {
        Segments::Guides(self.sections[k].guides)
    }
}

impl Actuation for TendonDrive {
    fn kind(&self) -> ActuatorKind {
        ActuatorKind::Lengths
    }

    fn sections(&self) -> usize {
        self.sections.len()
    }

    fn shapes(&self, actuators: &[f64], shapes: &mut [Shape]) -> Result<(), ActuationError> {
        let n = self.sections.len();
        check_forward(actuators, shapes, n)?;
        for j in 0..n {
            let d = self.sections[j].cable_radius;
            let mut own = [0.0; 3];
            for (i, l) in own.iter_mut().enumerate() {
                *l = actuators[3 * j + i];
                for (k, sh) in shapes.iter().enumerate().take(j) {
                    *l -= geometry::line_length(sh, self.segments(k), d, self.dirs[j][i]);
                }
            }
            let sh = geometry::shape_from_lengths(j, own, self.segments(j), d, self.sections[j].offset)?;
            // This section's shape must also leave room for the distal cables that run through it.
            for later in &self.sections[j + 1..] {
                geometry::check_shape(j, &sh, self.segments(j), later.cable_radius)?;
            }
            shapes[j] = sh;
        }
        Ok(())
    }

    fn actuators(&self, shapes: &[Shape], actuators: &mut [f64]) -> Result<(), ActuationError> {
        let n = self.sections.len();
        check_inverse(shapes, actuators, n)?;
        for (k, sh) in shapes.iter().enumerate() {
            for crossing in &self.sections[k..] {
                geometry::check_shape(k, sh, self.segments(k), crossing.cable_radius)?;
            }
        }
        for j in 0..n {
            let d = self.sections[j].cable_radius;
            for i in 0..3 {
                actuators[3 * j + i] = shapes[..=j]
                    .iter()
                    .enumerate()
                    .map(|(k, sh)| geometry::line_length(sh, self.segments(k), d, self.dirs[j][i]))
                    .sum();
            }
        }
        Ok(())
    }

    fn actuator_partials(&self, shapes: &[Shape], _actuators: &[f64], out: &mut DMatrix<f64>) {
        out.fill(0.0);
        for j in 0..self.sections.len() {
            let d = self.sections[j].cable_radius;
            for i in 0..3 {
                for (k, sh) in shapes.iter().enumerate().take(j + 1) {
                    let (_, g) = geometry::line_length_partials(sh, self.segments(k), d, self.dirs[j][i]);
                    out.fixed_view_mut::<1, 3>(3 * j + i, 3 * k).copy_from(&g.transpose());
                }
            }
        }
    }
}
