//! Bindings of `lidar2d_core::track`.

use crate::convert::{array2, IntoPyResult};
use lidar2d_core::track::{Measurement, Tracker, TrackerParams, KINDS};
use lidar2d_core::Error;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Track arrays after an update: ids, states (T, 4), covariances (T, 16), hits, misses,
/// ages, kinds, moving, confirmed, size partial, sizes (T, 3), matched detection.
type State<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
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

    /// One frame: centres `z (M, 2)` (world frame), class indices `kinds (M,)`, sizes
    /// `(M, 3)` (a box's angle in the world frame), `occluded (M,)`, `whole (M,)` (the size
    /// whole), `map_sized (M,)` (a whole size from the map), `seeds (M,)` (may start a track), map shares `mapped (M,)` (NaN: no
    /// map), at `time` (s). Returns the track arrays ([`State`]); the integer block is
    /// `(hits, misses, age, kind)`, the bool block `(moving, confirmed, size partial)`.
    #[allow(clippy::too_many_arguments)]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        z: PyReadonlyArray2<'py, f64>,
        kinds: PyReadonlyArray1<'py, i64>,
        sizes: PyReadonlyArray2<'py, f64>,
        occluded: PyReadonlyArray1<'py, bool>,
        whole: PyReadonlyArray1<'py, bool>,
        map_sized: PyReadonlyArray1<'py, bool>,
        seeds: PyReadonlyArray1<'py, bool>,
        mapped: PyReadonlyArray1<'py, f64>,
        time: f64,
    ) -> PyResult<State<'py>> {
        let m = z.shape()[0];
        let (z, kinds, sizes, occ, whole, map_sized, seeds, mapped) = (
            z.as_array(),
            kinds.as_array(),
            sizes.as_array(),
            occluded.as_array(),
            whole.as_array(),
            map_sized.as_array(),
            seeds.as_array(),
            mapped.as_array(),
        );
        if z.shape()[1] != 2
            || kinds.len() != m
            || sizes.shape() != [m, 3]
            || occ.len() != m
            || whole.len() != m
            || map_sized.len() != m
            || seeds.len() != m
            || mapped.len() != m
        {
            return Err(Error::InvalidInput(
                "detection arrays have mismatched shapes".into(),
            ))
            .py(py);
        }
        let meas: Vec<Measurement> = (0..m)
            .map(|i| Measurement {
                z: [z[[i, 0]], z[[i, 1]]],
                kind: usize::try_from(kinds[i]).unwrap_or(KINDS),
                size: [sizes[[i, 0]], sizes[[i, 1]], sizes[[i, 2]]],
                occluded: occ[i],
                whole: whole[i],
                map_sized: map_sized[i],
                seeds: seeds[i],
                mapped: mapped[i],
            })
            .collect();
        self.inner.update(&meas, time).py(py)?;
        let ts = self.inner.tracks();
        let n = ts.len();
        let ids: Vec<i64> = ts.iter().map(|t| t.id as i64).collect();
        let x: Vec<f64> = ts.iter().flat_map(|t| t.x).collect();
        let p: Vec<f64> = ts.iter().flat_map(|t| t.p.into_iter().flatten()).collect();
        let ints: Vec<i64> = ts
            .iter()
            .flat_map(|t| {
                [
                    i64::from(t.hits),
                    i64::from(t.misses),
                    i64::from(t.age),
                    t.kind() as i64,
                ]
            })
            .collect();
        let sizes: Vec<([f64; 3], bool)> = ts.iter().map(|t| t.size.get(t.kind())).collect();
        let flags: Vec<bool> = ts
            .iter()
            .zip(&sizes)
            .flat_map(|(t, s)| [t.moving, self.inner.confirmed(t), s.1])
            .collect();
        let size: Vec<f64> = sizes.iter().flat_map(|s| s.0).collect();
        let det: Vec<i64> = ts.iter().map(|t| t.detection).collect();
        Ok((
            PyArray1::from_vec(py, ids),
            array2(py, x, n, 4)?,
            array2(py, p, n, 16)?,
            array2(py, ints, n, 4)?,
            array2(py, flags, n, 3)?,
            array2(py, size, n, 3)?,
            PyArray1::from_vec(py, det),
        ))
    }

    /// Number of live tracks.
    fn __len__(&self) -> usize {
        self.inner.tracks().len()
    }
}
