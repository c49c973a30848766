//! Faults a scenario injects into its run (`[faults]`): what goes wrong with the sensors, the actuators, the loop
//! and the world, so that a run shows the controller staying safe and saying what it saw.
//!
//! * `noise`: Gaussian measurement noise, standard deviation in the actuator's unit (m or Pa);
//! * `[[faults.stuck]]`: an actuator that stops following its command from `from` (until `until`);
//! * `[faults.late_ticks]`: with `probability` per tick the loop wakes `delay` of a period late (the measurement is
//!   taken late, the old rates run on until then, the loop keeps its absolute deadlines);
//! * `[faults.dropped_ticks]`: with `probability` per tick the controller is not called (the plant keeps the last
//!   rates for another period);
//! * `[[faults.moving_obstacles]]`: a static obstacle that moves at `velocity` (world frame, m/s) from `from` to
//!   `until`; the controller is told its pose and velocity every tick, as a tracker would;
//! * `[faults.slip]`: a graspable object whose friction drops to `friction` at `at` (it slips out of the wrap);
//! * `expect_reported`: faults the run must report (controller faults by name, or `object_slipped`), each a
//!   criterion;
//! * `travel_tolerance`: how far (fraction of the travel) the true actuator values may go beyond their travel.

use nalgebra::Vector3;
use wholearm_core::file::FileError;
use wholearm_core::robot::Robot;
use wholearm_core::world::Obstacle;

use super::Validator;
use super::raw::RawFaults;

pub use wholearm_outcome::OBJECT_SLIPPED;

/// Every fault a scenario can expect to be reported (the monitor's, in [`wholearm_core::control::FaultSet::ALL`] order, and
/// the run's), with the name of the criterion that checks it.
pub const REPORTABLE: [(&str, &str); 11] = [
    ("measurement_inconsistent", "reported_measurement_inconsistent"),
    ("actuator_stalled", "reported_actuator_stalled"),
    ("late_tick", "reported_late_tick"),
    ("outside_travel", "reported_outside_travel"),
    ("inside_safe_distance", "reported_inside_safe_distance"),
    ("penetration", "reported_penetration"),
    ("obstacle_approaching", "reported_obstacle_approaching"),
    ("sensor_disagrees", "reported_sensor_disagrees"),
    ("sensor_silent", "reported_sensor_silent"),
    ("sensor_rejected", "reported_sensor_rejected"),
    (OBJECT_SLIPPED, "reported_object_slipped"),
];

/// The criterion name of "fault `name` was reported" (`name` from [`REPORTABLE`]).
pub fn reported_criterion(name: &str) -> &'static str {
    REPORTABLE.iter().find(|(n, _)| *n == name).map_or("reported_fault", |(_, r)| r)
}

/// An actuator that stops.
#[derive(Clone, Debug, PartialEq)]
pub struct Stuck {
    /// Actuator index, section-major.
    pub actuator: usize,
    /// From, s.
    pub from: f64,
    /// Until, s (∞: for good).
    pub until: f64,
}

/// An obstacle that moves.
#[derive(Clone, Debug, PartialEq)]
pub struct MovingObstacle {
    /// Index in the scenario's obstacles.
    pub obstacle: usize,
    /// Velocity, world frame, m/s.
    pub velocity: Vector3<f64>,
    /// From, s.
    pub from: f64,
    /// Until, s.
    pub until: f64,
}

impl MovingObstacle {
    /// Displacement from the start pose and velocity at time `t`.
    pub fn motion(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let moving = t >= self.from && t < self.until;
        let travelled = (t.clamp(self.from, self.until) - self.from) * self.velocity;
        (travelled, if moving { self.velocity } else { Vector3::zeros() })
    }
}

/// A grasped object that slips.
#[derive(Clone, Debug, PartialEq)]
pub struct Slip {
    /// Index in the scenario's objects.
    pub object: usize,
    /// When its friction drops, s.
    pub at: f64,
    /// Its friction afterwards.
    pub friction: f64,
}

