//! Benchmark workloads shared by `wholearm bench` (latency percentiles over many ticks) and the criterion benches:
//! each shipped robot tracking a moving tip target beside a wall, with 0, 8 or 32 inequality rows in the QP, plus
//! the two references the controller is measured against (the paper's unconstrained pseudo-inverse pipeline, and
//! the same QP handed to a dense active-set solver).

use std::path::Path;
use std::time::Instant;

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};

use wholearm_core::control::{
    Command, Controller, ControllerConfig, Input, Output, PositionTarget, QpProblem, TipCommand,
};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::obstacle::at;
use wholearm_core::world::{Obstacle, ObstacleSet, ObstacleShape};

/// Control period of every workload, s (500 Hz, the reference robots' loop).
pub const DT: f64 = 0.002;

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
}

/// The robots and row counts of the benchmark table: the shipped robots × {0, 8, 32} rows.
pub fn workloads(robots_dir: &Path) -> Result<Vec<Workload>, wholearm_core::robot::RobotFileError> {
    let mut out = Vec::new();
    for file in ["air-octor.toml", "octarm.toml", "octarm4.toml"] {
        let robot = Robot::from_file(robots_dir.join(file))?;
        for rows in [0, 8, 32] {
            let obstacles = if rows == 0 { ObstacleSet::new() } else { wall_beside(&robot) };
            out.push(Workload { name: format!("{}/{rows}", robot.name), robot: robot.clone(), obstacles, rows });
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
}

impl Run {
    /// Sets up a run of `w` with `config`.
    pub fn new(w: &Workload, config: ControllerConfig) -> Result<Self, wholearm_core::control::ControllerError> {
        let home = ArmState::new(&w.robot)?;
        let centre = home.chain().tip().translation.vector - Vector3::new(0.0, 0.0, 0.05);
        let mut controller = Controller::new(w.robot.clone(), config)?;
        controller.force_rows(Some(w.rows));
        let out = controller.output();
        Ok(Run {
            q: home.actuators().to_vec(),
            command: Command::tip(TipCommand::Position(PositionTarget::new(centre))),
            obstacles: w.obstacles.clone(),
            centre,
            controller,
            out,
            k: 0,
        })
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
        let input = Input::new(&self.q, DT, &self.command, &self.obstacles);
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
        assert_eq!(w.len(), 9);
        let octarm8 = w.iter().find(|w| w.name == "octarm/8").unwrap();
        let mut run = Run::new(octarm8, ControllerConfig::default()).unwrap();
        let out = run.tick();
        assert_eq!(out.diagnostics.near_pairs, 8, "{:?}", out.diagnostics);
        assert!(out.diagnostics.row_capacity >= 8);
        let mut paper = PaperPipeline::new(&octarm8.robot).unwrap();
        let target = run.current_target();
        assert!(paper.rates(&octarm8.robot, &run.q.clone(), &target).is_some());
    }
}
