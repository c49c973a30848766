//! The per-tick record the run loop hands to the log writer: plain, fixed-size data (no heap), copied into a
//! bounded queue, so that recording a tick neither allocates nor waits on the file.

use nalgebra::{Isometry3, Vector3};

use wholearm_core::control::sensing::MAX_SHAPE_POINTS;
use wholearm_core::control::{
    Command, Diagnostics, MAX_ACTUATORS, Output, SensedPoint, Sensors, Status, TipCommand, TipReading,
};
use wholearm_core::kinematics::{BackbonePoint, Body, Shape};
use wholearm_core::robot::ArmState;
use wholearm_core::robot::file::MAX_SECTIONS;
use wholearm_outcome::{ContactForces, PhaseTimeout, TickView};

/// Objects whose poses a record carries.
pub const MAX_OBJECTS: usize = 8;
/// Backbone-point targets a record carries.
pub const MAX_POINTS: usize = 16;
/// Shape targets a record carries.
pub const MAX_SHAPES: usize = MAX_SECTIONS;
/// Arm segments whose contact forces a record carries: 16 a section of the longest arm. A scene with more logs the
/// largest force of each run of ⌈segments / `MAX_SEGMENTS`⌉ neighbours.
pub const MAX_SEGMENTS: usize = 16 * MAX_SECTIONS;
/// Obstacles whose contact forces a record carries, the first in the scenario's order (the largest force on any
/// obstacle, and which, are carried whatever their number).
pub const MAX_FORCE_OBSTACLES: usize = 32;
/// Points of the arm's true shape a record carries: a point more than the segments. A longer polyline is thinned
/// to this many points, evenly by index, its ends kept.
pub const MAX_BODY_POINTS: usize = MAX_SEGMENTS + 1;

/// The contact forces of a tick's last physics step, N, copied into fixed capacity.
#[derive(Clone, Copy, Debug)]
pub struct ContactRecord {
    /// Number of segment forces.
    pub segments_len: usize,
    /// Per arm segment, base first.
    pub segments: [f64; MAX_SEGMENTS],
    /// Number of obstacle forces (at most [`MAX_FORCE_OBSTACLES`]).
    pub obstacles_len: usize,
    /// Per obstacle, scenario order.
    pub obstacles: [f64; MAX_FORCE_OBSTACLES],
    /// Number of object forces.
    pub objects_len: usize,
    /// Per graspable object.
    pub objects: [f64; MAX_OBJECTS],
    /// The obstacle pushed hardest and its force, among all obstacles (also those beyond the capacity).
    pub max_obstacle: Option<(usize, f64)>,
    /// The largest segment force, among all segments.
    pub max_segment: f64,
    /// The total force on the objects (the squeeze), of all objects.
    pub object_total: f64,
}

impl Default for ContactRecord {
    fn default() -> Self {
        ContactRecord {
            segments_len: 0,
            segments: [0.0; MAX_SEGMENTS],
            obstacles_len: 0,
            obstacles: [0.0; MAX_FORCE_OBSTACLES],
            objects_len: 0,
            objects: [0.0; MAX_OBJECTS],
            max_obstacle: None,
            max_segment: 0.0,
            object_total: 0.0,
        }
    }
}

impl ContactRecord {
    /// Copies a step's forces.
    pub fn new(c: &ContactForces) -> Self {
        let mut r = ContactRecord {
            obstacles_len: c.obstacles.len().min(MAX_FORCE_OBSTACLES),
            objects_len: c.objects.len().min(MAX_OBJECTS),
            max_obstacle: c.max_obstacle(),
            max_segment: c.max_segment().map_or(0.0, |(_, f)| f),
            object_total: c.object_total(),
            ..ContactRecord::default()
        };
        r.obstacles[..r.obstacles_len].copy_from_slice(&c.obstacles[..r.obstacles_len]);
        r.objects[..r.objects_len].copy_from_slice(&c.objects[..r.objects_len]);
        let per = c.segments.len().div_ceil(MAX_SEGMENTS).max(1);
        for (slot, group) in r.segments.iter_mut().zip(c.segments.chunks(per)) {
            *slot =
                group.iter().copied().fold(0.0, |a: f64, f| if f.is_nan() || a.is_nan() { f64::NAN } else { a.max(f) });
            r.segments_len += 1;
        }
        r
    }
}

