//! Plants: what the controller's rates drive. A [`Plant`] takes one period's [`Drive`] and returns timestamped
//! [`Readings`] for the next tick; it owns the true actuator values (and, for a compliant plant, may own the
//! physics world). [`IdealPlant`] is the actuators following their commanded rates exactly; [`Faulty`] wraps any
//! plant with a scenario's `[faults]` on the sensors, the actuators and the loop (noise, stuck actuators, late and
//! dropped ticks), drawing its random numbers in a fixed order so that a seeded run is reproducible.
//!
//! [`ScenePlant`] is the drivers with an arm in a physics [`Scene`], which the plant owns: the run's plant. With a
//! compliant scene (`[plant] kind = "compliant"`) it is the compliant plant: the actuator state commands a shape
//! that the scene's pseudo-rigid-body arm is pulled toward against its own stiffness, gravity and contacts, and the
//! arm's true shape is the scene's. With the ideal arm the scene places the arm exactly on the commanded shape and
//! only checks it.
//!
//! Readings carry actuator values; the sensors on the arm (a tip tracker, a shape sensor) sample its true shape
//! beside the plant, in [`crate::sensors`], on the readings' clock.

use wholearm_core::rng::SplitMix64;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_outcome::Injected;

use crate::scenario::faults::Faults;
use crate::scene::{Scene, StepReport};

/// What a plant reports for a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Readings {
    /// When they were taken, s (a late tick takes them after the tick's start).
    pub t: f64,
    /// Measured actuator values, section-major (m or Pa).
    pub actuators: Vec<f64>,
    /// Time since the previous readings that reached the controller, s.
    pub elapsed: f64,
    /// Whether they reach the controller (false: the tick is dropped and the controller does not run).
    pub delivered: bool,
}

/// What drives a plant over one period.
#[derive(Clone, Copy, Debug)]
pub struct Drive<'a> {
    /// The controller's new rates, or `None` (a dropped tick: the drivers keep the last ones). A non-finite rate
    /// also keeps the last one.
    pub rates: Option<&'a [f64]>,
    /// The period, s.
    pub dt: f64,
    /// How far into the period the new rates arrive, s; until then the last ones run on.
    pub latency: f64,
    /// Actuators that do not move this period (`true` at index i: actuator i is stuck); empty: none.
    pub stuck: &'a [bool],
}

impl<'a> Drive<'a> {
    /// New rates arriving at the start of a period of `dt`, every actuator moving.
    pub fn new(rates: Option<&'a [f64]>, dt: f64) -> Drive<'a> {
        Drive { rates, dt, latency: 0.0, stuck: &[] }
    }

    fn is_stuck(&self, i: usize) -> bool {
        self.stuck.get(i).copied().unwrap_or(false)
    }
}

/// Something the controller's rates drive.
pub trait Plant {
    /// Runs one period and returns the readings for the next tick.
    fn step(&mut self, drive: &Drive) -> &Readings;
    /// The readings for the current tick.
    fn readings(&self) -> &Readings;
    /// The true actuator values now.
    fn actuators(&self) -> &[f64];
    /// The rates the actuators' drivers are applying now.
    fn applied(&self) -> &[f64];
}

impl<P: Plant + ?Sized> Plant for Box<P> {
    fn step(&mut self, drive: &Drive) -> &Readings {
        (**self).step(drive)
    }
    fn readings(&self) -> &Readings {
        (**self).readings()
    }
    fn actuators(&self) -> &[f64] {
        (**self).actuators()
    }
    fn applied(&self) -> &[f64] {
        (**self).applied()
    }
}

/// The actuators follow the rates exactly; the readings are the true values.
#[derive(Clone, Debug)]
pub struct IdealPlant {
    q: Vec<f64>,
    applied: Vec<f64>,
    readings: Readings,
}

impl IdealPlant {
    /// A plant at actuator values `start`, at rest.
    pub fn new(start: &[f64]) -> IdealPlant {
        IdealPlant {
            q: start.to_vec(),
            applied: vec![0.0; start.len()],
            readings: Readings { t: 0.0, actuators: start.to_vec(), elapsed: 0.0, delivered: true },
        }
    }

    /// Sets the true actuator values (and the readings) to `q`, keeping the applied rates: a disturbance from
    /// outside, or a reset.
    pub fn set_actuators(&mut self, q: &[f64]) {
        self.q.copy_from_slice(q);
        self.readings.actuators.copy_from_slice(q);
    }
}

impl Plant for IdealPlant {
    fn step(&mut self, drive: &Drive) -> &Readings {
        for i in 0..self.q.len() {
            let new = match drive.rates {
                Some(r) if r[i].is_finite() => r[i],
                _ => self.applied[i],
            };
            if !drive.is_stuck(i) {
                self.q[i] += drive.latency * self.applied[i] + (drive.dt - drive.latency) * new;
            }
            self.applied[i] = new;
        }
        self.readings.actuators.copy_from_slice(&self.q);
        self.readings.t += drive.dt;
        self.readings.elapsed = drive.dt;
        &self.readings
    }

    fn readings(&self) -> &Readings {
        &self.readings
    }

