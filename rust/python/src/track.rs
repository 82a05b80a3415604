//! Bindings of `lidar2d_core::track`.

use crate::convert::{array2, value_error, IntoPyResult};
use lidar2d_core::track::{Tracker, TrackerParams};
use lidar2d_core::track_frames::{track_frames, FrameSettings, Frames};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Track rows of consecutive frames: offsets (F + 1), ids, states (T, 4), covariances
/// (T, 16), `(hits, misses, age, kind)` (T, 4), `(moving, confirmed, size partial)` (T, 3),
/// sizes (T, 3), matched detection (an index into the frame's detections, -1: none).
type Rows<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
);

/// The detections after the track classes: classes (D,), sizes (D, 3), size lengths (D,),
/// and which frames changed (F,).
type Relabelled<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<bool>>,
);

/// The tracking engine of `lidar2d.Tracker`.
#[pyclass(module = "lidar2d._core", name = "TrackerCore")]
pub struct TrackerCore {
    inner: Tracker,
}

#[pymethods]
impl TrackerCore {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        gate: f64,
        measurement_noise: f64,
        acceleration_noise: f64,
        initial_speed_std: f64,
        confirm_hits: u32,
        max_misses: u32,
        moving_speed: f64,
        static_speed: f64,
        min_age_moving: u32,
        kind_mismatch_cost: f64,
        occluded_noise: f64,
        static_share: f64,
    ) -> PyResult<Self> {
        let params = TrackerParams {
            gate,
            measurement_noise,
            acceleration_noise,
            initial_speed_std,
            confirm_hits,
            max_misses,
            moving_speed,
            static_speed,
            min_age_moving,
            kind_mismatch_cost,
            occluded_noise,
            static_share,
        };
        Ok(TrackerCore {
            inner: Tracker::new(params).py(py)?,
        })
    }

    /// Frames in order (see `lidar2d_core::track_frames`): row offsets `offsets (F + 1,)`
    /// of the concatenated detections, robot `poses (F, 3)` (world frame), `times (F,)`
    /// (s); per detection its class `kinds` (`KINDS` of `lidar2d.perception.detections`),
    /// `centers (D, 2)` (robot frame, or world where `world`), `sizes (D, 3)`, `size_len`,
    /// `world`, `occluded`, `partial`, `map_sized`, map shares `mapped` (NaN: not known);
    /// `box_reference_side` (m) and `class_hits` (0: detections keep their classes).
    /// Returns the track rows of every frame ([`Rows`]) and the detections' classes, sizes
    /// and size lengths after the track classes, with which frames changed.
    #[allow(clippy::too_many_arguments)]
    fn update_frames<'py>(
        &mut self,
        py: Python<'py>,
        offsets: PyReadonlyArray1<'py, i64>,
        poses: PyReadonlyArray2<'py, f64>,
        times: PyReadonlyArray1<'py, f64>,
        kinds: PyReadonlyArray1<'py, i64>,
        centers: PyReadonlyArray2<'py, f64>,
        sizes: PyReadonlyArray2<'py, f64>,
        size_len: PyReadonlyArray1<'py, i64>,
        flags: PyReadonlyArray2<'py, bool>,
        mapped: PyReadonlyArray1<'py, f64>,
        box_reference_side: f64,
        class_hits: u32,
    ) -> PyResult<(Rows<'py>, Relabelled<'py>)> {
        let n = kinds.len();
        let f = times.len();
        if poses.shape() != [f, 3]
            || centers.shape() != [n, 2]
            || sizes.shape() != [n, 3]
            || flags.shape() != [n, 4]
        {
            return Err(value_error(
                py,
                "frame arrays have mismatched shapes".into(),
            ));
        }
        let flag = flags.as_array();
        let column = |c: usize| flag.column(c).to_vec();
        let frames = Frames {
            offsets: offsets
                .as_array()
                .iter()
                .map(|&o| usize::try_from(o).unwrap_or(usize::MAX))
                .collect(),
            poses: poses
                .as_array()
                .outer_iter()
                .map(|r| [r[0], r[1], r[2]])
                .collect(),
            times: times.as_array().to_vec(),
            kinds: kinds.as_array().to_vec(),
            centers: centers
                .as_array()
                .outer_iter()
                .map(|r| [r[0], r[1]])
                .collect(),
            sizes: sizes
                .as_array()
                .outer_iter()
                .map(|r| [r[0], r[1], r[2]])
                .collect(),
            size_len: size_len.as_array().to_vec(),
            world: column(0),
            occluded: column(1),
            partial: column(2),
            map_sized: column(3),
            mapped: mapped.as_array().to_vec(),
        };
        let settings = FrameSettings {
            box_reference_side,
            class_hits,
        };
        let inner = &mut self.inner;
        let out = py
            .detach(|| track_frames(inner, &frames, settings))
            .py(py)?;
        let t = out.tracks.len();
        let ids: Vec<i64> = out.tracks.iter().map(|t| t.id as i64).collect();
        let x: Vec<f64> = out.tracks.iter().flat_map(|t| t.x).collect();
        let p: Vec<f64> = out
            .tracks
            .iter()
            .flat_map(|t| t.p.into_iter().flatten())
            .collect();
        let ints: Vec<i64> = out
            .tracks
            .iter()
            .zip(&out.kinds)
            .flat_map(|(t, &k)| {
                [
                    i64::from(t.hits),
                    i64::from(t.misses),
                    i64::from(t.age),
                    k as i64,
                ]
            })
            .collect();
        let bools: Vec<bool> = (0..t)
            .flat_map(|r| [out.tracks[r].moving, out.confirmed[r], out.sizes[r].1])
            .collect();
        let size: Vec<f64> = out.sizes.iter().flat_map(|s| s.0).collect();
        let offsets: Vec<i64> = out.offsets.iter().map(|&o| o as i64).collect();
        let det_sizes: Vec<f64> = out.det_sizes.into_iter().flatten().collect();
        Ok((
            (
                PyArray1::from_vec(py, offsets),
                PyArray1::from_vec(py, ids),
                array2(py, x, t, 4)?,
                array2(py, p, t, 16)?,
                array2(py, ints, t, 4)?,
                array2(py, bools, t, 3)?,
                array2(py, size, t, 3)?,
                PyArray1::from_vec(py, out.detections),
            ),
            (
                PyArray1::from_vec(py, out.det_kinds),
                array2(py, det_sizes, n, 3)?,
                PyArray1::from_vec(py, out.det_size_len),
                PyArray1::from_vec(py, out.changed),
            ),
        ))
    }

    /// Number of live tracks.
    fn __len__(&self) -> usize {
        self.inner.tracks().len()
    }
}