/// Everything a scenario injects.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faults {
    /// Seed of the fault generator.
    pub seed: u64,
    /// Measurement noise standard deviation (m or Pa).
    pub noise: f64,
    /// Stuck actuators.
    pub stuck: Vec<Stuck>,
    /// Late ticks: probability per tick and the delay as a fraction of the period.
    pub late: Option<(f64, f64)>,
    /// Dropped ticks: probability per tick.
    pub dropped: Option<f64>,
    /// Moving obstacles.
    pub moving: Vec<MovingObstacle>,
    /// A slipping object.
    pub slip: Option<Slip>,
    /// Fault names the run must report.
    pub expect_reported: Vec<&'static str>,
    /// Allowed excursion of the true actuator values beyond their travel, fraction of the travel.
    pub travel_tolerance: f64,
}

impl Faults {
    /// True if nothing is injected.
    pub fn is_empty(&self) -> bool {
        self.noise == 0.0
            && self.stuck.is_empty()
            && self.late.is_none()
            && self.dropped.is_none()
            && self.moving.is_empty()
            && self.slip.is_none()
    }

    /// Whether actuator `i` is stuck at time `t`.
    pub fn is_stuck(&self, i: usize, t: f64) -> bool {
        self.stuck.iter().any(|s| s.actuator == i && t >= s.from && t < s.until)
    }
}

/// Default `travel_tolerance`.
pub const TRAVEL_TOLERANCE: f64 = 0.01;

