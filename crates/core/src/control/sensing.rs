//! Sensors in the loop: what a tip tracker and a shape sensor say about the arm, turned into the estimate every
//! task and the collision stage read.
//!
//! The controller's model is the constant-curvature shape its measured actuator values make. A real arm sags
//! under its weight and bends against what it touches, by what the model does not know. A sensor reading, taken
//! `age` seconds before the tick (the latency of the sensor and its link), is compared with the *model at the
//! reading's time* (the actuator history of the last [`HISTORY`] ticks, interpolated): the difference is the
//! model's error, an offset that changes slowly with the arm's load, while the arm's own motion since the reading
//! is the model's. So the estimate of the arm now is
//!
//! ```text
//! tip     p̂ = p_model(now) + Δp,   R̂ = ΔR R_model(now),   Δp = p_s − p_model(t_s),  ΔR = R_s R_model(t_s)ᵀ
//! point   x̂(σ) = x_model(σ, now) + Δ(σ)                     Δ piecewise linear in σ over the sensed points
//! ```
//!
//! with σ = section + fraction the backbone parameter, Δ(0) = 0 at the fixed base, and each offset low-passed over
//! `filter_time` (sensor noise). The tasks' errors are measured, target − estimate; their Jacobians stay the
//! model's, so the loop converges wherever the model's Jacobian points the true arm's motion within 90° of the
//! asked one, and stops where the correction needs travel or strength the arm has not
//! (results/sensors.md reports both).
//!
//! A reading is used once: a caller may hand the latest one every tick, and only a reading newer than the last
//! used changes the estimate. One that is non-finite, from the future, older than `max_latency` or larger than
//! the buffers is dropped and reported (`sensor_rejected`). A sensor that was seen and has sent nothing new for
//! `silent_after` is `sensor_silent`: by default ([`SilentPolicy::Hold`]) the tasks then stop asking for motion
//! (the arm holds its actuator state, the constraints stay), and the estimate is frozen with a wider margin. An
//! offset larger than `disagreement` is `sensor_disagrees` (a loose sensor, a wrong frame, an arm far off its
//! model).
//!
//! Everything is fixed-size: the estimator allocates in [`Estimator::new`] only.

use nalgebra::{Isometry3, IsometryMatrix3, UnitQuaternion, Vector3};

use super::MAX_ACTUATORS;
use super::monitor::FaultSet;
use super::validate::positive;
use crate::actuation::Actuation;
use crate::kinematics::{BackbonePoint, ChainState, Shape};
use crate::robot::Robot;

/// Ticks of actuator history kept to evaluate the model at a reading's time.
pub const HISTORY: usize = 256;

/// Most backbone points one shape reading may carry.
pub const MAX_SHAPE_POINTS: usize = 64;

/// A pose of the tip frame measured by a tracker (an electromagnetic coil at the tip, a camera marker).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipReading {
    /// The tip frame in the robot's base frame.
    pub pose: Isometry3<f64>,
    /// When it was measured, s, on the clock of [`super::Input::time`].
    pub time: f64,
}

/// One measured point of the backbone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensedPoint {
    /// Where along the backbone.
    pub at: BackbonePoint,
    /// Its position in the base frame, m.
    pub position: Vector3<f64>,
}

/// Points along the backbone measured at one time (fibre-Bragg shape sensing, markers), base to tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeReading<'a> {
    /// The points, ordered from the base toward the tip, at most [`MAX_SHAPE_POINTS`].
    pub points: &'a [SensedPoint],
    /// When they were measured, s, on the clock of [`super::Input::time`].
    pub time: f64,
}

/// The sensor readings of one tick: the latest of each sensor, or none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensors<'a> {
    /// The latest tip pose.
    pub tip: Option<TipReading>,
    /// The latest shape.
    pub shape: Option<ShapeReading<'a>>,
}

impl Sensors<'_> {
    /// No sensor.
    pub const NONE: Sensors<'static> = Sensors { tip: None, shape: None };
}

/// What the tasks do while a sensor they rely on is silent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SilentPolicy {
    /// Ask for no motion: the arm holds its actuator state (the limit and collision rows stay). Default.
    Hold,
    /// Go on with the last offset, as if the model had stayed that far off.
    Model,
}

