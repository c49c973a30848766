//! The fault monitor: what successive measurements say about the hardware and the loop, and how the controller
//! protects itself from what they say.
//!
//! The controller knows what it commanded last tick and, from the caller, for how long the command ran
//! ([`super::Input::elapsed`], or else the previous tick's dt). A measurement that disagrees is a fault to report
//! in [`super::Diagnostics::faults`], and two of them change the next plan:
//!
//! * `measurement_inconsistent`: a value lies farther from its prediction q_prev + elapsed·u_prev than the noise
//!   floor (`jump_tolerance` of its travel) plus one tick at full rate explain: sensor noise or glitches, a push, a
//!   slipping cable.
//! * `actuator_stalled`: an actuator commanded at ≥ 2% of its rate limit has moved less than 20% of what it was
//!   told for `stall_ticks` ticks in a row (a stuck valve, a jammed spool). It is then held at rate zero and the
//!   QP plans with the others, for `stall_release` s; then it is tried again.
//! * `late_tick`: elapsed exceeded `late_factor` times the previous dt (a late or dropped tick: the last rates ran
//!   longer than planned). Every bound that divides by dt (travel, shape, collision) uses the *planning period*,
//!   the longest recent elapsed time, a peak hold that decays back to dt over about `late_memory` s: so repeated
//!   lateness cannot carry the arm past a limit that one on-time tick would have respected.
//! * `outside_travel`: a measured value lies outside its travel (the limits then demand a return).
//! * `inside_safe_distance`, `penetration`: the arm's body is nearer an obstacle than the safe distance, or
//!   overlaps it (the collision rows then demand a separation).
//! * `obstacle_approaching`: an obstacle within the influence distance moves toward the arm (its velocity, given
//!   with the obstacle's pose, enters the collision rows: the arm yields).
//! * `sensor_disagrees`, `sensor_silent`, `sensor_rejected`: a tip or shape sensor is farther from the model than
//!   the bound, has gone quiet, or sent a reading that cannot be used ([`super::sensing`]: while one is silent the
//!   tasks hold by default).
//!
//! The monitor keeps fixed-size state and allocates nothing after [`Monitor::new`].

use super::validate::positive;
use crate::robot::Robot;

/// A set of faults, as bits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct FaultSet(pub u32);

impl FaultSet {
    /// Measured values disagree with the last command beyond noise.
    pub const MEASUREMENT_INCONSISTENT: FaultSet = FaultSet(1);
    /// An actuator does not follow its command and is held.
    pub const ACTUATOR_STALLED: FaultSet = FaultSet(1 << 1);
    /// The tick came later than the previous dt promised.
    pub const LATE_TICK: FaultSet = FaultSet(1 << 2);
    /// A measured value lies outside its travel.
    pub const OUTSIDE_TRAVEL: FaultSet = FaultSet(1 << 3);
    /// The arm is nearer an obstacle than the safe distance.
    pub const INSIDE_SAFE_DISTANCE: FaultSet = FaultSet(1 << 4);
    /// The arm's body overlaps an obstacle.
    pub const PENETRATION: FaultSet = FaultSet(1 << 5);
    /// An obstacle within the influence distance moves toward the arm.
    pub const OBSTACLE_APPROACHING: FaultSet = FaultSet(1 << 6);
    /// A sensor's reading disagrees with the model by more than the bound ([`super::SensingConfig::disagreement`]).
    pub const SENSOR_DISAGREES: FaultSet = FaultSet(1 << 7);
    /// A sensor that was seen has sent nothing new for [`super::SensingConfig::silent_after`].
    pub const SENSOR_SILENT: FaultSet = FaultSet(1 << 8);
    /// A sensor reading was dropped: not finite, from the future, too old, or too many or disordered points.
    pub const SENSOR_REJECTED: FaultSet = FaultSet(1 << 9);

