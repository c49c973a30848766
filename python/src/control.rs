//! `wholearm.Controller`, `Command` and `Obstacles`: the per-tick QP controller of the core for a loop written in
//! Python, with the Rust API's guarantees (rates within the rate limits, inside the travel limits, never NaN; a
//! bad input is a status, not an exception, once the arrays have the right shape).
//!
//! Per tick the core's tick allocates nothing and, with `tick_into` and output arrays the caller keeps, no Python
//! object is made: the status is an interned string, the rates and the telemetry are written into the caller's
//! arrays (numpy's borrow checks around them make a few small, freed Rust allocations). `tick` is the convenient
//! form that returns new arrays.

use nalgebra::{Isometry3, IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods, PyString};
use wholearm_core::actuation::Actuation;
use wholearm_core::control::telemetry::{FIELDS, Telemetry};
use wholearm_core::control::{
    Command as CoreCommand, Controller as CoreController, ControllerConfig, FallbackPolicy, Input, MAX_SHAPE_POINTS,
    Output, PoseTarget, PositionTarget, SensedPoint, Sensors, ShapeReading, ShapeTarget, SilentPolicy, Status,
    TipCommand, TipReading, TwistCommand,
};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::world::convert::to_isometry;
use wholearm_core::world::{CloudId, CloudSettings, Obstacle, ObstacleId, ObstacleSet, ObstacleShape, PointCloud};

use crate::arrays::{ArrayIn, array_of, rotation3, vector3};
use crate::errors::{guard, value, wholearm};
use crate::robot::Robot;

/// The names of the telemetry fields, in the order of the diagnostics array (`wholearm.TELEMETRY_FIELDS`).
pub fn telemetry_names() -> Vec<&'static str> {
    FIELDS.iter().map(|f| f.name).collect()
}

/// Every status name a tick can return.
pub const STATUS_NAMES: [&str; 8] = [
    "ok",
    "limits_active",
    "fallback_infeasible",
    "fallback_iteration_limit",
    "fallback_time_limit",
    "fallback_solver_failed",
    "fallback_non_finite",
    "invalid_input",
];

/// The configuration keys a `Controller` takes (dotted paths of the Rust `ControllerConfig`).
const CONFIG_KEYS: [&str; 19] = [
    "collision.safe_distance",
    "collision.influence_distance",
    "collision.capsules_per_section",
    "collision.gain",
    "solver.time_limit",
    "solver.max_iterations",
    "solver.tolerance",
    "damping.sigma_threshold",
    "damping.max_damping",
    "limits.gain",
    "deadline",
    "fallback",
    "monitor.max_period",
    "sensing.filter_time",
    "sensing.max_latency",
    "sensing.silent_after",
    "sensing.on_silent",
    "sensing.disagreement",
    "sensing.margin",
];

/// Flattens `{"collision": {"safe_distance": 0.01}}` and `{"collision.safe_distance": 0.01}` alike.
fn flatten<'py>(prefix: &str, dict: &Bound<'py, PyDict>, out: &mut Vec<(String, Bound<'py, PyAny>)>) -> PyResult<()> {
    for (k, v) in dict.iter() {
        let key: String = k.extract().map_err(|_| value(format!("config: key {k} must be a string")))?;
        let key = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
        match v.cast::<PyDict>() {
            Ok(d) => flatten(&key, d, out)?,
            Err(_) => out.push((key, v)),
        }
    }
    Ok(())
}