/// How the controller uses its sensors.
#[derive(Clone, Debug, PartialEq)]
pub struct SensingConfig {
    /// Time constant of the low-pass on each offset, s (0: none). Default 0.05.
    pub filter_time: f64,
    /// Oldest reading used, s: older ones are rejected. At most the history the controller keeps ([`HISTORY`]
    /// ticks). Default 0.1.
    pub max_latency: f64,
    /// A sensor seen before that sends nothing new for this long is silent, s. Default 0.1.
    pub silent_after: f64,
    /// What the tasks do while a sensor is silent. Default [`SilentPolicy::Hold`].
    pub on_silent: SilentPolicy,
    /// Offset between a sensor and the model beyond which the sensor is reported as disagreeing, m. Default 0.6 (a
    /// horizontal OctArm sags by up to half a metre from its model: results/sag.md).
    pub disagreement: f64,
    /// Margin added to the collision safe distance while the backbone is estimated from sensors, m: what the
    /// estimate between and beyond the sensed points can be off by. Default 0.005.
    pub margin: f64,
}

impl Default for SensingConfig {
    fn default() -> Self {
        SensingConfig {
            filter_time: 0.05,
            max_latency: 0.1,
            silent_after: 0.1,
            on_silent: SilentPolicy::Hold,
            disagreement: 0.6,
            margin: 0.005,
        }
    }
}

impl SensingConfig {
    /// Checks every field; the error names it and its value.
    pub fn validate(&self) -> Result<(), String> {
        let nonneg = |v: f64, name: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be non-negative and finite"))
            }
        };
        nonneg(self.filter_time, "sensing.filter_time")?;
        positive(self.max_latency, "sensing.max_latency")?;
        positive(self.silent_after, "sensing.silent_after")?;
        positive(self.disagreement, "sensing.disagreement")?;
        nonneg(self.margin, "sensing.margin")
    }
}

/// What the sensors told the controller this tick (part of [`super::Diagnostics`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensingReport {
    /// Estimated tip − model tip, base frame, m (zero without a tip estimate).
    pub tip_offset: Vector3<f64>,
    /// Angle of the estimated tip orientation from the model's, rad.
    pub tip_angle: f64,
    /// Largest offset of a sensed backbone point from the model, m.
    pub shape_offset: f64,
    /// Age of the tip tracker's latest reading at this tick, s (∞ if none was ever used).
    pub tip_age: f64,
    /// Age of the shape sensor's latest reading at this tick, s (∞ if none was ever used).
    pub shape_age: f64,
    /// Margin added to the safe distance this tick, m.
    pub margin: f64,
    /// True if the tasks held because a sensor is silent.
    pub holding: bool,
}

impl Default for SensingReport {
    fn default() -> Self {
        SensingReport {
            tip_offset: Vector3::zeros(),
            tip_angle: 0.0,
            shape_offset: 0.0,
            tip_age: f64::INFINITY,
            shape_age: f64::INFINITY,
            margin: 0.0,
            holding: false,
        }
    }
}

/// The estimate the tasks and the collision stage read: offsets from the model, nothing if no sensor is used.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// Tip offset (position, orientation), if a tracker (or a shape reading reaching the tip) was seen.
    tip: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Anchors (σ, offset) of the backbone offset, ascending in σ, the base's (0, 0) first.
    anchors: [(f64, Vector3<f64>); MAX_SHAPE_POINTS + 2],
    anchor_count: usize,
    /// Added to the safe distance, m.
    margin: f64,
    /// The tasks hold.
    holding: bool,
}

impl Default for Estimate {
    fn default() -> Self {
        Estimate {
            tip: None,
            anchors: [(0.0, Vector3::zeros()); MAX_SHAPE_POINTS + 2],
            anchor_count: 0,
            margin: 0.0,
            holding: false,
        }
    }
}

impl Estimate {
    /// True if no sensor shapes the estimate (the model is the estimate).
    pub fn is_model(&self) -> bool {
        self.tip.is_none() && self.anchor_count == 0
    }

    /// The estimated tip pose, from the model's.
    pub fn tip(&self, model: &IsometryMatrix3<f64>) -> IsometryMatrix3<f64> {
        match &self.tip {
            None => *model,
            Some((dp, dr)) => IsometryMatrix3::from_parts(
                (model.translation.vector + dp).into(),
                dr.to_rotation_matrix() * model.rotation,
            ),
        }
    }

    /// The estimated position of a backbone point, from the model's.
    pub fn point(&self, at: BackbonePoint, model: &Vector3<f64>) -> Vector3<f64> {
        if self.anchor_count == 0 { *model } else { model + self.offset(at.section as f64 + at.fraction) }
    }

