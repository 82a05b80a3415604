//! Bindings of `lidar2d_core::grid`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::grid::{self, Params};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// A growing log-odds occupancy grid (world frame).
#[pyclass(module = "lidar2d._core")]
pub struct OccupancyGridCore {
    inner: grid::OccupancyGrid,
}

#[pymethods]
impl OccupancyGridCore {
    #[new]
    fn new(
        py: Python<'_>,
        resolution: f64,
        hit: f32,
        miss: f32,
        min: f32,
        max: f32,
    ) -> PyResult<Self> {
        let inner = grid::OccupancyGrid::new(
            resolution,
            Params {
                hit,
                miss,
                min,
                max,
            },
        )
        .py(py)?;
        Ok(OccupancyGridCore { inner })
    }

    /// A grid holding `logodds` `(rows, cols)` whose first cell has cell index `lower`.
    #[staticmethod]
    fn from_logodds(
        py: Python<'_>,
        resolution: f64,
        params: (f32, f32, f32, f32),
        lower: (i64, i64),
        logodds: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Self> {
        let (h, w) = (logodds.shape()[0], logodds.shape()[1]);
        let cells: Vec<f32> = logodds.as_array().iter().copied().collect();
        let params = Params {
            hit: params.0,
            miss: params.1,
            min: params.2,
            max: params.3,
        };
        let inner =
            grid::OccupancyGrid::from_logodds(resolution, params, [lower.0, lower.1], w, h, cells)
                .py(py)?;
        Ok(OccupancyGridCore { inner })
    }

    fn insert_scan(
        &mut self,
        py: Python<'_>,
        origin: (f64, f64),
        ends: PyReadonlyArray2<'_, f64>,
        hits: PyReadonlyArray1<'_, bool>,
    ) -> PyResult<()> {
        let e = points(py, "ends", &ends)?;
        let h: Vec<bool> = hits.as_array().to_vec();
        let inner = &mut self.inner;
        py.detach(|| inner.insert_scan([origin.0, origin.1], &e, &h))
            .py(py)
    }

    fn clear(&mut self) {
        self.inner.clear();
    }

    /// `(height, width)` float32 log-odds, row 0 at the lowest y.
    fn logodds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (w, h) = self.inner.shape();
        array2(py, self.inner.logodds().to_vec(), h, w)
    }

    /// `(height, width)` float32 log-odds of the surface layer, laid out as `logodds`.
    fn surface<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (w, h) = self.inner.shape();
        array2(py, self.inner.surface().to_vec(), h, w)
    }

    /// World coordinates (m) of the lower-left corner.
    fn origin(&self) -> (f64, f64) {
        let o = self.inner.origin();
        (o[0], o[1])
    }

    fn resolution(&self) -> f64 {
        self.inner.resolution()
    }
}
