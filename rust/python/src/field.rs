//! Bindings of `lidar2d_core::field`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::field::{self, CheckConfig, DistanceField, FitConfig};
use numpy::{PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// `(pose (x, y, theta), covariance (3, 3), iterations, converged, agreement, contradiction)`.
type Tracked<'py> = (
    (f64, f64, f64),
    Bound<'py, PyArray2<f64>>,
    usize,
    bool,
    f64,
    f64,
);

/// A map's distance field with the settings of the alignment and of the checks.
#[pyclass(frozen, module = "lidar2d._core")]
pub struct DistanceFieldCore {
    inner: DistanceField,
    fit: FitConfig,
    check: CheckConfig,
}

#[pymethods]
impl DistanceFieldCore {
    /// `occupied`: `(rows, cols)` bool, row 0 at the lowest y; `fit`: `(kernel_width,
    /// max_iterations, tolerance)`; `check`: `(inlier_distance, ray_tolerance)`.
    #[new]
    fn new(
        py: Python<'_>,
        occupied: PyReadonlyArray2<'_, bool>,
        resolution: f64,
        origin: (f64, f64),
        max_distance: f64,
        fit: (f64, usize, f64),
        check: (f64, f64),
    ) -> PyResult<Self> {
        let (h, w) = (occupied.shape()[0], occupied.shape()[1]);
        let mask: Vec<bool> = occupied.as_array().iter().copied().collect();
        let inner = py
            .detach(|| {
                DistanceField::new(&mask, w, h, resolution, [origin.0, origin.1], max_distance)
            })
            .py(py)?;
        Ok(DistanceFieldCore {
            inner,
            fit: FitConfig {
                kernel_width: fit.0,
                max_iterations: fit.1,
                tolerance: fit.2,
            },
            check: CheckConfig {
                inlier_distance: check.0,
                ray_tolerance: check.1,
            },
        })
    }

    /// `(rows, cols)` float32 distances (m) of the cells, capped.
    fn distances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (w, h) = self.inner.shape();
        array2(py, self.inner.distances(), h, w)
    }

    /// Interpolated distances (m) at `(N, 2)` points (grid frame).
    fn sample<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let pts = points(py, "points", &points_)?;
        let d: Vec<f64> = py.detach(|| pts.iter().map(|&p| self.inner.distance(p)).collect());
        Ok(numpy::PyArray1::from_vec(py, d))
    }

    /// Aligns robot-frame `points` from `initial`, then checks the result against the map
    /// with beams from the sensor at `origin` (robot frame).
    fn track<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'_, f64>,
        origin: (f64, f64),
        initial: (f64, f64, f64),
    ) -> PyResult<Tracked<'py>> {
        let pts = points(py, "points", &points_)?;
        let init = [initial.0, initial.1, initial.2];
        let (fit, agreement) = py
            .detach(|| {
                let f = field::fit(&self.inner, &pts, init, &self.fit)?;
                let a = field::check(&self.inner, &pts, [origin.0, origin.1], f.pose, &self.check)?;
                Ok((f, a))
            })
            .py(py)?;
        let cov = array2(py, fit.covariance.iter().flatten().copied().collect(), 3, 3)?;
        let p = fit.pose;
        Ok((
            (p[0], p[1], p[2]),
            cov,
            fit.iterations,
            fit.converged,
            agreement.agreement,
            agreement.contradiction,
        ))
    }

    /// `(agreement, contradiction)` of robot-frame `points` at `pose`, beams from `origin`.
    fn check(
        &self,
        py: Python<'_>,
        points_: PyReadonlyArray2<'_, f64>,
        origin: (f64, f64),
        pose: (f64, f64, f64),
    ) -> PyResult<(f64, f64)> {
        let pts = points(py, "points", &points_)?;
        let a = py
            .detach(|| {
                field::check(
                    &self.inner,
                    &pts,
                    [origin.0, origin.1],
                    [pose.0, pose.1, pose.2],
                    &self.check,
                )
            })
            .py(py)?;
        Ok((a.agreement, a.contradiction))
    }
}