/// A `ControllerConfig` from the defaults and a dict of overrides; unknown keys and invalid values are errors
/// naming them.
fn config_of(dict: Option<&Bound<'_, PyDict>>) -> PyResult<ControllerConfig> {
    let mut c = ControllerConfig::default();
    let mut items = Vec::new();
    if let Some(d) = dict {
        flatten("", d, &mut items)?;
    }
    for (key, v) in items {
        let f = || -> PyResult<f64> {
            v.extract::<f64>().map_err(|_| value(format!("config: {key} = {v} must be a number")))
        };
        let u = || -> PyResult<usize> {
            v.extract::<usize>().map_err(|_| value(format!("config: {key} = {v} must be a non-negative integer")))
        };
        let text = || -> PyResult<String> {
            v.extract::<String>().map_err(|_| value(format!("config: {key} = {v} must be a string")))
        };
        match key.as_str() {
            "collision.safe_distance" => c.collision.safe_distance = f()?,
            "collision.influence_distance" => c.collision.influence_distance = f()?,
            "collision.capsules_per_section" => c.collision.capsules_per_section = u()?,
            "collision.gain" => c.collision.gain = f()?,
            "solver.time_limit" => c.solver.time_limit = f()?,
            "solver.max_iterations" => {
                c.solver.max_iterations = v
                    .extract::<u32>()
                    .map_err(|_| value(format!("config: {key} = {v} must be an integer from 0 to {}", u32::MAX)))?
            }
            "solver.tolerance" => c.solver.tolerance = f()?,
            "damping.sigma_threshold" => c.damping.sigma_threshold = f()?,
            "damping.max_damping" => c.damping.max_damping = f()?,
            "limits.gain" => c.limits.gain = f()?,
            "deadline" => c.deadline = f()?,
            "monitor.max_period" => c.monitor.max_period = f()?,
            "sensing.filter_time" => c.sensing.filter_time = f()?,
            "sensing.max_latency" => c.sensing.max_latency = f()?,
            "sensing.silent_after" => c.sensing.silent_after = f()?,
            "sensing.disagreement" => c.sensing.disagreement = f()?,
            "sensing.margin" => c.sensing.margin = f()?,
            "fallback" => {
                c.fallback = match text()?.as_str() {
                    "hold" => FallbackPolicy::Hold,
                    "damped_least_squares" => FallbackPolicy::DampedLeastSquares,
                    other => {
                        return Err(value(format!(
                            "config: fallback = {other:?} must be \"hold\" or \"damped_least_squares\""
                        )));
                    }
                }
            }
            "sensing.on_silent" => {
                c.sensing.on_silent = match text()?.as_str() {
                    "hold" => SilentPolicy::Hold,
                    "model" => SilentPolicy::Model,
                    other => {
                        return Err(value(format!(
                            "config: sensing.on_silent = {other:?} must be \"hold\" or \"model\""
                        )));
                    }
                }
            }
            other => {
                return Err(value(format!("config: unknown key {other:?}; the keys are {}", CONFIG_KEYS.join(", "))));
            }
        }
    }
    c.validate().map_err(|e| value(format!("config: {e}")))?;
    Ok(c)
}

/// What the controller should do: a tip task (position, pose or twist), shape targets per section, or nothing
/// (hold). Build one with a constructor and pass it to `Controller.tick`; change it between ticks with the
/// setters.
#[pyclass(module = "wholearm")]
#[derive(Clone, Default)]
pub struct Command {
    pub(crate) command: CoreCommand,
}

fn pose_of(position: Vector3<f64>, rotation: Matrix3<f64>) -> Isometry3<f64> {
    to_isometry(&IsometryMatrix3::from_parts(Translation3::from(position), Rotation3::from_matrix_unchecked(rotation)))
}

#[pymethods]
impl Command {
    /// No task: the arm holds (every tick still keeps the limits and clearances).
    #[new]
    fn new() -> Command {
        Command::default()
    }

    /// Move the tip to `position` (m, base frame) at most `max_speed` (m/s), with proportional `gain` (1/s).
    #[staticmethod]
    #[pyo3(signature = (position, *, gain = 4.0, max_speed = 0.1, weight = 1.0))]
    fn position(position: ArrayIn<'_>, gain: f64, max_speed: f64, weight: f64) -> PyResult<Command> {
        let target = PositionTarget { gain, max_speed, weight, ..PositionTarget::new(vector3(&position, "position")?) };
        Ok(Command { command: CoreCommand::tip(TipCommand::Position(target)) })
    }

    /// Move the tip frame to a pose: `position` (3,) and `rotation` (3, 3), base frame.
    #[staticmethod]
    #[pyo3(signature = (position, rotation, *, max_speed = 0.1, max_angular_speed = 0.5))]
    fn pose(position: ArrayIn<'_>, rotation: ArrayIn<'_>, max_speed: f64, max_angular_speed: f64) -> PyResult<Command> {
        let pose = pose_of(vector3(&position, "position")?, rotation3(&rotation, "rotation")?);
        let target = PoseTarget { max_speed, max_angular_speed, ..PoseTarget::new(pose) };
        Ok(Command { command: CoreCommand::tip(TipCommand::Pose(target)) })
    }

