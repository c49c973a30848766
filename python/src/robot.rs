//! `wholearm.Robot`: a robot file, its limits, and its kinematics over batches of states.
//!
//! Every kinematic function takes one state or a batch: actuator values of shape `(..., m)` (or section shapes of
//! shape `(..., n, 3)` as `[s, κx, κy]` rows), and returns arrays with the same leading shape. The loop over the
//! batch runs in Rust with the interpreter released, so a workspace study of a million states is one call. The
//! formulas are the core's (`wholearm_core::actuation`, `::kinematics`): nothing is recomputed here.

use nalgebra::Matrix6xX;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use wholearm_core::actuation::Actuation;
use wholearm_core::kinematics::{self, BackbonePoint, ChainState, Shape};
use wholearm_core::robot::{ArmState, Robot as CoreRobot};
use wholearm_plan::ik::{self, IkConfig, IkTarget};

use crate::arrays::{ArrayIn, OnInvalid, Rows, array_of, rotation3, rows, state_error, vector3, write_pose};
use crate::errors::{file_error, guard, value};

/// A validated robot: its sections, drive and limits (load with `Robot.from_file` or `Robot.from_toml`).
#[pyclass(module = "wholearm", frozen)]
pub struct Robot {
    pub(crate) robot: CoreRobot,
}

/// Most states `Robot.sample` returns from one call (10⁸: 14 GB of shapes and actuator values for a 3-section
/// arm); more is an error, and memory that cannot be had a `MemoryError`, never an abort. It draws at most 100
/// shapes per state asked for.
pub const MAX_SAMPLES: usize = 100_000_000;

/// `count × width` zeros, or a `MemoryError` when that is more than can be had (never an abort).
pub fn zeros(count: usize, width: usize) -> PyResult<Vec<f64>> {
    let len = count
        .checked_mul(width)
        .ok_or_else(|| pyo3::exceptions::PyMemoryError::new_err(format!("{count} states × {width} values")))?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|_| {
        pyo3::exceptions::PyMemoryError::new_err(format!(
            "the output of {count} states × {width} values ({:.1} GB) cannot be allocated",
            len as f64 * 8e-9
        ))
    })?;
    out.resize(len, 0.0);
    Ok(out)
}

/// A float64 array returned to Python.
type Array<'py> = Bound<'py, PyArrayDyn<f64>>;

/// What a batched kinematic function is given: actuator values or section shapes.
enum States<'a> {
    Actuators(Rows<'a>),
    Shapes(Rows<'a>),
}

impl States<'_> {
    fn rows(&self) -> &Rows<'_> {
        match self {
            States::Actuators(r) | States::Shapes(r) => r,
        }
    }
}

fn shapes_of(row: &[f64], out: &mut [Shape]) {
    for (sh, v) in out.iter_mut().zip(row.chunks_exact(3)) {
        *sh = Shape { s: v[0], kx: v[1], ky: v[2] };
    }
}

/// Checks a shapes row against the robot's sections: finite, positive lengths.
fn check_shapes(shapes: &[Shape]) -> Result<(), String> {
    match shapes.iter().position(|s| !(s.is_finite() && s.s > 0.0)) {
        Some(i) => Err(format!(
            "section {i}: shape [s, κx, κy] = [{}, {}, {}] must be finite with s > 0",
            shapes[i].s, shapes[i].kx, shapes[i].ky
        )),
        None => Ok(()),
    }
}

impl Robot {
    fn n(&self) -> usize {
        self.robot.section_count()
    }

    fn m(&self) -> usize {
        self.robot.actuator_count()
    }

    fn states<'a>(&self, q: Option<&'a ArrayIn<'_>>, shapes: Option<&'a ArrayIn<'_>>) -> PyResult<States<'a>> {
        match (q, shapes) {
            (Some(q), None) => Ok(States::Actuators(rows(q, &[self.m()], "actuators")?)),
            (None, Some(s)) => Ok(States::Shapes(rows(s, &[self.n(), 3], "shapes")?)),
            _ => Err(value("give either actuator values (q) or section shapes (shapes=), not both")),
        }
    }

