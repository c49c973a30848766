//! Benchmark workloads shared by `wholearm bench` (latency percentiles over many ticks) and the criterion benches:
//! each shipped robot tracking a moving tip target beside a wall, with 0, 8 or 32 inequality rows in the QP, plus
//! the two references the controller is measured against (the paper's unconstrained pseudo-inverse pipeline, and
//! the same QP handed to a dense active-set solver).
//!
//! Sensors in the loop cost the controller their estimate ([`wholearm_core::control::sensing`]: the model at each
//! reading's time from the actuator history, its offset): `octarm/8` is also run with a tip tracker and with a
//! tracker and a 16-point shape reading, a new reading of each every tick (the worst case: every tick evaluates
//! the past model), each 3 ms old (between two ticks of the history, so the history is interpolated), of an arm
//! that sags 2 cm below its model at the tip. The readings are made by [`Run::sense`], outside the timed
//! [`Run::tick`].

use std::path::Path;
use std::time::Instant;

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};

use wholearm_core::control::{
    Command, Controller, ControllerConfig, Input, Output, PositionTarget, QpProblem, SensedPoint, Sensors,
    ShapeReading, TipCommand, TipReading,
};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::rng::SplitMix64;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::obstacle::at;
use wholearm_core::world::obstacle::{Aabb3, may_be_near};
use wholearm_core::world::{
    CloudSettings, Obstacle, ObstacleEntry, ObstacleSet, ObstacleShape, ObstacleSource, PointCloud,
};

/// Control period of every workload, s (500 Hz, the reference robots' loop).
pub const DT: f64 = 0.002;

/// Age of a sensor workload's readings at the tick, s.
pub const SENSOR_LATENCY: f64 = 0.003;

/// The sensors a workload feeds the controller, a new reading of each every tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorLoad {
    /// None (the model alone).
    None,
    /// A tip tracker.
    Tracker,
    /// A tip tracker and a shape sensor of this many points, evenly along the backbone.
    TrackerShape(usize),
}

impl SensorLoad {
    /// The suffix of a workload's name ("" without sensors).
    pub fn suffix(self) -> String {
        match self {
            SensorLoad::None => String::new(),
            SensorLoad::Tracker => "+tracker".into(),
            SensorLoad::TrackerShape(n) => format!("+tracker+shape{n}"),
        }
    }
}

/// One benchmark configuration: a robot, its obstacles and the QP size to use.
#[derive(Clone)]
pub struct Workload {
    /// Short name, e.g. `octarm/8`.
    pub name: String,
    /// The robot.
    pub robot: Robot,
    /// Obstacles (walls either side of the base section, or none).
    pub obstacles: ObstacleSet,
    /// Inequality rows the QP is given (the solver of at least this many rows is used); `None`: the controller's
    /// own choice, the smallest solver of its ladder that holds every row that can bind.
    pub rows: Option<usize>,
    /// The sensor readings of every tick.
    pub sensors: SensorLoad,
    /// The workload with only this one's near obstacles, whose ticks this one's are compared with (clutter
    /// workloads).
    pub baseline: Option<String>,
}

/// The robots and row counts of the benchmark table: the shipped robots × {0, 8, 32} rows, and `octarm/8` with a
/// tracker and with a tracker and a 16-point shape reading (named `octarm/8+tracker`, `octarm/8+tracker+shape16`).
pub fn workloads(robots_dir: &Path) -> Result<Vec<Workload>, wholearm_core::robot::RobotFileError> {
    let mut out = Vec::new();
    for file in ["air-octor.toml", "octarm.toml", "octarm4.toml"] {
        let robot = Robot::from_file(robots_dir.join(file))?;
        for rows in [0, 8, 32] {
            let obstacles = if rows == 0 { ObstacleSet::new() } else { wall_beside(&robot) };
            let name = format!("{}/{rows}", robot.name);
            let sensed = if name == "octarm/8" {
                &[SensorLoad::None, SensorLoad::Tracker, SensorLoad::TrackerShape(16)][..]
            } else {
                &[SensorLoad::None][..]
            };
            for &sensors in sensed {
                out.push(Workload {
                    name: format!("{name}{}", sensors.suffix()),
                    robot: robot.clone(),
                    obstacles: obstacles.clone(),
                    rows: Some(rows),
                    sensors,
                    baseline: None,
                });
            }
        }
    }
    Ok(out)
}