    fn actuators(&self) -> &[f64] {
        &self.q
    }

    fn applied(&self) -> &[f64] {
        &self.applied
    }
}

/// The actuators' drivers follow the rates exactly (as [`IdealPlant`]: the readings are their values, what a
/// cable encoder or a pressure sensor reports), and the arm is in a physics [`Scene`]: every `ticks_per_step`
/// ticks the scene steps its arm toward the shape the actuator state commands (placed there, for the ideal arm).
pub struct ScenePlant {
    drivers: IdealPlant,
    robot: Robot,
    commanded: ArmState,
    scene: Scene,
    ticks_per_step: usize,
    tick: usize,
    report: StepReport,
    physics_time: Option<f64>,
}

impl ScenePlant {
    /// The plant at actuator values `start` with the arm of `scene` (built at `start`'s shape), stepping the physics
    /// every `ticks_per_step` ticks. A compliant arm is first let settle toward its start shape for up to `settle`
    /// seconds (gravity sags it before the run begins, as a real arm hangs before it is commanded).
    pub fn new(
        robot: &Robot,
        start: &[f64],
        scene: Scene,
        ticks_per_step: usize,
        settle: f64,
    ) -> Result<ScenePlant, wholearm_core::actuation::ActuationError> {
        let mut commanded = ArmState::new(robot)?;
        commanded.set_actuators(robot, start)?;
        let mut plant = ScenePlant {
            drivers: IdealPlant::new(start),
            robot: robot.clone(),
            commanded,
            scene,
            ticks_per_step: ticks_per_step.max(1),
            tick: 0,
            report: StepReport::default(),
            physics_time: None,
        };
        if settle > 0.0 {
            plant.scene.settle(plant.commanded.chain(), settle);
        }
        Ok(plant)
    }

    /// The shape the actuator state commands now (the controller's model of the arm).
    pub fn commanded(&self) -> &ArmState {
        &self.commanded
    }

    /// The physics world.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The physics world, to move what the scenario moves (obstacles, an object's friction).
    pub fn scene_mut(&mut self) -> &mut Scene {
        &mut self.scene
    }

    /// The report of the last physics step.
    pub fn report(&self) -> &StepReport {
        &self.report
    }

    /// The wall time of the physics step the last [`Plant::step`] took, s (`None`: it took none).
    pub fn physics_time(&self) -> Option<f64> {
        self.physics_time
    }
}

impl Plant for ScenePlant {
    fn step(&mut self, drive: &Drive) -> &Readings {
        self.drivers.step(drive);
        // An actuator state with no physical shape keeps the last commanded one (the controller reports it).
        let _ = self.commanded.set_actuators(&self.robot, self.drivers.actuators());
        self.tick += 1;
        self.physics_time = None;
        if self.tick.is_multiple_of(self.ticks_per_step) {
            let start = std::time::Instant::now();
            self.report = self.scene.step(self.commanded.chain());
            self.physics_time = Some(start.elapsed().as_secs_f64());
        }
        self.drivers.readings()
    }

    fn readings(&self) -> &Readings {
        self.drivers.readings()
    }

    fn actuators(&self) -> &[f64] {
        self.drivers.actuators()
    }

    fn applied(&self) -> &[f64] {
        self.drivers.applied()
    }
}

/// A plant with a scenario's faults: Gaussian measurement noise, stuck actuators, late ticks (the readings are
/// taken `delay` into the period while the last rates run on, and the new rates arrive then) and dropped ticks
/// (the controller does not run; the last rates run for another period).
///
/// Per tick it draws, in this order: whether the tick is dropped, whether it is late (if not dropped), and one
/// Gaussian per actuator for the noise (if not dropped and there is noise).
pub struct Faulty<P: Plant> {
    inner: P,
    faults: Faults,
    rng: SplitMix64,
    /// Nominal period, s, and the index of the current tick.
    dt: f64,
    tick: usize,
    /// This tick's lateness, s, and the time since the last delivered readings before this tick, s.
    delay: f64,
    since: f64,
    stuck: Vec<bool>,
    readings: Readings,
    injected: Injected,
}

impl<P: Plant> Faulty<P> {
    /// `inner` with `faults`, ticking at the nominal period `dt`; draws the first tick's faults now.
    pub fn new(inner: P, faults: &Faults, dt: f64) -> Faulty<P> {
        let m = inner.actuators().len();
        let readings = inner.readings().clone();
        let mut f = Faulty {
            inner,
            faults: faults.clone(),
            rng: SplitMix64::new(faults.seed, 0),
            dt,
            tick: 0,
            delay: 0.0,
            since: 0.0,
            stuck: vec![false; m],
            readings,
            injected: Injected::default(),
        };
        f.sense();
        f
    }

    /// The faults injected into the ticks run so far.
    pub fn injected(&self) -> Injected {
        self.injected
    }

    /// The plant inside.
    pub fn inner(&self) -> &P {
        &self.inner
    }

    /// The plant inside, mutably (its world, not its actuators: the faults' bookkeeping stays in step).
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.inner
    }