    /// Every fault with its name, in bit order.
    pub const ALL: [(FaultSet, &'static str); 10] = [
        (FaultSet::MEASUREMENT_INCONSISTENT, "measurement_inconsistent"),
        (FaultSet::ACTUATOR_STALLED, "actuator_stalled"),
        (FaultSet::LATE_TICK, "late_tick"),
        (FaultSet::OUTSIDE_TRAVEL, "outside_travel"),
        (FaultSet::INSIDE_SAFE_DISTANCE, "inside_safe_distance"),
        (FaultSet::PENETRATION, "penetration"),
        (FaultSet::OBSTACLE_APPROACHING, "obstacle_approaching"),
        (FaultSet::SENSOR_DISAGREES, "sensor_disagrees"),
        (FaultSet::SENSOR_SILENT, "sensor_silent"),
        (FaultSet::SENSOR_REJECTED, "sensor_rejected"),
    ];

    /// The empty set.
    pub const NONE: FaultSet = FaultSet(0);

    /// True if no fault is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True if every fault of `other` is set.
    pub fn contains(self, other: FaultSet) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }

    /// Adds the faults of `other`.
    pub fn insert(&mut self, other: FaultSet) {
        self.0 |= other.0;
    }

    /// The names of the faults set, in bit order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        FaultSet::ALL.into_iter().filter(move |(f, _)| self.contains(*f)).map(|(_, n)| n)
    }

    /// The fault of a name.
    pub fn from_name(name: &str) -> Option<FaultSet> {
        FaultSet::ALL.iter().find(|(_, n)| *n == name).map(|(f, _)| *f)
    }
}

impl std::fmt::Display for FaultSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (i, name) in self.names().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

/// Fault monitor settings.
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorConfig {
    /// Measurement noise floor, as a fraction of each actuator's travel. Default 0.005.
    pub jump_tolerance: f64,
    /// Consecutive ticks without response before an actuator counts as stalled. Default 50 (0.1 s at 500 Hz).
    pub stall_ticks: u32,
    /// How long a stalled actuator is held before it is tried again, s. Default 2.
    pub stall_release: f64,
    /// Elapsed time over the previous dt beyond which a tick is late. Default 1.5.
    pub late_factor: f64,
    /// Time constant over which the planning period decays back to dt after a late tick, s. Default 1.
    pub late_memory: f64,
    /// Longest dt accepted, and longest planning period, s. Default 1.
    pub max_period: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            jump_tolerance: 0.005,
            stall_ticks: 50,
            stall_release: 2.0,
            late_factor: 1.5,
            late_memory: 1.0,
            max_period: 1.0,
        }
    }
}

impl MonitorConfig {
    /// Checks every field; the error names it and its value.
    pub fn validate(&self) -> Result<(), String> {
        positive(self.jump_tolerance, "monitor.jump_tolerance")?;
        if self.stall_ticks == 0 {
            return Err("monitor.stall_ticks = 0 must be at least 1".into());
        }
        positive(self.stall_release, "monitor.stall_release")?;
        if !(self.late_factor.is_finite() && self.late_factor > 1.0) {
            return Err(format!("monitor.late_factor = {} must be finite and greater than 1", self.late_factor));
        }
        positive(self.late_memory, "monitor.late_memory")?;
        // A longest period below the shortest one would refuse every tick.
        if !(self.max_period.is_finite() && self.max_period >= super::MIN_PERIOD) {
            return Err(format!(
                "monitor.max_period = {:?} must be finite and at least the shortest period {:?} s (MIN_PERIOD)",
                self.max_period,
                super::MIN_PERIOD
            ));
        }
        Ok(())
    }

    /// The period a rejected tick's hold is planned for: `dt` if it is usable, clamped to `max_period`; else
    /// `max_period`.
    pub fn hold_period(&self, dt: f64) -> f64 {
        if dt.is_finite() && dt >= super::MIN_PERIOD { dt.min(self.max_period) } else { self.max_period }
    }
}

/// Commanded fraction of the rate limit above which a lack of response counts toward a stall.
const STALL_COMMAND: f64 = 0.02;
/// Response, as a fraction of the commanded motion, below which a tick counts toward a stall.
const STALL_RESPONSE: f64 = 0.2;