    /// The backbone offset at σ = section + fraction: linear between anchors, the last one's beyond it.
    pub fn offset(&self, sigma: f64) -> Vector3<f64> {
        let anchors = &self.anchors[..self.anchor_count];
        let Some(last) = anchors.last() else { return Vector3::zeros() };
        if sigma >= last.0 {
            return last.1;
        }
        let i = anchors.partition_point(|a| a.0 <= sigma).max(1);
        let (a, b) = (anchors[i - 1], anchors[i]);
        let w = if b.0 > a.0 { (sigma - a.0) / (b.0 - a.0) } else { 1.0 };
        a.1 + (b.1 - a.1) * w.clamp(0.0, 1.0)
    }

    /// Margin the collision stage adds to the safe distance, m.
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// True if the tasks should ask for no motion (a sensor they rely on is silent).
    pub fn holding(&self) -> bool {
        self.holding
    }
}

/// One sensor's filtered offset and bookkeeping.
#[derive(Clone, Copy, Debug)]
struct Track {
    /// Time of the last reading used (−∞: none yet).
    last: f64,
}

impl Track {
    const NEW: Track = Track { last: f64::NEG_INFINITY };

    fn seen(&self) -> bool {
        self.last > f64::NEG_INFINITY
    }

    /// The low-pass weight of a reading at `time` (1 for the first).
    fn weight(&self, time: f64, filter_time: f64) -> f64 {
        if !self.seen() || filter_time <= 0.0 { 1.0 } else { 1.0 - (-(time - self.last) / filter_time).exp() }
    }
}

/// The estimator: the actuator history, the filtered offsets of each sensor, and the estimate they make.
#[derive(Clone, Debug)]
pub struct Estimator {
    /// Ring of (time, actuator values).
    times: [f64; HISTORY],
    history: Vec<[f64; MAX_ACTUATORS]>,
    head: usize,
    len: usize,
    /// The model at a reading's time (scratch).
    past_q: [f64; MAX_ACTUATORS],
    past_shapes: Vec<Shape>,
    past: ChainState,
    tip_track: Track,
    tip_offset: (Vector3<f64>, UnitQuaternion<f64>),
    shape_track: Track,
    shape_offsets: [(f64, Vector3<f64>); MAX_SHAPE_POINTS],
    shape_count: usize,
    estimate: Estimate,
    report: SensingReport,
}

impl Estimator {
    /// An estimator for `robot`.
    pub fn new(robot: &Robot) -> Self {
        let n = robot.section_count();
        let shapes = robot.home_shapes();
        Estimator {
            times: [f64::NEG_INFINITY; HISTORY],
            history: vec![[0.0; MAX_ACTUATORS]; HISTORY],
            head: 0,
            len: 0,
            past_q: [0.0; MAX_ACTUATORS],
            past_shapes: vec![Shape::default(); n],
            past: ChainState::new(&shapes),
            tip_track: Track::NEW,
            tip_offset: (Vector3::zeros(), UnitQuaternion::identity()),
            shape_track: Track::NEW,
            shape_offsets: [(0.0, Vector3::zeros()); MAX_SHAPE_POINTS],
            shape_count: 0,
            estimate: Estimate::default(),
            report: SensingReport::default(),
        }
    }

    /// Forgets every reading and the history (the arm was moved by other means, or a sensor was replaced).
    pub fn reset(&mut self) {
        self.len = 0;
        self.tip_track = Track::NEW;
        self.shape_track = Track::NEW;
        self.shape_count = 0;
        self.estimate = Estimate::default();
        self.report = SensingReport::default();
    }

    /// The estimate of the last tick.
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// What the sensors told the last tick.
    pub fn report(&self) -> &SensingReport {
        &self.report
    }

