//! The controller: built once, then one [`Controller::tick`] per control period.

use std::time::Instant;

use nalgebra::DMatrix;

use super::collision::Collisions;
use super::command::Command;
use super::config::{ControllerConfig, FallbackPolicy};
use super::fallback::{Fallback, make_safe};
use super::limits::{project, rate_box, shape_rows};
use super::monitor::{FaultSet, Monitor};
use super::objective::{Objective, TaskErrors};
use super::qp::{QpOutcome, QpProblem, QpSolver};
use crate::actuation::ActuationError;
use crate::robot::{ArmState, Robot};
use crate::world::ObstacleSet;

/// Why a controller could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// A configuration value is out of range.
    #[error("controller config: {0}")]
    Config(String),
    /// The robot has more actuators than the controller's fixed buffers hold.
    #[error("robot has {0} actuators; at most {max} are supported", max = super::MAX_ACTUATORS)]
    TooManyActuators(usize),
    /// The robot's home state is not a valid state.
    #[error("robot home state: {0}")]
    Home(#[from] ActuationError),
    /// The QP solver could not be set up.
    #[error("QP setup: {0}")]
    Solver(String),
}

/// One tick's input: the measured state, the command, the obstacles and the period.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// Measured actuator values (m or Pa), one per actuator, section-major.
    pub actuators: &'a [f64],
    /// Time until the next tick, s: the period the rates are planned for (pass an upper bound if it varies).
    pub dt: f64,
    /// Time since the previous tick's measurement by the caller's clock, s; 0 if unknown (the previous dt is then
    /// assumed). It lets the monitor see late and dropped ticks ([`super::monitor`]).
    pub elapsed: f64,
    /// What to do.
    pub command: &'a Command,
    /// What to avoid.
    pub obstacles: &'a ObstacleSet,
}

impl<'a> Input<'a> {
    /// An input with `elapsed` unknown.
    pub fn new(actuators: &'a [f64], dt: f64, command: &'a Command, obstacles: &'a ObstacleSet) -> Self {
        Input { actuators, dt, elapsed: 0.0, command, obstacles }
    }

    /// Sets the time since the previous tick.
    pub fn elapsed(mut self, elapsed: f64) -> Self {
        self.elapsed = elapsed;
        self
    }
}

/// Why the measured input was rejected (the output then holds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputFault {
    /// The number of actuator values differs from the robot's.
    WrongCount,
    /// A measured actuator value is NaN or infinite.
    NonFiniteMeasurement {
        /// Actuator index.
        index: usize,
    },
    /// dt is not between [`MIN_PERIOD`] and the monitor's `max_period`, or elapsed is negative or not finite.
    BadPeriod,
    /// The measured values match no physical shape (e.g. κd ≥ 1).
    NoPhysicalShape,
    /// The command has a non-finite number, a negative gain or weight, or names what the robot lacks.
    BadCommand,
}

impl InputFault {
    /// Short name for logs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            InputFault::WrongCount => "wrong_count",
            InputFault::NonFiniteMeasurement { .. } => "non_finite_measurement",
            InputFault::BadPeriod => "bad_period",
            InputFault::NoPhysicalShape => "no_physical_shape",
            InputFault::BadCommand => "bad_command",
        }
    }
}

/// Why the QP's answer was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FallbackReason {
    /// The constraints cannot all hold (typically a start deep inside a limit or an obstacle).
    Infeasible,
    /// Clarabel's iteration cap.
    IterationLimit,
    /// Clarabel's time limit: the QP missed its deadline.
    TimeLimit,
    /// Numerical failure or lack of progress.
    SolverFailed,
    /// The solution contained NaN or infinity.
    NonFiniteSolution,
}

/// How a tick ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Status {
    /// Solved; no limit or collision constraint is binding.
    #[default]
    Ok,
    /// Solved; some travel, rate, shape or collision constraints are binding (counts in the diagnostics).
    LimitsActive,
    /// The QP's answer was not used; the fallback policy's rates were sent.
    Fallback(FallbackReason),
    /// The input was rejected; the output holds (zero rates, or the smallest return inside violated travel).
    InvalidInput(InputFault),
}

