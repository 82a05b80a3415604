//! Bindings of `lidar2d_core::frontend`.

use crate::cluster::points_fast;
use crate::convert::{array2, IntoPyResult};
use crate::icp::PyIcpConfig;
use crate::localmap::LocalMapCore;
use lidar2d_core::frontend::{self, Config, MovingConfig};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

/// `(pose (x, y, theta), fallback reason or None, pose relative to the last keyframe,
/// keyframe, still flags (N,) or None)`.
type RegistrationTuple<'py> = (
    [f64; 3],
    Option<String>,
    [f64; 3],
    bool,
    Option<Bound<'py, PyArray1<bool>>>,
);

/// `(points (N, 2), beams (N,))`.
type RobotPoints<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>);

/// SLAM's per-scan front end with its settings (validated by `lidar2d.SlamConfig`).
#[pyclass(frozen, module = "lidar2d._core")]
pub struct FrontEnd {
    cfg: Config,
}

#[pymethods]
impl FrontEnd {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (icp, coarse_icp, coarse_turn, max_correction, min_inlier_fraction, clean_inlier_fraction, outmatch_ratio, degeneracy_ratio, min_points, moving, local_map_keyframes, movement_threshold, polish=None))]
    fn new(
        icp: &PyIcpConfig,
        coarse_icp: &PyIcpConfig,
        coarse_turn: f64,
        max_correction: (f64, f64),
        min_inlier_fraction: f64,
        clean_inlier_fraction: f64,
        outmatch_ratio: f64,
        degeneracy_ratio: f64,
        min_points: usize,
        moving: Option<(f64, f64)>,
        local_map_keyframes: usize,
        movement_threshold: (f64, f64),
        polish: Option<PyRef<'_, PyIcpConfig>>,
    ) -> Self {
        let moving = moving.map(|(margin, max_fraction)| MovingConfig {
            margin,
            max_fraction,
        });
        FrontEnd {
            cfg: Config {
                icp: *icp.config(),
                coarse_icp: *coarse_icp.config(),
                polish: polish.map(|p| *p.config()),
                coarse_turn,
                max_correction,
                min_inlier_fraction,
                clean_inlier_fraction,
                outmatch_ratio,
                degeneracy_ratio,
                min_points,
                moving,
                local_map_keyframes,
                movement_threshold,
            },
        }
    }

    /// The motion predictions after the scan at `last`, most trusted first: the odometry
    /// increment `(before, now)`, constant velocity from `prev`, standing still.
    #[staticmethod]
    #[pyo3(signature = (last, prev=None, odometry=None))]
    fn predict(
        last: [f64; 3],
        prev: Option<[f64; 3]>,
        odometry: Option<([f64; 3], [f64; 3])>,
    ) -> Vec<[f64; 3]> {
        frontend::predict(last, prev, odometry)
    }

    /// A scan's valid returns in the robot frame `(N, 2)` and their beams `(N,)`: `ranges`
    /// within `min_range..=max_range`, beam `cos` and `sin`, the sensor's `mount`, and the
    /// robot-frame `velocity` with the `beam_times` to undo the motion during the sweep.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (ranges, cos, sin, min_range, max_range, mount, velocity=None, beam_times=None))]
    fn robot_points<'py>(
        py: Python<'py>,
        ranges: PyReadonlyArray1<'py, f64>,
        cos: PyReadonlyArray1<'py, f64>,
        sin: PyReadonlyArray1<'py, f64>,
        min_range: f64,
        max_range: f64,
        mount: [f64; 3],
        velocity: Option<[f64; 3]>,
        beam_times: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<RobotPoints<'py>> {
        let (r, c, s) = (ranges.as_slice()?, cos.as_slice()?, sin.as_slice()?);
        let times = beam_times.as_ref().map(|t| t.as_slice()).transpose()?;
        let motion = velocity.zip(times);
        let (points, beams) = py
            .detach(|| frontend::robot_points(r, c, s, min_range, max_range, mount, motion))
            .py(py)?;
        let n = points.len();
        let beams = beams.into_iter().map(|b| b as i64).collect();
        Ok((
            array2(py, points.into_iter().flatten().collect(), n, 2)?,
            PyArray1::from_vec(py, beams),
        ))
    }

    /// Registers a scan's robot-frame `points` `(N, 2)` against the local map of `keyframes`
    /// from the motion `guesses` (most trusted first); `last` is the previous scan's pose.
    fn register<'py>(
        &self,
        py: Python<'py>,
        keyframes: &mut LocalMapCore,
        points: numpy::PyReadonlyArray2<'py, f64>,
        guesses: Vec<[f64; 3]>,
        last: [f64; 3],
    ) -> PyResult<RegistrationTuple<'py>> {
        let pts = points_fast(py, "points", &points)?;
        let map = keyframes.map_mut();
        let r = py
            .detach(|| frontend::register(map, &self.cfg, &pts, &guesses, last))
            .py(py)?;
        let still = r.keyframe.then(|| PyArray1::from_vec(py, r.still));
        Ok((r.pose, r.fallback, r.relative, r.keyframe, still))
    }
}
