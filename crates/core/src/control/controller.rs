//! The controller: built once, then one [`Controller::tick`] per control period.
//!
//! A tick runs these stages, each a method below: validate the input (`check`), evaluate the arm and the box at the
//! measured state (`evaluate`), assemble the objective from the task ingredients (`assemble_objective`) and the
//! dense rows from the constraint ingredients (`assemble_constraints`), solve (`solve`, relaxing once if rows that
//! demand a return conflict), make the answer safe and send it (`send`: fallback, projection), and report
//! (`report`: telemetry, and what the monitor remembers).

use std::time::Instant;

use nalgebra::{DMatrix, Matrix6xX};

use super::collision::Collisions;
use super::command::Command;
use super::config::{ControllerConfig, FallbackPolicy};
use super::fallback::{Fallback, make_safe};
use super::ingredient::{Clearance, Constraint, ConstraintKind, RowCapacity, Rows, TickContext};
use super::limits::ShapeLimits;
use super::limits::{project, rate_box};
use super::monitor::{FaultSet, Monitor};
use super::objective::{Objective, TaskErrors};
use super::qp::{QpOutcome, QpProblem, QpSolver};
use super::sensing::{Estimator, SensingReport, Sensors};
use super::task::{Dims, TASKS, Task};
use crate::actuation::ActuationError;
use crate::robot::{ArmState, Robot};
use crate::world::ObstacleSource;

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
    /// What to avoid: an [`crate::world::ObstacleSet`], or any other [`ObstacleSource`] (a broad phase, a point
    /// cloud).
    pub obstacles: &'a dyn ObstacleSource,
    /// When the actuator values were measured, s, by the caller's clock (monotonic; the readings of `sensors` are
    /// stamped on it). Default 0: without sensors it is not used.
    pub time: f64,
    /// The latest reading of each sensor in the loop, if any ([`super::sensing`]).
    pub sensors: Sensors<'a>,
}

impl<'a> Input<'a> {
    /// An input with `elapsed` unknown.
    pub fn new(actuators: &'a [f64], dt: f64, command: &'a Command, obstacles: &'a dyn ObstacleSource) -> Self {
        Input { actuators, dt, elapsed: 0.0, command, obstacles, time: 0.0, sensors: Sensors::NONE }
    }

    /// Sets the time of the measurement, by the clock the sensor readings are stamped on.
    pub fn at(mut self, time: f64) -> Self {
        self.time = time;
        self
    }

    /// Sets the sensor readings.
    pub fn sensors(mut self, sensors: Sensors<'a>) -> Self {
        self.sensors = sensors;
        self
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
    /// Largest contact force the model predicts on an obstacle the arm may touch, N (0 if none is touched).
    pub contact_force: f64,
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
    /// What the sensors told this tick: the model's error and the readings' ages.
    pub sensing: SensingReport,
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
    scale: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    x: Vec<f64>,
    /// The task ingredients, in accumulation order.
    tasks: &'static [&'static dyn Task],
    objective: Objective,
    /// Point-Jacobian scratch of the tasks.
    jacobian: Matrix6xX<f64>,
    /// The constraint ingredients, and the dense rows each wrote last tick.
    constraints: Vec<Box<dyn Constraint>>,
    spans: Vec<RowSpan>,
    dense_a: DMatrix<f64>,
    dense_b: Vec<f64>,
    solvers: Vec<QpSolver>,
    fallback: Fallback,
    monitor: Monitor,
    estimator: Estimator,
    forced_rows: Option<usize>,
    last_rows: usize,
    last_solver_rows: usize,
}

/// The dense rows one constraint wrote: `first .. first + len`.
#[derive(Clone, Copy, Debug, Default)]
struct RowSpan {
    first: usize,
    len: usize,
}

/// What the objective stage found.
struct Assembled {
    /// Task errors at the measured state.
    errors: TaskErrors,
    /// σ_min of the weighted tip rows (∞ without a tip task).
    sigma_min: f64,
    /// λ² applied.
    damping: f64,
}

/// The dense block of one tick, as the constraint stage laid it out.
struct Layout {
    /// The planning period the rows were computed for, s.
    dt: f64,
    /// Rows in use.
    used: usize,
    /// Rows of collision-kind constraints.
    collision_rows: usize,
    /// The solver picked.
    solver: usize,
    /// What the obstacle constraints found.
    clearance: Clearance,
}

