//! Bindings of `lidar2d_core::perceive`: classification of a frame's clusters and the
//! per-frame chain over the frames of a log. Conversion only.

use crate::cluster::points_fast;
use crate::convert::{array2, value_error, IntoPyResult};
use lidar2d_core::cluster::{CornerSplit, JumpParams, OccluderSplit, ScanLinks};
use lidar2d_core::perceive::{
    self, Classifier, Clustering, Detection, Perceived, PerceptionConfig, Sensor,
};
use lidar2d_core::shapes::{BoxModel, ClassifierConfig, View, BOX_SIDE_SLACK};
use lidar2d_core::Error;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// `lidar2d.ClassifierConfig`, read attribute by attribute (the Python class validates it).
#[derive(FromPyObject)]
pub(crate) struct PyClassifierConfig {
    #[pyo3(attribute)]
    range_noise: f64,
    #[pyo3(attribute)]
    max_box_side: f64,
    #[pyo3(attribute)]
    max_radius: f64,
    #[pyo3(attribute)]
    min_box_side: f64,
    #[pyo3(attribute)]
    square: Option<bool>,
    #[pyo3(attribute)]
    measured_end_gap: f64,
    #[pyo3(attribute)]
    free_end_margin: f64,
    #[pyo3(attribute)]
    dropout_beams: usize,
    #[pyo3(attribute)]
    spacing_ratio: f64,
    #[pyo3(attribute)]
    split_occluders: bool,
    #[pyo3(attribute)]
    split_corners: bool,
}

/// The classifier: a `ClassifierConfig` for the fitted one, `None` for the paper's.
fn classifier(config: Option<PyClassifierConfig>) -> Classifier {
    match config {
        None => Classifier::Paper,
        Some(c) => Classifier::Fit {
            config: ClassifierConfig {
                range_noise: c.range_noise,
                max_box_side: c.max_box_side,
                max_radius: c.max_radius,
                min_box_side: c.min_box_side,
                boxes: match c.square {
                    Some(true) => BoxModel::Square,
                    Some(false) => BoxModel::Rectangle,
                    None => BoxModel::Auto,
                },
                measured_end_gap: c.measured_end_gap,
            },
            free_end_margin: c.free_end_margin,
        },
    }
}

/// Detections as arrays: `kind (C,)` (index into `KINDS`), `rows (C, 7)` of centre x, y,
/// three size values (zeros after `n_size`), residual and angle, `extra (C,)`, `n_size (C,)`,
/// `n_points (C,)`, `occluded (C,)`.
type DetectionArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<bool>>,
);

fn detection_arrays<'py, 'a>(
    py: Python<'py>,
    dets: impl Iterator<Item = &'a Detection> + Clone,
) -> PyResult<DetectionArrays<'py>> {
    let n = dets.clone().count();
    let rows: Vec<f64> = dets
        .clone()
        .flat_map(|d| {
            [
                d.center[0],
                d.center[1],
                d.size[0],
                d.size[1],
                d.size[2],
                d.residual,
                d.angle,
            ]
        })
        .collect();
    Ok((
        PyArray1::from_iter(py, dets.clone().map(|d| d.kind as i64)),
        array2(py, rows, n, 7)?,
        PyArray1::from_iter(py, dets.clone().map(|d| d.extra)),
        PyArray1::from_iter(py, dets.clone().map(|d| d.n_size as i64)),
        PyArray1::from_iter(py, dets.clone().map(|d| d.n_points as i64)),
        PyArray1::from_iter(py, dets.map(|d| d.occluded)),
    ))
}

/// Classifies every cluster of one frame (`config=None`: the paper's Algorithm 1); returns
/// the detection arrays.
#[pyfunction]
#[pyo3(signature = (points_, labels, origin, beam_step, config, free_ends=None))]
pub fn classify_clusters<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    labels: PyReadonlyArray1<'py, i64>,
    origin: (f64, f64),
    beam_step: f64,
    config: Option<PyClassifierConfig>,
    free_ends: Option<PyReadonlyArray1<'py, i64>>,
) -> PyResult<DetectionArrays<'py>> {
    let pts = points_fast(py, "points", &points_)?;
    let lab = labels.as_array().to_vec();
    let ends: Option<Vec<i64>> = free_ends.map(|e| e.as_array().to_vec());
    let cls = classifier(config);
    let view = View {
        origin: [origin.0, origin.1],
        beam_step,
    };
    let dets = py
        .detach(|| perceive::classify(&pts, &lab, &cls, view, ends.as_deref()))
        .py(py)?;
    detection_arrays(py, dets.iter())
}

/// A scanner: beam angles, their cosines and sines, `(min_range, max_range)`, the mount as
/// `(x, y, cos, sin)` and the beam step.
type PySensor<'py> = (
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    (f64, f64),
    (f64, f64, f64, f64),
    f64,
);

/// The clustering: `(method, tolerance, k, lambda, sigma, wrap)` with `method` one of
/// `"euclidean"`, `"knn"`, `"jump"` (the other entries as the method needs them).
type PyClustering = (String, f64, usize, f64, f64, bool);

fn clustering(c: PyClustering) -> Result<Clustering, Error> {
    let (method, tolerance, k, lambda, sigma, wrap) = c;
    match method.as_str() {
        "euclidean" => Ok(Clustering::Euclidean { tolerance }),
        "knn" => Ok(Clustering::Knn { k, tolerance }),
        "jump" => Ok(Clustering::Jump(JumpParams {
            lambda,
            sigma,
            wrap,
        })),
        other => Err(Error::InvalidInput(format!(
            "clustering must be 'euclidean', 'knn' or 'jump', got {other:?}"
        ))),
    }
}