/// An obstacle set read as before the broad phase: every entry's box tested against every capsule, in index order
/// (the "before" of `wholearm bench`'s before/after rows; tests/integration/clutter.rs checks the two command the
/// same).
pub struct EveryEntry<'a>(pub &'a ObstacleSet);

impl ObstacleSource for EveryEntry<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn near(&self, aabb: &Aabb3, margin: f64, visit: &mut dyn FnMut(usize, &ObstacleEntry)) {
        for (i, e) in self.0.entries().iter().enumerate() {
            if may_be_near(aabb, &e.aabb(), margin) {
                visit(i, e);
            }
        }
    }

    fn clouds(&self) -> &[PointCloud] {
        self.0.clouds()
    }
}

/// Obstacle counts of the far-clutter workloads.
pub const FAR_COUNTS: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];

/// Far points added to the cloud workloads.
pub const FAR_POINTS: [usize; 2] = [100_000, 1_000_000];

/// Points of the sleeve workload, all within the influence distance of the base section.
pub const SLEEVE_POINTS: usize = 10_000;

/// The clutter workloads (issue 17), on octarm with the controller's own choice of solver (the smallest of its
/// ladder that holds every row that can bind):
/// - `octarm/walls+farN`: N obstacles, the two walls of `octarm/8` and N − 2 small balls 2–20 m from the base,
///   beyond the arm's reach (compared with `octarm/walls`, the walls alone);
/// - `octarm/wallcloud+farN`: the walls' faces sampled as a point cloud (1 cm apart) plus N far points (compared
///   with `octarm/wallcloud`);
/// - `octarm/sleeve10000`: 10 000 points on a tube 3.5 cm outside the base section's body, all within the
///   influence distance (culling cannot help; compared with `octarm/walls`).
///
/// Each workload builds its obstacles when called (10⁶ obstacles take a few hundred MB): `only` filters by name
/// first.
pub fn clutter_workloads(robots_dir: &Path, only: &dyn Fn(&str) -> bool) -> Result<Vec<Workload>, String> {
    let robot = Robot::from_file(robots_dir.join("octarm.toml")).map_err(|e| e.to_string())?;
    let rows = None;
    let mut out = Vec::new();
    let mut push = |name: String, obstacles: &dyn Fn() -> Result<ObstacleSet, String>, baseline: Option<&str>| {
        if only(&name) {
            out.push(Workload {
                name,
                robot: robot.clone(),
                obstacles: obstacles()?,
                rows,
                sensors: SensorLoad::None,
                baseline: baseline.map(str::to_string),
            });
        }
        Ok::<_, String>(())
    };
    push("octarm/walls".into(), &|| Ok(wall_beside(&robot)), None)?;
    for n in FAR_COUNTS {
        push(format!("octarm/walls+far{n}"), &|| far_obstacles(&robot, n), Some("octarm/walls"))?;
    }
    push("octarm/wallcloud".into(), &|| wall_cloud(&robot, 0), None)?;
    for n in FAR_POINTS {
        push(format!("octarm/wallcloud+far{n}"), &|| wall_cloud(&robot, n), Some("octarm/wallcloud"))?;
    }
    push(format!("octarm/sleeve{SLEEVE_POINTS}"), &|| sleeve(&robot, SLEEVE_POINTS), Some("octarm/walls"))?;
    Ok(out)
}

