//! The private extension module `lidar2d._core`. Conversion only: every algorithm lives in
//! `lidar2d-core`; the public, documented API is the Python package `lidar2d`.

mod convert;
mod knn;
mod world;

use pyo3::prelude::*;

#[pymodule]
mod _core {
    use pyo3::prelude::*;

    #[pymodule_export]
    use super::knn::knn;
    #[pymodule_export]
    use super::world::World;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
