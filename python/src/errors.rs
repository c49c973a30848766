//! Rust errors as Python exceptions, with the Rust message unchanged (file, line, field, value), and the guard
//! that keeps a panic inside wholearm from reaching Python.
//!
//! The classes: `WholearmError` (every error of wholearm), `InputFileError` (a robot, scenario or point file that
//! cannot be loaded: attributes `path`, `line`, `field`, `value` where the error has them), `CannotDo` (a planner
//! refused the task before the arm moved: attribute `reason`) and `LogError` (a log that cannot be read). Bad
//! arrays (wrong shape, non-finite values) are `ValueError`s.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyAnyMethods;
use wholearm_core::file::FileError;

pyo3::create_exception!(wholearm, WholearmError, PyException, "Every error wholearm raises derives from this.");
pyo3::create_exception!(
    wholearm,
    InputFileError,
    WholearmError,
    "A robot, scenario or point file (or text) that cannot be loaded: the message names the file, line, field and \
     value; the attributes `path`, `line`, `field` and `value` hold them (None where the error has none)."
);
pyo3::create_exception!(
    wholearm,
    CannotDo,
    WholearmError,
    "A planner refused the task before the arm moved; `reason` says why."
);
pyo3::create_exception!(wholearm, LogError, WholearmError, "A log that cannot be read.");

/// A `FileError` as `InputFileError`, with its parts as attributes.
pub fn file_error(py: Python<'_>, e: &FileError) -> PyErr {
    let err = InputFileError::new_err(e.to_string());
    let (path, line, field, value): (Option<&str>, Option<usize>, Option<&str>, Option<String>) = match e {
        FileError::Io { path, .. } | FileError::TooLarge { path, .. } => (Some(path), None, None, None),
        FileError::Syntax { path, line, .. } => (Some(path), Some(*line), None, None),
        FileError::Invalid { path, line, field, value, .. } => (Some(path), *line, Some(field.as_str()), value.clone()),
        _ => (None, None, None, None),
    };
    let v = err.value(py);
    // Setting attributes on a fresh exception instance cannot fail short of memory exhaustion; the message
    // carries the same facts if it did.
    let _ = v.setattr("path", path);
    let _ = v.setattr("line", line);
    let _ = v.setattr("field", field);
    let _ = v.setattr("value", value);
    err
}

/// A planner's refusal as `CannotDo`, with `reason`.
pub fn cannot_do(py: Python<'_>, reason: &str) -> PyErr {
    let err = CannotDo::new_err(format!("cannot do: {reason}"));
    let _ = err.value(py).setattr("reason", reason);
    err
}

/// Any other wholearm error.
pub fn wholearm(e: impl std::fmt::Display) -> PyErr {
    WholearmError::new_err(e.to_string())
}

/// A bad argument.
pub fn value(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Runs `f`, turning a panic inside wholearm into a `WholearmError` naming it as a bug (no panic reaches Python).
pub fn guard<T>(what: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let text = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            Err(WholearmError::new_err(format!("{what}: internal error in wholearm (a bug; please report it): {text}")))
        }
    }
}
