//! The per-tick record the run loop hands to the log writer: plain, fixed-size data (no heap), copied into a
//! bounded queue, so that recording a tick neither allocates nor waits on the file.

use nalgebra::{Isometry3, Vector3};

use wholearm_core::control::{Command, Diagnostics, MAX_ACTUATORS, Status, TipCommand};
use wholearm_core::kinematics::Shape;
use wholearm_core::robot::file::MAX_SECTIONS;
use wholearm_outcome::TickView;

/// Objects whose poses a record carries.
pub const MAX_OBJECTS: usize = 8;
/// Backbone-point targets a record carries.
pub const MAX_POINTS: usize = 16;
/// Shape targets a record carries.
pub const MAX_SHAPES: usize = MAX_SECTIONS;

/// The tip task of a tick, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum TipTarget {
    /// No tip task.
    #[default]
    None,
    /// A position.
    Position(Vector3<f64>),
    /// A pose.
    Pose(Isometry3<f64>),
    /// A twist (linear, angular).
    Twist(Vector3<f64>, Vector3<f64>),
}

/// Everything the log keeps of one tick.
#[derive(Clone, Copy, Debug)]
pub struct TickRecord {
    /// Simulated time at the end of the tick, s.
    pub t: f64,
    /// Task phase.
    pub phase: &'static str,
    /// Controller status.
    pub status: Status,
    /// Controller telemetry.
    pub diagnostics: Diagnostics,
    /// Number of actuators.
    pub m: usize,
    /// Actuator values after the tick's motion.
    pub actuators: [f64; MAX_ACTUATORS],
    /// Commanded rates.
    pub rates: [f64; MAX_ACTUATORS],
    /// Number of sections.
    pub n: usize,
    /// Section shapes.
    pub shapes: [Shape; MAX_SECTIONS],
    /// Number of objects.
    pub objects_len: usize,
    /// Object poses, world frame.
    pub objects: [Isometry3<f64>; MAX_OBJECTS],
    /// The tip task.
    pub tip: TipTarget,
    /// Number of point targets.
    pub points_len: usize,
    /// Point targets, world frame.
    pub points: [Vector3<f64>; MAX_POINTS],
    /// Number of shape targets.
    pub shapes_len: usize,
    /// Shape targets: (section, κ or NaN, φ or NaN).
    pub shape_targets: [(u32, f64, f64); MAX_SHAPES],
    /// Deepest static penetration of the last physics step, m.
    pub penetration: f64,
    /// Number of moving obstacles.
    pub moving_len: usize,
    /// Their world poses.
    pub moving: [Isometry3<f64>; MAX_OBJECTS],
    /// The grasped object slipped this tick.
    pub object_slipped: bool,
    /// The tick was dropped: the controller did not run (its status and diagnostics are the last tick's).
    pub dropped: bool,
}

/// A tick with nothing in it: no actuators, sections, objects or targets (shape targets NaN), at t = 0.
impl Default for TickRecord {
    fn default() -> Self {
        TickRecord {
            t: 0.0,
            phase: "",
            status: Status::default(),
            diagnostics: Diagnostics::default(),
            m: 0,
            actuators: [0.0; MAX_ACTUATORS],
            rates: [0.0; MAX_ACTUATORS],
            n: 0,
            shapes: [Shape::default(); MAX_SECTIONS],
            objects_len: 0,
            objects: [Isometry3::identity(); MAX_OBJECTS],
            tip: TipTarget::None,
            points_len: 0,
            points: [Vector3::zeros(); MAX_POINTS],
            shapes_len: 0,
            shape_targets: [(0, f64::NAN, f64::NAN); MAX_SHAPES],
            penetration: 0.0,
            moving_len: 0,
            moving: [Isometry3::identity(); MAX_OBJECTS],
            object_slipped: false,
            dropped: false,
        }
    }
}

impl TickRecord {
    /// Copies a tick of the run loop; `base` places the robot in the world.
    pub fn new(v: &TickView, base: &Isometry3<f64>) -> Self {
        let mut r = TickRecord {
            t: v.t,
            phase: v.phase,
            status: v.output.status,
            diagnostics: v.output.diagnostics,
            m: v.output.rates.len().min(MAX_ACTUATORS),
            n: v.state.shapes().len().min(MAX_SECTIONS),
            objects_len: v.objects.len().min(MAX_OBJECTS),
            penetration: v.penetration,
            moving_len: v.moving.len().min(MAX_OBJECTS),
            object_slipped: v.object_slipped,
            dropped: v.dropped,
            ..TickRecord::default()
        };
        r.moving[..r.moving_len].copy_from_slice(&v.moving[..r.moving_len]);
        r.actuators[..r.m].copy_from_slice(&v.state.actuators()[..r.m]);
        r.rates[..r.m].copy_from_slice(&v.output.rates[..r.m]);
        r.shapes[..r.n].copy_from_slice(&v.state.shapes()[..r.n]);
        r.objects[..r.objects_len].copy_from_slice(&v.objects[..r.objects_len]);
        r.set_command(v.command, base);
        r
    }

    fn set_command(&mut self, c: &Command, base: &Isometry3<f64>) {
        let world = |p: &Vector3<f64>| (base * nalgebra::Point3::from(*p)).coords;
        self.tip = match &c.tip {
            TipCommand::None => TipTarget::None,
            TipCommand::Position(p) => TipTarget::Position(world(&p.position)),
            TipCommand::Pose(p) => TipTarget::Pose(base * p.pose),
            TipCommand::Twist(t) => TipTarget::Twist(base.rotation * t.linear, base.rotation * t.angular),
        };
        for (slot, p) in self.points.iter_mut().zip(&c.points) {
            *slot = world(&p.position);
        }
        self.points_len = c.points.len().min(MAX_POINTS);
        for (slot, s) in self.shape_targets.iter_mut().zip(&c.shapes) {
            let (kappa, phi) = s.curvature.unwrap_or((f64::NAN, f64::NAN));
            *slot = (s.section as u32, kappa, phi);
        }
        self.shapes_len = c.shapes.len().min(MAX_SHAPES);
    }
}
