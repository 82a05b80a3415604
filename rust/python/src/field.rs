//! Bindings of `lidar2d_core::field`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::field::{self, CheckConfig, DistanceField, FitConfig, TrackConfig};
use numpy::{PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// `(pose (x, y, theta), covariance (3, 3), agreement, contradiction)`.
type Fitted<'py> = ((f64, f64, f64), Bound<'py, PyArray2<f64>>, f64, f64);
/// `(index of the kept guess or -1, pose, covariance (3, 3), agreement, contradiction)`.
type Tracked<'py> = (i64, (f64, f64, f64), Bound<'py, PyArray2<f64>>, f64, f64);

/// A map's walls with the settings of the alignment, the checks and the acceptance.
#[pyclass(frozen, module = "lidar2d._core")]
pub struct DistanceFieldCore {
    inner: DistanceField,
    config: TrackConfig,
}

#[pymethods]
impl DistanceFieldCore {
    /// `occupied`: `(rows, cols)` bool, row 0 at the lowest y; `fit`: `(kernel_width,
    /// max_iterations, tolerance)`; `accept`: `(inlier_distance, ray_tolerance,
    /// min_agreement, max_contradiction, window (m), angular window (rad))`.
    #[new]
    fn new(
        py: Python<'_>,
        occupied: PyReadonlyArray2<'_, bool>,
        resolution: f64,
        origin: (f64, f64),
        max_distance: f64,
        fit: (f64, usize, f64),
        accept: (f64, f64, f64, f64, f64, f64),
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
            config: TrackConfig {
                fit: FitConfig {
                    kernel_width: fit.0,
                    max_iterations: fit.1,
                    tolerance: fit.2,
                },
                check: CheckConfig {
                    inlier_distance: accept.0,
                    ray_tolerance: accept.1,
                },
                min_agreement: accept.2,
                max_contradiction: accept.3,
                window: [accept.4, accept.5],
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
    fn fit<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'_, f64>,
        origin: (f64, f64),
        initial: (f64, f64, f64),
    ) -> PyResult<Fitted<'py>> {
        let pts = points(py, "points", &points_)?;
        let init = [initial.0, initial.1, initial.2];
        let c = &self.config;
        let (fit, agreement) = py
            .detach(|| {
                let f = field::fit(&self.inner, &pts, init, &c.fit)?;
                let a = field::check(&self.inner, &pts, [origin.0, origin.1], f.pose, &c.check)?;
                Ok((f, a))
            })
            .py(py)?;
        let cov = array2(py, fit.covariance.iter().flatten().copied().collect(), 3, 3)?;
        let p = fit.pose;
        Ok((
            (p[0], p[1], p[2]),
            cov,
            agreement.agreement,
            agreement.contradiction,
        ))
    }

    /// One tracking step: aligns from each of `guesses` `(K, 3)` in turn and keeps the first
    /// fit that fits the map near its guess.
    fn track<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'_, f64>,
        origin: (f64, f64),
        guesses: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Tracked<'py>> {
        let pts = points(py, "points", &points_)?;
        let g = guesses.as_array();
        if g.ncols() != 3 {
            let msg = format!("guesses must have shape (K, 3), got {:?}", g.shape());
            return Err(crate::convert::to_pyerr(
                py,
                lidar2d_core::Error::InvalidInput(msg),
            ));
        }
        let guesses: Vec<[f64; 3]> = g.outer_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let t = py
            .detach(|| {
                field::track(
                    &self.inner,
                    &pts,
                    [origin.0, origin.1],
                    &guesses,
                    &self.config,
                )
            })
            .py(py)?;
        let cov = array2(
            py,
            t.fit.covariance.iter().flatten().copied().collect(),
            3,
            3,
        )?;
        let p = t.fit.pose;
        let kept = t.accepted.map_or(-1, |k| k as i64);
        Ok((
            kept,
            (p[0], p[1], p[2]),
            cov,
            t.agreement.agreement,
            t.agreement.contradiction,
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
                    &self.config.check,
                )
            })
            .py(py)?;
        Ok((a.agreement, a.contradiction))
    }
}
