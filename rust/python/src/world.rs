//! Bindings of `lidar2d_core::world`.

use crate::convert::{array2, points, to_pyerr, IntoPyResult};
use lidar2d_core::world::{Circle, ShapeSpec, World as CoreWorld};
use lidar2d_core::Error;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// Two fresh numpy arrays.
type Pair<'py, A, B> = PyResult<(Bound<'py, A>, Bound<'py, B>)>;

fn invalid(py: Python<'_>, msg: String) -> PyErr {
    to_pyerr(py, Error::InvalidInput(msg))
}

/// Copies `frames` frames of circles `[x, y, radius]` (`frames * D` rows, frame after frame)
/// with the ids `ids (D,)` into owned circles.
fn circles(py: Python<'_>, ids: &[i64], rows: &[f64], frames: usize) -> PyResult<Vec<Circle>> {
    if rows.len() != 3 * ids.len() * frames {
        return Err(invalid(
            py,
            format!(
                "dynamic circles must be {frames} frame(s) of {} [x, y, radius] rows, got {} values",
                ids.len(),
                rows.len()
            ),
        ));
    }
    if ids.is_empty() {
        return Ok(Vec::new());
    }
    Ok(rows
        .chunks_exact(3)
        .enumerate()
        .map(|(k, r)| Circle {
            id: ids[k % ids.len()],
            center: [r[0], r[1]],
            radius: r[2],
        })
        .collect())
}

/// Static world of segments, boxes and circles, ray cast in Rust.
#[pyclass(frozen, module = "lidar2d._core", name = "World")]
pub struct World {
    inner: CoreWorld,
}