/// How the solve stage ended.
struct Solved {
    /// Why the answer is not used, if it is not.
    fallback: Option<FallbackReason>,
    iterations: u32,
    relaxed: bool,
    solve_time: f64,
    /// Binding constraints (shape and collision rows here, travel and rate after the projection).
    active: ActiveConstraints,
}

/// The constraint ingredients of a controller for `robot`, each with its buffers allocated, in the order of their
/// rows (kept ones are then moved first): the constraint registry. `max_rows` is the largest solver's row count
/// (the top of the collision row ladder).
fn constraints(robot: &Robot, config: &ControllerConfig, max_rows: usize) -> Vec<Box<dyn Constraint>> {
    vec![Box::new(ShapeLimits::new(robot)), Box::new(Collisions::new(robot, &config.collision, max_rows))]
}

/// Shortest dt accepted, s (1 MHz): below it the bounds that divide by dt lose their meaning.
pub const MIN_PERIOD: f64 = 1e-6;

/// Slack below which a row counts as binding, in normalised units.
const ACTIVE_TOLERANCE: f64 = 1e-5;

/// The tick context of the ingredients, borrowing the controller's fields one by one (so that the objective and
/// the constraint buffers stay free to borrow beside it).
macro_rules! tick_context {
    ($c:ident, $input:expr, $dt:expr) => {
        TickContext {
            robot: &$c.robot,
            config: &$c.config,
            state: &mut $c.state,
            scale: &$c.scale,
            dt: $dt,
            obstacles: $input.obstacles,
            jacobian: &mut $c.jacobian,
            estimate: $c.estimator.estimate(),
        }
    };
}

