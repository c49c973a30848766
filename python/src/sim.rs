//! Scenarios, their plans, runs and sweeps (wholearm-sim), from Python.
//!
//! A run or a sweep goes on a worker thread with the interpreter released; the calling thread waits for it,
//! checking for a signal (Ctrl-C) every 50 ms: on one, the run is cancelled through its `Cancel` token (it ends
//! at its next tick, its log finished), and the `KeyboardInterrupt` is raised. Summaries and reports come back
//! as plain dicts, built from the same serde form as `summary.json` and `report.json` (one definition of each
//! field); the Python package wraps them (`wholearm.Summary`, `wholearm.Report`).

use std::path::PathBuf;

use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wholearm_core::robot::ArmState;
use wholearm_plan::{Observation, Plan as CorePlan};
use wholearm_sim::run::{Cancel, run, run_logged};
use wholearm_sim::scenario::{self, Scenario as CoreScenario};
use wholearm_sim::sweep::{self as sweeps, Logs, Sweep};

use crate::arrays::{ArrayIn, array_of, rows, write_pose};
use crate::control::{Command, Obstacles};
use crate::errors::{cannot_do, file_error, guard, value, wholearm};
use crate::robot::Robot;

/// A JSON value as Python objects (dicts, lists, floats, ints, strings, None).
pub fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => py.None().into_bound(py),
        J::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        J::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(f)) => f.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
        J::String(s) => s.into_pyobject(py)?.into_any(),
        J::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        J::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn dict_of<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, &serde_json::to_value(v).map_err(wholearm)?)
}

/// Runs `work` on a worker thread with the interpreter released, cancelling it on a signal (see the module doc).
fn interruptible<T: Send>(py: Python<'_>, cancel: &Cancel, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    std::thread::scope(|scope| {
        let handle = scope.spawn(work);
        let mut signal = None;
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
            if signal.is_none()
                && let Err(e) = py.check_signals()
            {
                cancel.cancel();
                signal = Some(e);
            }
        }
        let out = py.detach(|| handle.join());
        match (out, signal) {
            (_, Some(e)) => Err(e),
            (Ok(v), None) => Ok(v),
            (Err(p), None) => std::panic::resume_unwind(p),
        }
    })
}

/// A validated scenario file (or an instance of a family): robot, base pose, start, obstacles, objects, task,
/// criteria. Load with `Scenario.load`.
#[pyclass(module = "wholearm", frozen)]
pub struct Scenario {
    pub(crate) scenario: CoreScenario,
}

#[pymethods]
impl Scenario {
    /// Loads a scenario file; for a family, `instance` picks instance k (None: the family's base scenario, as
    /// the file writes it). Raises `InputFileError` naming the file, line, field and value.
    #[staticmethod]
    #[pyo3(signature = (path, instance = None))]
    fn load(py: Python<'_>, path: PathBuf, instance: Option<usize>) -> PyResult<Scenario> {
        let base = CoreScenario::from_file(&path).map_err(|e| file_error(py, &e))?;
        let scenario = match (&base.family, instance) {
            (_, None) => base,
            (None, Some(k)) => {
                return Err(value(format!("instance = {k}: {} declares no [family]", path.display())));
            }
            (Some(f), Some(k)) if k >= f.count => {
                return Err(value(format!(
                    "instance = {k}: {} has instances 0 to {} (family.count = {})",
                    path.display(),
                    f.count - 1,
                    f.count
                )));
            }
            (Some(_), Some(k)) => scenario::instance(&path, k).map_err(|e| file_error(py, &e))?,
        };
        Ok(Scenario { scenario })
    }

