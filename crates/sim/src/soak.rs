//! Soak testing: the controller ticked millions of times on random robots, starts, obstacles, commands, periods
//! and faults, every output checked against the guarantee (finite rates within the rate limits that keep the
//! travel), every panic caught and counted.
//!
//! Each episode picks a shipped robot, a random start shape (in a quarter of episodes with some actuators pushed
//! outside their travel, where the shape may not even exist), up to four
//! obstacles placed near the start backbone (so that some overlap the arm), and a command: a random tip position,
//! pose or twist (some unreachable), or random shape targets, sometimes with a non-finite number. It then ticks an
//! imperfect plant: the period jitters, some ticks are late, actuators may stick, measurements may be noisy, and
//! now and then a measured value, the period or the elapsed time is garbage (NaN, infinite, negative, huge).
//! Obstacles may move. The plant is the run harness's [`IdealPlant`] with the episode's stuck actuator held.
//! Episodes run in parallel on all cores.

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use wholearm_core::control::guarantee::{self, Breach};
use wholearm_core::control::{
    Command, Controller, ControllerConfig, FaultSet, Input, PoseTarget, PositionTarget, ShapeTarget, Status,
    TipCommand, TwistCommand,
};
use wholearm_core::kinematics::{BackbonePoint, Shape};
use wholearm_core::rng::SplitMix64;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::stats::percentiles_us;
use wholearm_core::world::{Obstacle, ObstacleId, ObstacleSet, ObstacleShape};

use crate::plant::{Drive, IdealPlant, Plant};

/// What to soak.
#[derive(Clone, Debug)]
pub struct SoakConfig {
    /// Ticks in total (rounded up to whole episodes).
    pub ticks: u64,
    /// Seed: the same seed gives the same episodes.
    pub seed: u64,
    /// The robots to draw from.
    pub robots: Vec<Robot>,
    /// Nominal control period, s.
    pub dt: f64,
    /// The controller's configuration (the default has a wall-clock solver limit: ticks that miss it fall back,
    /// which makes counts depend on the machine's load).
    pub controller: ControllerConfig,
}

impl SoakConfig {
    /// Every robot file (`*.toml`) of `dir`.
    pub fn robots_in(dir: &Path) -> Result<Vec<Robot>, String> {
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(format!("{}: no robot files (*.toml)", dir.display()));
        }
        files.iter().map(|f| Robot::from_file(f).map_err(|e| e.to_string())).collect()
    }
}

/// What a soak found.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct SoakReport {
    /// Ticks run.
    pub ticks: u64,
    /// Episodes run.
    pub episodes: u64,
    /// Ticks whose rates broke a rate limit or took an actuator out of (or further out of) its travel.
    pub limit_violations: u64,
    /// Ticks with a non-finite rate.
    pub non_finite: u64,
    /// Panics caught inside a tick.
    pub panics: u64,
    /// Ticks per status (rejected input by its reason).
    pub statuses: BTreeMap<&'static str, u64>,
    /// Ticks per fault the monitor reported.
    pub faults: BTreeMap<&'static str, u64>,
    /// Ticks over the controller's deadline.
    pub deadline_exceeded: u64,
    /// Episodes that started outside the travel, whose first tick found the arm inside an obstacle, and with
    /// garbage in the command.
    pub episodes_outside_travel: u64,
    /// See `episodes_outside_travel`.
    pub episodes_overlapping: u64,
    /// See `episodes_outside_travel`.
    pub episodes_bad_command: u64,
    /// Tick latency, µs: median, 99th and 99.9th percentiles, largest.
    pub latency_us: [f64; 4],
    /// Threads the episodes ran on (latency is measured under that load).
    pub threads: usize,
    /// Wall time, s.
    pub wall_time: f64,
}

impl SoakReport {
    /// True if no guarantee was broken.
    pub fn clean(&self) -> bool {
        self.limit_violations == 0 && self.non_finite == 0 && self.panics == 0
    }

