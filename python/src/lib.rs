//! The Python package `wholearm` (its compiled part, `wholearm._wholearm`): the core's kinematics and controller,
//! the planners, scenarios, runs, sweeps and logs, with numpy arrays in and out. The Python part of the package
//! (`python/wholearm/__init__.py`) re-exports these and adds the `Summary` and `Report` wrappers; the type stubs
//! (`_wholearm.pyi`) document every signature.
//!
//! * [`robot`]: `Robot` (a robot file and its batched kinematics: f2, its inverse, poses, backbone points,
//!   Jacobians, inverse kinematics).
//! * [`control`]: `Controller`, `Command`, `Obstacles` (the per-tick QP; the allocation-free `tick_into`).
//! * [`sim`]: `Scenario`, `Plan`, `run_scenario`, `sweep`.
//! * [`log`]: `log_topics`, `log_channel` (a run's MCAP log as numpy arrays).
//! * [`errors`]: the exception classes, and the guard that keeps a panic from reaching Python.

mod arrays;
mod control;
mod errors;
mod log;
mod robot;
mod sim;

use pyo3::prelude::*;

/// wholearm: whole-arm planning and control of multisection continuum robots.
#[pymodule]
fn _wholearm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", wholearm_outcome::VERSION)?;
    m.add("BUILD_COMMIT", wholearm_outcome::BUILD_COMMIT)?;
    m.add("TELEMETRY_FIELDS", control::telemetry_names())?;
    m.add("STATUS_NAMES", control::STATUS_NAMES.to_vec())?;
    m.add("WholearmError", py.get_type::<errors::WholearmError>())?;
    m.add("InputFileError", py.get_type::<errors::InputFileError>())?;
    m.add("CannotDo", py.get_type::<errors::CannotDo>())?;
    m.add("LogError", py.get_type::<errors::LogError>())?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<robot::IkResult>()?;
    m.add_class::<control::Controller>()?;
    m.add_class::<control::Command>()?;
    m.add_class::<control::Obstacles>()?;
    m.add_class::<sim::Scenario>()?;
    m.add_class::<sim::Plan>()?;
    m.add_function(wrap_pyfunction!(sim::run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(log::log_topics, m)?)?;
    m.add_function(wrap_pyfunction!(log::log_channel, m)?)?;
    Ok(())
}
