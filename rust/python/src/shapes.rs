//! Bindings of `lidar2d_core::shapes`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::shapes::{self, ShapeParams, COLUMNS};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// Line, rectangle and circle fits of every cluster: a `(C, 19)` float64 array.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn fit_shapes<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    labels: PyReadonlyArray1<'py, i64>,
    origin: (f64, f64),
    beam_step: f64,
    max_box_side: f64,
    max_radius: f64,
    square: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pts = points(py, "points", &points_)?;
    let lab = labels.as_array().to_vec();
    let params = ShapeParams {
        origin: [origin.0, origin.1],
        beam_step,
        max_box_side,
        max_radius,
        square,
    };
    let fits = py.detach(|| shapes::fit_shapes(&pts, &lab, params)).py(py)?;
    let rows = fits.len();
    let data: Vec<f64> = fits.iter().flat_map(|f| f.row()).collect();
    array2(py, data, rows, COLUMNS.len())
}

/// The column names of [`fit_shapes`].
#[pyfunction]
pub fn shape_columns() -> Vec<&'static str> {
    COLUMNS.to_vec()
}