/// A point 2–20 m from the base in a direction uniform on the sphere.
fn far_point(rng: &mut SplitMix64) -> Vector3<f64> {
    let z: f64 = rng.between(-1.0, 1.0);
    let phi = rng.between(0.0, std::f64::consts::TAU);
    let r = rng.between(2.0, 20.0);
    let s = (1.0 - z * z).sqrt();
    r * Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

/// The walls of `octarm/8` and balls of 2 cm radius far beyond the arm's reach: `n` obstacles in all.
fn far_obstacles(robot: &Robot, n: usize) -> Result<ObstacleSet, String> {
    let mut rng = SplitMix64::new(17, n);
    let walls = wall_beside(robot);
    let balls = (walls.len()..n).map(|i| {
        let p = far_point(&mut rng);
        Obstacle { name: format!("far {i}"), shape: ObstacleShape::Sphere { radius: 0.02 }, pose: at(p.x, p.y, p.z) }
    });
    ObstacleSet::from_obstacles(walls.entries().iter().map(|e| e.obstacle().clone()).chain(balls))
        .map_err(|e| e.to_string())
}

/// A cloud of `points` with capacity for them, named `name`.
fn cloud_of(name: &str, points: &[Vector3<f64>]) -> Result<ObstacleSet, String> {
    let mut cloud =
        PointCloud::with_capacity(name, points.len().max(1), CloudSettings::default()).map_err(|e| e.to_string())?;
    cloud.set_points(points).map_err(|e| e.to_string())?;
    let mut set = ObstacleSet::new();
    set.add_cloud(cloud).map_err(|e| e.to_string())?;
    Ok(set)
}

/// The faces of `octarm/8`'s walls that face the arm, sampled 1 cm apart, and `far` points beyond its reach.
pub fn wall_cloud_points(robot: &Robot, far: usize) -> Vec<Vector3<f64>> {
    let walls = wall_beside(robot);
    let mut points = Vec::new();
    for e in walls.entries() {
        let (lo, hi) = e.aabb();
        let x = if lo.x > 0.0 { lo.x } else { hi.x };
        let (ny, nz) = (((hi.y - lo.y) / 0.01) as usize, ((hi.z - lo.z) / 0.01) as usize);
        for j in 0..=ny {
            for k in 0..=nz {
                points.push(Vector3::new(x, lo.y + j as f64 * 0.01, lo.z + k as f64 * 0.01));
            }
        }
    }
    let mut rng = SplitMix64::new(23, far);
    points.extend((0..far).map(|_| far_point(&mut rng)));
    points
}

fn wall_cloud(robot: &Robot, far: usize) -> Result<ObstacleSet, String> {
    cloud_of("walls", &wall_cloud_points(robot, far))
}

/// `n` points on a tube around the base section, 3.5 cm outside its body, from 2 cm above the base to 6 cm
/// below its end (uniform, seeded).
pub fn sleeve_points(robot: &Robot, n: usize) -> Vec<Vector3<f64>> {
    let s = &robot.sections[0];
    let (radius, top) = (s.body_radius + 0.035, s.length.mid() - 0.06);
    let mut rng = SplitMix64::new(29, n);
    (0..n)
        .map(|_| {
            let phi = rng.between(0.0, std::f64::consts::TAU);
            Vector3::new(radius * phi.cos(), radius * phi.sin(), rng.between(0.02, top))
        })
        .collect()
}

fn sleeve(robot: &Robot, n: usize) -> Result<ObstacleSet, String> {
    cloud_of("sleeve", &sleeve_points(robot, n))
}

/// Two thin walls 3 cm either side of the straight base section, their top edge 6 cm below its end (so that the
/// first capsule of section 1 stays beyond the influence distance, √(0.03² + 0.06²) > 0.06): with 4 capsules per
/// section, 8 capsule–wall pairs are near, and they stay near while the base section moves little.
fn wall_beside(robot: &Robot) -> ObstacleSet {
    let height = robot.sections[0].length.mid() - 0.06;
    let x = robot.sections[0].body_radius + 0.03 + 0.01;
    let wall = |name: &str, x: f64| Obstacle {
        name: name.into(),
        shape: ObstacleShape::Box { half_extents: Vector3::new(0.01, 0.3, 0.5 * height) },
        pose: at(x, 0.0, 0.5 * height),
    };
    ObstacleSet::from_obstacles([wall("wall +x", x), wall("wall -x", -x)]).expect("the walls are valid boxes")
}

/// A closed-loop run of a workload: the controller, an ideal plant (q += rate · dt) and a tip target moving on a
/// circle of 8 cm radius, one turn per 8 s (0.06 m/s, within the default tip speed), centred 5 cm below the start
/// tip.
pub struct Run {
    /// The controller.
    pub controller: Controller,
    /// The plant's actuator values.
    pub q: Vec<f64>,
    command: Command,
    obstacles: ObstacleSet,
    centre: Vector3<f64>,
    out: Output,
    k: u64,
    sensors: SensorLoad,
    /// The readings [`Run::sense`] made for the next tick.
    tip: Option<TipReading>,
    shape: Vec<SensedPoint>,
    shape_time: f64,
}

/// The benchmark arm's sag below its model at backbone parameter σ of `sections`: 2 cm at the tip, growing with
/// (σ/n)².
fn sag(sigma: f64, sections: usize) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -0.02) * (sigma / sections as f64).powi(2)
}

