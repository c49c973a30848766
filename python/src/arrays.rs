//! numpy arrays in and out: batches of rows (an array of shape `(..., *trailing)`, each leading index one state),
//! the output arrays the batched functions fill, poses as 4 × 4 matrices, and the in-place output arrays of the
//! controller's tick.

use std::borrow::Cow;

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use numpy::{AllowTypeChange, PyArray1, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use wholearm_core::kinematics::rotation;

use crate::errors::value;

/// An array-like argument as float64 (lists, tuples and arrays of any number type are converted).
pub type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A batch of states: `count` rows of `width` values each, and the leading shape they came in.
pub struct Rows<'a> {
    /// The leading dimensions (empty for a single state).
    pub lead: Vec<usize>,
    /// Row-major values, `count × width`.
    pub data: Cow<'a, [f64]>,
    /// Values per row.
    pub width: usize,
}

impl Rows<'_> {
    /// Number of rows.
    pub fn count(&self) -> usize {
        self.data.len() / self.width.max(1)
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// The output shape for rows of `trailing` dimensions.
    pub fn shape(&self, trailing: &[usize]) -> Vec<usize> {
        self.lead.iter().chain(trailing).copied().collect()
    }
}

/// The rows of `array`, whose shape must end in `trailing` (`name` names it in errors).
pub fn rows<'a>(array: &'a ArrayIn<'_>, trailing: &[usize], name: &str) -> PyResult<Rows<'a>> {
    let shape = array.shape();
    let k = trailing.len();
    if shape.len() < k || shape[shape.len() - k..] != *trailing {
        return Err(value(format!(
            "{name}: shape {shape:?} must end in {trailing:?} (one state, or a batch of shape (..., {}))",
            trailing.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
        )));
    }
    let data = match array.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(array.as_array().iter().copied().collect()),
    };
    Ok(Rows { lead: shape[..shape.len() - k].to_vec(), data, width: trailing.iter().product() })
}

/// A float64 array of `shape` holding `values` (row-major).
pub fn array_of<'py>(py: Python<'py>, values: Vec<f64>, shape: Vec<usize>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, values).reshape(shape)
}

/// What a batched function does with a state it cannot evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnInvalid {
    /// Raise, naming the state and the reason.
    Raise,
    /// Fill that state's output with NaN and go on.
    Nan,
}

impl OnInvalid {
    /// From the keyword argument's text.
    pub fn parse(text: &str) -> PyResult<OnInvalid> {
        match text {
            "raise" => Ok(OnInvalid::Raise),
            "nan" => Ok(OnInvalid::Nan),
            other => Err(value(format!("on_invalid = {other:?} must be \"raise\" or \"nan\""))),
        }
    }
}

/// The error of state `i` of `count` (or of the one state).
pub fn state_error(i: usize, rows: &Rows, e: impl std::fmt::Display) -> PyErr {
    if rows.lead.is_empty() { value(e.to_string()) } else { value(format!("state {i} (flat index): {e}")) }
}

/// A pose as a row-major 4 × 4 homogeneous matrix.
pub fn write_pose(pose: &IsometryMatrix3<f64>, out: &mut [f64]) {
    let r = pose.rotation.matrix();
    let t = pose.translation.vector;
    for i in 0..3 {
        out[4 * i] = r[(i, 0)];
        out[4 * i + 1] = r[(i, 1)];
        out[4 * i + 2] = r[(i, 2)];
        out[4 * i + 3] = t[i];
    }
    out[12..16].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
}

/// A 3-vector argument.
pub fn vector3(a: &ArrayIn<'_>, name: &str) -> PyResult<Vector3<f64>> {
    let r = rows(a, &[3], name)?;
    if r.count() != 1 || !r.lead.is_empty() {
        return Err(value(format!("{name}: shape {:?} must be (3,)", a.shape())));
    }
    let v = Vector3::from_column_slice(r.row(0));
    if !v.iter().all(|x| x.is_finite()) {
        return Err(value(format!("{name} = {:?} must be finite", v.as_slice())));
    }
    Ok(v)
}

/// A rotation given as a 3 × 3 matrix, checked to be one.
pub fn rotation3(a: &ArrayIn<'_>, name: &str) -> PyResult<Matrix3<f64>> {
    let r = rows(a, &[3, 3], name)?;
    if r.count() != 1 || !r.lead.is_empty() {
        return Err(value(format!("{name}: shape {:?} must be (3, 3)", a.shape())));
    }
    let m = Matrix3::from_row_slice(r.row(0));
    if !rotation::is_proper(&m) {
        return Err(value(format!("{name} must be a proper rotation matrix (orthonormal, determinant +1)")));
    }
    Ok(m)
}

/// A pose given as a 4 × 4 homogeneous matrix.
pub fn pose4(a: &ArrayIn<'_>, name: &str) -> PyResult<IsometryMatrix3<f64>> {
    let r = rows(a, &[4, 4], name)?;
    if r.count() != 1 || !r.lead.is_empty() {
        return Err(value(format!("{name}: shape {:?} must be (4, 4)", a.shape())));
    }
    let m = r.row(0);
    if m[12..16] != [0.0, 0.0, 0.0, 1.0] {
        return Err(value(format!("{name}: the last row {:?} must be [0, 0, 0, 1]", &m[12..16])));
    }
    let rot = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let t = Vector3::new(m[3], m[7], m[11]);
    if !(t.iter().all(|x| x.is_finite()) && rotation::is_proper(&rot)) {
        return Err(value(format!("{name} must be a finite rigid transform (its rotation orthonormal, det +1)")));
    }
    Ok(IsometryMatrix3::from_parts(Translation3::from(t), Rotation3::from_matrix_unchecked(rot)))
}
