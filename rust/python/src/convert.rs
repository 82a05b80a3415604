//! numpy <-> Rust conversions and the one mapping of core errors to Python exceptions.
//!
//! Inputs are copied into owned vectors before the GIL is released: a numpy borrow does not
//! stop another thread from writing the array while we compute.

use lidar2d_core::Error;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Raises the Python exception of `lidar2d.errors` that matches a core error.
pub fn to_pyerr(py: Python<'_>, err: Error) -> PyErr {
    let Error::InvalidInput(msg) = err;
    match py
        .import("lidar2d.errors")
        .and_then(|m| m.getattr("InvalidInputError"))
    {
        Ok(cls) => PyErr::from_value(
            cls.call1((msg,))
                .unwrap_or_else(|e| e.into_value(py).into_bound(py).into_any()),
        ),
        Err(e) => e,
    }
}

/// Extension trait: `result.py(py)?` converts a core result into a Python one.
pub trait IntoPyResult<T> {
    /// Maps the error with [`to_pyerr`].
    fn py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for lidar2d_core::Result<T> {
    fn py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_pyerr(py, e))
    }
}

/// An `InvalidInputError` with `msg`, for checks made in the bindings.
pub fn value_error(py: Python<'_>, msg: String) -> PyErr {
    to_pyerr(py, Error::InvalidInput(msg))
}

/// Copies an `(N, 2)` float64 array into owned points.
pub fn points(
    py: Python<'_>,
    name: &str,
    arr: &PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<[f64; 2]>> {
    let shape = arr.shape();
    if shape[1] != 2 {
        return Err(value_error(
            py,
            format!("{name} must have shape (N, 2), got {shape:?}"),
        ));
    }
    let view = arr.as_array();
    Ok(view.outer_iter().map(|r| [r[0], r[1]]).collect())
}

/// A fresh `(rows, cols)` numpy array from row-major data.
pub fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, numpy::PyArray2<T>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}
