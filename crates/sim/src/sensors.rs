//! Sensor models in the plant: what a tip tracker and a shape sensor on the arm would report, sampled from the
//! arm's *true* shape (the compliant scene's body, or on the ideal plant the chain at the plant's true actuators),
//! so that a run with sensors shows the controller correcting what its constant-curvature model gets wrong, with
//! the errors, the latency and the silences a real sensor has.
//!
//! How: each sensor samples at its own rate, at the sample times k / rate of the run's clock (the plant readings'
//! `t`). The run calls [`SensorSuite::update`] once a tick with the true body at that time; a sample time between
//! two ticks takes the true values interpolated between them (positions linearly, the tip orientation by slerp).
//! A sample becomes available `latency` after it was taken, stamped with its sample time; the run passes the
//! latest available reading of each sensor to the controller every tick ([`SensorSuite::latest`]), which uses a
//! reading once.
//!
//! * The tracker ([`TrackerSpec`]): the true tip pose with Gaussian position noise (σ per axis) and an orientation
//!   turned by a Gaussian rotation vector (σ per axis), the noise rotation applied in the base frame.
//! * The shape sensor ([`ShapeSpec`]): `points` backbone points evenly spaced in σ = section + fraction (the base
//!   excluded, the tip included) on the true body, plus the integrated strain error of a fibre: walking from the
//!   base along the true body, two bending-angle errors (about the two axes perpendicular to the local tangent,
//!   parallel-transported along it) random-walk with increments N(0, strain_noise² ds) + bias ds, and the position
//!   error is the integral of the tangent's error along the arc, so it grows toward the tip (σ √(2/3) L^{3/2} in
//!   magnitude for a straight arm of length L without bias). The walk is drawn afresh for every reading (white per
//!   reading); the bias once per run.
//! * Silence: random dropouts, whose starts are a Poisson process of `dropout_rate` per second, each lasting
//!   `dropout_duration`, and scripted outages `[from, until)`. A sample time inside either produces nothing; the
//!   controller then sees the old reading again (which it ignores) and reports `sensor_silent` after its
//!   `silent_after`.
//!
//! Randomness: each sensor draws from its own [`SplitMix64`] seeded by its `seed` (stream 0 for the tracker, 1 for
//! the shape sensor), so adding one sensor does not change the other's draws. The order is fixed: the shape
//! sensor's two bias components first (once); then, sample time by sample time, the dropout starts up to it
//! (exponential gaps), and, if the sensor is not silent, its noise: the tracker's three position then three
//! rotation components; the shape sensor's two angle increments per step, base to tip. A seeded run is
//! reproducible.

use std::collections::VecDeque;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use wholearm_core::control::{SensedPoint, SensingReport, Sensors, ShapeReading, TipReading};
use wholearm_core::kinematics::{BackbonePoint, Body};
use wholearm_core::rng::SplitMix64;
use wholearm_outcome::{SensorTally, SensorsSummary};

use crate::scenario::sensors::{SensorSpecs, ShapeSpec, Timing, TrackerSpec};

/// Two times closer than this are one instant (sample times against tick times that are sums of periods), s.
const SAME_TIME: f64 = 1e-9;

/// Integration steps of the strain walk per chord of the body.
const STEPS_PER_CHORD: usize = 4;

/// When a sensor samples and whether it is silent; its random stream.
struct Clock {
    timing: Timing,
    rng: SplitMix64,
    /// Index of the next sample time (k / rate).
    next: u64,
    /// Start of the next random dropout, and the end of the last one started, s.
    dropout_next: f64,
    dropout_until: f64,
    /// Samples produced, and lost to silence.
    taken: usize,
    lost: usize,
    /// Samples made available to the controller.
    delivered: usize,
}

impl Clock {
    fn new(timing: &Timing, stream: usize) -> Clock {
        Clock {
            timing: timing.clone(),
            rng: SplitMix64::new(timing.seed, stream),
            next: 0,
            dropout_next: f64::NAN,
            dropout_until: f64::NEG_INFINITY,
            taken: 0,
            lost: 0,
            delivered: 0,
        }
    }