    /// One tick at `time` with measured actuators `q` (valid: they made the model `now`): records them, takes in
    /// the new readings, and updates the estimate. Returns the sensor faults seen.
    pub fn update(
        &mut self,
        robot: &Robot,
        now: &ChainState,
        q: &[f64],
        time: f64,
        sensors: &Sensors,
        cfg: &SensingConfig,
    ) -> FaultSet {
        let mut faults = FaultSet::NONE;
        self.record(q, time);
        // A reading newer than the last used, or with a time that is not a number (rejected, not ignored).
        let new = |time: f64, track: &Track| time > track.last || time.is_nan();
        if let Some(reading) = &sensors.tip
            && new(reading.time, &self.tip_track)
            && self.take_tip(robot, reading, time, cfg).is_none()
        {
            faults.insert(FaultSet::SENSOR_REJECTED);
        }
        if let Some(reading) = &sensors.shape
            && new(reading.time, &self.shape_track)
            && self.take_shape(robot, reading, time, cfg).is_none()
        {
            faults.insert(FaultSet::SENSOR_REJECTED);
        }
        faults.insert(self.build(now, time, cfg));
        faults
    }

    /// Appends (time, q) to the history; a time not after the newest replaces it (a caller without a clock).
    fn record(&mut self, q: &[f64], time: f64) {
        let newest = (self.head + HISTORY - 1) % HISTORY;
        let slot = if self.len > 0 && time <= self.times[newest] {
            newest
        } else {
            let slot = self.head;
            self.head = (self.head + 1) % HISTORY;
            self.len = (self.len + 1).min(HISTORY);
            slot
        };
        self.times[slot] = time;
        self.history[slot][..q.len()].copy_from_slice(q);
    }

    /// Sets `past` to the model at `time`, interpolating the history (the oldest or newest sample beyond it).
    /// `None` if the history is empty or the interpolated actuators make no shape.
    fn model_at(&mut self, robot: &Robot, time: f64) -> Option<()> {
        let m = robot.actuator_count();
        // The newest sample at or before `time` and the one after it (newest first).
        let mut later: Option<usize> = None;
        let mut before = None;
        for k in 0..self.len {
            let slot = (self.head + HISTORY - 1 - k) % HISTORY;
            if self.times[slot] <= time {
                before = Some(slot);
                break;
            }
            later = Some(slot);
        }
        match (before, later) {
            (Some(b), Some(l)) => {
                let (t0, t1) = (self.times[b], self.times[l]);
                let w = if t1 > t0 { (time - t0) / (t1 - t0) } else { 1.0 };
                for i in 0..m {
                    let (a, c) = (self.history[b][i], self.history[l][i]);
                    self.past_q[i] = a + (c - a) * w;
                }
            }
            // The newest sample, or (older than the history) its oldest.
            (Some(s), None) | (None, Some(s)) => self.past_q[..m].copy_from_slice(&self.history[s][..m]),
            (None, None) => return None,
        }
        robot.drive.shapes(&self.past_q[..m], &mut self.past_shapes).ok()?;
        self.past.update(&self.past_shapes);
        Some(())
    }

    /// Whether a reading at `time` may be used at tick time `now`.
    fn usable(time: f64, now: f64, cfg: &SensingConfig) -> bool {
        // A reading stamped a microsecond after the tick is the same instant on two clocks.
        time.is_finite() && time <= now + 1e-6 && now - time <= cfg.max_latency
    }

    /// Takes in a tip reading. `None`: rejected.
    fn take_tip(&mut self, robot: &Robot, r: &TipReading, now: f64, cfg: &SensingConfig) -> Option<()> {
        let finite = r.pose.translation.vector.iter().chain(r.pose.rotation.coords.iter()).all(|v| v.is_finite());
        if !finite || !Self::usable(r.time, now, cfg) {
            return None;
        }
        self.model_at(robot, r.time)?;
        let model = self.past.tip();
        let dp = r.pose.translation.vector - model.translation.vector;
        let model_rotation = UnitQuaternion::from_rotation_matrix(&model.rotation);
        let dr = r.pose.rotation * model_rotation.inverse();
        let w = self.tip_track.weight(r.time, cfg.filter_time);
        let (p, q) = &mut self.tip_offset;
        if self.tip_track.seen() {
            *p += (dp - *p) * w;
            *q = q.try_slerp(&dr, w, 1e-9).unwrap_or(dr);
        } else {
            (*p, *q) = (dp, dr);
        }
        self.tip_track.last = r.time;
        Some(())
    }