/// Labels `(F, B)`, cluster offsets `(F + 1,)` into the detection arrays of all frames,
/// the detection arrays, and seconds `(F, 2)` of clustering and classification per frame.
type Frames<'py> = (
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<i64>>,
    DetectionArrays<'py>,
    Bound<'py, PyArray2<f64>>,
);

/// Every frame of `ranges (F, B)` through the chain on up to `threads` threads
/// (`classifier=None`: the paper's Algorithm 1); with `velocities (F, 3)` and
/// `beam_times (B,)`, each frame's returns deskewed (see `perceive::perceive_frame`).
#[pyfunction]
#[pyo3(signature = (ranges, sensor, clustering_, min_size, classifier_, threads, velocities=None, beam_times=None))]
#[allow(clippy::too_many_arguments)]
pub fn perceive_frames<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray2<'py, f64>,
    sensor: PySensor<'py>,
    clustering_: PyClustering,
    min_size: usize,
    classifier_: Option<PyClassifierConfig>,
    threads: usize,
    velocities: Option<PyReadonlyArray2<'py, f64>>,
    beam_times: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Frames<'py>> {
    if velocities.as_ref().is_some_and(|v| v.shape()[1] != 3) {
        return Err(value_error(py, "velocities must have shape (F, 3)".into()));
    }
    let velocities: Option<Vec<[f64; 3]>> = velocities.map(|v| {
        v.as_array()
            .outer_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect()
    });
    let beam_times: Option<Vec<f64>> = beam_times.map(|t| t.as_array().to_vec());
    let (f, b) = (ranges.shape()[0], ranges.shape()[1]);
    let r: Vec<f64> = match ranges.as_slice() {
        Ok(flat) => flat.to_vec(),
        Err(_) => ranges.as_array().iter().copied().collect(),
    };
    let (angles, cos, sin) = (
        sensor.0.as_array().to_vec(),
        sensor.1.as_array().to_vec(),
        sensor.2.as_array().to_vec(),
    );
    let wrap = clustering_.5;
    // The fitted chain links sparse surfaces and dropout gaps along the scan; a chain of
    // single returns longer than any box is a wall's.
    let links = classifier_.as_ref().map(|c| ScanLinks {
        max_gap: c.dropout_beams,
        spacing_ratio: c.spacing_ratio,
        sigma: c.range_noise,
        wrap,
        sparse_length: BOX_SIDE_SLACK * c.max_box_side,
    });
    // A stretch seen in front of the rest of its cluster is its own: a depth jump is what
    // makes a cluster's end free (`free_end_margin`) across more than the clustering
    // distance; dropouts are bridged as by the links.
    let occluders = classifier_
        .as_ref()
        .filter(|c| c.split_occluders)
        .map(|c| OccluderSplit {
            margin: c.free_end_margin,
            min_step: clustering_.1,
            max_gap: c.dropout_beams,
            wrap,
        });
    // Inside corners beside a box's corner: the outline simplified at four noise
    // deviations plus 1 cm (at three, 2 cm of RPLIDAR noise zigzags a wall seen from 1 m
    // into corners 0.1 m apart), legs of 0.15 m and three returns turning by 30 degrees.
    let corners = classifier_
        .as_ref()
        .filter(|c| c.split_corners)
        .map(|c| CornerSplit {
            tolerance: 4.0 * c.range_noise + 0.01,
            min_leg: 0.15,
            min_points: min_size.max(3),
            min_turn: 30f64.to_radians(),
            max_gap: c.dropout_beams,
            max_step: clustering_.1,
            wrap,
        });
    let config = PerceptionConfig {
        clustering: clustering(clustering_).py(py)?,
        min_size,
        classifier: classifier(classifier_),
        links,
        occluders,
        corners,
    };
    let (range_limits, mount, beam_step) = (sensor.3, sensor.4, sensor.5);
    let frames: Vec<Perceived> = py
        .detach(|| {
            if angles.len() != b {
                return Err(Error::InvalidInput(format!(
                    "ranges have {b} beams per frame but the sensor has {}",
                    angles.len()
                )));
            }
            let sensor = Sensor {
                angles: &angles,
                cos: &cos,
                sin: &sin,
                min_range: range_limits.0,
                max_range: range_limits.1,
                mount: [mount.0, mount.1, mount.2, mount.3],
                beam_step,
            };
            let sweeps = velocities.as_deref().zip(beam_times.as_deref());
            perceive::perceive_frames(&r, &sensor, &config, threads, sweeps)
        })
        .py(py)?;
    let mut offsets = Vec::with_capacity(f + 1);
    offsets.push(0i64);
    for p in &frames {
        offsets.push(offsets[offsets.len() - 1] + p.detections.len() as i64);
    }
    let labels: Vec<i64> = frames
        .iter()
        .flat_map(|p| p.labels.iter().copied())
        .collect();
    let seconds: Vec<f64> = frames
        .iter()
        .flat_map(|p| [p.clustering_seconds, p.classification_seconds])
        .collect();
    let dets = frames.iter().flat_map(|p| p.detections.iter());
    Ok((
        array2(py, labels, f, b)?,
        PyArray1::from_vec(py, offsets),
        detection_arrays(py, dets)?,
        array2(py, seconds, f, 2)?,
    ))
}