    /// The next sample time at or before `t`, if there is one (and counts it).
    fn due(&mut self, t: f64) -> Option<f64> {
        let s = self.next as f64 / self.timing.rate;
        (s <= t + SAME_TIME).then(|| {
            self.next += 1;
            s
        })
    }

    /// An exponential gap of the dropout process, s.
    fn gap(&mut self) -> f64 {
        -(1.0 - self.rng.unit()).ln() / self.timing.dropout_rate
    }

    /// Whether the sensor is silent at sample time `s` (sample times come in order): draws the dropout starts up
    /// to `s` first.
    fn silent(&mut self, s: f64) -> bool {
        if self.timing.dropout_rate > 0.0 {
            if self.dropout_next.is_nan() {
                self.dropout_next = self.gap();
            }
            while self.dropout_next <= s {
                self.dropout_until = self.dropout_until.max(self.dropout_next + self.timing.dropout_duration);
                self.dropout_next += self.gap();
            }
        }
        let silent = s < self.dropout_until || self.timing.outages.iter().any(|o| s >= o.from && s < o.until);
        if silent {
            self.lost += 1;
        } else {
            self.taken += 1;
        }
        silent
    }

    fn tally(&self) -> SensorTally {
        SensorTally { readings: self.delivered, lost: self.lost, out_time: self.lost as f64 / self.timing.rate }
    }
}

/// The true values a sensor samples at one tick.
#[derive(Clone, Debug, Default)]
struct Truth {
    t: f64,
    tip: Isometry3<f64>,
    /// The shape sensor's points, and the body they lie on.
    points: Vec<Vector3<f64>>,
    body: Body,
}

/// The tip tracker.
pub struct Tracker {
    spec: TrackerSpec,
    clock: Clock,
    pending: VecDeque<TipReading>,
    latest: Option<TipReading>,
}

impl Tracker {
    /// A tracker as `spec` describes it, none of its samples taken yet.
    pub fn new(spec: &TrackerSpec) -> Tracker {
        Tracker { spec: spec.clone(), clock: Clock::new(&spec.timing, 0), pending: VecDeque::new(), latest: None }
    }

    /// A reading of the true tip pose `tip` at sample time `time`: the noise drawn in the module's order.
    fn read(&mut self, tip: &Isometry3<f64>, time: f64) -> TipReading {
        let rng = &mut self.clock.rng;
        let (sp, sa) = (self.spec.position_noise, self.spec.angle_noise);
        let dp = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * sp;
        let dr = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * sa;
        let pose = Isometry3::from_parts(
            (tip.translation.vector + dp).into(),
            UnitQuaternion::from_scaled_axis(dr) * tip.rotation,
        );
        TipReading { pose, time }
    }

    /// Takes the samples due by `now.t` (interpolating from `before`), and makes available those old enough.
    fn update(&mut self, before: Option<&Truth>, now: &Truth) {
        while let Some(s) = self.clock.due(now.t) {
            if self.clock.silent(s) {
                continue;
            }
            let tip = match before {
                Some(b) if now.t - b.t > SAME_TIME && s < now.t => {
                    let w = ((s - b.t) / (now.t - b.t)).clamp(0.0, 1.0);
                    b.tip.lerp_slerp(&now.tip, w)
                }
                _ => now.tip,
            };
            let reading = self.read(&tip, s);
            self.pending.push_back(reading);
        }
        while let Some(r) = self.pending.front()
            && r.time + self.spec.timing.latency <= now.t + SAME_TIME
        {
            self.latest = self.pending.pop_front();
            self.clock.delivered += 1;
        }
    }

    /// The latest reading available.
    pub fn latest(&self) -> Option<TipReading> {
        self.latest
    }
}

/// The shape sensor.
pub struct ShapeSensor {
    spec: ShapeSpec,
    clock: Clock,
    /// Where the points are, base to tip.
    at: Vec<BackbonePoint>,
    /// The fixed curvature bias about the two transported normals, rad/m.
    bias: [f64; 2],
    pending: VecDeque<(f64, Vec<SensedPoint>)>,
    latest: Option<(f64, Vec<SensedPoint>)>,
    /// Scratch: the integrated position error at each body vertex.
    errors: Vec<Vector3<f64>>,
}