    /// The current tick's faults and readings.
    fn sense(&mut self) {
        let t = self.tick as f64 * self.dt;
        for (i, s) in self.stuck.iter_mut().enumerate() {
            *s = self.faults.is_stuck(i, t);
        }
        let dropped = self.faults.dropped.is_some_and(|p| self.rng.unit() < p);
        self.delay = match self.faults.late {
            Some((p, d)) if !dropped && self.rng.unit() < p => d * self.dt,
            _ => 0.0,
        };
        self.readings.delivered = !dropped;
        self.readings.t = t + self.delay;
        self.readings.elapsed = self.since + self.delay;
        if !dropped {
            let (q, applied) = (self.inner.actuators(), self.inner.applied());
            for (i, measured) in self.readings.actuators.iter_mut().enumerate() {
                let moved = if self.stuck[i] { 0.0 } else { self.delay * applied[i] };
                let noise = if self.faults.noise > 0.0 { self.faults.noise * self.rng.gaussian() } else { 0.0 };
                *measured = q[i] + moved + noise;
            }
        }
    }
}

impl<P: Plant> Plant for Faulty<P> {
    fn step(&mut self, drive: &Drive) -> &Readings {
        let dropped = !self.readings.delivered;
        self.injected.dropped_ticks += usize::from(dropped);
        self.injected.late_ticks += usize::from(self.delay > 0.0);
        let rates = if dropped { None } else { drive.rates };
        self.inner.step(&Drive { rates, dt: drive.dt, latency: self.delay, stuck: &self.stuck });
        self.since = if dropped { self.since + drive.dt } else { drive.dt - self.delay };
        self.tick += 1;
        self.sense();
        &self.readings
    }

    fn readings(&self) -> &Readings {
        &self.readings
    }

    fn actuators(&self) -> &[f64] {
        self.inner.actuators()
    }

    fn applied(&self) -> &[f64] {
        self.inner.applied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::faults::Stuck;

    /// With no latency the ideal plant moves each actuator by exactly rate · dt (the soak's plant, bit for bit);
    /// a stuck actuator stays; a non-finite rate keeps the last one.
    #[test]
    fn the_ideal_plant_integrates_the_rates_exactly() {
        let mut plant = IdealPlant::new(&[0.3, -0.2, 1.5]);
        let mut reference = [0.3, -0.2, 1.5];
        let mut last = [0.0; 3];
        let steps = [([0.01, -0.02, 0.5], 0.002), ([0.013, f64::NAN, -0.7], 0.0037), ([1e-3; 3], 0.001)];
        for (rates, dt) in steps {
            let stuck = [false, false, true];
            plant.step(&Drive { stuck: &stuck, ..Drive::new(Some(&rates), dt) });
            for i in 0..3 {
                if rates[i].is_finite() {
                    last[i] = rates[i];
                }
                if !stuck[i] {
                    reference[i] += last[i] * dt;
                }
            }
            assert_eq!(plant.actuators(), &reference[..]);
            assert_eq!(plant.readings().actuators, reference);
        }
        assert_eq!(plant.applied(), &last[..]);
    }

    /// Without faults the wrapper changes nothing; with dropped and late ticks it draws them reproducibly from its
    /// seed, and counts what it injected.
    #[test]
    fn faults_wrap_any_plant_reproducibly() {
        let start = [0.3, 0.4];
        let mut ideal = IdealPlant::new(&start);
        let mut clean = Faulty::new(IdealPlant::new(&start), &Faults::default(), 0.002);
        for _ in 0..20 {
            ideal.step(&Drive::new(Some(&[0.01, -0.01]), 0.002));
            let r = clean.step(&Drive::new(Some(&[0.01, -0.01]), 0.002)).clone();
            assert_eq!(r.actuators, ideal.readings().actuators);
            assert!(r.delivered && r.elapsed == 0.002);
        }
        let faults = Faults {
            seed: 7,
            noise: 1e-4,
            late: Some((0.3, 0.5)),
            dropped: Some(0.2),
            stuck: vec![Stuck { actuator: 1, from: 0.01, until: f64::INFINITY }],
            ..Faults::default()
        };
        let run = || {
            let mut plant = Faulty::new(IdealPlant::new(&start), &faults, 0.002);
            let (mut delivered, mut at_stick) = (0, 0.0);
            for k in 0..200 {
                delivered += usize::from(plant.readings().delivered);
                if k == 5 {
                    at_stick = plant.actuators()[1];
                }
                plant.step(&Drive::new(Some(&[0.01, 0.01]), 0.002));
            }
            (plant.actuators().to_vec(), at_stick, plant.injected(), delivered)
        };
        let (q, at_stick, injected, delivered) = run();
        assert_eq!(run(), (q.clone(), at_stick, injected, delivered));
        assert_eq!(injected.dropped_ticks + delivered, 200);
        assert!(injected.dropped_ticks > 10 && injected.late_ticks > 10, "{injected:?}");
        // Actuator 1 is stuck from the sixth tick (t = 0.01 s) on; actuator 0 moves on.
        assert!(at_stick > 0.4 && q[1] == at_stick && q[0] > 0.3 + 150.0 * 0.01 * 0.002, "{q:?}");
    }
}