pub(super) fn validate(
    v: &Validator,
    raw: Option<&RawFaults>,
    robot: &Robot,
    duration: f64,
    obstacles: &[Obstacle],
    objects: &[super::GraspObject],
) -> Result<Faults, FileError> {
    let Some(r) = raw else { return Ok(Faults { travel_tolerance: TRAVEL_TOLERANCE, ..Faults::default() }) };
    let probability = |field: &str, p: f64| {
        if p.is_finite() && (0.0..=0.5).contains(&p) {
            Ok(p)
        } else {
            Err(v.invalid(field, p, "must be a probability between 0 and 0.5"))
        }
    };
    let time = |field: &str, t: f64| {
        if t.is_finite() && t >= 0.0 && t <= duration {
            Ok(t)
        } else {
            Err(v.invalid(field, t, format!("must be a time between 0 and the duration {duration} s")))
        }
    };
    let noise = match r.noise {
        None => 0.0,
        Some(n) => {
            let span = robot.limits.travel.iter().map(|t| t.max - t.min).fold(0.0, f64::max);
            if !(n.is_finite() && n >= 0.0 && n <= 0.1 * span) {
                return Err(v.invalid(
                    "faults.noise",
                    n,
                    format!("must be between 0 and a tenth of the widest travel ({:.3e})", 0.1 * span),
                ));
            }
            n
        }
    };
    let mut stuck = Vec::new();
    for (i, s) in r.stuck.iter().enumerate() {
        let f = |name: &str| format!("faults.stuck[{i}].{name}");
        if s.actuator >= robot.actuator_count() {
            return Err(v.invalid(
                &f("actuator"),
                s.actuator,
                format!("the robot has actuators 0 to {}", robot.actuator_count() - 1),
            ));
        }
        let from = time(&f("from"), s.from)?;
        let until = match s.until {
            Some(u) => {
                let u = time(&f("until"), u)?;
                if u <= from {
                    return Err(v.invalid(&f("until"), u, format!("must be after from = {from}")));
                }
                u
            }
            None => f64::INFINITY,
        };
        stuck.push(Stuck { actuator: s.actuator, from, until });
    }
    let late = match &r.late_ticks {
        None => None,
        Some(l) => {
            let p = probability("faults.late_ticks.probability", l.probability)?;
            if !(l.delay.is_finite() && l.delay > 0.0 && l.delay < 1.0) {
                return Err(v.invalid("faults.late_ticks.delay", l.delay, "must be a fraction of a period in (0, 1)"));
            }
            Some((p, l.delay))
        }
    };
    let dropped = match &r.dropped_ticks {
        None => None,
        Some(d) => Some(probability("faults.dropped_ticks.probability", d.probability)?),
    };
    let mut moving = Vec::new();
    for (i, m) in r.moving_obstacles.iter().enumerate() {
        let f = |name: &str| format!("faults.moving_obstacles[{i}].{name}");
        let obstacle = obstacles.iter().position(|o| o.name == m.obstacle).ok_or_else(|| {
            v.invalid(&f("obstacle"), &m.obstacle, "names no obstacle of the scenario (objects cannot be moved)")
        })?;
        if matches!(obstacles[obstacle].shape, wholearm_core::world::ObstacleShape::Tunnel(_)) {
            return Err(v.invalid(&f("obstacle"), &m.obstacle, "a tunnel cannot move"));
        }
        if moving.iter().any(|o: &MovingObstacle| o.obstacle == obstacle) {
            return Err(v.invalid(&f("obstacle"), &m.obstacle, "moves twice"));
        }
        if m.velocity.iter().any(|x| !x.is_finite() || x.abs() > 1.0) {
            return Err(v.invalid(&f("velocity"), m.velocity, "components must be finite and within ±1 m/s"));
        }
        let from = time(&f("from"), m.from)?;
        let until = time(&f("until"), m.until)?;
        if until <= from {
            return Err(v.invalid(&f("until"), until, format!("must be after from = {from}")));
        }
        moving.push(MovingObstacle { obstacle, velocity: Vector3::from(m.velocity), from, until });
    }
    let slip = match &r.slip {
        None => None,
        Some(s) => {
            let object = objects.iter().position(|o| o.body.name == s.object).ok_or_else(|| {
                v.invalid("faults.slip.object", &s.object, "names no graspable object of the scenario")
            })?;
            let at = time("faults.slip.at", s.at)?;
            if !(s.friction.is_finite() && (0.0..=2.0).contains(&s.friction)) {
                return Err(v.invalid("faults.slip.friction", s.friction, "must be between 0 and 2"));
            }
            Some(Slip { object, at, friction: s.friction })
        }
    };
    let mut expect_reported = Vec::new();
    for (i, name) in r.expect_reported.iter().enumerate() {
        match REPORTABLE.iter().find(|(n, _)| n == name) {
            Some((n, _)) => expect_reported.push(*n),
            None => {
                let names: Vec<_> = REPORTABLE.iter().map(|(n, _)| *n).collect();
                return Err(v.invalid(
                    &format!("faults.expect_reported[{i}]"),
                    name,
                    format!("is not a fault name (one of {})", names.join(", ")),
                ));
            }
        }
    }
    let travel_tolerance = match r.travel_tolerance {
        None => TRAVEL_TOLERANCE,
        Some(t) if t.is_finite() && (0.0..=0.5).contains(&t) => t,
        Some(t) => return Err(v.invalid("faults.travel_tolerance", t, "must be a fraction between 0 and 0.5")),
    };
    Ok(Faults {
        seed: r.seed.unwrap_or(1),
        noise,
        stuck,
        late,
        dropped,
        moving,
        slip,
        expect_reported,
        travel_tolerance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::control::FaultSet;

    /// The list covers exactly the monitor's faults and the run's own, and names each criterion after its fault.
    #[test]
    fn every_fault_is_reportable_under_its_own_criterion() {
        let faults: Vec<&str> = FaultSet::ALL.iter().map(|(_, n)| *n).chain([OBJECT_SLIPPED]).collect();
        let listed: Vec<&str> = REPORTABLE.iter().map(|(n, _)| *n).collect();
        assert_eq!(listed, faults);
        for (name, criterion) in REPORTABLE {
            assert_eq!(criterion, format!("reported_{name}"));
            assert_eq!(reported_criterion(name), criterion);
        }
    }
}