/// The `count` points evenly spaced in σ = section + fraction over `sections`, the base excluded, the tip last.
pub fn shape_points(sections: usize, count: usize) -> Vec<BackbonePoint> {
    (1..=count)
        .map(|j| {
            let sigma = j as f64 * sections as f64 / count as f64;
            let section = (sigma.floor() as usize).min(sections - 1);
            BackbonePoint { section, fraction: (sigma - section as f64).clamp(0.0, 1.0) }
        })
        .collect()
}

impl ShapeSensor {
    /// A shape sensor on an arm of `sections` sections; draws its bias.
    pub fn new(spec: &ShapeSpec, sections: usize) -> ShapeSensor {
        let mut clock = Clock::new(&spec.timing, 1);
        let bias = [clock.rng.gaussian() * spec.strain_bias, clock.rng.gaussian() * spec.strain_bias];
        ShapeSensor {
            spec: spec.clone(),
            clock,
            at: shape_points(sections, spec.points),
            bias,
            pending: VecDeque::new(),
            latest: None,
            errors: Vec::new(),
        }
    }

    /// The true positions of the sensed points on `body`, into `out`.
    fn true_points(&self, body: &Body, out: &mut Vec<Vector3<f64>>) {
        out.clear();
        out.extend(self.at.iter().map(|a| body.point(a.section, a.fraction)));
    }

    /// A reading of points at `truth` on `body`: each point plus the strain error integrated
    /// from the base to it along `body`, the walk drawn in the module's order.
    fn read(&mut self, body: &Body, truth: &[Vector3<f64>]) -> Vec<SensedPoint> {
        let pts = &body.points;
        self.errors.clear();
        self.errors.push(Vector3::zeros());
        let (sigma, bias) = (self.spec.strain_noise, self.bias);
        let rng = &mut self.clock.rng;
        let mut angle = [0.0_f64; 2];
        let mut error = Vector3::zeros();
        // A normal transported along the backbone, starting from the base frame's x axis.
        let mut normal = Vector3::x();
        for w in pts.windows(2) {
            let chord = w[1] - w[0];
            let length = chord.norm();
            if length > 0.0 {
                let tangent = chord / length;
                normal -= tangent * normal.dot(&tangent);
                if normal.norm() < 1e-9 {
                    normal = tangent.cross(&Vector3::y());
                }
                normal.normalize_mut();
                let binormal = tangent.cross(&normal);
                let ds = length / STEPS_PER_CHORD as f64;
                for _ in 0..STEPS_PER_CHORD {
                    for (a, b) in angle.iter_mut().zip(bias) {
                        *a += sigma * ds.sqrt() * rng.gaussian() + b * ds;
                    }
                    // The tangent turned by angle[0] about the normal and angle[1] about the binormal.
                    let turned = normal.cross(&tangent) * angle[0] + binormal.cross(&tangent) * angle[1];
                    error += turned * ds;
                }
            }
            self.errors.push(error);
        }
        // Each point's error, linear along the chord it lies on (as `Body::point` finds it).
        let mut out = Vec::with_capacity(self.at.len());
        for (a, p) in self.at.iter().zip(truth) {
            let e = error_at(body, &self.errors, a.section, a.fraction);
            out.push(SensedPoint { at: *a, position: p + e });
        }
        out
    }

    fn update(&mut self, before: Option<&Truth>, now: &Truth) {
        while let Some(s) = self.clock.due(now.t) {
            if self.clock.silent(s) {
                continue;
            }
            let (body, truth) = match before {
                Some(b) if now.t - b.t > SAME_TIME && s < now.t => {
                    let w = ((s - b.t) / (now.t - b.t)).clamp(0.0, 1.0);
                    let truth: Vec<_> = b.points.iter().zip(&now.points).map(|(p, q)| p + (q - p) * w).collect();
                    (&b.body, truth)
                }
                _ => (&now.body, now.points.clone()),
            };
            let reading = self.read(body, &truth);
            self.pending.push_back((s, reading));
        }
        while let Some(r) = self.pending.front()
            && r.0 + self.spec.timing.latency <= now.t + SAME_TIME
        {
            self.latest = self.pending.pop_front();
            self.clock.delivered += 1;
        }
    }

