//! Bindings of `lidar2d_core::shapes`.

use crate::cluster::points_fast;
use crate::convert::{array2, IntoPyResult};
use lidar2d_core::shapes::{self, DecideParams, ShapeParams};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// Fits and the class decision of every cluster: `(choice (C,) int64, rows (C, 8) float64 of
/// centre x, centre y, size0, size1, size2, residual, angle, faces; n_size (C,) int64)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (points_, labels, origin, beam_step, max_box_side, max_radius, square, tol, min_box_side, free_ends=None))]
pub fn classify_shapes<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    labels: PyReadonlyArray1<'py, i64>,
    origin: (f64, f64),
    beam_step: f64,
    max_box_side: f64,
    max_radius: f64,
    square: bool,
    tol: f64,
    min_box_side: f64,
    free_ends: Option<PyReadonlyArray1<'py, i64>>,
) -> PyResult<Decided<'py>> {
    let pts = points_fast(py, "points", &points_)?;
    let lab = labels.as_array().to_vec();
    let ends: Option<Vec<i64>> = free_ends.map(|e| e.as_array().to_vec());
    let origin = [origin.0, origin.1];
    let params = ShapeParams {
        origin,
        beam_step,
        max_box_side,
        max_radius,
        square,
    };
    let decide = DecideParams {
        tol,
        min_box_side,
        max_box_side,
        max_radius,
    };
    let (decisions, fits) = py
        .detach(|| {
            let fits = shapes::fit_shapes(&pts, &lab, params)?;
            shapes::decide(&fits, ends.as_deref(), origin, decide).map(|d| (d, fits))
        })
        .py(py)?;
    let n = decisions.len();
    let choice: Vec<i64> = decisions.iter().map(|d| d.choice as i64).collect();
    let n_size: Vec<i64> = decisions.iter().map(|d| d.n_size as i64).collect();
    let rows: Vec<f64> = decisions
        .iter()
        .zip(&fits)
        .flat_map(|(d, f)| {
            [
                d.center[0],
                d.center[1],
                d.size[0],
                d.size[1],
                d.size[2],
                d.residual,
                d.angle,
                f.rect_faces as f64,
            ]
        })
        .collect();
    Ok((
        PyArray1::from_vec(py, choice),
        array2(py, rows, n, 8)?,
        PyArray1::from_vec(py, n_size),
    ))
}

/// Class codes, the decided rows and the sizes in use.
type Decided<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
);