/// How far inside the safe distance the arm may be before it is a fault, m: the collision rows are linearised,
/// so an arm sliding along an obstacle at the safe distance dips below it by micrometres.
const CLEARANCE_TOLERANCE: f64 = 1e-4;

/// The monitor's state between ticks.
#[derive(Clone, Debug)]
pub struct Monitor {
    prev_q: Vec<f64>,
    prev_u: Vec<f64>,
    prev_dt: f64,
    has_prev: bool,
    stall_count: Vec<u32>,
    held_until: Vec<f64>,
    clock: f64,
    peak: f64,
    /// Faults of the last observed tick.
    pub faults: FaultSet,
    /// Held (stalled) actuators, one bit per actuator index.
    pub stalled: u32,
}

impl Monitor {
    /// A monitor for `m` actuators (at most 32).
    pub fn new(m: usize) -> Self {
        Monitor {
            prev_q: vec![0.0; m],
            prev_u: vec![0.0; m],
            prev_dt: 0.0,
            has_prev: false,
            stall_count: vec![0; m],
            held_until: vec![f64::NEG_INFINITY; m],
            clock: 0.0,
            peak: 0.0,
            faults: FaultSet::NONE,
            stalled: 0,
        }
    }

    /// Forgets the history: the next tick is treated as the first (no prediction, nothing held).
    pub fn reset(&mut self) {
        self.has_prev = false;
        self.stall_count.fill(0);
        self.held_until.fill(f64::NEG_INFINITY);
        self.peak = 0.0;
        self.stalled = 0;
    }

    /// Compares a valid measurement `q` with the last command, given `dt` (until the next tick) and `elapsed`
    /// (since the last, 0 if unknown). Sets [`Monitor::faults`] and [`Monitor::stalled`]; returns the planning
    /// period.
    pub fn observe(&mut self, robot: &Robot, q: &[f64], dt: f64, elapsed: f64, cfg: &MonitorConfig) -> f64 {
        self.faults = FaultSet::NONE;
        let mut period = dt;
        if self.has_prev && elapsed > cfg.max_period {
            // A gap longer than any period (the loop was paused): nothing can be predicted across it.
            self.faults.insert(FaultSet::LATE_TICK);
            self.clock += cfg.max_period;
            period = dt.max(self.peak.min(cfg.max_period));
            self.stall_count.fill(0);
        } else if self.has_prev {
            let e = if elapsed > 0.0 { elapsed } else { self.prev_dt };
            self.clock += e;
            if e > cfg.late_factor * self.prev_dt {
                self.faults.insert(FaultSet::LATE_TICK);
            }
            self.peak = e.max(dt + (self.peak - dt).max(0.0) * (-e / cfg.late_memory).exp());
            period = dt.max(self.peak.min(cfg.max_period));
            for (i, &qi) in q.iter().enumerate() {
                let travel = robot.limits.travel[i];
                let rate = robot.limits.max_rate[i];
                let (q0, u0) = (self.prev_q[i], self.prev_u[i]);
                let tolerance = cfg.jump_tolerance * (travel.max - travel.min) + rate * e;
                if (qi - (q0 + e * u0)).abs() > tolerance {
                    self.faults.insert(FaultSet::MEASUREMENT_INCONSISTENT);
                }
                if u0.abs() >= STALL_COMMAND * rate {
                    if (qi - q0).abs() < STALL_RESPONSE * u0.abs() * e {
                        self.stall_count[i] += 1;
                    } else {
                        self.stall_count[i] = 0;
                    }
                }
                if self.stall_count[i] >= cfg.stall_ticks {
                    self.held_until[i] = self.clock + cfg.stall_release;
                    self.stall_count[i] = 0;
                }
            }
        }
        self.stalled = 0;
        for (i, &until) in self.held_until.iter().enumerate() {
            if self.clock < until {
                self.stalled |= 1 << i;
            }
        }
        if self.stalled != 0 {
            self.faults.insert(FaultSet::ACTUATOR_STALLED);
        }
        if robot.limits.outside_travel(q) {
            self.faults.insert(FaultSet::OUTSIDE_TRAVEL);
        }
        period
    }