    /// The latest reading available.
    pub fn latest(&self) -> Option<ShapeReading<'_>> {
        self.latest.as_ref().map(|(time, points)| ShapeReading { points, time: *time })
    }
}

/// The value of per-point `errors` of `body` where [`Body::point`] puts `fraction` of section `section`.
fn error_at(body: &Body, errors: &[Vector3<f64>], section: usize, fraction: f64) -> Vector3<f64> {
    match body.locate(section, fraction) {
        Some((i, w)) if w > 0.0 => errors[i] + (errors[i + 1] - errors[i]) * w,
        Some((i, _)) => errors[i],
        None => errors[errors.len() - 1],
    }
}

/// The sensors of a run: each sensor's model, the true values of the last tick, and what the controller made of
/// the readings (for the summary).
pub struct SensorSuite {
    tracker: Option<Tracker>,
    shape: Option<ShapeSensor>,
    before: Option<Truth>,
    now: Truth,
    max_tip_offset: f64,
    max_shape_offset: f64,
    holding_ticks: usize,
}

impl SensorSuite {
    /// The sensors `specs` describes on an arm of `sections` sections.
    pub fn new(specs: &SensorSpecs, sections: usize) -> SensorSuite {
        SensorSuite {
            tracker: specs.tracker.as_ref().map(Tracker::new),
            shape: specs.shape.as_ref().map(|s| ShapeSensor::new(s, sections)),
            before: None,
            now: Truth::default(),
            max_tip_offset: 0.0,
            max_shape_offset: 0.0,
            holding_ticks: 0,
        }
    }

    /// True if the arm carries no sensor.
    pub fn is_empty(&self) -> bool {
        self.tracker.is_none() && self.shape.is_none()
    }

    /// The arm's true shape at time `t` of the run's clock (called once a tick, `t` increasing): takes the samples
    /// due since the last call, and makes available those whose latency has passed.
    pub fn update(&mut self, t: f64, body: &Body) {
        if self.is_empty() {
            return;
        }
        let mut truth = std::mem::take(&mut self.now);
        truth.t = t;
        truth.tip = body.tip;
        if let Some(shape) = &self.shape {
            shape.true_points(body, &mut truth.points);
            truth.body.clone_from(body);
        }
        let before = self.before.take();
        if let Some(tracker) = &mut self.tracker {
            tracker.update(before.as_ref(), &truth);
        }
        if let Some(shape) = &mut self.shape {
            shape.update(before.as_ref(), &truth);
        }
        // The old `before` becomes scratch for the next `now`.
        self.now = before.unwrap_or_default();
        self.before = Some(truth);
    }