    fn merge(&mut self, o: SoakReport) {
        self.ticks += o.ticks;
        self.episodes += o.episodes;
        self.limit_violations += o.limit_violations;
        self.non_finite += o.non_finite;
        self.panics += o.panics;
        for (k, v) in o.statuses {
            *self.statuses.entry(k).or_insert(0) += v;
        }
        for (k, v) in o.faults {
            *self.faults.entry(k).or_insert(0) += v;
        }
        self.deadline_exceeded += o.deadline_exceeded;
        self.episodes_outside_travel += o.episodes_outside_travel;
        self.episodes_overlapping += o.episodes_overlapping;
        self.episodes_bad_command += o.episodes_bad_command;
    }
}

/// Ticks per episode.
const EPISODE: u64 = 1000;

/// Runs the soak.
pub fn soak(config: &SoakConfig) -> SoakReport {
    let start = std::time::Instant::now();
    let episodes = config.ticks.div_ceil(EPISODE).max(1);
    let results: Vec<(SoakReport, Vec<f64>)> = (0..episodes).into_par_iter().map(|k| episode(config, k)).collect();
    let mut report = SoakReport::default();
    let mut latency = Vec::with_capacity((episodes * EPISODE) as usize);
    for (r, l) in results {
        report.merge(r);
        latency.extend(l);
    }
    report.latency_us = percentiles_us(&mut latency);
    report.threads = rayon::current_num_threads();
    report.wall_time = start.elapsed().as_secs_f64();
    report
}

fn pick<T: Copy>(rng: &mut SplitMix64, items: &[T]) -> T {
    items[rng.below(items.len())]
}

fn unit_vector(rng: &mut SplitMix64) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.between(-1.0, 1.0), rng.between(-1.0, 1.0), rng.between(-1.0, 1.0));
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

fn random_rotation(rng: &mut SplitMix64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(unit_vector(rng) * rng.between(0.0, std::f64::consts::PI))
}

/// A garbage number: NaN, ±∞, or absurdly large.
fn garbage(rng: &mut SplitMix64) -> f64 {
    pick(rng, &[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e12, -1e12, 0.0])
}

