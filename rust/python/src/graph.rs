//! Bindings of `lidar2d_core::graph`.

use crate::convert::{array2, IntoPyResult};
use lidar2d_core::graph::{EdgeKind, OptimizeOptions, PoseGraph, RobustKernel};
use lidar2d_core::Error;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;

fn kind_of(kind: &str) -> lidar2d_core::Result<EdgeKind> {
    match kind {
        "odometry" => Ok(EdgeKind::Odometry),
        "loop" => Ok(EdgeKind::Loop),
        other => Err(Error::InvalidInput(format!(
            "kind must be 'odometry' or 'loop', got {other:?}"
        ))),
    }
}

/// SE(2) pose graph (see `lidar2d.PoseGraph` for the documented API).
#[pyclass(module = "lidar2d._core", name = "PoseGraph")]
#[derive(Default)]
pub struct PyPoseGraph {
    inner: PoseGraph,
}

#[pymethods]
impl PyPoseGraph {
    #[new]
    fn new() -> Self {
        Self::default()
    }

    /// An independent copy (poses, edges, fixed nodes and the cached structure).
    fn copy(&self) -> Self {
        Self {
            inner: self.inner.clone(),
        }
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn num_edges(&self) -> usize {
        self.inner.num_edges()
    }

    fn add_node(&mut self, py: Python<'_>, pose: [f64; 3]) -> PyResult<usize> {
        self.inner.add_node(pose).py(py)
    }

    fn set_pose(&mut self, py: Python<'_>, i: usize, pose: [f64; 3]) -> PyResult<()> {
        self.inner.set_pose(i, pose).py(py)
    }

    fn fix(&mut self, py: Python<'_>, i: usize) -> PyResult<()> {
        self.inner.fix(i).py(py)
    }

    fn add_edge(
        &mut self,
        py: Python<'_>,
        i: usize,
        j: usize,
        measurement: [f64; 3],
        information: [[f64; 3]; 3],
        kind: &str,
    ) -> PyResult<usize> {
        let k = kind_of(kind).py(py)?;
        self.inner
            .add_edge(i, j, measurement, information, k)
            .py(py)
    }

    fn remove_edge(&mut self, py: Python<'_>, e: usize) -> PyResult<()> {
        self.inner.remove_edge(e).py(py)
    }

    /// `(initial_error, final_error, initial_cost, final_cost, iterations, converged)`.
    fn optimize(
        &mut self,
        py: Python<'_>,
        max_iterations: usize,
        robust_kernel: Option<&str>,
        kernel_width: f64,
        relative_tolerance: f64,
    ) -> PyResult<(f64, f64, f64, f64, usize, bool)> {
        let kernel = match robust_kernel {
            None => RobustKernel::None,
            Some("huber") => RobustKernel::Huber(kernel_width),
            Some("cauchy") => RobustKernel::Cauchy(kernel_width),
            Some(other) => {
                return Err(Error::InvalidInput(format!(
                    "robust_kernel must be 'cauchy', 'huber' or None, got {other:?}"
                )))
                .py(py)
            }
        };
        let opts = OptimizeOptions {
            max_iterations,
            kernel,
            relative_tolerance,
        };
        let inner = &mut self.inner;
        let r = py.detach(|| inner.optimize(&opts)).py(py)?;
        Ok((
            r.initial_error,
            r.final_error,
            r.initial_cost,
            r.final_cost,
            r.iterations,
            r.converged,
        ))
    }

    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.inner.poses();
        array2(py, p.iter().flatten().copied().collect(), p.len(), 3)
    }

    fn fixed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(
            py,
            (0..self.inner.len())
                .map(|i| self.inner.is_fixed(i))
                .collect(),
        )
    }

    fn edge_errors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.edge_errors())
    }

    /// Active edges: `(ids (M,), ends (M, 2), measurements (M, 3), information (M, 3, 3), loop (M,))`.
    #[allow(clippy::type_complexity)]
    fn edges<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray2<i64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray3<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (mut ids, mut ends, mut meas, mut info, mut loops) =
            (vec![], vec![], vec![], vec![], vec![]);
        for (k, e) in self.inner.edges().iter().enumerate() {
            if let Some(e) = e {
                ids.push(k as i64);
                ends.extend([e.from as i64, e.to as i64]);
                meas.extend(e.measurement);
                info.extend(e.information.iter().flatten());
                loops.push(e.kind == EdgeKind::Loop);
            }
        }
        let m = ids.len();
        Ok((
            PyArray1::from_vec(py, ids),
            array2(py, ends, m, 2)?,
            array2(py, meas, m, 3)?,
            PyArray1::from_vec(py, info).reshape([m, 3, 3])?,
            PyArray1::from_vec(py, loops),
        ))
    }
}