impl Run {
    /// Sets up a run of `w` with `config`.
    pub fn new(w: &Workload, config: ControllerConfig) -> Result<Self, wholearm_core::control::ControllerError> {
        let home = ArmState::new(&w.robot)?;
        let centre = home.chain().tip().translation.vector - Vector3::new(0.0, 0.0, 0.05);
        let mut controller = Controller::new(w.robot.clone(), config)?;
        controller.force_rows(w.rows);
        let out = controller.output();
        let points = match w.sensors {
            SensorLoad::TrackerShape(n) => n,
            _ => 0,
        };
        let n = w.robot.section_count();
        // Evenly along the backbone, the last at the tip.
        let shape = (1..=points)
            .map(|i| {
                let sigma = n as f64 * i as f64 / points as f64;
                let section = ((sigma.ceil() as usize).max(1) - 1).min(n - 1);
                SensedPoint {
                    at: BackbonePoint { section, fraction: (sigma - section as f64).clamp(0.0, 1.0) },
                    position: Vector3::zeros(),
                }
            })
            .collect();
        Ok(Run {
            q: home.actuators().to_vec(),
            command: Command::tip(TipCommand::Position(PositionTarget::new(centre))),
            obstacles: w.obstacles.clone(),
            centre,
            controller,
            out,
            k: 0,
            sensors: w.sensors,
            tip: None,
            shape,
            shape_time: 0.0,
        })
    }

    /// Makes the next tick's readings (untimed): the arm as the controller's model of the last tick had it, sagged
    /// ([`sag`]), stamped [`SENSOR_LATENCY`] before the next tick. Nothing without sensors.
    pub fn sense(&mut self) {
        if self.sensors == SensorLoad::None {
            return;
        }
        let time = self.k as f64 * DT - SENSOR_LATENCY;
        let chain = self.controller.state().chain();
        let n = chain.sections();
        let tip = wholearm_core::world::convert::to_isometry(chain.tip());
        let mut pose = tip;
        pose.translation.vector += sag(n as f64, n);
        self.tip = Some(TipReading { pose, time });
        for p in &mut self.shape {
            let sigma = p.at.section as f64 + p.at.fraction;
            p.position = chain.point(p.at).translation.vector + sag(sigma, n);
        }
        self.shape_time = time;
    }

    /// The tip target at tick k.
    fn target(&self) -> Vector3<f64> {
        let phase = std::f64::consts::TAU * self.k as f64 * DT / 8.0;
        self.centre + 0.08 * Vector3::new(phase.cos(), phase.sin(), 0.0)
    }

    /// Advances one tick; returns the output.
    pub fn tick(&mut self) -> &Output {
        self.step(None)
    }

    /// Advances one tick with the workload's obstacles read through `wrap` (e.g. [`EveryEntry`], the set without
    /// its broad phase); returns the output.
    pub fn tick_via(&mut self, wrap: impl Fn(&ObstacleSet) -> Box<dyn ObstacleSource + '_>) -> &Output {
        self.step(Some(&wrap))
    }

    fn step(&mut self, wrap: Option<&Wrap<'_>>) -> &Output {
        let target = self.target();
        let Run { controller, q, command, obstacles, out, k, tip, shape, shape_time, .. } = self;
        if let TipCommand::Position(p) = &mut command.tip {
            p.position = target;
        }
        let wrapped = wrap.map(|w| w(obstacles));
        let source: &dyn ObstacleSource = wrapped.as_deref().unwrap_or(obstacles);
        let shape = (!shape.is_empty()).then_some(ShapeReading { points: shape, time: *shape_time });
        let input = Input::new(q, DT, command, source).at(*k as f64 * DT).sensors(Sensors { tip: *tip, shape });
        controller.tick(&input, out);
        for (q, r) in q.iter_mut().zip(&out.rates) {
            *q += r * DT;
        }
        *k += 1;
        &self.out
    }

    /// The current tip target (what the paper pipeline tracks too).
    pub fn current_target(&self) -> Vector3<f64> {
        self.target()
    }
}

/// A view of a workload's obstacle set through another source ([`Run::tick_via`]).
type Wrap<'w> = dyn Fn(&ObstacleSet) -> Box<dyn ObstacleSource + '_> + 'w;

/// The paper's pipeline at a state: forward actuation, the tip's linear-velocity Jacobian in actuator coordinates
/// (3 × m) and its pseudo-inverse by SVD, u = J⁺ K (p* − p), no limits and no obstacles. Returns the rates.
pub struct PaperPipeline {
    state: ArmState,
    jacobian: Matrix6xX<f64>,
}

impl PaperPipeline {
    /// Buffers for `robot`.
    pub fn new(robot: &Robot) -> Result<Self, wholearm_core::actuation::ActuationError> {
        Ok(PaperPipeline { state: ArmState::new(robot)?, jacobian: Matrix6xX::zeros(robot.actuator_count()) })
    }