    /// Holds the stalled actuators: their normalised rate box becomes [0, 0].
    pub fn hold_stalled(&self, lower: &mut [f64], upper: &mut [f64]) {
        for i in 0..lower.len() {
            if self.stalled & (1 << i) != 0 {
                lower[i] = 0.0;
                upper[i] = 0.0;
            }
        }
    }

    /// Adds the clearance faults of the tick's smallest obstacle clearance and fastest approach of a near obstacle
    /// toward the arm (m/s).
    pub fn clearance(&mut self, min_clearance: f64, safe_distance: f64, approach: f64) {
        if approach > 1e-6 {
            self.faults.insert(FaultSet::OBSTACLE_APPROACHING);
        }
        if min_clearance < 0.0 {
            self.faults.insert(FaultSet::PENETRATION);
        }
        if min_clearance < safe_distance - CLEARANCE_TOLERANCE {
            self.faults.insert(FaultSet::INSIDE_SAFE_DISTANCE);
        }
    }

    /// Remembers the measurement and the rates sent, for the next tick's prediction.
    pub fn record(&mut self, q: &[f64], rates: &[f64], dt: f64) {
        self.prev_q.copy_from_slice(q);
        self.prev_u.copy_from_slice(rates);
        self.prev_dt = dt;
        self.has_prev = true;
    }