    /// Follow a tip twist: `linear` (m/s) and `angular` (rad/s), base frame.
    #[staticmethod]
    fn twist(linear: ArrayIn<'_>, angular: ArrayIn<'_>) -> PyResult<Command> {
        let t = TwistCommand::new(vector3(&linear, "linear")?, vector3(&angular, "angular")?);
        Ok(Command { command: CoreCommand::tip(TipCommand::Twist(t)) })
    }

    /// Adds a whole-arm shape target for `section`: its arc length (m) and/or its curvature `kappa` (1/m) toward
    /// direction `phi` (rad). Returns the command, so calls chain.
    #[pyo3(signature = (section, *, length = None, kappa = None, phi = 0.0, gain = 4.0))]
    fn with_shape<'py>(
        mut slf: PyRefMut<'py, Self>,
        section: usize,
        length: Option<f64>,
        kappa: Option<f64>,
        phi: f64,
        gain: f64,
    ) -> PyRefMut<'py, Self> {
        let mut t = ShapeTarget { gain, ..ShapeTarget::new(section) };
        t.length = length;
        t.curvature = kappa.map(|k| (k, phi));
        slf.command.shapes.push(t);
        slf
    }

    /// Moves a position or pose target to `position` (between ticks: no allocation).
    fn set_position(&mut self, position: ArrayIn<'_>) -> PyResult<()> {
        let p = vector3(&position, "position")?;
        match &mut self.command.tip {
            TipCommand::Position(t) => t.position = p,
            TipCommand::Pose(t) => t.pose.translation.vector = p,
            _ => return Err(value("set_position: the command has no position or pose target")),
        }
        Ok(())
    }

    /// The tip task's kind: "none", "position", "pose" or "twist".
    #[getter]
    fn kind(&self) -> &'static str {
        match self.command.tip {
            TipCommand::None => "none",
            TipCommand::Position(_) => "position",
            TipCommand::Pose(_) => "pose",
            TipCommand::Twist(_) => "twist",
        }
    }

    fn __repr__(&self) -> String {
        format!("Command(tip={}, shape_targets={})", self.kind(), self.command.shapes.len())
    }
}

/// The obstacles the controller keeps its safe distance from, in the arm's base frame. Add them before the
/// loop (allocates); move one between ticks with `set_pose`.
#[pyclass(module = "wholearm")]
#[derive(Default)]
pub struct Obstacles {
    pub(crate) set: ObstacleSet,
    /// Per point cloud of the set, a spare frame of the same capacity: `set_cloud` fills it and swaps it in.
    spares: Vec<PointCloud>,
}

impl Obstacles {
    /// A set built elsewhere (a scenario's), with a spare frame for each of its clouds.
    pub(crate) fn of(set: ObstacleSet) -> PyResult<Obstacles> {
        let spares = set
            .clouds()
            .iter()
            .map(|c| PointCloud::with_capacity(c.name(), c.capacity(), *c.settings()).map_err(|e| value(e.to_string())))
            .collect::<PyResult<_>>()?;
        Ok(Obstacles { set, spares })
    }

    fn push(
        &mut self,
        name: Option<String>,
        shape: ObstacleShape,
        position: &ArrayIn<'_>,
        rotation: Option<&ArrayIn<'_>>,
    ) -> PyResult<usize> {
        let position = vector3(position, "position")?;
        let rotation = rotation.map(|r| rotation3(r, "rotation")).transpose()?.unwrap_or_else(Matrix3::identity);
        let name = name.unwrap_or_else(|| format!("obstacle {}", self.set.len()));
        let id = self
            .set
            .add(Obstacle { name, shape, pose: pose_of(position, rotation) })
            .map_err(|e| value(e.to_string()))?;
        Ok(id.0)
    }
}

#[pymethods]
impl Obstacles {
    /// An empty set.
    #[new]
    fn new() -> Obstacles {
        Obstacles::default()
    }

    /// Adds a ball of `radius` at `position`; returns its index.
    #[pyo3(signature = (radius, position, *, name = None))]
    fn add_sphere(&mut self, radius: f64, position: ArrayIn<'_>, name: Option<String>) -> PyResult<usize> {
        self.push(name, ObstacleShape::Sphere { radius }, &position, None)
    }