    /// Takes in a shape reading. `None`: rejected.
    fn take_shape(&mut self, robot: &Robot, r: &ShapeReading, now: f64, cfg: &SensingConfig) -> Option<()> {
        let n = robot.section_count();
        let valid = |p: &SensedPoint| {
            p.position.iter().all(|v| v.is_finite())
                && p.at.section < n
                && p.at.fraction.is_finite()
                && (0.0..=1.0).contains(&p.at.fraction)
        };
        let sigma = |p: &SensedPoint| p.at.section as f64 + p.at.fraction;
        let ordered = r.points.windows(2).all(|w| sigma(&w[0]) < sigma(&w[1]));
        if r.points.is_empty()
            || r.points.len() > MAX_SHAPE_POINTS
            || !ordered
            || !r.points.iter().all(valid)
            || !Self::usable(r.time, now, cfg)
        {
            return None;
        }
        self.model_at(robot, r.time)?;
        // A reading of other points than the last starts the filter afresh.
        let same =
            self.shape_count == r.points.len() && self.shape_offsets.iter().zip(r.points).all(|(o, p)| o.0 == sigma(p));
        let w = if same { self.shape_track.weight(r.time, cfg.filter_time) } else { 1.0 };
        for (o, p) in self.shape_offsets.iter_mut().zip(r.points) {
            let d = p.position - self.past.point(p.at).translation.vector;
            *o = if same { (o.0, o.1 + (d - o.1) * w) } else { (sigma(p), d) };
        }
        self.shape_count = r.points.len();
        self.shape_track.last = r.time;
        Some(())
    }