    /// Forgets the last measurement (after a rejected one): the next tick makes no prediction.
    pub fn forget(&mut self) {
        self.has_prev = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A longest period below the shortest accepted one would refuse every tick: refused at creation instead.
    #[test]
    fn max_period_below_the_shortest_period_is_refused() {
        let at = |max_period| MonitorConfig { max_period, ..MonitorConfig::default() }.validate();
        let e = at(1e-9).unwrap_err();
        assert_eq!(e, "monitor.max_period = 1e-9 must be finite and at least the shortest period 1e-6 s (MIN_PERIOD)");
        assert!(at(f64::INFINITY).is_err() && at(f64::NAN).is_err());
        assert_eq!(at(super::super::MIN_PERIOD), Ok(()));
    }

    fn home(robot: &Robot) -> Vec<f64> {
        crate::robot::ArmState::new(robot).unwrap().actuators().to_vec()
    }

    fn robot() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    /// Ticks an ideal plant that follows `rates`, except actuator `stuck` which does not move.
    fn run(monitor: &mut Monitor, robot: &Robot, ticks: usize, stuck: Option<usize>) -> Vec<f64> {
        let cfg = MonitorConfig::default();
        let dt = 0.002;
        let mut q = home(robot);
        let rates: Vec<f64> = robot.limits.max_rate.iter().map(|r| 0.5 * r).collect();
        for _ in 0..ticks {
            monitor.observe(robot, &q, dt, dt, &cfg);
            let mut sent = rates.clone();
            for (i, s) in sent.iter_mut().enumerate() {
                if monitor.stalled & (1 << i) != 0 {
                    *s = 0.0;
                }
            }
            monitor.record(&q, &sent, dt);
            for (i, v) in q.iter_mut().enumerate() {
                if Some(i) != stuck {
                    *v += dt * sent[i] * 0.01;
                }
            }
        }
        q
    }

    #[test]
    fn a_plant_that_follows_raises_nothing() {
        let robot = robot();
        let cfg = MonitorConfig::default();
        let mut monitor = Monitor::new(robot.actuator_count());
        let dt = 0.002;
        let mut q = home(&robot);
        let u: Vec<f64> = robot.limits.max_rate.iter().map(|r| 0.3 * r).collect();
        for _ in 0..200 {
            let period = monitor.observe(&robot, &q, dt, dt, &cfg);
            assert_eq!(monitor.faults, FaultSet::NONE);
            assert_eq!(period, dt);
            monitor.record(&q, &u, dt);
            q.iter_mut().zip(&u).for_each(|(v, r)| *v += dt * r);
        }
    }

    #[test]
    fn an_actuator_that_does_not_move_is_held_then_released() {
        let robot = robot();
        let mut monitor = Monitor::new(robot.actuator_count());
        // Every actuator responds at 1% of its command: all stall.
        run(&mut monitor, &robot, 60, None);
        assert!(monitor.faults.contains(FaultSet::ACTUATOR_STALLED));
        assert_eq!(monitor.stalled.count_ones() as usize, robot.actuator_count());
        let mut lower = vec![-1.0; robot.actuator_count()];
        let mut upper = vec![1.0; robot.actuator_count()];
        monitor.hold_stalled(&mut lower, &mut upper);
        assert!(lower.iter().chain(&upper).all(|&v| v == 0.0));
        // Held for stall_release (2 s = 1000 ticks from the detection at tick 50), then tried again ...
        run(&mut monitor, &robot, 1000, None);
        assert_eq!(monitor.stalled, 0, "released after stall_release");
        // ... and found stalled again after stall_ticks more.
        run(&mut monitor, &robot, 100, None);
        assert_eq!(monitor.stalled.count_ones() as usize, robot.actuator_count(), "stalled again after release");
        monitor.reset();
        assert_eq!(monitor.stalled, 0);
    }

    #[test]
    fn a_late_tick_raises_the_planning_period_which_then_decays() {
        let robot = robot();
        let cfg = MonitorConfig::default();
        let mut monitor = Monitor::new(robot.actuator_count());
        let q = home(&robot);
        let zero = vec![0.0; q.len()];
        let dt = 0.002;
        monitor.observe(&robot, &q, dt, 0.0, &cfg);
        monitor.record(&q, &zero, dt);
        let p = monitor.observe(&robot, &q, dt, 5.0 * dt, &cfg);
        assert!(monitor.faults.contains(FaultSet::LATE_TICK));
        assert!((p - 5.0 * dt).abs() < 1e-12, "{p}");
        monitor.record(&q, &zero, dt);
        let mut last = p;
        for _ in 0..5000 {
            last = monitor.observe(&robot, &q, dt, dt, &cfg);
            assert!(!monitor.faults.contains(FaultSet::LATE_TICK));
            monitor.record(&q, &zero, dt);
        }
        assert!(last < 1.01 * dt, "planning period decays back to dt: {last}");
        // A pause longer than max_period is a late tick, but it does not slow the ticks after it down.
        let p = monitor.observe(&robot, &q, dt, 1e6, &cfg);
        assert!(monitor.faults.contains(FaultSet::LATE_TICK));
        assert!(p < 1.01 * dt, "{p}");
    }

    #[test]
    fn a_jump_is_inconsistent_and_travel_is_checked() {
        let robot = robot();
        let cfg = MonitorConfig::default();
        let mut monitor = Monitor::new(robot.actuator_count());
        let mut q = home(&robot);
        let zero = vec![0.0; q.len()];
        monitor.observe(&robot, &q, 0.002, 0.0, &cfg);
        monitor.record(&q, &zero, 0.002);
        let span = robot.limits.travel[0].max - robot.limits.travel[0].min;
        q[0] += 0.02 * span;
        monitor.observe(&robot, &q, 0.002, 0.002, &cfg);
        assert_eq!(monitor.faults, FaultSet::MEASUREMENT_INCONSISTENT);
        q[0] = robot.limits.travel[0].max + 0.01 * span;
        monitor.forget();
        monitor.observe(&robot, &q, 0.002, 0.002, &cfg);
        assert_eq!(monitor.faults, FaultSet::OUTSIDE_TRAVEL);
        assert_eq!(monitor.faults.to_string(), "outside_travel");
        monitor.clearance(-0.001, 0.01, 0.0);
        assert_eq!(monitor.faults.to_string(), "outside_travel,inside_safe_distance,penetration");
    }
}