    /// Adds a box of `half_extents` (3,) at `position`, turned by `rotation` (3, 3); returns its index.
    #[pyo3(signature = (half_extents, position, rotation = None, *, name = None))]
    fn add_box(
        &mut self,
        half_extents: ArrayIn<'_>,
        position: ArrayIn<'_>,
        rotation: Option<ArrayIn<'_>>,
        name: Option<String>,
    ) -> PyResult<usize> {
        let half_extents = vector3(&half_extents, "half_extents")?;
        self.push(name, ObstacleShape::Box { half_extents }, &position, rotation.as_ref())
    }

    /// Adds a cylinder (axis: its local z) of `radius` and `half_length`; returns its index.
    #[pyo3(signature = (radius, half_length, position, rotation = None, *, name = None))]
    fn add_cylinder(
        &mut self,
        radius: f64,
        half_length: f64,
        position: ArrayIn<'_>,
        rotation: Option<ArrayIn<'_>>,
        name: Option<String>,
    ) -> PyResult<usize> {
        self.push(name, ObstacleShape::Cylinder { radius, half_length }, &position, rotation.as_ref())
    }

    /// Adds a capsule (axis: its local z) of `radius` and axis `half_length`; returns its index.
    #[pyo3(signature = (radius, half_length, position, rotation = None, *, name = None))]
    fn add_capsule(
        &mut self,
        radius: f64,
        half_length: f64,
        position: ArrayIn<'_>,
        rotation: Option<ArrayIn<'_>>,
        name: Option<String>,
    ) -> PyResult<usize> {
        self.push(name, ObstacleShape::Capsule { radius, half_length }, &position, rotation.as_ref())
    }

    /// Adds a point cloud (a depth sensor's points, (k, 3), base frame) the controller keeps its safe distance
    /// from, as from a surface of balls of `point_radius`; returns its index among the clouds (at most 8).
    /// `capacity` (default k) is the most points a later frame (`set_cloud`) may have: every buffer is sized
    /// here. Non-finite points are skipped (`cloud_skipped`).
    #[pyo3(signature = (points, *, capacity = None, point_radius = 0.005, cell_size = 0.1, name = None))]
    fn add_cloud(
        &mut self,
        points: ArrayIn<'_>,
        capacity: Option<usize>,
        point_radius: f64,
        cell_size: f64,
        name: Option<String>,
    ) -> PyResult<usize> {
        let r = crate::arrays::rows(&points, &[3], "points")?;
        let name = name.unwrap_or_else(|| format!("cloud {}", self.spares.len()));
        let settings = CloudSettings { point_radius, cell_size, ..CloudSettings::default() };
        let capacity = capacity.unwrap_or(r.count().max(1));
        let make = || PointCloud::with_capacity(&name, capacity, settings).map_err(|e| value(e.to_string()));
        let (mut cloud, spare) = (make()?, make()?);
        cloud.set_xyz(&r.data).map_err(|e| value(e.to_string()))?;
        let id = self.set.add_cloud(cloud).map_err(|e| value(e.to_string()))?;
        self.spares.push(spare);
        Ok(id.0)
    }

    /// Replaces cloud `index`'s points with a new frame ((k, 3), k ≤ its capacity): filled into the spare frame
    /// and swapped in, so it allocates nothing.
    fn set_cloud(&mut self, index: usize, points: ArrayIn<'_>) -> PyResult<()> {
        let r = crate::arrays::rows(&points, &[3], "points")?;
        let n = self.spares.len();
        let spare =
            self.spares.get_mut(index).ok_or_else(|| value(format!("index = {index}: there are {n} clouds")))?;
        spare.set_xyz(&r.data).map_err(|e| value(e.to_string()))?;
        self.set.swap_cloud(CloudId(index), spare).map_err(|e| value(e.to_string()))
    }

    /// Points of cloud `index` now held, and how many of its last frame were skipped as not finite.
    fn cloud_len(&self, index: usize) -> PyResult<(usize, usize)> {
        let c = self.set.clouds().get(index).ok_or_else(|| value(format!("index = {index}: no such cloud")))?;
        Ok((c.len(), c.skipped()))
    }