/// The arm's true shape (base frame), copied into fixed capacity: its polyline's points and each point's section.
#[derive(Clone, Copy, Debug)]
pub struct BodyRecord {
    /// Number of points.
    pub len: usize,
    /// Backbone points, base first, base frame.
    pub points: [Vector3<f64>; MAX_BODY_POINTS],
    /// The section of the segment ending at each point (0 for the base point).
    pub sections: [u8; MAX_BODY_POINTS],
    /// The tip's frame, base frame.
    pub tip: Isometry3<f64>,
}

impl Default for BodyRecord {
    fn default() -> Self {
        BodyRecord {
            len: 0,
            points: [Vector3::zeros(); MAX_BODY_POINTS],
            sections: [0; MAX_BODY_POINTS],
            tip: Isometry3::identity(),
        }
    }
}

impl BodyRecord {
    /// Copies a body, thinned to [`MAX_BODY_POINTS`] if longer.
    pub fn new(b: &Body) -> Self {
        let n = b.points.len();
        let mut r = BodyRecord { len: n.min(MAX_BODY_POINTS), tip: b.tip, ..BodyRecord::default() };
        for k in 0..r.len {
            let j = if n <= MAX_BODY_POINTS { k } else { (k * (n - 1) + (r.len - 1) / 2) / (r.len - 1) };
            r.points[k] = b.points[j];
            let section = b.section_ends.iter().position(|&end| end >= j).unwrap_or(b.section_ends.len().max(1) - 1);
            r.sections[k] = section.min(u8::MAX as usize) as u8;
        }
        r
    }

    /// The points.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points[..self.len]
    }
}

/// The sensor readings the controller was given in a tick (the latest of each sensor, repeated from tick to tick
/// until a newer one comes), copied into fixed capacity: a shape reading's first [`MAX_SHAPE_POINTS`] points (the
/// controller rejects a longer one).
#[derive(Clone, Copy, Debug)]
pub struct SensorsRecord {
    /// The tip tracker's latest reading (base frame).
    pub tip: Option<TipReading>,
    /// The shape sensor's latest reading's time, s (`None`: no shape reading).
    pub shape_time: Option<f64>,
    /// Number of sensed points.
    pub shape_len: usize,
    /// The sensed points, base to tip (base frame).
    pub shape: [SensedPoint; MAX_SHAPE_POINTS],
}

impl Default for SensorsRecord {
    fn default() -> Self {
        let none = SensedPoint { at: BackbonePoint { section: 0, fraction: 0.0 }, position: Vector3::zeros() };
        SensorsRecord { tip: None, shape_time: None, shape_len: 0, shape: [none; MAX_SHAPE_POINTS] }
    }
}

impl SensorsRecord {
    /// Copies a tick's readings.
    pub fn new(s: &Sensors) -> Self {
        let mut r = SensorsRecord { tip: s.tip, ..SensorsRecord::default() };
        if let Some(shape) = &s.shape {
            r.shape_time = Some(shape.time);
            r.shape_len = shape.points.len().min(MAX_SHAPE_POINTS);
            r.shape[..r.shape_len].copy_from_slice(&shape.points[..r.shape_len]);
        }
        r
    }

    /// The sensed points.
    pub fn shape_points(&self) -> &[SensedPoint] {
        &self.shape[..self.shape_len]
    }
}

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
    /// The phase that ran out of time this tick, if one did.
    pub timed_out: Option<PhaseTimeout>,
    /// The tick was dropped: the controller did not run (its status and diagnostics are the last tick's).
    pub dropped: bool,
    /// The contact forces of the last physics step.
    pub contact: ContactRecord,
    /// The arm's true shape (base frame); empty: draw the constant-curvature shape of `shapes`.
    pub body: BodyRecord,
    /// The sensor readings the controller was given.
    pub sensors: SensorsRecord,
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
            timed_out: None,
            dropped: false,
            contact: ContactRecord::default(),
            body: BodyRecord::default(),
            sensors: SensorsRecord::default(),
        }
    }
}

impl TickRecord {
    /// Copies a tick of the run loop; `base` places the robot in the world.
    pub fn new(v: &TickView, base: &Isometry3<f64>) -> Self {
        let mut r = TickRecord {
            objects_len: v.objects.len().min(MAX_OBJECTS),
            penetration: v.penetration,
            moving_len: v.moving.len().min(MAX_OBJECTS),
            object_slipped: v.object_slipped,
            timed_out: v.timed_out,
            dropped: v.dropped,
            contact: ContactRecord::new(v.contact),
            body: BodyRecord::new(v.body),
            sensors: SensorsRecord::new(&v.sensors),
            ..TickRecord::of_controller(v.t, v.phase, v.state, v.output, v.command, base)
        };
        r.moving[..r.moving_len].copy_from_slice(&v.moving[..r.moving_len]);
        r.objects[..r.objects_len].copy_from_slice(&v.objects[..r.objects_len]);
        r
    }

