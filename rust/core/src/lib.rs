//! lidar2d-core: the hot paths of lidar2d, free of Python.
//!
//! Modules follow the steps of the pipeline: the world is raycast by the simulated LIDAR,
//! scans are clustered and matched, and matched scans build the map.
#![warn(missing_docs)]

pub mod assign;
pub mod cluster;
pub mod cputime;
pub mod detection;
pub mod error;
pub mod field;
pub mod frontend;
pub mod graph;
pub mod grid;
pub mod icp;
pub mod knn;
pub mod localmap;
pub mod maplabel;
pub mod matcher;
pub mod paper;
pub mod perceive;
pub mod se2;
pub mod shapes;
pub mod track;
pub mod track_frames;
pub mod visibility;
pub mod voxel;
pub mod world;

#[cfg(test)]
mod testing;

pub use error::{Error, Result};