impl Status {
    /// Short name for logs and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::LimitsActive => "limits_active",
            Status::Fallback(FallbackReason::Infeasible) => "fallback_infeasible",
            Status::Fallback(FallbackReason::IterationLimit) => "fallback_iteration_limit",
            Status::Fallback(FallbackReason::TimeLimit) => "fallback_time_limit",
            Status::Fallback(FallbackReason::SolverFailed) => "fallback_solver_failed",
            Status::Fallback(FallbackReason::NonFiniteSolution) => "fallback_non_finite",
            Status::InvalidInput(_) => "invalid_input",
        }
    }
}

/// Which constraints bind at the answer sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActiveConstraints {
    /// Actuators at a travel bound (or its attenuation).
    pub travel: u32,
    /// Actuators at their rate limit.
    pub rate: u32,
    /// Binding shape-limit rows.
    pub shape: u32,
    /// Binding collision rows.
    pub collision: u32,
}

impl ActiveConstraints {
    /// True if none binds.
    pub fn none(&self) -> bool {
        self.travel + self.rate + self.shape + self.collision == 0
    }
}

/// Telemetry of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Task errors at the measured state.
    pub errors: TaskErrors,
    /// Smallest singular value of the weighted tip-task Jacobian (∞ without a tip task).
    pub sigma_min: f64,
    /// Damping λ² applied.
    pub damping: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Time spent in the QP stage (loading and solving), s.
    pub solve_time: f64,
    /// Time of the whole tick, s.
    pub tick_time: f64,
    /// True if the tick took longer than the configured deadline.
    pub deadline_exceeded: bool,
    /// Smallest signed clearance between the arm's capsules and any obstacle, m (∞ if none is within the influence
    /// distance).
    pub min_clearance: f64,
    /// Capsule–obstacle pairs within the influence distance.
    pub near_pairs: u32,
    /// Collision rows given to the QP.
    pub collision_rows: u32,
    /// Row capacity of the solver used.
    pub row_capacity: u32,
    /// Exact proximity queries run.
    pub proximity_queries: u32,
    /// True if rows demanding a return from a violated limit or from inside d_safe made the QP infeasible and
    /// were relaxed to "get no worse" for this tick.
    pub relaxed: bool,
    /// Binding constraints.
    pub active: ActiveConstraints,
    /// Faults the monitor saw this tick ([`super::monitor`]).
    pub faults: FaultSet,
    /// Actuators held because they stalled, one bit per index.
    pub stalled: u32,
    /// The period the travel, shape and collision bounds were computed for, s (≥ dt after late ticks).
    pub planning_period: f64,
}

/// One tick's output, allocated once by [`Controller::output`] and refilled by every tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// Commanded actuator rates (m/s or Pa/s), within the rate limits, such that q + dt·rate stays inside the
    /// travel limits (or moves back toward them). Never NaN.
    pub rates: Vec<f64>,
    /// How the tick ended.
    pub status: Status,
    /// Telemetry.
    pub diagnostics: Diagnostics,
}

/// The per-tick QP controller for one robot.
pub struct Controller {
    robot: Robot,
    config: ControllerConfig,
    state: ArmState,
    radii: Vec<f64>,
    scale: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    x: Vec<f64>,
    objective: Objective,
    dense_a: DMatrix<f64>,
    dense_b: Vec<f64>,
    solvers: Vec<QpSolver>,
    collisions: Collisions,
    fallback: Fallback,
    monitor: Monitor,
    forced_rows: Option<usize>,
    last_rows: usize,
    last_solver_rows: usize,
}

/// Shortest dt accepted, s (1 MHz): below it the bounds that divide by dt lose their meaning.
pub const MIN_PERIOD: f64 = 1e-6;

/// Slack below which a row counts as binding, in normalised units.
const ACTIVE_TOLERANCE: f64 = 1e-5;