    /// A scenario from TOML text, as if read from `path` (its robot file is found relative to it).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str, path: PathBuf) -> PyResult<Scenario> {
        CoreScenario::from_toml(text, &path).map(|scenario| Scenario { scenario }).map_err(|e| file_error(py, &e))
    }

    /// Every instance of the family this file declares (or the scenario itself), drawn as a sweep draws them.
    #[staticmethod]
    fn instances(py: Python<'_>, path: PathBuf) -> PyResult<Vec<Scenario>> {
        let all = scenario::instances(&path).map_err(|e| file_error(py, &e))?;
        Ok(all.into_iter().map(|scenario| Scenario { scenario }).collect())
    }

    /// Name (`name#k` for a family instance).
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.name
    }

    /// What it shows.
    #[getter]
    fn description(&self) -> &str {
        &self.scenario.description
    }

    /// The scenario file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.scenario.path.clone()
    }

    /// The task kind: "reach", "explore" or "grasp".
    #[getter]
    fn task(&self) -> &'static str {
        self.scenario.task.kind()
    }

    /// Simulated duration, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.scenario.duration
    }

    /// Control rate, Hz.
    #[getter]
    fn rate(&self) -> f64 {
        self.scenario.rate
    }

    /// "pass" or "fail": what the scenario expects.
    #[getter]
    fn expect(&self) -> &'static str {
        match self.scenario.expect {
            scenario::Expect::Pass => "pass",
            scenario::Expect::Fail => "fail",
        }
    }

    /// The robot.
    #[getter]
    fn robot(&self) -> Robot {
        Robot { robot: self.scenario.robot.clone() }
    }

    /// Start actuator values, shape (m,).
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.scenario.start.clone(), vec![self.scenario.start.len()])
    }

    /// Pose of the robot's base in the world, 4 × 4.
    #[getter]
    fn base<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let mut m = vec![0.0; 16];
        let b = &self.scenario.base;
        write_pose(&nalgebra::IsometryMatrix3::from_parts(b.translation, b.rotation.to_rotation_matrix()), &mut m);
        array_of(py, m, vec![4, 4])
    }

    /// For a family: its instance count (None for a single scenario).
    #[getter]
    fn family_count(&self) -> Option<usize> {
        self.scenario.family.as_ref().map(|f| f.count)
    }

    /// For a family instance: its index and the value drawn for each varied field, as (k, {field: value}).
    #[getter]
    fn drawn<'py>(&self, py: Python<'py>) -> PyResult<Option<(usize, Bound<'py, PyDict>)>> {
        let Some((k, values)) = &self.scenario.instance else { return Ok(None) };
        let d = PyDict::new(py);
        for (field, v) in values {
            d.set_item(field, v)?;
        }
        Ok(Some((*k, d)))
    }

    /// The obstacles the controller keeps clear of, in the base frame (with `objects`, the graspable objects at
    /// their initial poses too).
    #[pyo3(signature = (objects = true))]
    fn obstacles(&self, objects: bool) -> PyResult<Obstacles> {
        let set = self.scenario.obstacle_set(objects).map_err(|e| value(e.to_string()))?;
        Obstacles::of(set)
    }

    /// The plan for the scenario's task, checked before the arm moves; raises `CannotDo` (with the reason) when
    /// the robot cannot do it.
    fn plan(&self, py: Python<'_>) -> PyResult<Plan> {
        let s = &self.scenario;
        let spec = wholearm_sim::plan::TaskSpec::of(s);
        let plan = guard("Scenario.plan", || Ok(py.detach(|| spec.plan(s))))?.map_err(|e| cannot_do(py, &e.reason))?;
        let state = ArmState::new(&s.robot).map_err(|e| value(e.to_string()))?;
        Ok(Plan { plan: std::sync::Mutex::new(plan), robot: s.robot.clone(), state })
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}: {} on {})", self.scenario.name, self.scenario.task.kind(), self.scenario.robot.name)
    }
}

/// A task in progress: once per tick, `update` fills a `Command` for the controller from the arm's state and
/// moves the phase on (the same plans the offline runs and the C ABI drive).
#[pyclass(module = "wholearm")]
pub struct Plan {
    /// Behind a lock only because a Python class must be shareable between threads; `update` takes it once.
    plan: std::sync::Mutex<Box<dyn CorePlan>>,
    robot: wholearm_core::robot::Robot,
    state: ArmState,
}

impl Plan {
    fn lock(&self) -> std::sync::MutexGuard<'_, Box<dyn CorePlan>> {
        self.plan.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl Plan {
    /// Fills `command` for this tick from the measured actuator values `q` at time `t` (s since the plan began)
    /// and, for a grasp, the object's tracked pose in the world (`object_pose`, 4 × 4; None: its initial pose).
    /// Returns the phase name after the update.
    #[pyo3(signature = (t, q, command, *, object_pose = None))]
    fn update(
        &mut self,
        t: f64,
        q: ArrayIn<'_>,
        mut command: PyRefMut<'_, Command>,
        object_pose: Option<ArrayIn<'_>>,
    ) -> PyResult<&'static str> {
        let r = rows(&q, &[self.robot.actuator_count()], "q")?;
        if !r.lead.is_empty() {
            return Err(value(format!("q: one state of {} actuator values, not a batch", self.robot.actuator_count())));
        }
        if !t.is_finite() {
            return Err(value(format!("t = {t} must be finite")));
        }
        self.state.set_actuators(&self.robot, r.row(0)).map_err(|e| value(e.to_string()))?;
        let object = match &object_pose {
            Some(p) => Some(wholearm_core::world::convert::to_isometry(&crate::arrays::pose4(p, "object_pose")?)),
            None => None,
        };
        let observation = Observation { t, state: &self.state, object, estimate: None };
        let step = guard("Plan.update", || {
            Ok(self.plan.get_mut().unwrap_or_else(|p| p.into_inner()).update(&observation, &mut command.command))
        })?;
        Ok(step.phase.name())
    }

