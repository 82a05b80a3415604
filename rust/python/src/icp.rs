//! Bindings of `lidar2d_core::icp`.

use crate::convert::{array2, points, IntoPyResult};
use lidar2d_core::icp::{self, Config, Kernel, Method, Target};
use lidar2d_core::voxel;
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

fn method_name(m: Method) -> &'static str {
    match m {
        Method::PointToLine => "point_to_line",
        Method::PointToPoint => "point_to_point",
    }
}

fn kernel_name(k: Kernel) -> Option<&'static str> {
    match k {
        Kernel::None => None,
        Kernel::Huber => Some("huber"),
        Kernel::Cauchy => Some("cauchy"),
    }
}

/// `lidar2d.IcpConfig`, read attribute by attribute (the Python class validates it).
#[derive(FromPyObject)]
struct Fields {
    #[pyo3(attribute)]
    method: String,
    #[pyo3(attribute)]
    kernel: Option<String>,
    #[pyo3(attribute)]
    kernel_width: f64,
    #[pyo3(attribute)]
    max_correspondence_distance: f64,
    #[pyo3(attribute)]
    max_iterations: usize,
    #[pyo3(attribute)]
    tolerance: f64,
    #[pyo3(attribute)]
    coarse_stride: usize,
}

impl TryFrom<Fields> for Config {
    type Error = Error;

    fn try_from(f: Fields) -> lidar2d_core::Result<Config> {
        let method = match f.method.as_str() {
            "point_to_line" => Method::PointToLine,
            "point_to_point" => Method::PointToPoint,
            m => {
                return Err(Error::InvalidInput(format!(
                    "method must be 'point_to_line' or 'point_to_point', got {m:?}"
                )))
            }
        };
        let kernel = match f.kernel.as_deref() {
            None => Kernel::None,
            Some("huber") => Kernel::Huber,
            Some("cauchy") => Kernel::Cauchy,
            Some(k) => {
                return Err(Error::InvalidInput(format!(
                    "kernel must be 'cauchy', 'huber' or None, got {k:?}"
                )))
            }
        };
        let cfg = Config {
            method,
            kernel,
            kernel_width: f.kernel_width,
            max_correspondence_distance: f.max_correspondence_distance,
            max_iterations: f.max_iterations,
            tolerance: f.tolerance,
            coarse_stride: f.coarse_stride,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// The core `icp::Config`, converted once from a `lidar2d.IcpConfig` and then passed whole
/// to every alignment. `IcpConfig.default()` is the one place the defaults are written.
#[pyclass(frozen, module = "lidar2d._core", name = "IcpConfig")]
pub struct PyIcpConfig {
    inner: Config,
}

impl PyIcpConfig {
    /// The core settings.
    pub(crate) fn config(&self) -> &Config {
        &self.inner
    }
}

#[pymethods]
impl PyIcpConfig {
    /// Reads `config`'s attributes (`method`, `kernel`, `kernel_width`, ...).
    #[new]
    fn new(py: Python<'_>, config: Fields) -> PyResult<Self> {
        let inner = Config::try_from(config).py(py)?;
        Ok(PyIcpConfig { inner })
    }

    /// The core's defaults (`icp::Config::default()`).
    #[staticmethod]
    fn default() -> Self {
        PyIcpConfig {
            inner: Config::default(),
        }
    }

    #[getter]
    fn method(&self) -> &'static str {
        method_name(self.inner.method)
    }

    #[getter]
    fn kernel(&self) -> Option<&'static str> {
        kernel_name(self.inner.kernel)
    }

    #[getter]
    fn kernel_width(&self) -> f64 {
        self.inner.kernel_width
    }

    #[getter]
    fn max_correspondence_distance(&self) -> f64 {
        self.inner.max_correspondence_distance
    }

    #[getter]
    fn max_iterations(&self) -> usize {
        self.inner.max_iterations
    }

    #[getter]
    fn tolerance(&self) -> f64 {
        self.inner.tolerance
    }

    #[getter]
    fn coarse_stride(&self) -> usize {
        self.inner.coarse_stride
    }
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
    inner: Target,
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

    /// Aligns `source` starting from `initial` with the settings of `config`.
    fn align<'py>(
        &self,
        py: Python<'py>,
        source: PyReadonlyArray2<'py, f64>,
        initial: (f64, f64, f64),
        config: &PyIcpConfig,
    ) -> PyResult<AlignmentTuple<'py>> {
        let src = points(py, "source", &source)?;
        let init = [initial.0, initial.1, initial.2];
        let cfg = &config.inner;
        let a = py
            .detach(|| icp::align(&src, &self.inner, init, cfg))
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
    let out = py.detach(|| voxel::voxel_mean(&pts, size)).py(py)?;
    let n = out.len();
    array2(py, out.into_iter().flatten().collect(), n, 2)
}