impl Controller {
    /// Builds the controller: validates the configuration, allocates every buffer and sets up one Clarabel solver
    /// per entry of the collision row ladder.
    pub fn new(robot: Robot, config: ControllerConfig) -> Result<Self, ControllerError> {
        config.validate().map_err(ControllerError::Config)?;
        let m = robot.actuator_count();
        if m > super::MAX_ACTUATORS {
            return Err(ControllerError::TooManyActuators(m));
        }
        let n = robot.section_count();
        let state = ArmState::new(&robot)?;
        let max_rows = *config.collision.row_ladder.last().unwrap_or(&0);
        if max_rows < 3 * n {
            return Err(ControllerError::Config(format!(
                "collision.row_ladder tops out at {max_rows} rows; this {n}-section robot needs at least {} for its \
                 shape limits",
                3 * n
            )));
        }
        let solvers = config
            .collision
            .row_ladder
            .iter()
            .map(|&k| QpSolver::new(m, k, &config.solver))
            .collect::<Result<Vec<_>, _>>()
            .map_err(ControllerError::Solver)?;
        Ok(Controller {
            radii: robot.body_radii(),
            scale: robot.limits.max_rate.clone(),
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            x: vec![0.0; m],
            objective: Objective::new(m),
            dense_a: DMatrix::zeros(max_rows, m),
            dense_b: vec![0.0; max_rows],
            forced_rows: None,
            last_rows: 0,
            last_solver_rows: 0,
            solvers,
            collisions: Collisions::new(n, &config.collision, max_rows),
            fallback: Fallback::new(m),
            monitor: Monitor::new(m),
            state,
            robot,
            config,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The arm state evaluated at the last valid measurement.
    pub fn state(&self) -> &ArmState {
        &self.state
    }

    /// Forgets the fault monitor's history: held actuators are released and the next tick makes no prediction
    /// (after the robot was repositioned by other means, or a fault was cleared).
    pub fn reset_faults(&mut self) {
        self.monitor.reset();
    }

    /// The collision stage of the last tick (capsules and the pairs given rows).
    pub fn collisions(&self) -> &Collisions {
        &self.collisions
    }

    /// Makes every tick use the smallest solver with at least `rows` inequality rows, padding with unused rows and
    /// dropping the farthest collision pairs beyond it: for measuring what a given problem size costs. `None` (the
    /// default) picks the smallest solver that holds every row that can bind.
    pub fn force_rows(&mut self, rows: Option<usize>) {
        self.forced_rows = rows;
    }

    /// The QP of the last tick that reached the solver.
    pub fn last_problem(&self) -> QpProblem<'_> {
        QpProblem {
            h: &self.objective.h,
            g: &self.objective.g,
            lower: &self.lower,
            upper: &self.upper,
            a: &self.dense_a,
            b: &self.dense_b,
            rows: self.last_rows,
            solver_rows: self.last_solver_rows,
        }
    }

    /// An output buffer sized for this robot.
    pub fn output(&self) -> Output {
        Output {
            rates: vec![0.0; self.robot.actuator_count()],
            status: Status::Ok,
            diagnostics: Diagnostics::default(),
        }
    }

    fn check(&self, input: &Input) -> Result<(), InputFault> {
        let m = self.robot.actuator_count();
        if input.actuators.len() != m {
            return Err(InputFault::WrongCount);
        }
        if let Some(index) = input.actuators.iter().position(|v| !v.is_finite()) {
            return Err(InputFault::NonFiniteMeasurement { index });
        }
        let max = self.config.monitor.max_period;
        if !(input.dt.is_finite() && input.dt >= MIN_PERIOD && input.dt <= max && input.elapsed.is_finite())
            || input.elapsed < 0.0
        {
            return Err(InputFault::BadPeriod);
        }
        input.command.check(self.robot.section_count(), m).map_err(|_| InputFault::BadCommand)
    }

    /// Rejects the input: the output holds, moving back only if measured values lie outside their travel.
    fn reject(&mut self, input: &Input, fault: InputFault, out: &mut Output) {
        out.rates.fill(0.0);
        let m = self.robot.actuator_count();
        let finite = fault != InputFault::WrongCount && input.actuators.iter().all(|v| v.is_finite());
        if finite {
            // A bad dt still gets a return inside violated travel, planned for the longest accepted period.
            let dt = self.config.monitor.hold_period(input.dt);
            rate_box(&self.robot, input.actuators, dt, &self.config.limits, &mut self.lower, &mut self.upper);
            for i in 0..m {
                out.rates[i] = 0.0_f64.clamp(self.lower[i], self.upper[i]) * self.scale[i];
            }
            if self.robot.limits.outside_travel(input.actuators) {
                out.diagnostics.faults.insert(FaultSet::OUTSIDE_TRAVEL);
            }
        }
        // The next accepted tick cannot be predicted from this one.
        self.monitor.forget();
        out.status = Status::InvalidInput(fault);
    }

    /// Runs one control tick: evaluates the kinematics at the measured state, builds and solves the QP, and writes
    /// safe rates into `out`. Allocates nothing.
    pub fn tick(&mut self, input: &Input, out: &mut Output) -> Status {
        let start = Instant::now();
        out.diagnostics = Diagnostics { sigma_min: f64::INFINITY, min_clearance: f64::INFINITY, ..Default::default() };
        if out.rates.len() != self.robot.actuator_count() {
            // A foreign output buffer: nothing can be written safely without resizing it.
            out.rates.iter_mut().for_each(|r| *r = 0.0);
            out.status = Status::InvalidInput(InputFault::WrongCount);
            return out.status;
        }
        if let Err(fault) = self.check(input) {
            self.reject(input, fault, out);
            return self.finish(start, out);
        }
        if self.state.set_actuators(&self.robot, input.actuators).is_err() {
            self.reject(input, InputFault::NoPhysicalShape, out);
            return self.finish(start, out);
        }
        let m = self.robot.actuator_count();
        let cfg = &self.config;
        // Bounds are planned for the longest recent period (dt, or more after late ticks).
        let dt = self.monitor.observe(&self.robot, input.actuators, input.dt, input.elapsed, &cfg.monitor);
        rate_box(&self.robot, input.actuators, dt, &cfg.limits, &mut self.lower, &mut self.upper);
        self.monitor.hold_stalled(&mut self.lower, &mut self.upper);
        let errors = self.objective.build(&mut self.state, input.command, &self.scale);
        let (sigma, lambda2) = self.objective.damp(&cfg.damping);

        let shape_used = shape_rows(
            &self.robot,
            self.state.shapes(),
            self.state.shape_jacobian(),
            &self.scale,
            dt,
            &cfg.limits,
            &mut self.dense_a,
            &mut self.dense_b,
        );
        self.collisions.gather(&self.state, &self.radii, input.obstacles, &cfg.collision);
        self.monitor.clearance(
            self.collisions.min_clearance,
            cfg.collision.safe_distance,
            self.collisions.max_approach,
        );
        let fits = |rows: usize| self.solvers.iter().position(|s| s.dense_rows() >= rows);
        let forced = self.forced_rows.map(|k| fits(k.max(shape_used)).unwrap_or(self.solvers.len() - 1));
        let capacity = forced.map_or(self.dense_b.len(), |i| self.solvers[i].dense_rows());
        let rows = self.collisions.rows(
            &mut self.state,
            &self.scale,
            dt,
            &cfg.collision,
            &mut self.dense_a,
            &mut self.dense_b,
            shape_used,
            capacity - shape_used,
        );
        let used = shape_used + rows;

        // Scale the objective to unit diagonal magnitude: the solution is unchanged, the solver's tolerances are
        // then relative to a well-scaled problem.
        let h_scale = 1.0 / (0..m).map(|i| self.objective.h[(i, i)]).fold(f64::MIN_POSITIVE, f64::max);
        self.objective.h.scale_mut(h_scale);
        self.objective.g.iter_mut().for_each(|v| *v *= h_scale);

        let solver_index = forced.or_else(|| fits(used)).unwrap_or(self.solvers.len() - 1);
        let solve_start = Instant::now();
        // The solvers leave `self` for the solve (a move, not a copy) so that the problem can borrow the rest of it.
        let mut solvers = std::mem::take(&mut self.solvers);
        let solver = &mut solvers[solver_index];
        self.last_rows = used;
        self.last_solver_rows = solver.dense_rows();
        let mut outcome = solver.solve(&self.last_problem());
        let mut iterations = solver.iterations();
        // Rows that demand a return (negative bound: a start outside a shape limit, or closer than d_safe) can
        // conflict with each other or with the box. Then ask only that they get no worse, and solve once more.
        let mut relaxed = false;
        if outcome == QpOutcome::Infeasible && self.dense_b[..used].iter().any(|&b| b < 0.0) {
            self.dense_b[..used].iter_mut().for_each(|b| *b = b.max(0.0));
            relaxed = true;
            outcome = solver.solve(&self.last_problem());
            iterations += solver.iterations();
        }
        let solve_time = solve_start.elapsed().as_secs_f64();

        let mut fallback = match outcome {
            QpOutcome::Solved => None,
            QpOutcome::Infeasible => Some(FallbackReason::Infeasible),
            QpOutcome::IterationLimit => Some(FallbackReason::IterationLimit),
            QpOutcome::TimeLimit => Some(FallbackReason::TimeLimit),
            QpOutcome::Failed => Some(FallbackReason::SolverFailed),
        };
        if fallback.is_none() {
            self.x.copy_from_slice(solver.x());
            if !self.x.iter().all(|v| v.is_finite()) {
                fallback = Some(FallbackReason::NonFiniteSolution);
            }
        }
        let mut active = ActiveConstraints::default();
        if fallback.is_none() {
            let slack = &solver.slack()[2 * m..];
            active.shape = slack[..shape_used].iter().filter(|&&s| s < ACTIVE_TOLERANCE).count() as u32;
            active.collision = slack[shape_used..used].iter().filter(|&&s| s < ACTIVE_TOLERANCE).count() as u32;
        }
        self.solvers = solvers;
        if let Some(_reason) = fallback {
            match cfg.fallback {
                FallbackPolicy::Hold => self.x.fill(0.0),
                FallbackPolicy::DampedLeastSquares => {
                    if !self.fallback.least_squares(&self.objective.h, &self.objective.g, &mut self.x) {
                        self.x.fill(0.0);
                    }
                }
            }
            make_safe(&mut self.x, &self.lower, &self.upper, &self.dense_a, &self.dense_b, used);
        }
        // The guarantee that does not depend on the solver: the box (rate and travel limits).
        project(&mut self.x, &self.lower, &self.upper);
        for i in 0..m {
            let at_bound = |b: f64| (self.x[i] - b).abs() < ACTIVE_TOLERANCE;
            if at_bound(self.upper[i]) || at_bound(self.lower[i]) {
                if (self.x[i].abs() - 1.0).abs() < ACTIVE_TOLERANCE {
                    active.rate += 1;
                } else {
                    active.travel += 1;
                }
            }
            out.rates[i] = self.x[i] * self.scale[i];
        }
        if !out.rates.iter().all(|v| v.is_finite()) {
            // Unreachable with finite bounds, kept as the last line of defence.
            out.rates.fill(0.0);
            fallback = Some(FallbackReason::NonFiniteSolution);
        }
        out.status = match fallback {
            Some(reason) => Status::Fallback(reason),
            None if active.none() => Status::Ok,
            None => Status::LimitsActive,
        };
        let c = &self.collisions;
        out.diagnostics = Diagnostics {
            errors,
            sigma_min: sigma,
            damping: lambda2,
            iterations,
            solve_time,
            tick_time: 0.0,
            deadline_exceeded: false,
            min_clearance: c.min_clearance,
            near_pairs: c.near as u32,
            collision_rows: rows as u32,
            row_capacity: self.last_solver_rows as u32,
            proximity_queries: c.queries as u32,
            relaxed,
            active,
            faults: self.monitor.faults,
            stalled: self.monitor.stalled,
            planning_period: dt,
        };
        self.monitor.record(input.actuators, &out.rates, input.dt);
        self.finish(start, out)
    }

    fn finish(&self, start: Instant, out: &mut Output) -> Status {
        let t = start.elapsed().as_secs_f64();
        out.diagnostics.tick_time = t;
        out.diagnostics.deadline_exceeded = t > self.config.deadline;
        out.status
    }
}
