//! Bindings of `lidar2d_core::knn`.

use crate::cluster::points_fast;
use crate::convert::{array2, IntoPyResult};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

/// Distances and indices of the neighbours.
type Neighbours<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// Exact k nearest neighbours: `(distances (Q, k) float64, indices (Q, k) int64)`.
#[pyfunction]
pub fn knn<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    queries: PyReadonlyArray2<'py, f64>,
    k: usize,
) -> PyResult<Neighbours<'py>> {
    let pts = points_fast(py, "points", &points_)?;
    let qs = points_fast(py, "queries", &queries)?;
    let (d, i) = py.detach(|| lidar2d_core::knn::knn(&pts, &qs, k)).py(py)?;
    let idx: Vec<i64> = i.into_iter().map(|v| v as i64).collect();
    Ok((array2(py, d, qs.len(), k)?, array2(py, idx, qs.len(), k)?))
}