    fn point(&self, section: Option<i64>, fraction: f64) -> PyResult<BackbonePoint> {
        let n = self.n() as i64;
        let s = section.unwrap_or(n - 1);
        let s = if s < 0 { s + n } else { s };
        if !(0..n).contains(&s) {
            return Err(value(format!(
                "section = {} is not a section of this {n}-section robot",
                section.unwrap_or(s)
            )));
        }
        if !(0.0..=1.0).contains(&fraction) {
            return Err(value(format!("fraction = {fraction} must be in [0, 1]")));
        }
        Ok(BackbonePoint { section: s as usize, fraction })
    }

    /// Runs `each` over the batch's states with their shapes (and, from actuator values, through f2), writing
    /// `width` outputs per state; a state that cannot be evaluated raises or is NaN as `on_invalid` says.
    fn map<'py>(
        &self,
        py: Python<'py>,
        states: &States,
        trailing: &[usize],
        on_invalid: OnInvalid,
        mut each: impl FnMut(&[Shape], Option<&[f64]>, &mut [f64]) -> Result<(), String> + Send,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let rows = states.rows();
        let width: usize = trailing.iter().product();
        let count = rows.count();
        let robot = &self.robot;
        let mut out = zeros(count, width)?;
        let result = py.detach(|| {
            let mut shapes = vec![Shape::default(); robot.section_count()];
            for (i, o) in out.chunks_exact_mut(width.max(1)).enumerate().take(count) {
                let row = rows.row(i);
                let r = match states {
                    States::Actuators(_) => robot
                        .drive
                        .shapes(row, &mut shapes)
                        .map_err(|e| e.to_string())
                        .and_then(|()| each(&shapes, Some(row), o)),
                    States::Shapes(_) => {
                        shapes_of(row, &mut shapes);
                        check_shapes(&shapes).and_then(|()| each(&shapes, None, o))
                    }
                };
                if let Err(e) = r {
                    match on_invalid {
                        OnInvalid::Raise => return Err((i, e)),
                        OnInvalid::Nan => o.fill(f64::NAN),
                    }
                }
            }
            Ok(out)
        });
        match result {
            Ok(out) => array_of(py, out, rows.shape(trailing)),
            Err((i, e)) => Err(state_error(i, rows, e)),
        }
    }
}