    /// The latest available reading of each sensor.
    pub fn latest(&self) -> Sensors<'_> {
        Sensors {
            tip: self.tracker.as_ref().and_then(Tracker::latest),
            shape: self.shape.as_ref().and_then(ShapeSensor::latest),
        }
    }

    /// What the controller made of the readings this tick (its diagnostics' sensing report).
    pub fn record(&mut self, report: &SensingReport) {
        self.max_tip_offset = self.max_tip_offset.max(report.tip_offset.norm());
        self.max_shape_offset = self.max_shape_offset.max(report.shape_offset);
        self.holding_ticks += usize::from(report.holding);
    }

    /// The summary's record, if the arm carries a sensor.
    pub fn summary(&self) -> Option<SensorsSummary> {
        (!self.is_empty()).then(|| SensorsSummary {
            tracker: self.tracker.as_ref().map(|t| t.clock.tally()),
            shape: self.shape.as_ref().map(|s| s.clock.tally()),
            max_tip_offset: self.max_tip_offset,
            max_shape_offset: self.max_shape_offset,
            holding_ticks: self.holding_ticks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::sensors::{Outage, STRAIN_NOISE};
    use wholearm_core::kinematics::{ChainState, Shape};

    fn timing(rate: f64, latency: f64) -> Timing {
        Timing { rate, latency, dropout_rate: 0.0, dropout_duration: 0.05, outages: Vec::new(), seed: 3 }
    }

    fn tracker(rate: f64, latency: f64) -> TrackerSpec {
        TrackerSpec { timing: timing(rate, latency), position_noise: 0.001, angle_noise: 0.008727 }
    }

    fn shape(points: usize, strain_noise: f64) -> ShapeSpec {
        ShapeSpec { timing: timing(100.0, 0.0), points, strain_noise, strain_bias: 0.0 }
    }

    /// A straight arm of three sections, 1 m in all, along the base's z axis.
    fn straight() -> Body {
        Body::of_chain(&ChainState::new(&[Shape { s: 1.0 / 3.0, kx: 0.0, ky: 0.0 }; 3]), 10)
    }

    /// Runs `suite` on `body` at 500 Hz for `duration`, calling `each` with the tick time and the latest readings.
    fn tick(suite: &mut SensorSuite, body: &Body, duration: f64, mut each: impl FnMut(f64, Sensors)) {
        for k in 0..=(duration * 500.0).round() as usize {
            let t = k as f64 / 500.0;
            suite.update(t, body);
            each(t, suite.latest());
        }
    }

    /// Over 10⁴ readings of a still tip, the position and rotation-vector noise per axis have the σ asked for.
    #[test]
    fn tracker_noise_has_its_sigma() {
        let body = straight();
        let mut t = Tracker::new(&tracker(100.0, 0.0));
        let (mut p2, mut a2, n) = (Vector3::zeros(), Vector3::zeros(), 10_000);
        for _ in 0..n {
            let r = t.read(&body.tip, 0.0);
            let dp = r.pose.translation.vector - body.tip.translation.vector;
            let da = (r.pose.rotation * body.tip.rotation.inverse()).scaled_axis();
            p2 += dp.component_mul(&dp);
            a2 += da.component_mul(&da);
        }
        for i in 0..3 {
            let (sp, sa) = ((p2[i] / n as f64).sqrt(), (a2[i] / n as f64).sqrt());
            assert!((sp / 0.001 - 1.0).abs() < 0.1, "position σ on axis {i}: {sp}");
            assert!((sa / 0.008727 - 1.0).abs() < 0.1, "angle σ on axis {i}: {sa}");
        }
    }

    /// The shape error is integrated strain noise: zero at the base, its size growing as L^{3/2} toward the tip
    /// (for a straight arm, σ √(2/3) L^{3/2} in magnitude), and perpendicular to the backbone.
    #[test]
    fn shape_error_grows_toward_the_tip_as_l_three_halves() {
        let body = straight();
        let mut s = ShapeSensor::new(&shape(4, STRAIN_NOISE), 3);
        let mut truth = Vec::new();
        s.true_points(&body, &mut truth);
        let n = 4000;
        let mut squares = [0.0; 4];
        for _ in 0..n {
            for (sq, (p, q)) in squares.iter_mut().zip(s.read(&body, &truth).iter().zip(&truth)) {
                let e = p.position - q;
                assert!(e.z.abs() < 1e-3 * e.norm().max(1e-9) + 1e-6, "along the backbone: {e}");
                *sq += e.norm_squared();
            }
        }
        let rms: Vec<f64> = squares.iter().map(|s| (s / n as f64).sqrt()).collect();
        let expected = |l: f64| STRAIN_NOISE * (2.0 / 3.0_f64).sqrt() * l.powf(1.5);
        for (j, r) in rms.iter().enumerate() {
            let l = (j + 1) as f64 / 4.0;
            assert!((r / expected(l) - 1.0).abs() < 0.1, "rms at {l} m: {r} (expected {})", expected(l));
        }
        assert!((rms[3] / rms[0] / 8.0 - 1.0).abs() < 0.15, "{rms:?}");
    }

    /// A reading is available exactly `latency` after its sample, stamped with its sample time, and samples come
    /// at the sensor's rate: a 100 Hz tracker with 4 ms latency seen at 500 Hz.
    #[test]
    fn readings_arrive_latency_after_their_sample_at_the_rate() {
        let body = straight();
        let mut suite = SensorSuite::new(&SensorSpecs { tracker: Some(tracker(100.0, 0.004)), shape: None }, 3);
        let mut seen = Vec::new();
        tick(&mut suite, &body, 1.0, |t, s| seen.push((t, s.tip.map(|r| r.time))));
        for (t, time) in seen {
            // The newest sample time s = k / 100 with s + 0.004 ≤ t.
            let expected = ((t - 0.004 + 1e-9) * 100.0).floor() / 100.0;
            match time {
                None => assert!(t < 0.004 - 1e-9, "nothing at {t}"),
                Some(time) => assert!((time - expected).abs() < 1e-9, "at {t}: reading of {time}, expected {expected}"),
            }
        }
        let tally = suite.summary().unwrap().tracker.unwrap();
        assert_eq!((tally.readings, tally.lost), (100, 0));
    }

    /// A scripted outage produces no reading from its start to its end: the controller sees the last one before
    /// it until the first after it arrives; a Poisson dropout process loses about the fraction it should.
    #[test]
    fn an_outage_produces_nothing() {
        let body = straight();
        let mut spec = tracker(100.0, 0.0);
        spec.timing.outages.push(Outage { from: 0.1, until: 0.3 });
        let mut suite = SensorSuite::new(&SensorSpecs { tracker: Some(spec.clone()), shape: None }, 3);
        tick(&mut suite, &body, 0.5, |t, s| {
            let time = s.tip.unwrap().time;
            if (0.1..0.3).contains(&t) {
                assert!((time - 0.09).abs() < 1e-9, "at {t}: {time}");
            } else {
                assert!(t - time < 0.01 + 1e-9, "at {t}: {time}");
            }
        });
        let tally = suite.summary().unwrap().tracker.unwrap();
        assert_eq!((tally.readings, tally.lost), (31, 20));
        assert!((tally.out_time - 0.2).abs() < 1e-9);
        // Dropouts of 50 ms starting at 2 /s: out a fraction 1 − e^{−0.1} ≈ 9.5 % of the time.
        spec.timing.outages.clear();
        spec.timing.dropout_rate = 2.0;
        let mut suite = SensorSuite::new(&SensorSpecs { tracker: Some(spec), shape: None }, 3);
        tick(&mut suite, &body, 200.0, |_, _| {});
        let tally = suite.summary().unwrap().tracker.unwrap();
        let fraction = tally.lost as f64 / (tally.lost + tally.readings) as f64;
        assert!((fraction - (1.0 - (-0.1_f64).exp())).abs() < 0.015, "out {fraction}");
    }

    /// A seeded run is reproducible, and each sensor has its own stream: adding a shape sensor leaves the
    /// tracker's readings as they were; another seed changes them.
    #[test]
    fn readings_are_reproducible_and_streams_independent() {
        let body = straight();
        let record = |specs: &SensorSpecs| {
            let mut suite = SensorSuite::new(specs, 3);
            let mut out = Vec::new();
            tick(&mut suite, &body, 0.2, |_, s| {
                out.push((s.tip, s.shape.map(|r| r.points.iter().map(|p| p.position).collect::<Vec<_>>())))
            });
            out
        };
        let alone = SensorSpecs { tracker: Some(tracker(100.0, 0.004)), shape: None };
        let both = SensorSpecs { shape: Some(shape(8, STRAIN_NOISE)), ..alone.clone() };
        let (a, b, c) = (record(&alone), record(&alone), record(&both));
        assert_eq!(a, b);
        assert!(c.iter().any(|x| x.1.is_some()) && a.iter().all(|x| x.1.is_none()));
        let tips = |r: &[(Option<TipReading>, _)]| r.iter().map(|x| x.0).collect::<Vec<_>>();
        assert_eq!(tips(&a), tips(&c));
        assert_eq!(record(&both), c);
        let mut other = alone.clone();
        other.tracker.as_mut().unwrap().timing.seed = 4;
        assert_ne!(tips(&record(&other)), tips(&a));
    }
}