    /// Moves obstacle `index` to `position` (and `rotation`), e.g. every tick as it moves.
    #[pyo3(signature = (index, position, rotation = None))]
    fn set_pose(&mut self, index: usize, position: ArrayIn<'_>, rotation: Option<ArrayIn<'_>>) -> PyResult<()> {
        if index >= self.set.len() {
            return Err(value(format!("index = {index}: there are {} obstacles", self.set.len())));
        }
        let position = vector3(&position, "position")?;
        let rotation = rotation.map(|r| rotation3(&r, "rotation")).transpose()?.unwrap_or_else(Matrix3::identity);
        self.set.set_pose(ObstacleId(index), pose_of(position, rotation)).map_err(|e| value(e.to_string()))
    }

    /// The obstacles' names, in index order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.set.entries().iter().map(|e| e.obstacle().name.clone()).collect()
    }

    fn __len__(&self) -> usize {
        self.set.len()
    }

    fn __repr__(&self) -> String {
        format!("Obstacles({} obstacles, {} point clouds)", self.set.len(), self.set.clouds().len())
    }
}

/// The per-tick QP controller for one robot. `config` is a dict of overrides of the defaults, by the Rust
/// field paths (`{"collision": {"safe_distance": 0.02}}` or `{"collision.safe_distance": 0.02}`; the keys:
/// `Controller.CONFIG_KEYS`).
#[pyclass(module = "wholearm", unsendable)]
pub struct Controller {
    controller: CoreController,
    output: Output,
    /// The command of a tick given none.
    command: CoreCommand,
    /// The obstacles of a tick given none.
    empty: ObstacleSet,
    /// Each status's name, interned once.
    statuses: Vec<Py<PyString>>,
    /// Set when a panic was caught inside a tick: the controller's state is not trusted again (as the C ABI's
    /// handle is poisoned); every later tick raises.
    poisoned: bool,
    /// Makes the next tick panic (tests of the panic guard only, as the C ABI's handle has).
    panic_next: bool,
    /// The tick's shape reading in the controller's form (sized once).
    shape: [SensedPoint; MAX_SHAPE_POINTS],
}

impl Controller {
    fn status(&self, py: Python<'_>, s: &Status) -> Py<PyString> {
        use wholearm_core::control::FallbackReason as F;
        let i = match s {
            Status::Ok => 0,
            Status::LimitsActive => 1,
            Status::Fallback(F::Infeasible) => 2,
            Status::Fallback(F::IterationLimit) => 3,
            Status::Fallback(F::TimeLimit) => 4,
            Status::Fallback(F::SolverFailed) => 5,
            Status::Fallback(F::NonFiniteSolution) => 6,
            Status::InvalidInput(_) => 7,
        };
        debug_assert_eq!(STATUS_NAMES[i], s.name());
        self.statuses[i].clone_ref(py)
    }

    /// One tick into the controller's own output (no allocation); the caller copies what it needs.
    fn step(
        &mut self,
        measured: &[f64],
        dt: f64,
        stamp: Stamp,
        command: Option<&CoreCommand>,
        obstacles: Option<&ObstacleSet>,
    ) -> Status {
        if std::mem::take(&mut self.panic_next) {
            panic!("a panic injected by Controller._panic_next_tick (tests of the panic guard)");
        }
        let command = command.unwrap_or(&self.command);
        let obstacles = obstacles.unwrap_or(&self.empty);
        let shape = stamp.shape.map(|(time, k)| ShapeReading { points: &self.shape[..k], time });
        let sensors = Sensors { tip: stamp.tip, shape };
        let input = Input::new(measured, dt, command, obstacles).at(stamp.time).elapsed(stamp.elapsed).sensors(sensors);
        self.controller.tick(&input, &mut self.output)
    }

    /// One tick under the panic guard; a caught panic poisons the controller.
    fn guarded(
        &mut self,
        what: &str,
        measured: &[f64],
        dt: f64,
        stamp: Stamp,
        command: Option<&CoreCommand>,
        obstacles: Option<&ObstacleSet>,
    ) -> PyResult<Status> {
        if self.poisoned {
            return Err(wholearm(format!(
                "{what}: this controller hit an internal error in an earlier tick and is not used again; build a new one"
            )));
        }
        let r = guard(what, || Ok(self.step(measured, dt, stamp, command, obstacles)));
        self.poisoned = r.is_err();
        r
    }