    /// The current phase's name.
    #[getter]
    fn phase(&self) -> &'static str {
        self.lock().phase().name()
    }

    /// What the plan will not do that its task may lead one to expect, or None.
    #[getter]
    fn note(&self) -> Option<&'static str> {
        self.lock().note()
    }

    /// How the planner's search went (`iterations`, constraint residual `violation`, `time` s), or None for a
    /// plan made without one.
    #[getter]
    fn search<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(s) = self.lock().search() else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("iterations", s.iterations)?;
        d.set_item("violation", s.violation)?;
        d.set_item("time", s.time)?;
        Ok(Some(d))
    }
}

/// Runs a scenario to its end (physics check, criteria) and returns its summary as a dict (the fields of
/// `summary.json`). With `log`, writes the MCAP log there.
#[pyfunction]
#[pyo3(signature = (scenario, log = None))]
pub fn run_scenario<'py>(py: Python<'py>, scenario: &Scenario, log: Option<PathBuf>) -> PyResult<Bound<'py, PyAny>> {
    let cancel = Cancel::new();
    let s = &scenario.scenario;
    let result = guard("run", || {
        interruptible(py, &cancel, || match &log {
            Some(path) => run_logged(s, path, &cancel).map(|(summary, _)| summary).map_err(|e| e.to_string()),
            None => run(s, &cancel).map_err(|e| e.to_string()),
        })
    })?;
    let summary = result.map_err(|e| wholearm(format!("running {}: {e}", s.path.display())))?;
    dict_of(py, &summary)
}

/// Runs every scenario of `paths` (files or directories; families expanded) on all cores — or `threads` — and
/// returns the sweep's report as a dict (the fields of `report.json`). `shard` = (k, n) runs the k-th of n
/// slices. With `out`, the report is written to `out.json` and `out.md`, and the logs `logs` keeps ("none",
/// "failed" or "all") go under `out`'s directory in `runs/`.
#[pyfunction]
#[pyo3(signature = (paths, *, out = None, shard = None, logs = "none", threads = None))]
pub fn sweep<'py>(
    py: Python<'py>,
    paths: Vec<PathBuf>,
    out: Option<PathBuf>,
    shard: Option<(usize, usize)>,
    logs: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let logs = match logs {
        "none" => Logs::None,
        "failed" => Logs::Failed,
        "all" => Logs::All,
        other => return Err(value(format!("logs = {other:?} must be \"none\", \"failed\" or \"all\""))),
    };
    if logs != Logs::None && out.is_none() {
        return Err(value("logs: keeping logs needs out= (they go beside the report)"));
    }
    let mut plan = Sweep::of(&paths).map_err(|e| sweep_error(py, e))?;
    if let Some((k, n)) = shard {
        if n == 0 || k == 0 || k > n {
            return Err(value(format!("shard = ({k}, {n}) must be (k, n) with 1 ≤ k ≤ n")));
        }
        plan = plan.shard(k, n);
    }
    let root = out
        .as_ref()
        .and_then(|o| o.parent().map(PathBuf::from))
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    if logs != Logs::None {
        for job in &plan.jobs {
            let dir = root.join(job.dir());
            std::fs::create_dir_all(&dir).map_err(|e| wholearm(format!("creating {}: {e}", dir.display())))?;
        }
    }
    if threads.is_some_and(|t| t > 1024) {
        return Err(value(format!("threads = {}: at most 1024", threads.unwrap_or(0))));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| wholearm(format!("threads: {e}")))?;
    let cancel = Cancel::new();
    let lines = guard("sweep", || {
        interruptible(py, &cancel, || pool.install(|| sweeps::run_all(&plan.jobs, &root, logs, &cancel, |_, _| {})))
    })?;
    let report = sweeps::report(&plan, lines);
    if let Some(out) = &out {
        let md = sweeps::markdown(&report, "wholearm.sweep (Python)");
        let json = serde_json::to_string_pretty(&report).map_err(wholearm)?;
        for (ext, text) in [("json", json), ("md", md)] {
            let path = out.with_extension(ext);
            std::fs::write(&path, text).map_err(|e| wholearm(format!("writing {}: {e}", path.display())))?;
        }
    }
    dict_of(py, &report)
}

fn sweep_error(py: Python<'_>, e: sweeps::SweepError) -> PyErr {
    match e {
        sweeps::SweepError::File(f) => file_error(py, &f),
        other => wholearm(other),
    }
}