    /// The controller's part of a tick, for a loop without a physics scene (a user's own real-time loop): at time
    /// `t` (s), in `phase`, the actuator `state` after the tick, the controller's `output` and the `command` it
    /// followed; `base` places the robot in the world. The arm is drawn as its constant-curvature shape. No
    /// allocation.
    pub fn of_controller(
        t: f64,
        phase: &'static str,
        state: &ArmState,
        output: &Output,
        command: &Command,
        base: &Isometry3<f64>,
    ) -> Self {
        let mut r = TickRecord {
            t,
            phase,
            status: output.status,
            diagnostics: output.diagnostics,
            m: output.rates.len().min(state.actuators().len()).min(MAX_ACTUATORS),
            n: state.shapes().len().min(MAX_SECTIONS),
            ..TickRecord::default()
        };
        r.actuators[..r.m].copy_from_slice(&state.actuators()[..r.m]);
        r.rates[..r.m].copy_from_slice(&output.rates[..r.m]);
        r.shapes[..r.n].copy_from_slice(&state.shapes()[..r.n]);
        r.set_command(command, base);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Beyond the record's capacity: the segments' forces are the largest of each group of neighbours (a NaN
    /// kept), the obstacles' the first ones, and the figures of the step those of all entries.
    #[test]
    fn contact_beyond_capacity_keeps_the_largest_forces() {
        let n = 2 * MAX_SEGMENTS + 5;
        let mut segments: Vec<f64> = (0..n).map(|i| (i % 5) as f64).collect();
        segments[7] = f64::NAN;
        let mut obstacles = vec![1.0; MAX_FORCE_OBSTACLES + 10];
        obstacles[MAX_FORCE_OBSTACLES + 3] = 9.0;
        let c = ContactForces { segments: segments.clone(), obstacles, objects: vec![0.5; MAX_OBJECTS + 2] };
        let r = ContactRecord::new(&c);
        // ⌈261 / 128⌉ = 3 a group: 87 groups.
        assert_eq!(r.segments_len, n.div_ceil(3));
        for (g, &f) in r.segments[..r.segments_len].iter().enumerate() {
            let group = &segments[3 * g..(3 * g + 3).min(n)];
            if g == 2 {
                assert!(f.is_nan(), "group {g}: {f}");
            } else {
                assert_eq!(f, group.iter().copied().fold(0.0, f64::max), "group {g}");
            }
        }
        assert_eq!((r.obstacles_len, r.max_obstacle), (MAX_FORCE_OBSTACLES, Some((MAX_FORCE_OBSTACLES + 3, 9.0))));
        assert_eq!((r.objects_len, r.object_total), (MAX_OBJECTS, 0.5 * (MAX_OBJECTS + 2) as f64));
        assert!(r.max_segment.is_infinite(), "a NaN force counts as infinite: {}", r.max_segment);
    }

    /// A true shape longer than the capacity is thinned evenly with both ends kept, each point with its section.
    #[test]
    fn long_bodies_are_thinned_keeping_ends_and_sections() {
        let n = 3 * MAX_BODY_POINTS;
        let body = Body {
            points: (0..n).map(|i| Vector3::new(0.0, 0.0, i as f64)).collect(),
            section_ends: vec![n / 3, 2 * n / 3, n - 1],
            tip: Isometry3::identity(),
        };
        let r = BodyRecord::new(&body);
        assert_eq!(r.len, MAX_BODY_POINTS);
        assert_eq!((r.points()[0].z, r.points()[MAX_BODY_POINTS - 1].z), (0.0, (n - 1) as f64));
        for (p, &s) in r.points().iter().zip(&r.sections[..r.len]) {
            let j = p.z as usize;
            let expected = body.section_ends.iter().position(|&e| e >= j).unwrap();
            assert_eq!(s as usize, expected, "point {j}");
        }
        let steps: Vec<f64> = r.points().windows(2).map(|w| w[1].z - w[0].z).collect();
        assert!(steps.iter().all(|&d| (2.0..=4.0).contains(&d)), "{steps:?}");
        let short = Body { points: body.points[..5].to_vec(), section_ends: vec![2, 4], ..body };
        let r = BodyRecord::new(&short);
        assert_eq!((r.points(), &r.sections[..5]), (&short.points[..], &[0u8, 0, 0, 1, 1][..]));
    }
}