impl Controller {
    /// Builds the controller: validates the configuration, builds the ingredients (each constraint declaring its
    /// row capacity), allocates every buffer and sets up one Clarabel solver per entry of the collision row ladder.
    pub fn new(robot: Robot, config: ControllerConfig) -> Result<Self, ControllerError> {
        config.validate().map_err(ControllerError::Config)?;
        let m = robot.actuator_count();
        if m > super::MAX_ACTUATORS {
            return Err(ControllerError::TooManyActuators(m));
        }
        let n = robot.section_count();
        let state = ArmState::new(&robot)?;
        let max_rows = *config.collision.row_ladder.last().unwrap_or(&0);
        let constraints = constraints(&robot, &config, max_rows);
        let kept: usize = constraints
            .iter()
            .map(|c| match c.capacity() {
                RowCapacity::Kept(k) => k,
                RowCapacity::Budgeted(_) => 0,
            })
            .sum();
        if max_rows < kept {
            return Err(ControllerError::Config(format!(
                "collision.row_ladder tops out at {max_rows} rows; this {n}-section robot needs at least {kept} for \
                 its shape limits"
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
            scale: robot.limits.max_rate.clone(),
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            x: vec![0.0; m],
            tasks: TASKS,
            objective: Objective::new(m),
            jacobian: Matrix6xX::zeros(m),
            spans: vec![RowSpan::default(); constraints.len()],
            constraints,
            dense_a: DMatrix::zeros(max_rows, m),
            dense_b: vec![0.0; max_rows],
            forced_rows: None,
            last_rows: 0,
            last_solver_rows: 0,
            solvers,
            fallback: Fallback::new(m),
            monitor: Monitor::new(m),
            estimator: Estimator::new(&robot),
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

    /// Forgets every sensor reading and the actuator history the estimate is built on (a sensor replaced or
    /// re-registered, the arm moved by other means).
    pub fn reset_sensors(&mut self) {
        self.estimator.reset();
    }

    /// The estimate of the arm the last tick used (the model, corrected by the sensors).
    pub fn estimate(&self) -> &super::sensing::Estimate {
        self.estimator.estimate()
    }

    /// The task ingredients, in the order they add to the objective.
    pub fn tasks(&self) -> &[&'static dyn Task] {
        self.tasks
    }

    /// The constraint ingredients, in the order of their rows.
    pub fn constraints(&self) -> impl Iterator<Item = &dyn Constraint> {
        self.constraints.iter().map(|c| c.as_ref())
    }

    /// The constraint ingredient of type `T`, if one is registered.
    pub fn constraint<T: Constraint>(&self) -> Option<&T> {
        self.constraints.iter().find_map(|c| (c.as_ref() as &dyn std::any::Any).downcast_ref::<T>())
    }

    /// The collision stage of the last tick (capsules and the pairs given rows).
    pub fn collisions(&self) -> &Collisions {
        self.constraint::<Collisions>().expect("the collision constraint is registered")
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

    /// Validate: the measurement, the period, and each task's part of the command.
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
            || !input.time.is_finite()
        {
            return Err(InputFault::BadPeriod);
        }
        let dims = Dims { sections: self.robot.section_count(), actuators: m };
        self.tasks.iter().try_for_each(|t| t.check(input.command, dims)).map_err(|_| InputFault::BadCommand)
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
        let Some(dt) = self.evaluate(input) else {
            self.reject(input, InputFault::NoPhysicalShape, out);
            return self.finish(start, out);
        };
        let objective = self.assemble_objective(input, dt);
        let layout = self.assemble_constraints(input, dt);
        let mut solved = self.solve(&layout);
        out.status = self.send(&layout, &mut solved, out);
        self.report(input, &objective, &layout, &solved, out);
        self.finish(start, out)
    }

    /// Evaluate: the arm at the measured state, the planning period (the monitor stretches it after late ticks)
    /// and the box of rate and travel limits (stalled actuators held). `None` if the measurement matches no
    /// physical shape.
    fn evaluate(&mut self, input: &Input) -> Option<f64> {
        self.state.set_actuators(&self.robot, input.actuators).ok()?;
        let cfg = &self.config;
        // Bounds are planned for the longest recent period (dt, or more after late ticks).
        let dt = self.monitor.observe(&self.robot, input.actuators, input.dt, input.elapsed, &cfg.monitor);
        rate_box(&self.robot, input.actuators, dt, &cfg.limits, &mut self.lower, &mut self.upper);
        self.monitor.hold_stalled(&mut self.lower, &mut self.upper);
        let chain = self.state.chain();
        let sensed =
            self.estimator.update(&self.robot, chain, input.actuators, input.time, &input.sensors, &cfg.sensing);
        self.monitor.faults.insert(sensed);
        Some(dt)
    }

    /// Assemble the objective: every task adds its rows, then the damping (from the tip rows), the regularisation
    /// and the scaling to a unit diagonal.
    fn assemble_objective(&mut self, input: &Input, dt: f64) -> Assembled {
        let mut ctx = tick_context!(self, input, dt);
        self.objective.clear();
        let mut errors = TaskErrors::default();
        for task in self.tasks {
            task.add(&mut ctx, input.command, &mut self.objective, &mut errors);
        }
        if ctx.estimate.holding() {
            // A sensor the tasks rely on is silent: they ask for nothing (errors still reported), the arm holds.
            self.objective.clear();
        }
        let (sigma_min, damping) = self.objective.damp(&self.config.damping);
        self.objective.normalise();
        Assembled { errors, sigma_min, damping }
    }

    /// Assemble the constraints: every constraint prepares (the collision stage finds its near pairs; the monitor
    /// sees the clearance), the kept ones write their rows, the solver is picked from the ladder, and the budgeted
    /// ones fill what it has left.
    fn assemble_constraints(&mut self, input: &Input, dt: f64) -> Layout {
        let mut ctx = tick_context!(self, input, dt);
        let mut clearance = Clearance::NONE;
        for c in &mut self.constraints {
            c.prepare(&mut ctx);
            if let Some(found) = c.clearance() {
                clearance = clearance.merge(found);
            }
        }
        let safe_distance = ctx.config.collision.safe_distance;
        self.monitor.clearance(clearance.min_clearance, safe_distance, clearance.max_approach);
        let max_rows = self.dense_b.len();
        let mut used = 0;
        let mut collision_rows = 0;
        let mut write = |c: &mut Box<dyn Constraint>, span: &mut RowSpan, budget: usize, used: &mut usize| {
            let mut rows = Rows::new(&mut self.dense_a, &mut self.dense_b, *used, budget);
            c.write(&mut ctx, &mut rows);
            *span = RowSpan { first: *used, len: rows.len() };
            *used += rows.len();
            if c.kind() == ConstraintKind::Collision {
                collision_rows += rows.len();
            }
        };
        for (c, span) in self.constraints.iter_mut().zip(&mut self.spans) {
            if let RowCapacity::Kept(k) = c.capacity() {
                write(c, span, k, &mut used);
            }
        }
        let solvers = &self.solvers;
        let fits = |rows: usize| solvers.iter().position(|s| s.dense_rows() >= rows);
        let forced = self.forced_rows.map(|k| fits(k.max(used)).unwrap_or(solvers.len() - 1));
        let capacity = forced.map_or(max_rows, |i| solvers[i].dense_rows());
        for (c, span) in self.constraints.iter_mut().zip(&mut self.spans) {
            if let RowCapacity::Budgeted(k) = c.capacity() {
                let budget = k.min(capacity.saturating_sub(used));
                write(c, span, budget, &mut used);
            }
        }
        let solver = forced.or_else(|| fits(used)).unwrap_or(solvers.len() - 1);
        Layout { dt, used, collision_rows, solver, clearance }
    }

    /// Solve: load the problem into the solver picked and solve it; if rows demanding a return made it infeasible,
    /// relax them to "get no worse" and solve once more.
    fn solve(&mut self, layout: &Layout) -> Solved {
        let (m, used) = (self.robot.actuator_count(), layout.used);
        let solve_start = Instant::now();
        // The solvers leave `self` for the solve (a move, not a copy) so that the problem can borrow the rest of it.
        let mut solvers = std::mem::take(&mut self.solvers);
        let solver = &mut solvers[layout.solver];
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
            for (c, span) in self.constraints.iter().zip(&self.spans) {
                let binding = slack[span.first..span.first + span.len].iter().filter(|&&s| s < ACTIVE_TOLERANCE);
                let binding = binding.count() as u32;
                match c.kind() {
                    ConstraintKind::Shape => active.shape += binding,
                    ConstraintKind::Collision => active.collision += binding,
                }
            }
        }
        self.solvers = solvers;
        Solved { fallback, iterations, relaxed, solve_time, active }
    }

    /// Fallback and project: without a usable answer, the policy's rates scaled until the dense rows hold; then
    /// the guarantee that does not depend on the solver, the box. Writes the rates, counts the travel and rate
    /// bounds that bind, and returns the status.
    fn send(&mut self, layout: &Layout, solved: &mut Solved, out: &mut Output) -> Status {
        let m = self.robot.actuator_count();
        let (fallback, active) = (&mut solved.fallback, &mut solved.active);
        if fallback.is_some() {
            match self.config.fallback {
                FallbackPolicy::Hold => self.x.fill(0.0),
                FallbackPolicy::DampedLeastSquares => {
                    if !self.fallback.least_squares(&self.objective.h, &self.objective.g, &mut self.x) {
                        self.x.fill(0.0);
                    }
                }
            }
            make_safe(&mut self.x, &self.lower, &self.upper, &self.dense_a, &self.dense_b, layout.used);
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
            *fallback = Some(FallbackReason::NonFiniteSolution);
        }
        match *fallback {
            Some(reason) => Status::Fallback(reason),
            None if active.none() => Status::Ok,
            None => Status::LimitsActive,
        }
    }

    /// Report: the diagnostics of the tick, and what the monitor remembers for the next one.
    fn report(&mut self, input: &Input, objective: &Assembled, layout: &Layout, solved: &Solved, out: &mut Output) {
        let c = &layout.clearance;
        out.diagnostics = Diagnostics {
            errors: objective.errors,
            sigma_min: objective.sigma_min,
            damping: objective.damping,
            iterations: solved.iterations,
            solve_time: solved.solve_time,
            tick_time: 0.0,
            deadline_exceeded: false,
            min_clearance: c.min_clearance,
            near_pairs: c.near as u32,
            contact_force: c.contact_force,
            collision_rows: layout.collision_rows as u32,
            row_capacity: self.last_solver_rows as u32,
            proximity_queries: c.queries as u32,
            relaxed: solved.relaxed,
            active: solved.active,
            faults: self.monitor.faults,
            stalled: self.monitor.stalled,
            planning_period: layout.dt,
            sensing: *self.estimator.report(),
        };
        self.monitor.record(input.actuators, &out.rates, input.dt);
    }

    fn finish(&self, start: Instant, out: &mut Output) -> Status {
        let t = start.elapsed().as_secs_f64();
        out.diagnostics.tick_time = t;
        out.diagnostics.deadline_exceeded = t > self.config.deadline;
        out.status
    }
}
