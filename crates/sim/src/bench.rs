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
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::obstacle::at;
use wholearm_core::world::{Obstacle, ObstacleSet, ObstacleShape};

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
pub struct Workload {
    /// Short name, e.g. `octarm/8`.
    pub name: String,
    /// The robot.
    pub robot: Robot,
    /// Obstacles (walls either side of the base section, or none).
    pub obstacles: ObstacleSet,
    /// Inequality rows the QP is given (the solver of at least this many rows is used).
    pub rows: usize,
    /// The sensor readings of every tick.
    pub sensors: SensorLoad,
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
                    rows,
                    sensors,
                });
            }
        }
    }
    Ok(out)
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
        controller.force_rows(Some(w.rows));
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
        let target = self.target();
        if let TipCommand::Position(p) = &mut self.command.tip {
            p.position = target;
        }
        let shape = (!self.shape.is_empty()).then_some(ShapeReading { points: &self.shape, time: self.shape_time });
        let input = Input::new(&self.q, DT, &self.command, &self.obstacles)
            .at(self.k as f64 * DT)
            .sensors(Sensors { tip: self.tip, shape });
        self.controller.tick(&input, &mut self.out);
        for (q, r) in self.q.iter_mut().zip(&self.out.rates) {
            *q += r * DT;
        }
        self.k += 1;
        &self.out
    }

    /// The current tip target (what the paper pipeline tracks too).
    pub fn current_target(&self) -> Vector3<f64> {
        self.target()
    }
}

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