#[pymethods]
impl Robot {
    /// Loads and validates a robot file (TOML). Raises `InputFileError` naming the file, line, field and value.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Robot> {
        CoreRobot::from_file(&path).map(|robot| Robot { robot }).map_err(|e| file_error(py, &e))
    }

    /// Parses and validates robot TOML text; `origin` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<text>"))]
    fn from_toml(py: Python<'_>, text: &str, origin: &str) -> PyResult<Robot> {
        CoreRobot::from_toml(text, origin).map(|robot| Robot { robot }).map_err(|e| file_error(py, &e))
    }

    /// The robot file's name.
    #[getter]
    fn name(&self) -> &str {
        &self.robot.name
    }

    /// Number of sections n.
    #[getter]
    fn n_sections(&self) -> usize {
        self.n()
    }

    /// Number of actuators m = 3n.
    #[getter]
    fn n_actuators(&self) -> usize {
        self.m()
    }

    /// What the actuator values are: "lengths" (cables, m) or "pressures" (pneumatic, Pa).
    #[getter]
    fn kind(&self) -> &'static str {
        self.robot.kind().name()
    }

    /// The actuator values' unit: "m" or "Pa".
    #[getter]
    fn unit(&self) -> &'static str {
        self.robot.kind().unit()
    }

    /// Travel limits, shape (m, 2): [min, max] per actuator.
    #[getter]
    fn travel_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.robot.limits.travel.iter().flat_map(|r| [r.min, r.max]).collect();
        array_of(py, v, vec![self.m(), 2])
    }

    /// Rate limits, shape (m,): the largest |rate| per actuator (m/s or Pa/s).
    #[getter]
    fn rate_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.robot.limits.max_rate.clone(), vec![self.m()])
    }

    /// Arc-length limits, shape (n, 2): [min, max] per section, m.
    #[getter]
    fn length_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.robot.sections.iter().flat_map(|s| [s.length.min, s.length.max]).collect();
        array_of(py, v, vec![self.n(), 2])
    }

    /// Largest curvature per section, shape (n,), 1/m.
    #[getter]
    fn max_curvature<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.robot.sections.iter().map(|s| s.max_curvature).collect(), vec![self.n()])
    }

    /// Body radius per section, shape (n,), m.
    #[getter]
    fn body_radii<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.robot.body_radii(), vec![self.n()])
    }

    /// The home shapes (straight, mid length), shape (n, 3) as [s, κx, κy].
    fn home_shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.robot.home_shapes().iter().flat_map(|s| [s.s, s.kx, s.ky]).collect();
        array_of(py, v, vec![self.n(), 3])
    }

    /// The actuator values of the home shapes, shape (m,).
    fn home_actuators<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let state = ArmState::new(&self.robot).map_err(|e| value(e.to_string()))?;
        array_of(py, state.actuators().to_vec(), vec![self.m()])
    }

    /// `count` random states the robot can take: section shapes drawn uniformly (each section's length over its
    /// range, curvature over [0, `curvature` × its maximum], direction over the circle) and kept when the drive
    /// maps them to actuator values inside their travel. Returns `(shapes (count, n, 3), actuators (count, m))`;
    /// seeded (the core's generator), so the same seed gives the same states. For workspace studies.
    #[pyo3(signature = (count, *, seed = 0, curvature = 1.0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        count: usize,
        seed: u64,
        curvature: f64,
    ) -> PyResult<(Array<'py>, Array<'py>)> {
        if count > MAX_SAMPLES {
            return Err(value(format!("sample: count = {count} is more than {MAX_SAMPLES} states at once")));
        }
        let (mut shapes, mut actuators) = (zeros(count, 3 * self.n())?, zeros(count, self.m())?);
        if !(curvature.is_finite() && (0.0..=1.0).contains(&curvature)) {
            return Err(value(format!(
                "curvature = {curvature} must be in [0, 1] (a fraction of each section's maximum)"
            )));
        }
        let (n, m, robot) = (self.n(), self.m(), &self.robot);
        let draws = count.saturating_mul(100).saturating_add(1000);
        let found = py.detach(|| {
            let mut rng = wholearm_core::rng::SplitMix64::new(seed, 0);
            let (mut sh, mut q) = (vec![Shape::default(); n], vec![0.0; m]);
            let mut kept = 0;
            for _ in 0..draws {
                if kept == count {
                    break;
                }
                for (s, sec) in sh.iter_mut().zip(&robot.sections) {
                    let kappa = rng.between(0.0, curvature * sec.max_curvature);
                    let phi = rng.between(-std::f64::consts::PI, std::f64::consts::PI);
                    *s = Shape::from_polar(rng.between(sec.length.min, sec.length.max), kappa, phi);
                }
                if robot.drive.actuators(&sh, &mut q).is_ok() && !robot.limits.outside_travel(&q) {
                    for (o, s) in shapes[kept * 3 * n..(kept + 1) * 3 * n].chunks_exact_mut(3).zip(&sh) {
                        o.copy_from_slice(&[s.s, s.kx, s.ky]);
                    }
                    actuators[kept * m..(kept + 1) * m].copy_from_slice(&q);
                    kept += 1;
                }
            }
            kept
        });
        let kept = found;
        if kept < count {
            return Err(value(format!(
                "sample: only {kept} of {draws} drawn shapes are states the robot can take (asked for {count})"
            )));
        }
        Ok((array_of(py, shapes, vec![count, n, 3])?, array_of(py, actuators, vec![count, m])?))
    }

    /// Section shapes of actuator values (the drive's forward map f2): (..., m) → (..., n, 3) as [s, κx, κy].
    #[pyo3(signature = (q, *, on_invalid = "raise"))]
    fn shapes<'py>(&self, py: Python<'py>, q: ArrayIn<'py>, on_invalid: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let states = self.states(Some(&q), None)?;
        guard("Robot.shapes", || {
            self.map(py, &states, &[self.n(), 3], OnInvalid::parse(on_invalid)?, |shapes, _, o| {
                for (v, sh) in o.chunks_exact_mut(3).zip(shapes) {
                    v.copy_from_slice(&[sh.s, sh.kx, sh.ky]);
                }
                Ok(())
            })
        })
    }

    /// Actuator values of section shapes (the inverse map f2⁻¹): (..., n, 3) → (..., m).
    #[pyo3(signature = (shapes, *, on_invalid = "raise"))]
    fn actuators<'py>(
        &self,
        py: Python<'py>,
        shapes: ArrayIn<'py>,
        on_invalid: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let states = self.states(None, Some(&shapes))?;
        let drive = &self.robot.drive;
        guard("Robot.actuators", || {
            self.map(py, &states, &[self.m()], OnInvalid::parse(on_invalid)?, |shapes, _, o| {
                drive.actuators(shapes, o).map_err(|e| e.to_string())
            })
        })
    }

    /// Pose of a backbone point (default the tip: `section` = last, `fraction` = 1) in the base frame, as 4 × 4
    /// homogeneous matrices: (..., m) actuator values, or `shapes=` (..., n, 3), → (..., 4, 4).
    #[pyo3(signature = (q = None, *, shapes = None, section = None, fraction = 1.0, on_invalid = "raise"))]
    fn pose<'py>(
        &self,
        py: Python<'py>,
        q: Option<ArrayIn<'py>>,
        shapes: Option<ArrayIn<'py>>,
        section: Option<i64>,
        fraction: f64,
        on_invalid: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let states = self.states(q.as_ref(), shapes.as_ref())?;
        let at = self.point(section, fraction)?;
        guard("Robot.pose", || {
            self.map(py, &states, &[4, 4], OnInvalid::parse(on_invalid)?, |shapes, _, o| {
                write_pose(&kinematics::point_pose(shapes, at), o);
                Ok(())
            })
        })
    }

    /// Position of a backbone point (default the tip): (..., m), or `shapes=` (..., n, 3), → (..., 3), m.
    #[pyo3(signature = (q = None, *, shapes = None, section = None, fraction = 1.0, on_invalid = "raise"))]
    fn position<'py>(
        &self,
        py: Python<'py>,
        q: Option<ArrayIn<'py>>,
        shapes: Option<ArrayIn<'py>>,
        section: Option<i64>,
        fraction: f64,
        on_invalid: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let states = self.states(q.as_ref(), shapes.as_ref())?;
        let at = self.point(section, fraction)?;
        guard("Robot.position", || {
            self.map(py, &states, &[3], OnInvalid::parse(on_invalid)?, |shapes, _, o| {
                o.copy_from_slice(kinematics::point_pose(shapes, at).translation.vector.as_slice());
                Ok(())
            })
        })
    }

    /// Points along the whole backbone: the base, then `per_section` evenly spaced points of each section ending
    /// at its end: (..., m), or `shapes=`, → (..., 1 + n·per_section, 3), m.
    #[pyo3(signature = (q = None, *, shapes = None, per_section = 8, on_invalid = "raise"))]
    fn backbone<'py>(
        &self,
        py: Python<'py>,
        q: Option<ArrayIn<'py>>,
        shapes: Option<ArrayIn<'py>>,
        per_section: usize,
        on_invalid: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        if !(1..=1000).contains(&per_section) {
            return Err(value(format!("per_section = {per_section} must be 1 to 1000")));
        }
        let states = self.states(q.as_ref(), shapes.as_ref())?;
        let points = 1 + self.n() * per_section;
        guard("Robot.backbone", || {
            self.map(py, &states, &[points, 3], OnInvalid::parse(on_invalid)?, |shapes, _, o| {
                let mut base = nalgebra::IsometryMatrix3::identity();
                o[..3].fill(0.0);
                let mut k = 1;
                for sh in shapes {
                    for j in 1..=per_section {
                        let p = base * kinematics::section::pose(sh, j as f64 / per_section as f64);
                        o[3 * k..3 * k + 3].copy_from_slice(p.translation.vector.as_slice());
                        k += 1;
                    }
                    base *= kinematics::section::pose(sh, 1.0);
                }
                Ok(())
            })
        })
    }

    /// The 6 × m Jacobian of a backbone point (default the tip) with respect to the actuator rates (rows: linear
    /// then angular velocity in the base frame), or with `wrt="shapes"` the 6 × 3n one with respect to the shape
    /// coordinates [s, κx, κy] of each section: (..., m), or `shapes=`, → (..., 6, m) or (..., 6, 3n).
    #[pyo3(signature = (q = None, *, shapes = None, section = None, fraction = 1.0, wrt = "actuators", on_invalid = "raise"))]
    #[allow(clippy::too_many_arguments)]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: Option<ArrayIn<'py>>,
        shapes: Option<ArrayIn<'py>>,
        section: Option<i64>,
        fraction: f64,
        wrt: &str,
        on_invalid: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let states = self.states(q.as_ref(), shapes.as_ref())?;
        let at = self.point(section, fraction)?;
        let on_invalid = OnInvalid::parse(on_invalid)?;
        let robot = &self.robot;
        let n = self.n();
        guard("Robot.jacobian", || match wrt {
            "shapes" => {
                let (mut chain, mut j) = (ChainState::new(&robot.home_shapes()), Matrix6xX::zeros(3 * n));
                self.map(py, &states, &[6, 3 * n], on_invalid, move |shapes, _, o| {
                    chain.update(shapes);
                    chain.point_jacobian(at, &mut j);
                    write_rows(&j, o);
                    Ok(())
                })
            }
            "actuators" => {
                // The actuator Jacobian needs the drive's partials at the state: an ArmState per call, evaluated
                // from the shapes (f2⁻¹ gives the actuator values the partials are taken at).
                let mut state = ArmState::new(robot).map_err(|e| value(e.to_string()))?;
                let mut j = Matrix6xX::zeros(3 * n);
                self.map(py, &states, &[6, 3 * n], on_invalid, move |shapes, q, o| {
                    match q {
                        Some(q) => state.set_actuators(robot, q),
                        None => state.set_shapes(robot, shapes),
                    }
                    .map_err(|e| e.to_string())?;
                    state.point_jacobian(at, &mut j);
                    write_rows(&j, o);
                    Ok(())
                })
            }
            other => Err(value(format!("wrt = {other:?} must be \"actuators\" or \"shapes\""))),
        })
    }

    /// Inverse kinematics: the section shapes within the limits that put a backbone point (default the tip) at
    /// `position` (and, if given, its frame at `rotation`, a 3 × 3 matrix), in the base frame. Solved by
    /// sequential QP with Clarabel subproblems from `start` (shapes (n, 3); default the home shapes) and then from
    /// seeded random starts (`starts` in all) until one is within `tolerance` (m; `rotation_tolerance`, rad).
    /// Returns an `IkResult` whether or not it reached the target: check `reached` (and `reason`).
    #[pyo3(signature = (position, rotation = None, *, section = None, fraction = 1.0, start = None, starts = 12, tolerance = 1e-4, rotation_tolerance = 1e-3, seed = 1))]
    #[allow(clippy::too_many_arguments)]
    fn inverse_kinematics(
        &self,
        py: Python<'_>,
        position: ArrayIn<'_>,
        rotation: Option<ArrayIn<'_>>,
        section: Option<i64>,
        fraction: f64,
        start: Option<ArrayIn<'_>>,
        starts: usize,
        tolerance: f64,
        rotation_tolerance: f64,
        seed: u64,
    ) -> PyResult<IkResult> {
        let target = IkTarget {
            point: self.point(section, fraction)?,
            position: vector3(&position, "position")?,
            rotation: rotation.as_ref().map(|r| rotation3(r, "rotation")).transpose()?,
        };
        let start = match &start {
            Some(s) => {
                let r = rows(s, &[self.n(), 3], "start")?;
                if !r.lead.is_empty() {
                    return Err(value("start: one state of shape (n, 3), not a batch"));
                }
                let mut shapes = vec![Shape::default(); self.n()];
                shapes_of(r.row(0), &mut shapes);
                Some(shapes)
            }
            None => None,
        };
        let config = IkConfig { position_tolerance: tolerance, rotation_tolerance, starts, seed };
        let robot = &self.robot;
        guard("Robot.inverse_kinematics", || {
            let s =
                py.detach(|| ik::solve(robot, &target, start.as_deref(), &config)).map_err(|e| value(e.to_string()))?;
            Ok(IkResult {
                reason: s.reason(),
                shapes: s.shapes.iter().flat_map(|s| [s.s, s.kx, s.ky]).collect(),
                actuators: s.actuators,
                position_error: s.position_error,
                rotation_error: s.rotation_error,
                violation: s.violation,
                reached: s.reached,
                starts: s.starts,
                iterations: s.iterations,
            })
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot({:?}: {} sections, {} {} actuators)",
            self.robot.name,
            self.n(),
            self.m(),
            self.robot.kind().name()
        )
    }
}