fn episode(config: &SoakConfig, k: u64) -> (SoakReport, Vec<f64>) {
    let mut rng = SplitMix64::new(config.seed, k as usize);
    let mut report = SoakReport { episodes: 1, ..SoakReport::default() };
    let robot = &config.robots[rng.below(config.robots.len())];
    let Ok(mut controller) = Controller::new(robot.clone(), config.controller.clone()) else {
        return (report, Vec::new());
    };
    let mut out = controller.output();
    let m = robot.actuator_count();
    let travel = &robot.limits.travel;

    // The start: a random shape within the section limits, its actuator values, and in a quarter of episodes
    // some of them pushed up to 20 % of their travel outside it.
    let mut state: ArmState = controller.state().clone();
    let shapes: Vec<Shape> = robot
        .sections
        .iter()
        .map(|s| {
            let length = rng.between(s.length.min, s.length.max);
            Shape::from_polar(length, rng.between(0.0, s.max_curvature), rng.between(-3.2, 3.2))
        })
        .collect();
    let _ = state.set_shapes(robot, &shapes);
    let mut q = state.actuators().to_vec();
    let outside = rng.unit() < 0.25;
    report.episodes_outside_travel += u64::from(outside);
    if outside {
        for (i, v) in q.iter_mut().enumerate() {
            if rng.unit() < 0.3 {
                let span = travel[i].max - travel[i].min;
                *v = if rng.unit() < 0.5 { travel[i].min } else { travel[i].max } + rng.between(-0.2, 0.2) * span;
            }
        }
        let _ = state.set_actuators(robot, &q);
    }

    // Obstacles near the start backbone: some overlap the arm.
    let mut obstacles = ObstacleSet::new();
    let count = rng.below(5);
    for j in 0..count {
        let at = BackbonePoint { section: rng.below(robot.section_count()), fraction: rng.unit() };
        let centre = state.chain().point(at).translation.vector + unit_vector(&mut rng) * rng.between(0.0, 0.15);
        let size = rng.between(0.01, 0.08);
        let shape = match rng.below(4) {
            0 => ObstacleShape::Sphere { radius: size },
            1 => ObstacleShape::Box {
                half_extents: Vector3::new(size, rng.between(0.01, 0.08), rng.between(0.01, 0.08)),
            },
            2 => ObstacleShape::Cylinder { radius: size, half_length: rng.between(0.01, 0.2) },
            _ => ObstacleShape::Capsule { radius: size, half_length: rng.between(0.01, 0.2) },
        };
        let pose = Isometry3::from_parts(Translation3::from(centre), random_rotation(&mut rng));
        let _ = obstacles.add(Obstacle { name: format!("obstacle {j}"), shape, pose });
    }
    let moving = !obstacles.is_empty() && rng.unit() < 0.3;
    let obstacle_velocity = unit_vector(&mut rng) * rng.between(0.0, 0.05);

    // The command.
    let reach: f64 = robot.sections.iter().map(|s| s.length.max).sum();
    let mut command = Command::default();
    match rng.below(10) {
        0..=4 => {
            let p = Vector3::new(0.0, 0.0, 0.5 * reach) + unit_vector(&mut rng) * rng.between(0.0, 1.3 * reach);
            command.tip = TipCommand::Position(PositionTarget::new(p));
        }
        5..=6 => {
            let p = Vector3::new(0.0, 0.0, 0.5 * reach) + unit_vector(&mut rng) * rng.between(0.0, 1.3 * reach);
            let pose = Isometry3::from_parts(Translation3::from(p), random_rotation(&mut rng));
            command.tip = TipCommand::Pose(PoseTarget::new(pose));
        }
        7 => {
            let twist = TwistCommand::new(unit_vector(&mut rng) * 0.1, unit_vector(&mut rng) * 0.5);
            command.tip = TipCommand::Twist(twist);
        }
        _ => {
            for (i, s) in robot.sections.iter().enumerate() {
                let target = ShapeTarget::new(i)
                    .curvature(rng.between(0.0, 1.2 * s.max_curvature), rng.between(-4.0, 4.0))
                    .length(rng.between(0.8 * s.length.min, 1.2 * s.length.max));
                command.shapes.push(target);
            }
        }
    }
    let bad_command = rng.unit() < 0.05;
    if bad_command {
        let v = garbage(&mut rng);
        match &mut command.tip {
            TipCommand::Position(p) => p.position.x = v,
            TipCommand::Pose(p) => p.pose.translation.vector.y = v,
            TipCommand::Twist(t) => t.angular.z = v,
            TipCommand::None => command.shapes[0].curvature = Some((v, 0.0)),
        }
    }
    report.episodes_bad_command += u64::from(bad_command);

    // The plant's imperfections for this episode.
    let noise = if rng.unit() < 0.2 { rng.between(0.0, 0.003) } else { 0.0 };
    let stuck = if rng.unit() < 0.2 { Some(rng.below(m)) } else { None };
    let jitter = rng.between(0.0, 0.5);

    let mut latency = Vec::with_capacity(EPISODE as usize);
    let mut measured = q.clone();
    let mut plant = IdealPlant::new(&q);
    // The episode's stuck actuator, and those whose rate this tick is not finite: neither moves.
    let mut held = vec![false; m];
    let mut elapsed = 0.0;
    for t in 0..EPISODE {
        let mut dt = config.dt * (1.0 + jitter * rng.between(-1.0, 1.0));
        let mut reported_elapsed = elapsed;
        for i in 0..m {
            let span = travel[i].max - travel[i].min;
            measured[i] = plant.actuators()[i] + noise * span * rng.between(-1.0, 1.0);
        }
        if rng.unit() < 0.003 {
            measured[rng.below(m)] = garbage(&mut rng);
        }
        if rng.unit() < 0.002 {
            dt = garbage(&mut rng);
        }
        if rng.unit() < 0.002 {
            reported_elapsed = pick(&mut rng, &[-1.0, f64::NAN, 1e9]);
        }
        if moving {
            let shift = Translation3::from(obstacle_velocity * config.dt);
            for j in 0..obstacles.len() {
                let pose = shift * obstacles.entries()[j].obstacle().pose;
                let _ = obstacles.set_motion(ObstacleId(j), pose, obstacle_velocity);
            }
        }
        let input = Input::new(&measured, dt, &command, &obstacles).elapsed(reported_elapsed);
        let ticked = catch_unwind(AssertUnwindSafe(|| controller.tick(&input, &mut out)));
        report.ticks += 1;
        let Ok(status) = ticked else {
            report.panics += 1;
            // The controller's state after a panic is not trusted: start it again.
            match Controller::new(robot.clone(), config.controller.clone()) {
                Ok(c) => controller = c,
                Err(_) => break,
            }
            continue;
        };
        let name = match status {
            Status::InvalidInput(fault) => fault.name(),
            s => s.name(),
        };
        *report.statuses.entry(name).or_insert(0) += 1;
        for name in out.diagnostics.faults.names() {
            *report.faults.entry(name).or_insert(0) += 1;
        }
        if t == 0 && out.diagnostics.faults.contains(FaultSet::PENETRATION) {
            report.episodes_overlapping += 1;
        }
        report.deadline_exceeded += u64::from(out.diagnostics.deadline_exceeded);
        latency.push(out.diagnostics.tick_time);
        match guarantee::check(&robot.limits, &measured, &out.rates, config.controller.monitor.hold_period(dt)) {
            Err(Breach::NonFinite { .. }) => report.non_finite += 1,
            Err(_) => report.limit_violations += 1,
            Ok(()) => {}
        }
        // The plant: the rates run for the real period (sometimes up to three periods: a late tick).
        let real = if t % 50 == 49 { config.dt * rng.between(1.0, 3.0) } else { config.dt };
        for (i, h) in held.iter_mut().enumerate() {
            *h = Some(i) == stuck || !out.rates[i].is_finite();
        }
        plant.step(&Drive { stuck: &held, ..Drive::new(Some(&out.rates), real) });
        elapsed = real;
    }
    (report, latency)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_reproducible_and_exercise_the_bad_paths() {
        let robots =
            SoakConfig::robots_in(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots"))).unwrap();
        let mut controller = ControllerConfig::default();
        controller.solver.time_limit = f64::INFINITY;
        let config = SoakConfig { ticks: 0, seed: 3, robots, dt: 0.002, controller };
        let a = episode(&config, 7).0;
        let b = episode(&config, 7).0;
        assert_eq!(a.statuses, b.statuses);
        assert_eq!(a.faults, b.faults);
        assert_eq!(a.ticks, EPISODE);
        // Over a few episodes: rejected input and faults occur, and nothing breaks.
        let mut all = SoakReport::default();
        for k in 0..8 {
            all.merge(episode(&config, k).0);
        }
        assert!(all.clean(), "{all:?}");
        assert!(all.statuses.get("non_finite_measurement").copied().unwrap_or(0) > 0, "{all:?}");
        assert!(!all.faults.is_empty(), "{all:?}");
    }
}

/// A tick read from arbitrary bytes: the input of the `tick` fuzz target, and of the regression tests that replay
/// what it found (`tests/fixtures/fuzz/tick/`). Numbers are raw f64 bit patterns one time in eight (so NaN,
/// infinities, subnormals and huge values occur), otherwise values in a plausible range.
#[derive(Clone, Debug)]
pub struct ArbitraryTick {
    /// Index of the robot in the list given to [`ArbitraryTick::from_bytes`].
    pub robot: usize,
    /// Measured actuator values.
    pub q: Vec<f64>,
    /// dt, s.
    pub dt: f64,
    /// Elapsed, s.
    pub elapsed: f64,
    /// The command.
    pub command: Command,
    /// Obstacles (not yet validated).
    pub obstacles: Vec<Obstacle>,
}

struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> u8 {
        let (b, rest) = self.0.split_first().map_or((0, &[][..]), |(b, r)| (*b, r));
        self.0 = rest;
        b
    }
    fn number(&mut self, scale: f64) -> f64 {
        let mut raw = [0u8; 8];
        for b in &mut raw {
            *b = self.byte();
        }
        let bits = u64::from_le_bytes(raw);
        if bits & 0b111 == 0 {
            f64::from_bits(bits)
        } else {
            scale * ((bits >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
        }
    }
    fn vec3(&mut self, scale: f64) -> Vector3<f64> {
        Vector3::new(self.number(scale), self.number(scale), self.number(scale))
    }
}

impl ArbitraryTick {
    /// Reads a tick for one of `robots` from `data` (missing bytes read as zero).
    pub fn from_bytes(data: &[u8], robots: &[Robot]) -> ArbitraryTick {
        let mut b = Bytes(data);
        let index = b.byte() as usize % robots.len().max(1);
        let robot = &robots[index];
        let q = (0..robot.actuator_count())
            .map(|i| {
                let t = robot.limits.travel[i];
                let u = b.number(1.0);
                if u.abs() <= 1.0 { t.min + (0.5 + 0.7 * u) * (t.max - t.min) } else { u }
            })
            .collect();
        let dt = b.number(0.01);
        let elapsed = b.number(0.01);
        let tip = match b.byte() % 4 {
            0 => TipCommand::None,
            1 => TipCommand::Position(PositionTarget::new(b.vec3(2.0))),
            2 => {
                let q = nalgebra::Quaternion::new(b.number(1.0), b.number(1.0), b.number(1.0), b.number(1.0));
                let rotation = if q.norm() > 1e-9 && q.norm().is_finite() {
                    UnitQuaternion::from_quaternion(q)
                } else {
                    UnitQuaternion::identity()
                };
                TipCommand::Pose(PoseTarget::new(Isometry3::from_parts(Translation3::from(b.vec3(2.0)), rotation)))
            }
            _ => TipCommand::Twist(TwistCommand::new(b.vec3(1.0), b.vec3(3.0))),
        };
        let command = Command { tip, ..Command::default() };
        let obstacles = (0..b.byte() % 4)
            .map(|j| {
                let shape = match b.byte() % 3 {
                    0 => ObstacleShape::Sphere { radius: b.number(0.2) },
                    1 => ObstacleShape::Box { half_extents: b.vec3(0.2) },
                    _ => ObstacleShape::Capsule { radius: b.number(0.2), half_length: b.number(0.3) },
                };
                let pose = Isometry3::from_parts(Translation3::from(b.vec3(1.0)), UnitQuaternion::identity());
                Obstacle { name: format!("o{j}"), shape, pose }
            })
            .collect();
        ArbitraryTick { robot: index, q, dt, elapsed, command, obstacles }
    }

    /// Ticks `controller` (built for this tick's robot) twice with this input and checks the guarantee: finite
    /// rates, within the rate limits, keeping the travel (zero for a non-finite measurement). Obstacles the set
    /// rejects are left out, as a caller's would be.
    pub fn check(&self, controller: &mut Controller) -> Result<(), String> {
        let mut obstacles = ObstacleSet::new();
        for o in &self.obstacles {
            let _ = obstacles.add(o.clone());
        }
        let mut out = controller.output();
        let check_dt = controller.config().monitor.hold_period(self.dt);
        for _ in 0..2 {
            let input = Input::new(&self.q, self.dt, &self.command, &obstacles).elapsed(self.elapsed);
            controller.tick(&input, &mut out);
            if let Err(breach) = guarantee::check(&controller.robot().limits, &self.q, &out.rates, check_dt) {
                return Err(format!("{breach}: rates {:?} at {:?} (dt {})", out.rates, self.q, self.dt));
            }
        }
        Ok(())
    }
}
