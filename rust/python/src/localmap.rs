//! Bindings of `lidar2d_core::localmap`.

use crate::cluster::points_fast;
use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::localmap::{self, LocalMap};
use lidar2d_core::visibility::RangeView;
use lidar2d_core::Error;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// The keyframes of a SLAM run.
#[pyclass(module = "lidar2d._core")]
pub struct LocalMapCore {
    inner: LocalMap,
}

fn pose3(p: (f64, f64, f64)) -> [f64; 3] {
    [p.0, p.1, p.2]
}

impl LocalMapCore {
    /// The keyframes, for the front end's registration.
    pub(crate) fn map_mut(&mut self) -> &mut LocalMap {
        &mut self.inner
    }
}

#[pymethods]
impl LocalMapCore {
    #[new]
    fn new(py: Python<'_>, voxel: f64) -> PyResult<Self> {
        Ok(LocalMapCore {
            inner: LocalMap::new(voxel).py(py)?,
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Appends a keyframe: robot-frame points `(N, 2)` and its world pose.
    fn push(
        &mut self,
        py: Python<'_>,
        points_: PyReadonlyArray2<'_, f64>,
        pose: (f64, f64, f64),
    ) -> PyResult<()> {
        let pts = points(py, "points", &points_)?;
        self.inner.push(pts, pose3(pose)).py(py)
    }

    /// Replaces every keyframe's pose, `(K, 3)` in keyframe order.
    fn set_poses(&mut self, py: Python<'_>, poses: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let view = poses.as_array();
        if view.ncols() != 3 {
            return Err(Error::InvalidInput(format!(
                "poses must have shape (K, 3), got {:?}",
                view.shape()
            )))
            .py(py);
        }
        let p: Vec<[f64; 3]> = view.outer_iter().map(|r| [r[0], r[1], r[2]]).collect();
        self.inner.set_poses(&p).py(py)
    }

    /// Attaches to keyframe `k` the free space its scan saw: beam `angles` (rad, sensor
    /// frame), `ranges` (m; non-finite = no return), `window` neighbours on each side, from
    /// a sensor at `mount` (robot frame).
    fn set_view(
        &mut self,
        py: Python<'_>,
        k: usize,
        angles: PyReadonlyArray1<'_, f64>,
        ranges: PyReadonlyArray1<'_, f64>,
        window: usize,
        mount: (f64, f64, f64),
    ) -> PyResult<()> {
        let (a, r) = (angles.to_vec()?, ranges.to_vec()?);
        let view = py.detach(|| RangeView::new(&a, &r, window)).py(py)?;
        self.inner.set_view(k, view, pose3(mount)).py(py)
    }

    /// Per world point `(N, 2)`: some keyframe of `first..end` saw through it by more than
    /// `margin` m.
    fn seen_through<'py>(
        &self,
        py: Python<'py>,
        first: usize,
        end: usize,
        points_: PyReadonlyArray2<'py, f64>,
        margin: f64,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let pts = points_fast(py, "points", &points_)?;
        let flags = py
            .detach(|| self.inner.seen_through(first, end, &pts, margin))
            .py(py)?;
        Ok(PyArray1::from_vec(py, flags))
    }

    /// Removes from keyframes `first..end` (but `k`) the points keyframe `k` saw through by
    /// more than `margin` m; per keyframe that lost points, `(index, removed flags (N,))`.
    fn clear_seen_by<'py>(
        &mut self,
        py: Python<'py>,
        k: usize,
        first: usize,
        end: usize,
        margin: f64,
    ) -> PyResult<Vec<(usize, Bound<'py, PyArray1<bool>>)>> {
        let removed = py
            .detach(|| self.inner.clear_seen_by(k, first, end, margin))
            .py(py)?;
        Ok(removed
            .into_iter()
            .map(|(j, gone)| (j, PyArray1::from_vec(py, gone)))
            .collect())
    }

    /// Keyframe `k`'s points in the world frame, `(N, 2)`.
    fn world<'py>(&mut self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = self.inner.world(k).py(py)?;
        array2(py, c.iter().flatten().copied().collect(), c.len(), 2)
    }

    /// The world-frame points of keyframes `first..end` together, `(N, 2)`, in order.
    fn points<'py>(
        &mut self,
        py: Python<'py>,
        first: usize,
        end: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let clouds = self.inner.clouds(first, end).py(py)?;
        let n = clouds.iter().map(|c| c.len()).sum();
        let flat = clouds
            .iter()
            .flat_map(|c| c.iter().flatten().copied())
            .collect();
        array2(py, flat, n, 2)
    }

    /// The local map of keyframes `first..end`: the voxel means `(M, 2)` of their world
    /// points, in order.
    fn voxel_means<'py>(
        &mut self,
        py: Python<'py>,
        first: usize,
        end: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let clouds = self.inner.clouds(first, end).py(py)?;
        let voxel = self.inner.voxel();
        let means = py.detach(|| localmap::voxel_means(&clouds, voxel)).py(py)?;
        let n = means.len();
        array2(py, means.into_iter().flatten().collect(), n, 2)
    }
}