/// A 6 × k matrix into a row-major buffer.
fn write_rows(j: &Matrix6xX<f64>, o: &mut [f64]) {
    let k = j.ncols();
    for r in 0..6 {
        for c in 0..k {
            o[r * k + c] = j[(r, c)];
        }
    }
}

/// What `Robot.inverse_kinematics` found: the best shapes over all starts, reached or not.
#[pyclass(module = "wholearm", frozen)]
pub struct IkResult {
    /// Whether the point is within the tolerances of the target and every limit holds.
    #[pyo3(get)]
    reached: bool,
    /// Why not ("cannot reach: ..."), or None.
    #[pyo3(get)]
    reason: Option<String>,
    /// Distance from the target position, m.
    #[pyo3(get)]
    position_error: f64,
    /// Angle from the target rotation, rad (0 without one).
    #[pyo3(get)]
    rotation_error: f64,
    /// The constraint residual: the largest violation of a limit row (scaled), 0 when every limit holds.
    #[pyo3(get)]
    violation: f64,
    /// Starts tried.
    #[pyo3(get)]
    starts: usize,
    /// SQP iterations over all starts.
    #[pyo3(get)]
    iterations: usize,
    shapes: Vec<f64>,
    actuators: Vec<f64>,
}

#[pymethods]
impl IkResult {
    /// The section shapes, shape (n, 3) as [s, κx, κy].
    #[getter]
    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.shapes.clone(), vec![self.shapes.len() / 3, 3])
    }

    /// Their actuator values, shape (m,).
    #[getter]
    fn actuators<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_of(py, self.actuators.clone(), vec![self.actuators.len()])
    }

    fn __repr__(&self) -> String {
        format!(
            "IkResult(reached={}, position_error={:.3e}, rotation_error={:.3e}, violation={:.1e}, starts={})",
            if self.reached { "True" } else { "False" },
            self.position_error,
            self.rotation_error,
            self.violation,
            self.starts
        )
    }
}