#[pymethods]
impl World {
    /// `kinds`: 0 segment `[x0, y0, x1, y1, _]`, 1 box `[cx, cy, w, h, angle]`, 2 circle
    /// `[cx, cy, r, _, _]`, one row of `params (N, 5)` each.
    #[new]
    fn new(
        py: Python<'_>,
        ids: PyReadonlyArray1<'_, i64>,
        kinds: PyReadonlyArray1<'_, i64>,
        params: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Self> {
        let (ids, kinds) = (ids.as_slice()?.to_vec(), kinds.as_slice()?.to_vec());
        if params.shape()[1] != 5 || ids.len() != kinds.len() || ids.len() != params.shape()[0] {
            return Err(invalid(
                py,
                "ids, kinds and params (N, 5) must agree in length".into(),
            ));
        }
        let rows = params.as_array();
        let mut specs = Vec::with_capacity(ids.len());
        for (i, r) in rows.outer_iter().enumerate() {
            let spec = match kinds[i] {
                0 => ShapeSpec::Segment {
                    a: [r[0], r[1]],
                    b: [r[2], r[3]],
                },
                1 => ShapeSpec::Box {
                    center: [r[0], r[1]],
                    size: [r[2], r[3]],
                    angle: r[4],
                },
                2 => ShapeSpec::Circle {
                    center: [r[0], r[1]],
                    radius: r[2],
                },
                k => return Err(invalid(py, format!("kinds[{i}] = {k} is not 0, 1 or 2"))),
            };
            specs.push((ids[i], spec));
        }
        let inner = py.detach(|| CoreWorld::new(&specs)).py(py)?;
        Ok(World { inner })
    }

    /// Number of static shapes.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// One ray per origin: `(ranges (N,), ids (N,))`, `+inf` / `-1` for no hit.
    fn raycast<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        max_range: f64,
        dyn_ids: PyReadonlyArray1<'py, i64>,
        dyn_circles: PyReadonlyArray2<'py, f64>,
    ) -> Pair<'py, PyArray1<f64>, PyArray1<i64>> {
        let o = points(py, "origins", &origins)?;
        let a = angles.as_slice()?.to_vec();
        let c = circles(py, dyn_ids.as_slice()?, dyn_circles.as_slice()?, 1)?;
        let (r, i) = py
            .detach(|| self.inner.raycast(&o, &a, max_range, &c))
            .py(py)?;
        Ok((PyArray1::from_vec(py, r), PyArray1::from_vec(py, i)))
    }

    /// Signed distances `(P, K + D)` from `points (P, 2)` to the static shapes then the circles
    /// `dyn_circles (D, 3)` `[x, y, r]`, and outward unit normals `(P, K + D, 2)`.
    fn surface_distances<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'py, f64>,
        dyn_circles: PyReadonlyArray2<'py, f64>,
    ) -> Pair<'py, PyArray2<f64>, PyArray3<f64>> {
        let p = points(py, "points", &points_)?;
        let rows = dyn_circles.as_slice()?;
        let ids = vec![0_i64; rows.len() / 3];
        let c = circles(py, &ids, rows, 1)?;
        let (d, n) = py.detach(|| self.inner.surface_distances(&p, &c)).py(py)?;
        let k = if p.is_empty() {
            self.inner.len() + c.len()
        } else {
            d.len() / p.len()
        };
        let flat: Vec<f64> = n.into_iter().flatten().collect();
        let normals = PyArray1::from_vec(py, flat).reshape([p.len(), k, 2])?;
        Ok((array2(py, d, p.len(), k)?, normals))
    }

    /// Scans from `poses (F, 3)` (sensor poses, world frame) with beam `angles (B,)` (sensor
    /// frame); `dyn_circles (F, D, 3)` move per frame. Returns `(ranges (F, B), ids (F, B))`.
    fn scan_batch<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        max_range: f64,
        dyn_ids: PyReadonlyArray1<'py, i64>,
        dyn_circles: PyReadonlyArray3<'py, f64>,
    ) -> Pair<'py, PyArray2<f64>, PyArray2<i64>> {
        if poses.shape()[1] != 3 {
            return Err(invalid(
                py,
                format!("poses must have shape (F, 3), got {:?}", poses.shape()),
            ));
        }
        let f = poses.shape()[0];
        let ds = dyn_circles.shape();
        if ds[0] != f || ds[2] != 3 || ds[1] != dyn_ids.len() {
            return Err(invalid(
                py,
                format!("dynamic circles must have shape ({f}, D, 3), got {ds:?}"),
            ));
        }
        let p: Vec<[f64; 3]> = poses
            .as_array()
            .outer_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        let a = angles.as_slice()?.to_vec();
        let c = circles(py, dyn_ids.as_slice()?, dyn_circles.as_slice()?, f)?;
        let (r, i) = py
            .detach(|| self.inner.scan_batch(&p, &a, max_range, &c))
            .py(py)?;
        let b = a.len();
        Ok((array2(py, r, f, b)?, array2(py, i, f, b)?))
    }

    /// Scans of a sweeping sensor: `poses (F + 1, 3)` sensor poses at the frame instants
    /// (world frame), beam `j` cast at `fractions[j]` of the way to the next instant with
    /// `angles[j]` (sensor frame); `dyn_circles (F + 1, D, 3)`. Returns `(ranges (F, B), ids
    /// (F, B))`.
    #[allow(clippy::too_many_arguments)]
    fn scan_sweep<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        fractions: PyReadonlyArray1<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        max_range: f64,
        dyn_ids: PyReadonlyArray1<'py, i64>,
        dyn_circles: PyReadonlyArray3<'py, f64>,
    ) -> Pair<'py, PyArray2<f64>, PyArray2<i64>> {
        let (ps, ds) = (poses.shape(), dyn_circles.shape());
        if ps[1] != 3 || ps[0] == 0 {
            return Err(invalid(
                py,
                format!("poses must have shape (F + 1, 3) with F >= 0, got {ps:?}"),
            ));
        }
        if ds[0] != ps[0] || ds[2] != 3 || ds[1] != dyn_ids.len() {
            return Err(invalid(
                py,
                format!(
                    "dynamic circles must have shape ({}, D, 3), got {ds:?}",
                    ps[0]
                ),
            ));
        }
        let p: Vec<[f64; 3]> = poses
            .as_array()
            .outer_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        let (s, a) = (fractions.as_slice()?.to_vec(), angles.as_slice()?.to_vec());
        let c = circles(py, dyn_ids.as_slice()?, dyn_circles.as_slice()?, ps[0])?;
        let (r, i) = py
            .detach(|| self.inner.scan_sweep(&p, &s, &a, max_range, &c))
            .py(py)?;
        let (f, b) = (ps[0] - 1, a.len());
        Ok((array2(py, r, f, b)?, array2(py, i, f, b)?))
    }
}
