//! The private extension module `lidar2d._core`. Conversion only: every algorithm lives in
//! `lidar2d-core`; the public, documented API is the Python package `lidar2d`.

mod assign;
mod cluster;
mod convert;
mod field;
mod frontend;
mod graph;
mod grid;
mod icp;
mod knn;
mod localmap;
mod maplabel;
mod matcher;
mod perceive;
mod track;
mod world;

use pyo3::prelude::*;

#[pymodule]
mod _core {
    use pyo3::prelude::*;

    #[pymodule_export]
    use super::assign::linear_assignment;
    #[pymodule_export]
    use super::cluster::{
        euclidean_clusters, free_ends, jump_segments, knn_clusters, link_along_scan,
    };
    #[pymodule_export]
    use super::field::DistanceFieldCore;
    #[pymodule_export]
    use super::frontend::FrontEnd;
    #[pymodule_export]
    use super::graph::PyPoseGraph;
    #[pymodule_export]
    use super::grid::OccupancyGridCore;
    #[pymodule_export]
    use super::icp::{voxel_mean, IcpTarget, PyIcpConfig};
    #[pymodule_export]
    use super::knn::knn;
    #[pymodule_export]
    use super::localmap::LocalMapCore;
    #[pymodule_export]
    use super::maplabel::label_with_map;
    #[pymodule_export]
    use super::matcher::{RegionCore, SubmapCore};
    #[pymodule_export]
    use super::perceive::{classify_clusters, perceive_frames};
    #[pymodule_export]
    use super::track::TrackerCore;
    #[pymodule_export]
    use super::world::World;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
