//! A robot: its sections' geometry and limits, its drive, and the state that ties actuators to poses.
//!
//! A [`Robot`] is what a robot file describes ([`file`] loads and validates it): per section the body radius and
//! shape limits, the [`Drive`] (tendon or pneumatic [`Actuation`]) and per actuator its travel and rate limits.
//! [`ArmState`] evaluates the whole pipeline at one actuator state: shapes (f2), the chain (f1 and the D-H
//! product) and the actuator Jacobian J_f2, so that the pose and actuator-space Jacobian of any backbone point
//! follow without recomputation.

pub mod file;
mod mechanics;
mod state;
mod statics;

use nalgebra::DMatrix;

use crate::actuation::{Actuation, ActuationError, ActuatorKind, PneumaticDrive, TendonDrive};
use crate::kinematics::Shape;
pub use file::RobotFileError;
pub use mechanics::{ActuatorStrength, Holding, Mechanics, Strength};
pub use state::ArmState;
pub use statics::{PIECES as SAG_PIECES, Payload, Sag};

/// An inclusive range [min, max].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

impl Range {
    /// True if `v` lies in the range.
    pub fn contains(&self, v: f64) -> bool {
        v >= self.min && v <= self.max
    }

    /// The midpoint.
    pub fn mid(&self) -> f64 {
        0.5 * (self.min + self.max)
    }
}

/// Geometry and shape limits of one section, independent of how it is driven.
#[derive(Clone, Debug, PartialEq)]
pub struct SectionSpec {
    /// Range of the section's arc length s, m.
    pub length: Range,
    /// Largest curvature κ the body may take, 1/m.
    pub max_curvature: f64,
    /// Outer radius of the body around the backbone, for collisions and the physics scene, m.
    pub body_radius: f64,
    /// What the section is made of, for the compliant plant (`None`: the robot runs on the ideal plant only).
    pub mechanics: Option<Mechanics>,
}

/// The robot's drive: the actuation model of its hardware.
#[derive(Clone, Debug, PartialEq)]
pub enum Drive {
    /// Cables (motor-side lengths).
    Tendon(TendonDrive),
    /// McKibben actuators (pressures).
    Pneumatic(PneumaticDrive),
}

impl Drive {
    fn inner(&self) -> &dyn Actuation {
        match self {
            Drive::Tendon(d) => d,
            Drive::Pneumatic(d) => d,
        }
    }
}

impl Actuation for Drive {
    fn kind(&self) -> ActuatorKind {
        self.inner().kind()
    }
    fn sections(&self) -> usize {
        self.inner().sections()
    }
    fn shapes(&self, actuators: &[f64], shapes: &mut [Shape]) -> Result<(), ActuationError> {
        self.inner().shapes(actuators, shapes)
    }
    fn actuators(&self, shapes: &[Shape], actuators: &mut [f64]) -> Result<(), ActuationError> {
        self.inner().actuators(shapes, actuators)
    }
    fn actuator_partials(&self, shapes: &[Shape], actuators: &[f64], out: &mut DMatrix<f64>) {
        self.inner().actuator_partials(shapes, actuators, out)
    }
}

/// Per-actuator travel and rate limits.
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorLimits {
    /// Travel range of each actuator (m or Pa).
    pub travel: Vec<Range>,
    /// Largest |rate| of each actuator (m/s or Pa/s).
    pub max_rate: Vec<f64>,
}

impl ActuatorLimits {
    /// Whether any of `actuators` lies outside its travel.
    pub fn outside_travel(&self, actuators: &[f64]) -> bool {
        actuators.iter().zip(&self.travel).any(|(&q, range)| !range.contains(q))
    }
}

/// Which limit a state violates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    /// An actuator value outside its travel range.
    ActuatorTravel,
    /// A section's arc length outside its range.
    SectionLength,
    /// A section's curvature above its maximum.
    Curvature,
}

impl LimitKind {
    /// Name used in JSON output.
    pub fn name(self) -> &'static str {
        match self {
            LimitKind::ActuatorTravel => "actuator_travel",
            LimitKind::SectionLength => "section_length",
            LimitKind::Curvature => "curvature",
        }
    }
}

/// One violated limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitViolation {
    /// Which limit.
    pub kind: LimitKind,
    /// Section index.
    pub section: usize,
    /// Actuator index (section-major) for travel limits.
    pub actuator: Option<usize>,
    /// The value found.
    pub value: f64,
    /// The allowed range (min = 0 for curvature).
    pub allowed: Range,
}

/// A validated robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Name from the robot file.
    pub name: String,
    /// Sections, base first.
    pub sections: Vec<SectionSpec>,
    /// The actuation model.
    pub drive: Drive,
    /// Actuator limits, section-major.
    pub limits: ActuatorLimits,
}

impl Robot {
    /// Loads and validates a robot file.
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Robot, RobotFileError> {
        file::load(path.as_ref())
    }

    /// Parses and validates robot TOML text; `origin` names it in errors (a path, or e.g. `"<inline>"`).
    pub fn from_toml(text: &str, origin: &str) -> Result<Robot, RobotFileError> {
        file::parse(text, origin)
    }

    /// Number of sections.
    pub fn section_count(&self) -> usize {
        self.sections.len()
    }

    /// Number of actuators.
    pub fn actuator_count(&self) -> usize {
        3 * self.sections.len()
    }

    /// What the actuator values are.
    pub fn kind(&self) -> ActuatorKind {
        self.drive.kind()
    }

    /// Body radius of each section, m.
    pub fn body_radii(&self) -> Vec<f64> {
        self.sections.iter().map(|s| s.body_radius).collect()
    }

    /// The straight shape at mid length of every section: a neutral configuration.
    pub fn home_shapes(&self) -> Vec<Shape> {
        self.sections.iter().map(|s| Shape::straight(s.length.mid())).collect()
    }

    /// Every limit the state (actuator values and their shapes) violates; empty if none.
    pub fn limit_violations(&self, actuators: &[f64], shapes: &[Shape]) -> Vec<LimitViolation> {
        let mut out = Vec::new();
        for (a, (&q, range)) in actuators.iter().zip(&self.limits.travel).enumerate() {
            if !range.contains(q) {
                out.push(LimitViolation {
                    kind: LimitKind::ActuatorTravel,
                    section: a / 3,
                    actuator: Some(a),
                    value: q,
                    allowed: *range,
                });
            }
        }
        for (section, (spec, sh)) in self.sections.iter().zip(shapes).enumerate() {
            if !spec.length.contains(sh.s) {
                out.push(LimitViolation {
                    kind: LimitKind::SectionLength,
                    section,
                    actuator: None,
                    value: sh.s,
                    allowed: spec.length,
                });
            }
            if sh.kappa() > spec.max_curvature {
                out.push(LimitViolation {
                    kind: LimitKind::Curvature,
                    section,
                    actuator: None,
                    value: sh.kappa(),
                    allowed: Range { min: 0.0, max: spec.max_curvature },
                });
            }
        }
        out
    }
}
