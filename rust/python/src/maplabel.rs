//! Bindings of `lidar2d_core::maplabel`.

use crate::cluster::points_fast;
use crate::convert::{array2, value_error, IntoPyResult};
use lidar2d_core::maplabel::{self, FrameClusters, MapRules, StructureGrid};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// `(points (M, 2), labels (M,), point_offsets (F + 1,), cluster_offsets (F + 1,),
/// poses (F, 3), kinds (N,), partial (N,))`.
type PyFrames<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, i64>,
    PyReadonlyArray1<'py, i64>,
    PyReadonlyArray1<'py, i64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, i64>,
    PyReadonlyArray1<'py, bool>,
);

/// `(structure (R, C), occupied (R, C), origin (x, y), resolution)`.
type PyGrid<'py> = (
    PyReadonlyArray2<'py, i64>,
    PyReadonlyArray2<'py, bool>,
    (f64, f64),
    f64,
);

/// `(objects (S,), lengths (S,), thin (S,), map_share, longest, largest_circle)`.
type PyRules<'py> = (
    PyReadonlyArray1<'py, bool>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, bool>,
    f64,
    f64,
    f64,
);

/// Per cluster: structure, to_box, to_wall, the line `(mean x, mean y, axis, lo, hi)`, and
/// the share of its points on a mapped structure (0 unless tracked: a square or circle).
type Labels<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
);

fn offsets(py: Python<'_>, name: &str, arr: &PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
    arr.as_array()
        .iter()
        .map(|&v| {
            usize::try_from(v).map_err(|_| value_error(py, format!("{name} must be >= 0, got {v}")))
        })
        .collect()
}

/// What the map says of every cluster of a run's frames (see the core's `maplabel`).
#[pyfunction]
pub fn label_with_map<'py>(
    py: Python<'py>,
    frames: PyFrames<'py>,
    grid: PyGrid<'py>,
    rules: PyRules<'py>,
) -> PyResult<Labels<'py>> {
    let (points_, labels, point_offsets, cluster_offsets, poses_, kinds, partial) = frames;
    let points = points_fast(py, "points", &points_)?;
    let labels = labels.as_array().to_vec();
    let (po, co) = (
        offsets(py, "point_offsets", &point_offsets)?,
        offsets(py, "cluster_offsets", &cluster_offsets)?,
    );
    if poses_.shape()[1] != 3 {
        return Err(value_error(
            py,
            format!("poses must have shape (F, 3), got {:?}", poses_.shape()),
        ));
    }
    let poses: Vec<[f64; 3]> = poses_
        .as_array()
        .outer_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect();
    let (kinds, partial) = (kinds.as_array().to_vec(), partial.as_array().to_vec());
    let (structure_, occupied_, origin, resolution) = grid;
    let shape = (structure_.shape()[0], structure_.shape()[1]);
    let structure: Vec<i64> = structure_.as_array().iter().copied().collect();
    let occupied: Vec<bool> = occupied_.as_array().iter().copied().collect();
    let (objects, lengths, thin, map_share, longest, largest_circle) = rules;
    let (objects, lengths) = (objects.as_array().to_vec(), lengths.as_array().to_vec());
    let thin = thin.as_array().to_vec();
    let out = py
        .detach(|| {
            let frames = FrameClusters {
                points: &points,
                labels: &labels,
                point_offsets: &po,
                cluster_offsets: &co,
                poses: &poses,
                kinds: &kinds,
                partial: &partial,
            };
            let grid = StructureGrid {
                structure: &structure,
                occupied: &occupied,
                shape,
                origin: [origin.0, origin.1],
                resolution,
            };
            let rules = MapRules {
                objects: &objects,
                lengths: &lengths,
                thin: &thin,
                map_share,
                longest,
                largest_circle,
            };
            maplabel::label_with_map(&frames, &grid, &rules)
        })
        .py(py)?;
    let n = out.len();
    let line: Vec<f64> = out
        .iter()
        .flat_map(|l| [l.mean[0], l.mean[1], l.axis, l.lo, l.hi])
        .collect();
    Ok((
        PyArray1::from_iter(py, out.iter().map(|l| l.structure)),
        PyArray1::from_iter(py, out.iter().map(|l| l.to_box)),
        PyArray1::from_iter(py, out.iter().map(|l| l.to_wall)),
        array2(py, line, n, 5)?,
        PyArray1::from_iter(py, out.iter().map(|l| l.share)),
    ))
}
