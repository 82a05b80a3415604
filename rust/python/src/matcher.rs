//! Bindings of `lidar2d_core::matcher`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::matcher::{self, Positions, Region, Window};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

/// `(table (height, width), origin (x, y))`.
type Table<'py> = (Bound<'py, PyArray2<f32>>, (f64, f64));
/// `((x, y, theta), score)` of the best match, if any.
type Found = Option<((f64, f64, f64), f64)>;

/// The search window, read from a dict by name (`linear`, `angular`, `angular_step`,
/// `min_score`; see `matcher::Window`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct WindowArgs {
    linear: f64,
    angular: f64,
    angular_step: f64,
    min_score: f64,
}

impl From<WindowArgs> for Window {
    fn from(w: WindowArgs) -> Window {
        Window {
            linear: w.linear,
            angular: w.angular,
            angular_step: w.angular_step,
            min_score: w.min_score,
        }
    }
}

/// Robot positions a search of one submap may return (see `SubmapCore.region`).
#[pyclass(frozen, module = "lidar2d._core")]
pub struct RegionCore {
    inner: Region,
}

/// A submap lookup table with its max-pooled pyramid.
#[pyclass(frozen, module = "lidar2d._core")]
pub struct SubmapCore {
    inner: matcher::Submap,
}

#[pymethods]
impl SubmapCore {
    #[new]
    fn new(
        py: Python<'_>,
        points_: PyReadonlyArray2<'_, f64>,
        resolution: f64,
        sigma: f64,
        depth: usize,
    ) -> PyResult<Self> {
        let pts = points(py, "points", &points_)?;
        let inner = py
            .detach(|| matcher::Submap::new(&pts, resolution, sigma, depth))
            .py(py)?;
        Ok(SubmapCore { inner })
    }

    /// `(table (height, width) float32, origin (x, y))`.
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Table<'py>> {
        let (t, w, h, o) = self.inner.table();
        Ok((array2(py, t.to_vec(), h, w)?, (o[0], o[1])))
    }

    /// Best pose of `points` (robot frame) around `initial`: `((x, y, theta), score)` or None.
    fn match_scan(
        &self,
        py: Python<'_>,
        points_: PyReadonlyArray2<'_, f64>,
        initial: (f64, f64, f64),
        window: WindowArgs,
    ) -> PyResult<Found> {
        let pts = points(py, "points", &points_)?;
        let w = Window::from(window);
        let init = [initial.0, initial.1, initial.2];
        let m = py
            .detach(|| matcher::match_scan(&self.inner, &pts, init, &w))
            .py(py)?;
        Ok(m.map(|m| ((m.pose[0], m.pose[1], m.pose[2]), m.score)))
    }

    /// The cells of this table holding at least one of `positions` `(N, 2)` (world frame).
    fn region(&self, py: Python<'_>, positions: PyReadonlyArray2<'_, f64>) -> PyResult<RegionCore> {
        let pts = points(py, "positions", &positions)?;
        let inner = py.detach(|| Region::new(&self.inner, &pts)).py(py)?;
        Ok(RegionCore { inner })
    }

    /// `match_scan` over the positions in `region` (if any) and outside the discs `exclude`
    /// `[(x, y, radius)]`.
    fn match_scan_in(
        &self,
        py: Python<'_>,
        points_: PyReadonlyArray2<'_, f64>,
        initial: (f64, f64, f64),
        window: WindowArgs,
        region: Option<PyRef<'_, RegionCore>>,
        exclude: Vec<(f64, f64, f64)>,
    ) -> PyResult<Found> {
        let pts = points(py, "points", &points_)?;
        let w = Window::from(window);
        let init = [initial.0, initial.1, initial.2];
        let discs: Vec<([f64; 2], f64)> = exclude.iter().map(|e| ([e.0, e.1], e.2)).collect();
        let region = region.as_deref().map(|r| &r.inner);
        let m = py
            .detach(|| {
                let positions = Positions {
                    region,
                    exclude: &discs,
                };
                matcher::match_scan_in(&self.inner, &pts, init, &w, positions)
            })
            .py(py)?;
        Ok(m.map(|m| ((m.pose[0], m.pose[1], m.pose[2]), m.score)))
    }
}
