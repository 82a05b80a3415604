//! Bindings of `lidar2d_core::icp`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::icp::{self, Config, Kernel, Method, Target};
use lidar2d_core::Error;
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

/// `(pose (x, y, theta), covariance (3, 3), rmse, inliers, iterations, converged)`.
pub type AlignmentTuple<'py> = (
    (f64, f64, f64),
    Bound<'py, PyArray2<f64>>,
    f64,
    usize,
    usize,
    bool,
);

#[allow(clippy::too_many_arguments)]
fn config(
    method: &str,
    kernel: &str,
    kernel_width: f64,
    max_correspondence_distance: f64,
    max_iterations: usize,
    tolerance: f64,
    coarse_stride: usize,
) -> lidar2d_core::Result<Config> {
    let method = match method {
        "point_to_line" => Method::PointToLine,
        "point_to_point" => Method::PointToPoint,
        m => {
            return Err(Error::InvalidInput(format!(
                "method must be 'point_to_line' or 'point_to_point', got {m:?}"
            )))
        }
    };
    let kernel = match kernel {
        "none" => Kernel::None,
        "huber" => Kernel::Huber,
        "cauchy" => Kernel::Cauchy,
        k => {
            return Err(Error::InvalidInput(format!(
                "kernel must be 'cauchy', 'huber' or None, got {k:?}"
            )))
        }
    };
    Ok(Config {
        method,
        kernel,
        kernel_width,
        max_correspondence_distance,
        max_iterations,
        tolerance,
        coarse_stride,
    })
}

fn to_tuple<'py>(py: Python<'py>, a: icp::Alignment) -> PyResult<AlignmentTuple<'py>> {
    let p = a.pose;
    Ok((
        (p[0], p[1], p[2]),
        array2(py, a.covariance.to_vec(), 3, 3)?,
        a.rmse,
        a.inliers,
        a.iterations,
        a.converged,
    ))
}

/// A target cloud prepared for repeated ICP: its bucket grid and normals.
#[pyclass(frozen, module = "lidar2d._core")]
pub struct IcpTarget {
    pub(crate) inner: Target,
}

#[pymethods]
impl IcpTarget {
    #[new]
    fn new(py: Python<'_>, points_: PyReadonlyArray2<'_, f64>) -> PyResult<Self> {
        let pts = points(py, "target", &points_)?;
        let inner = py
            .detach(|| Target::new(&pts, icp::NORMAL_NEIGHBORS))
            .py(py)?;
        Ok(IcpTarget { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The unit normals `(N, 2)`, zero where none could be estimated.
    fn normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.normals();
        array2(py, n.iter().flatten().copied().collect(), n.len(), 2)
    }

    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (source, initial, method, kernel, kernel_width, max_correspondence_distance, max_iterations, tolerance, coarse_stride))]
    fn align<'py>(
        &self,
        py: Python<'py>,
        source: PyReadonlyArray2<'py, f64>,
        initial: (f64, f64, f64),
        method: &str,
        kernel: &str,
        kernel_width: f64,
        max_correspondence_distance: f64,
        max_iterations: usize,
        tolerance: f64,
        coarse_stride: usize,
    ) -> PyResult<AlignmentTuple<'py>> {
        let src = points(py, "source", &source)?;
        let cfg = config(
            method,
            kernel,
            kernel_width,
            max_correspondence_distance,
            max_iterations,
            tolerance,
            coarse_stride,
        )
        .py(py)?;
        let init = [initial.0, initial.1, initial.2];
        let a = py
            .detach(|| icp::align(&src, &self.inner, init, &cfg))
            .py(py)?;
        to_tuple(py, a)
    }
}

/// `(M, 2)` one point per `size` m square cell, the mean of those in it (cells in key order).
#[pyfunction]
pub fn voxel_mean<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    size: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pts = points(py, "points", &points_)?;
    let out = py.detach(|| icp::voxel_mean(&pts, size)).py(py)?;
    let n = out.len();
    array2(py, out.into_iter().flatten().collect(), n, 2)
}