    /// The estimate from the offsets, the silence and disagreement faults, and the report.
    fn build(&mut self, now: &ChainState, time: f64, cfg: &SensingConfig) -> FaultSet {
        let mut faults = FaultSet::NONE;
        let n = now.sections() as f64;
        let (tip_seen, shape_seen) = (self.tip_track.seen(), self.shape_track.seen());
        let silent = |t: &Track| t.seen() && time - t.last > cfg.silent_after;
        let any_silent = silent(&self.tip_track) || silent(&self.shape_track);
        if any_silent {
            faults.insert(FaultSet::SENSOR_SILENT);
        }
        let e = &mut self.estimate;
        // The tip: the tracker's offset, else the shape's at the tip (position only) if it reaches the tip.
        e.tip = if tip_seen {
            Some(self.tip_offset)
        } else if shape_seen && self.shape_offsets[self.shape_count - 1].0 >= n - 1e-9 {
            Some((self.shape_offsets[self.shape_count - 1].1, UnitQuaternion::identity()))
        } else {
            None
        };
        // The backbone: the base's zero, the sensed points, and the tracker's tip beyond the last of them.
        e.anchor_count = 0;
        if tip_seen || shape_seen {
            e.anchors[0] = (0.0, Vector3::zeros());
            e.anchor_count = 1;
            for &o in &self.shape_offsets[..if shape_seen { self.shape_count } else { 0 }] {
                if o.0 > e.anchors[e.anchor_count - 1].0 {
                    e.anchors[e.anchor_count] = o;
                    e.anchor_count += 1;
                }
            }
            if tip_seen && n > e.anchors[e.anchor_count - 1].0 {
                e.anchors[e.anchor_count] = (n, self.tip_offset.0);
                e.anchor_count += 1;
            }
        }
        let largest = e.anchors[..e.anchor_count].iter().map(|a| a.1.norm()).fold(0.0, f64::max);
        e.margin = if e.is_model() {
            0.0
        } else if any_silent {
            // A frozen estimate: the arm may have moved off it by as much as the model was off.
            cfg.margin + largest
        } else {
            cfg.margin
        };
        e.holding = any_silent && cfg.on_silent == SilentPolicy::Hold;
        let shape_offset =
            self.shape_offsets[..if shape_seen { self.shape_count } else { 0 }].iter().map(|o| o.1.norm());
        let shape_offset = shape_offset.fold(0.0, f64::max);
        let (tip_offset, tip_angle) = match e.tip {
            Some((p, q)) => (p, q.angle()),
            None => (Vector3::zeros(), 0.0),
        };
        if tip_offset.norm() > cfg.disagreement || shape_offset > cfg.disagreement {
            faults.insert(FaultSet::SENSOR_DISAGREES);
        }
        let age = |t: &Track| if t.seen() { time - t.last } else { f64::INFINITY };
        self.report = SensingReport {
            tip_offset,
            tip_angle,
            shape_offset,
            tip_age: age(&self.tip_track),
            shape_age: age(&self.shape_track),
            margin: e.margin,
            holding: e.holding,
        };
        faults
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;

    fn robot() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    fn home_actuators(robot: &Robot) -> Vec<f64> {
        crate::robot::ArmState::new(robot).unwrap().actuators().to_vec()
    }

    /// The offset is the reading minus the model *at the reading's time*: an arm moving under a tracker with
    /// latency gets the model error, not the motion since the reading.
    #[test]
    fn a_late_reading_is_compared_with_the_model_when_it_was_taken() {
        let robot = robot();
        let mut est = Estimator::new(&robot);
        let cfg = SensingConfig { filter_time: 0.0, ..SensingConfig::default() };
        let mut q = home_actuators(&robot);
        let mut shapes = vec![Shape::default(); robot.section_count()];
        let mut chain = ChainState::new(&robot.home_shapes());
        let sag = Vector3::new(0.0, 0.0, -0.03);
        let mut tips = Vec::new();
        for k in 0..20 {
            let t = k as f64 * 0.002;
            q[0] += 2e-4; // the base section bends as time goes on
            robot.drive.shapes(&q, &mut shapes).unwrap();
            chain.update(&shapes);
            tips.push(*chain.tip());
            // The tracker's reading is 5 ticks (10 ms) old: the true tip then (the model's then, sagged).
            let sensors = if k >= 5 {
                let then = tips[k - 5];
                let pose = Isometry3::from_parts(
                    (then.translation.vector + sag).into(),
                    UnitQuaternion::from_rotation_matrix(&then.rotation),
                );
                Sensors { tip: Some(TipReading { pose, time: t - 0.01 }), shape: None }
            } else {
                Sensors::NONE
            };
            let faults = est.update(&robot, &chain, &q, t, &sensors, &cfg);
            assert!(faults.is_empty(), "{faults}");
        }
        let e = est.estimate();
        let estimated = e.tip(chain.tip());
        assert!((estimated.translation.vector - (chain.tip().translation.vector + sag)).norm() < 1e-9);
        assert!((est.report().tip_age - 0.01).abs() < 1e-12);
        // Between the base (no offset) and the tip the backbone offset is interpolated.
        let mid = e.offset(robot.section_count() as f64 / 2.0);
        assert!((mid - sag / 2.0).norm() < 1e-9, "{mid}");
        assert_eq!(e.margin(), cfg.margin);
    }

    /// A sensor that stops sending is silent after `silent_after`, and the tasks hold; one from the future, or
    /// non-finite, is rejected; a large offset disagrees.
    #[test]
    fn silence_rejection_and_disagreement_are_reported() {
        let robot = robot();
        let mut est = Estimator::new(&robot);
        let cfg = SensingConfig::default();
        let q = home_actuators(&robot);
        let chain = ChainState::new(&robot.home_shapes());
        let tip = |dz: f64, time: f64| {
            let mut pose = Isometry3::from_parts(chain.tip().translation, UnitQuaternion::identity());
            pose.translation.vector.z += dz;
            Sensors { tip: Some(TipReading { pose, time }), shape: None }
        };
        assert!(est.update(&robot, &chain, &q, 0.0, &tip(0.01, 0.0), &cfg).is_empty());
        // The same reading again changes nothing and is no fault until it is too old.
        assert!(est.update(&robot, &chain, &q, 0.05, &tip(0.01, 0.0), &cfg).is_empty());
        let f = est.update(&robot, &chain, &q, 0.2, &tip(0.01, 0.0), &cfg);
        assert!(f.contains(FaultSet::SENSOR_SILENT) && est.estimate().holding(), "{f}");
        assert!(est.estimate().margin() > cfg.margin);
        let f = est.update(&robot, &chain, &q, 0.21, &tip(0.01, 0.3), &cfg);
        assert!(f.contains(FaultSet::SENSOR_REJECTED), "{f}");
        let f = est.update(&robot, &chain, &q, 0.22, &tip(f64::NAN, 0.22), &cfg);
        assert!(f.contains(FaultSet::SENSOR_REJECTED), "{f}");
        // A time that is not a number is rejected too (no comparison with it is true).
        let f = est.update(&robot, &chain, &q, 0.225, &tip(0.01, f64::NAN), &cfg);
        assert!(f.contains(FaultSet::SENSOR_REJECTED), "{f}");
        let f = est.update(&robot, &chain, &q, 0.23, &tip(1.0, 0.23), &cfg);
        assert!(f.contains(FaultSet::SENSOR_DISAGREES) && !f.contains(FaultSet::SENSOR_SILENT), "{f}");
        assert!(!est.estimate().holding());
    }
}
