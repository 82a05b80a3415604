//! Bindings of `lidar2d_core::cluster`.

use crate::convert::{points, IntoPyResult};
use lidar2d_core::cluster::{self, JumpParams, ScanLinks, SizeLimits};
use numpy::PyUntypedArrayMethods;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// Copies `(N, 2)` points, straight from memory when the array is C-contiguous.
pub(crate) fn points_fast(
    py: Python<'_>,
    name: &str,
    arr: &PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<[f64; 2]>> {
    match arr.as_slice() {
        Ok(flat) if arr.shape()[1] == 2 => Ok(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect()),
        _ => points(py, name, arr),
    }
}

fn limits(min_size: usize, max_size: Option<usize>) -> SizeLimits {
    SizeLimits {
        min_size,
        max_size: max_size.unwrap_or(usize::MAX),
    }
}

/// Grid Euclidean clustering: labels `(N,)` int64, -1 for unclustered points.
#[pyfunction]
#[pyo3(signature = (points_, tolerance, min_size=1, max_size=None))]
pub fn euclidean_clusters<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    tolerance: f64,
    min_size: usize,
    max_size: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let pts = points_fast(py, "points", &points_)?;
    let lim = limits(min_size, max_size);
    let labels = py
        .detach(|| cluster::euclidean_clusters(&pts, tolerance, lim))
        .py(py)?;
    Ok(PyArray1::from_vec(py, labels))
}

/// The paper's K-NN clustering: labels `(N,)` int64.
#[pyfunction]
#[pyo3(signature = (points_, k, tolerance, min_size=1, max_size=None))]
pub fn knn_clusters<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    k: usize,
    tolerance: f64,
    min_size: usize,
    max_size: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let pts = points_fast(py, "points", &points_)?;
    let lim = limits(min_size, max_size);
    let labels = py
        .detach(|| cluster::knn_clusters(&pts, k, tolerance, lim))
        .py(py)?;
    Ok(PyArray1::from_vec(py, labels))
}

/// Adaptive-breakpoint segmentation of an ordered scan: labels `(N,)` int64 per beam.
#[pyfunction]
#[pyo3(signature = (ranges, angles, lambda_, sigma, wrap, min_size=1, max_size=None))]
#[allow(clippy::too_many_arguments)]
pub fn jump_segments<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray1<'py, f64>,
    angles: PyReadonlyArray1<'py, f64>,
    lambda_: f64,
    sigma: f64,
    wrap: bool,
    min_size: usize,
    max_size: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let r = ranges.as_array().to_vec();
    let a = angles.as_array().to_vec();
    let params = JumpParams {
        lambda: lambda_,
        sigma,
        wrap,
    };
    let lim = limits(min_size, max_size);
    let labels = py
        .detach(|| cluster::jump_segments(&r, &a, params, lim))
        .py(py)?;
    Ok(PyArray1::from_vec(py, labels))
}

/// Clusters of an ordered scan's valid returns joined along the scan: `(N,)` int64 labels
/// of the points.
#[pyfunction]
#[pyo3(signature = (points_, beams, n_beams, labels, links, min_size=1, max_size=None))]
#[allow(clippy::too_many_arguments)]
pub fn link_along_scan<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    beams: PyReadonlyArray1<'py, i64>,
    n_beams: usize,
    labels: PyReadonlyArray1<'py, i64>,
    links: (usize, f64, f64, bool, f64),
    min_size: usize,
    max_size: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let pts = points_fast(py, "points", &points_)?;
    let b: Vec<usize> = beams
        .as_array()
        .iter()
        .map(|&v| v.max(0) as usize)
        .collect();
    let l = labels.as_array().to_vec();
    let (max_gap, spacing_ratio, sigma, wrap, sparse_length) = links;
    let params = ScanLinks {
        max_gap,
        spacing_ratio,
        sigma,
        wrap,
        sparse_length,
    };
    let lim = limits(min_size, max_size);
    let out = py
        .detach(|| cluster::link_along_scan(&pts, &b, n_beams, &l, params, lim))
        .py(py)?;
    Ok(PyArray1::from_vec(py, out))
}

/// Free ends (0, 1, 2) of each cluster of an ordered scan: `(C,)` int64.
#[pyfunction]
pub fn free_ends<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray1<'py, f64>,
    labels: PyReadonlyArray1<'py, i64>,
    margin: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let r = ranges.as_array().to_vec();
    let l = labels.as_array().to_vec();
    let ends = py.detach(|| cluster::free_ends(&r, &l, margin)).py(py)?;
    Ok(PyArray1::from_vec(py, ends))
}
