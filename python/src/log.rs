//! Reading a run's MCAP log back as numpy arrays: every topic's fields as columns (`wholearm.read_log`). The
//! messages are decoded with the schemas the file carries (wholearm-log's reader), not with wholearm's types, so
//! a log written by another version reads the same way.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};
use wholearm_log::read;

use crate::errors::{LogError, guard};

fn log_error(e: read::ReadError) -> PyErr {
    LogError::new_err(e.to_string())
}

fn ending<'py>(py: Python<'py>, e: &read::Ending) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("finished", e.finished)?;
    d.set_item("truncated", e.truncated.clone())?;
    d.set_item("bytes", e.bytes)?;
    Ok(d)
}

/// The topics of the log at `path`: `({topic: (schema, messages)}, {"finished", "truncated", "bytes"})`.
#[pyfunction]
pub fn log_topics<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let (topics, end) = guard("log_topics", || Ok(py.detach(|| read::topics(&path))))?.map_err(log_error)?;
    let d = PyDict::new(py);
    for (topic, (schema, count)) in topics {
        d.set_item(topic, (schema, count))?;
    }
    Ok((d, ending(py, &end)?))
}

/// One topic of the log at `path` as a dict of numpy arrays: `log_time` (s), each numeric field (one value per
/// message; nested fields as `a.b`), each repeated numeric field as a 2-D array (messages × width; a list of
/// arrays when the width varies), each string field (and repeated string field) as a list; and `_ending` (`finished`, `truncated`, `bytes`).
#[pyfunction]
pub fn log_channel<'py>(py: Python<'py>, path: PathBuf, topic: String) -> PyResult<Bound<'py, PyDict>> {
    let c = guard("log_channel", || Ok(py.detach(|| read::columns(&path, &topic))))?.map_err(log_error)?;
    let d = PyDict::new(py);
    let t: Vec<f64> = c.log_time.iter().map(|&ns| ns as f64 * 1e-9).collect();
    d.set_item("log_time", PyArray1::from_vec(py, t))?;
    for (name, v) in c.numbers {
        d.set_item(name, PyArray1::from_vec(py, v))?;
    }
    for (name, rows) in c.lists {
        let width = rows.first().map_or(0, Vec::len);
        if rows.iter().all(|r| r.len() == width) {
            let n = rows.len();
            let flat: Vec<f64> = rows.into_iter().flatten().collect();
            d.set_item(name, PyArray1::from_vec(py, flat).reshape([n, width])?)?;
        } else {
            let list: Vec<_> = rows.into_iter().map(|r| PyArray1::from_vec(py, r)).collect();
            d.set_item(name, list)?;
        }
    }
    for (name, v) in c.strings {
        d.set_item(name, v)?;
    }
    for (name, v) in c.string_lists {
        d.set_item(name, v)?;
    }
    d.set_item("_ending", ending(py, &c.ending)?)?;
    Ok(d)
}