    /// One evaluation; `None` if the state is not physical or the SVD fails.
    pub fn rates(&mut self, robot: &Robot, q: &[f64], target: &Vector3<f64>) -> Option<DVector<f64>> {
        self.state.set_actuators(robot, q).ok()?;
        let n = robot.section_count();
        let tip = self.state.point_jacobian(BackbonePoint::tip(n), &mut self.jacobian);
        let j = DMatrix::from_fn(3, q.len(), |r, c| self.jacobian[(r, c)]);
        let v = DVector::from_column_slice((4.0 * (target - tip.translation.vector)).as_slice());
        let pinv = j.svd(true, true).pseudo_inverse(1e-9).ok()?;
        Some(pinv * v)
    }
}

/// Solves the QP of `p` with the dense Goldfarb–Idnani active-set method (the `quadprog` crate) and returns the
/// seconds it took and whether it succeeded. The box becomes 2m explicit rows, as in the Clarabel problem.
#[cfg(feature = "reference-qp")]
pub fn active_set_reference(p: &QpProblem) -> (f64, bool) {
    let m = p.g.len();
    let rows = 2 * m + p.rows;
    let start = Instant::now();
    let mut q = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            q[i * m + j] = p.h[(i, j)];
        }
    }
    let mut a = vec![0.0; rows * m];
    let mut b = vec![0.0; rows];
    for i in 0..m {
        a[i * m + i] = 1.0;
        b[i] = p.upper[i];
        a[(m + i) * m + i] = -1.0;
        b[m + i] = -p.lower[i];
    }
    for r in 0..p.rows {
        for j in 0..m {
            a[(2 * m + r) * m + j] = p.a[(r, j)];
        }
        b[2 * m + r] = p.b[r];
    }
    let ok = quadprog::solve_qp(&mut q, p.g, &a, &b, 0, false).is_ok();
    (start.elapsed().as_secs_f64(), ok)
}

/// Without the `reference-qp` feature there is no active-set reference.
#[cfg(not(feature = "reference-qp"))]
pub fn active_set_reference(_p: &QpProblem) -> (f64, bool) {
    (f64::NAN, false)
}

/// True if this build includes the active-set reference.
pub const HAS_ACTIVE_SET_REFERENCE: bool = cfg!(feature = "reference-qp");

/// Times `f` once, in seconds.
pub fn time<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let start = Instant::now();
    let r = f();
    (r, start.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workloads_have_their_rows_and_obstacles_near() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots");
        let w = workloads(&dir).unwrap();
        assert_eq!(w.len(), 11);
        let octarm8 = w.iter().find(|w| w.name == "octarm/8").unwrap();
        let mut run = Run::new(octarm8, ControllerConfig::default()).unwrap();
        let out = run.tick();
        assert_eq!(out.diagnostics.near_pairs, 8, "{:?}", out.diagnostics);
        assert!(out.diagnostics.row_capacity >= 8);
        let mut paper = PaperPipeline::new(&octarm8.robot).unwrap();
        let target = run.current_target();
        assert!(paper.rates(&octarm8.robot, &run.q.clone(), &target).is_some());
    }

    /// The sensor workloads are `octarm/8` with a new reading of each sensor every tick: the controller takes
    /// every one (its age is the latency, never a fault), and its estimate finds the arm's sag.
    #[test]
    fn sensor_workloads_feed_a_new_reading_every_tick() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots");
        let w = workloads(&dir).unwrap();
        for (name, shape) in [("octarm/8+tracker", false), ("octarm/8+tracker+shape16", true)] {
            let w = w.iter().find(|w| w.name == name).unwrap();
            let mut run = Run::new(w, ControllerConfig::default()).unwrap();
            assert_eq!(run.shape.len(), if shape { 16 } else { 0 });
            for k in 0..200 {
                run.sense();
                let d = run.tick().diagnostics;
                assert!(d.faults.is_empty(), "{name} tick {k}: {}", d.faults);
                if k > 0 {
                    assert!((d.sensing.tip_age - SENSOR_LATENCY).abs() < 1e-9, "{name} tick {k}: {:?}", d.sensing);
                    assert_eq!(d.sensing.shape_age.is_finite(), shape, "{name}");
                }
            }
            let d = &run.tick().diagnostics;
            assert!((d.sensing.tip_offset.norm() - 0.02).abs() < 1e-3, "{name}: {:?}", d.sensing);
            assert_eq!(d.sensing.shape_offset > 0.015, shape, "{name}: {:?}", d.sensing);
        }
    }
}