    /// Copies a shape reading into the controller's fixed buffer (no allocation); returns its time and count.
    fn shape_reading(&mut self, reading: Option<ShapeIn<'_>>) -> PyResult<Option<(f64, usize)>> {
        let Some((time, at, positions)) = reading else { return Ok(None) };
        let (at, p) = (
            crate::arrays::rows(&at, &[2], "shape_reading at")?,
            crate::arrays::rows(&positions, &[3], "shape_reading positions")?,
        );
        let k = at.count();
        if p.count() != k || at.lead.len() > 1 || p.lead.len() > 1 {
            return Err(value(format!(
                "shape_reading: at has {k} rows and positions {}; give (k, 2) and (k, 3)",
                p.count()
            )));
        }
        if k > MAX_SHAPE_POINTS {
            return Err(value(format!("shape_reading: {k} points, at most {MAX_SHAPE_POINTS}")));
        }
        let n = self.controller.robot().section_count();
        for i in 0..k {
            let (section, fraction) = (at.row(i)[0], at.row(i)[1]);
            if section.fract() != 0.0 || !(0.0..n as f64).contains(&section) {
                return Err(value(format!("shape_reading: point {i}: section {section} is not one of 0 to {}", n - 1)));
            }
            let at = BackbonePoint { section: section as usize, fraction };
            self.shape[i] = SensedPoint { at, position: Vector3::from_column_slice(p.row(i)) };
        }
        Ok(Some((time, k)))
    }

    fn check_measured(&self, n: usize) -> PyResult<()> {
        let m = self.controller.robot().actuator_count();
        if n != m {
            return Err(value(format!("measured: {n} values, the robot has {m} actuators")));
        }
        Ok(())
    }
}

/// When a tick's measurement was taken, and the tip tracker's latest reading.
struct Stamp {
    time: f64,
    elapsed: f64,
    tip: Option<TipReading>,
    /// The shape reading's time and its number of points (in `Controller::shape`).
    shape: Option<(f64, usize)>,
}

/// A shape sensor's reading as the tick takes it: (time, at (k, 2) rows [section, fraction], positions (k, 3)).
type ShapeIn<'py> = (f64, ArrayIn<'py>, ArrayIn<'py>);

