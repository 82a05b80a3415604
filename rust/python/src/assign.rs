//! Bindings of `lidar2d_core::assign`.

use crate::convert::IntoPyResult;
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Matched row and column indices.
type Pairs<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>);

/// Minimum-cost assignment: `(rows (M,), cols (M,))` int64, sorted by row.
#[pyfunction]
pub fn linear_assignment<'py>(
    py: Python<'py>,
    cost: PyReadonlyArray2<'py, f64>,
) -> PyResult<Pairs<'py>> {
    let (rows, cols) = (cost.shape()[0], cost.shape()[1]);
    let data: Vec<f64> = cost.as_array().iter().copied().collect();
    let pairs = py
        .detach(|| lidar2d_core::assign::linear_assignment(&data, rows, cols))
        .py(py)?;
    let (r, c): (Vec<i64>, Vec<i64>) = pairs.iter().map(|&(r, c)| (r as i64, c as i64)).unzip();
    Ok((PyArray1::from_vec(py, r), PyArray1::from_vec(py, c)))
}