/// A tip tracker's reading `(time, pose)`: its measurement time on the caller's clock (s) and the tip pose it saw
/// (4 × 4, base frame).
fn tip_reading(reading: Option<(f64, ArrayIn<'_>)>) -> PyResult<Option<TipReading>> {
    let Some((time, pose)) = reading else { return Ok(None) };
    let pose = to_isometry(&crate::arrays::pose4(&pose, "tip_reading pose")?);
    Ok(Some(TipReading { pose, time }))
}

fn write_telemetry(output: &Output, out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(Telemetry::of(&output.diagnostics).values()) {
        *o = v.as_f64();
    }
}

#[pymethods]
impl Controller {
    /// Builds the controller (all allocation happens here).
    #[new]
    #[pyo3(signature = (robot, config = None))]
    fn new(py: Python<'_>, robot: &Robot, config: Option<&Bound<'_, PyDict>>) -> PyResult<Controller> {
        let config = config_of(config)?;
        let controller = CoreController::new(robot.robot.clone(), config).map_err(wholearm)?;
        let statuses = STATUS_NAMES.iter().map(|n| PyString::intern(py, n).unbind()).collect();
        Ok(Controller {
            output: controller.output(),
            controller,
            command: CoreCommand::default(),
            empty: ObstacleSet::new(),
            statuses,
            poisoned: false,
            panic_next: false,
            shape: [SensedPoint { at: BackbonePoint { section: 0, fraction: 0.0 }, position: Vector3::zeros() };
                MAX_SHAPE_POINTS],
        })
    }

    /// The configuration keys `config` takes.
    #[classattr]
    #[allow(non_snake_case)]
    fn CONFIG_KEYS() -> Vec<&'static str> {
        CONFIG_KEYS.to_vec()
    }

    /// Number of actuators (the length of `measured` and of the rates).
    #[getter]
    fn n_actuators(&self) -> usize {
        self.controller.robot().actuator_count()
    }

    /// Sets the command used by ticks given none.
    fn set_command(&mut self, command: &Command) {
        self.command = command.command.clone();
    }

    /// Makes the next tick panic inside Rust: for tests of the guard that keeps a panic from reaching Python.
    #[pyo3(name = "_panic_next_tick")]
    fn panic_next_tick(&mut self) {
        self.panic_next = true;
    }

    /// Clears latched faults (after the cause is gone).
    fn reset_faults(&mut self) {
        self.controller.reset_faults();
    }

    /// One tick: `measured` actuator values (m,), the period `dt` (s) the rates are planned for, the command and
    /// obstacles (defaults: `set_command`'s, none), the measurement `time` (s) and the `elapsed` time since the
    /// previous tick (0: unknown). Returns `(rates, status, diagnostics)`: the rates (m,) (written into `out` if
    /// given), the status name (`wholearm.STATUS_NAMES`) and the telemetry (`wholearm.TELEMETRY_FIELDS` order;
    /// into `diagnostics` if given). A bad input value is status "invalid_input" with holding rates, as in Rust.
    /// `tip_reading` = (time, pose 4 × 4): the latest reading of a tip tracker, stamped on the clock of `time`
    /// (pass the latest every tick; the controller compares it with its model at the reading's time);
    /// `shape_reading` = (time, at, positions): a shape sensor's points, `at` (k, 2) rows [section, fraction]
    /// from the base toward the tip, `positions` (k, 3) in the base frame, k ≤ 64. A reading the controller cannot
    /// use (non-finite, from the future, disordered) is the fault `sensor_rejected`, not an exception.
    #[pyo3(signature = (measured, dt, command = None, obstacles = None, *, time = 0.0, elapsed = 0.0, out = None, diagnostics = None, tip_reading = None, shape_reading = None))]
    #[allow(clippy::too_many_arguments)]
    fn tick<'py>(
        &mut self,
        py: Python<'py>,
        measured: ArrayIn<'py>,
        dt: f64,
        command: Option<PyRef<'py, Command>>,
        obstacles: Option<PyRef<'py, Obstacles>>,
        time: f64,
        elapsed: f64,
        out: Option<Bound<'py, PyArray1<f64>>>,
        diagnostics: Option<Bound<'py, PyArray1<f64>>>,
        tip_reading: Option<(f64, ArrayIn<'py>)>,
        shape_reading: Option<ShapeIn<'py>>,
    ) -> PyResult<(Bound<'py, PyAny>, Py<PyString>, Bound<'py, PyAny>)> {
        let tip = self::tip_reading(tip_reading)?;
        let shape = self.shape_reading(shape_reading)?;
        let q = crate::arrays::rows(&measured, &[self.n_actuators()], "measured")?;
        if !q.lead.is_empty() {
            return Err(value(format!("measured: shape {:?} must be ({},)", measured.shape(), self.n_actuators())));
        }
        let mut out_w = out.as_ref().map(|a| output(a, self.n_actuators(), "out")).transpose()?;
        let mut diag_w = diagnostics.as_ref().map(|a| output(a, FIELDS.len(), "diagnostics")).transpose()?;
        let stamp = Stamp { time, elapsed, tip, shape };
        let (command, obstacles) = (command.as_ref().map(|c| &c.command), obstacles.as_ref().map(|o| &o.set));
        let status = self.guarded("Controller.tick", q.row(0), dt, stamp, command, obstacles)?;
        if let Some(w) = &mut out_w {
            slice(w).copy_from_slice(&self.output.rates);
        }
        if let Some(w) = &mut diag_w {
            write_telemetry(&self.output, slice(w));
        }
        drop((out_w, diag_w));
        let rates = match out {
            Some(a) => a.into_any(),
            None => PyArray1::from_slice(py, &self.output.rates).into_any(),
        };
        let diag = match diagnostics {
            Some(a) => a.into_any(),
            None => {
                let mut row = vec![0.0; FIELDS.len()];
                write_telemetry(&self.output, &mut row);
                PyArray1::from_vec(py, row).into_any()
            }
        };
        Ok((rates, self.status(py, &status), diag))
    }

    /// The allocation-free tick: `measured` (float64, (m,)), the rates written into `out` (float64, (m,)) and the
    /// telemetry into `diagnostics` (float64, (len(TELEMETRY_FIELDS),)); returns the status name (an interned
    /// string). No Python object is made (the core's tick allocates nothing; numpy's borrow checks make a few small
    /// Rust allocations, freed at once). The outputs are checked before the tick. `tip_reading` and
    /// `shape_reading` as for `tick`.
    #[pyo3(signature = (measured, dt, out, diagnostics, command = None, obstacles = None, *, time = 0.0, elapsed = 0.0, tip_reading = None, shape_reading = None))]
    #[allow(clippy::too_many_arguments)]
    fn tick_into(
        &mut self,
        py: Python<'_>,
        measured: PyReadonlyArray1<'_, f64>,
        dt: f64,
        out: &Bound<'_, PyArray1<f64>>,
        diagnostics: &Bound<'_, PyArray1<f64>>,
        command: Option<PyRef<'_, Command>>,
        obstacles: Option<PyRef<'_, Obstacles>>,
        time: f64,
        elapsed: f64,
        tip_reading: Option<(f64, ArrayIn<'_>)>,
        shape_reading: Option<ShapeIn<'_>>,
    ) -> PyResult<Py<PyString>> {
        let tip = self::tip_reading(tip_reading)?;
        let shape = self.shape_reading(shape_reading)?;
        let q = measured.as_slice().map_err(|_| value("measured must be a contiguous float64 array"))?;
        self.check_measured(q.len())?;
        let (mut out, mut diagnostics) =
            (output(out, self.n_actuators(), "out")?, output(diagnostics, FIELDS.len(), "diagnostics")?);
        let stamp = Stamp { time, elapsed, tip, shape };
        let (command, obstacles) = (command.as_ref().map(|c| &c.command), obstacles.as_ref().map(|o| &o.set));
        let status = self.guarded("Controller.tick_into", q, dt, stamp, command, obstacles)?;
        slice(&mut out).copy_from_slice(&self.output.rates);
        write_telemetry(&self.output, slice(&mut diagnostics));
        Ok(self.status(py, &status))
    }

    /// The telemetry of the last tick as a dict (name → value): for reading, not for the loop (it allocates).
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (f, v) in FIELDS.iter().zip(Telemetry::of(&self.output.diagnostics).values()) {
            d.set_item(f.name, v.as_f64())?;
        }
        Ok(d)
    }

    /// Pose of the tip at actuator values `q`, as the controller's model has it (4 × 4).
    fn tip_pose<'py>(&self, py: Python<'py>, q: ArrayIn<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let r = crate::arrays::rows(&q, &[self.n_actuators()], "q")?;
        if !r.lead.is_empty() {
            return Err(value(format!("q: shape {:?} must be ({},): one state", q.shape(), self.n_actuators())));
        }
        let robot = self.controller.robot();
        let mut shapes = vec![wholearm_core::kinematics::Shape::default(); robot.section_count()];
        robot.drive.shapes(r.row(0), &mut shapes).map_err(|e| value(e.to_string()))?;
        let tip = wholearm_core::kinematics::point_pose(&shapes, BackbonePoint::tip(shapes.len()));
        let mut m = vec![0.0; 16];
        crate::arrays::write_pose(&tip, &mut m);
        array_of(py, m, vec![4, 4])
    }

    fn __repr__(&self) -> String {
        format!("Controller({:?}, {} actuators)", self.controller.robot().name, self.n_actuators())
    }
}

/// Borrows an output array for a tick, checked first (writable, contiguous, `len` long), so that a tick is never
/// taken whose results cannot be handed back; the tick then writes into it through the one borrow.
fn output<'py>(a: &Bound<'py, PyArray1<f64>>, len: usize, name: &str) -> PyResult<PyReadwriteArray1<'py, f64>> {
    let mut w = a.try_readwrite().map_err(|e| value(format!("{name}: {e}")))?;
    let n = w.as_slice_mut().map_err(|_| value(format!("{name} must be a contiguous float64 array")))?.len();
    if n != len {
        return Err(value(format!("{name}: {n} values, needs {len}")));
    }
    Ok(w)
}

/// The slice of an output array `output` checked (contiguous, so this cannot fail while it is borrowed).
fn slice<'a>(w: &'a mut PyReadwriteArray1<'_, f64>) -> &'a mut [f64] {
    w.as_slice_mut().unwrap_or_default()
}
