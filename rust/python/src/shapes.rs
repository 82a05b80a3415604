//! Bindings of `lidar2d_core::shapes`.

use crate::cluster::points_fast;
use crate::convert::{array2, IntoPyResult};
use lidar2d_core::cluster::{self, SizeLimits};
use lidar2d_core::shapes::{self, ClassifierConfig, ShapeFit, View};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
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
    square: bool,
}

impl From<PyClassifierConfig> for ClassifierConfig {
    fn from(c: PyClassifierConfig) -> Self {
        ClassifierConfig {
            range_noise: c.range_noise,
            max_box_side: c.max_box_side,
            max_radius: c.max_radius,
            min_box_side: c.min_box_side,
            square: c.square,
        }
    }
}

/// Fits and the class decision of every cluster: `(choice (C,) int64, rows (C, 8) float64 of
/// centre x, centre y, size0, size1, size2, residual, angle, faces; n_size (C,) int64)`.
#[pyfunction]
#[pyo3(signature = (points_, labels, origin, beam_step, config, free_ends=None))]
pub fn classify_shapes<'py>(
    py: Python<'py>,
    points_: PyReadonlyArray2<'py, f64>,
    labels: PyReadonlyArray1<'py, i64>,
    origin: (f64, f64),
    beam_step: f64,
    config: PyClassifierConfig,
    free_ends: Option<PyReadonlyArray1<'py, i64>>,
) -> PyResult<Decided<'py>> {
    let pts = points_fast(py, "points", &points_)?;
    let lab = labels.as_array().to_vec();
    let ends: Option<Vec<i64>> = free_ends.map(|e| e.as_array().to_vec());
    let config = ClassifierConfig::from(config);
    let view = View {
        origin: [origin.0, origin.1],
        beam_step,
    };
    let (decisions, fits) = py
        .detach(|| {
            let fits = shapes::fit_shapes(&pts, &lab, view, &config)?;
            shapes::decide(&fits, ends.as_deref(), view.origin, &config).map(|d| (d, fits))
        })
        .py(py)?;
    decided(py, &decisions, &fits)
}

/// The arrays of [`classify_shapes`] from the decisions and fits.
fn decided<'py>(
    py: Python<'py>,
    decisions: &[shapes::Decision],
    fits: &[ShapeFit],
) -> PyResult<Decided<'py>> {
    let n = decisions.len();
    let choice: Vec<i64> = decisions.iter().map(|d| d.choice as i64).collect();
    let n_size: Vec<i64> = decisions.iter().map(|d| d.n_size as i64).collect();
    let rows: Vec<f64> = decisions
        .iter()
        .zip(fits)
        .flat_map(|(d, f)| {
            [
                d.center[0],
                d.center[1],
                d.size[0],
                d.size[1],
                d.size[2],
                d.residual,
                d.angle,
                f.rect_faces as f64,
            ]
        })
        .collect();
    Ok((
        PyArray1::from_vec(py, choice),
        array2(py, rows, n, 8)?,
        PyArray1::from_vec(py, n_size),
    ))
}

/// Class codes, the decided rows and the sizes in use.
type Decided<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
);

/// One frame of the perception pipeline with the fitted classifier, in one call: the valid
/// returns in the robot frame ([`cluster::scan_points`]), Euclidean clusters, free ends,
/// fits and decisions. Returns `(labels (B,) per beam, free_ends (C,), counts (C,),
/// choice, rows, n_size, fit_seconds)`, choice, rows and n_size as [`classify_shapes`].
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn perceive_fit<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray1<'py, f64>,
    cos_a: PyReadonlyArray1<'py, f64>,
    sin_a: PyReadonlyArray1<'py, f64>,
    range_limits: (f64, f64),
    mount: (f64, f64, f64, f64),
    tolerance: f64,
    min_size: usize,
    margin: f64,
    beam_step: f64,
    config: PyClassifierConfig,
) -> PyResult<Perceived<'py>> {
    let r = ranges.as_array().to_vec();
    let ca = cos_a.as_array().to_vec();
    let sa = sin_a.as_array().to_vec();
    let config = ClassifierConfig::from(config);
    let view = View {
        origin: [mount.0, mount.1],
        beam_step,
    };
    let limits = SizeLimits {
        min_size,
        max_size: usize::MAX,
    };
    let (labels, ends, counts, decisions, fits, fit_seconds) = py
        .detach(|| {
            let (pts, beams) = cluster::scan_points(
                &r,
                &ca,
                &sa,
                range_limits.0,
                range_limits.1,
                [mount.0, mount.1, mount.2, mount.3],
            )?;
            let lab_v = cluster::euclidean_clusters(&pts, tolerance, limits)?;
            let mut labels = vec![-1i64; r.len()];
            let mut masked = vec![f64::INFINITY; r.len()];
            for (&b, &l) in beams.iter().zip(&lab_v) {
                labels[b] = l;
                masked[b] = r[b];
            }
            let ends = cluster::free_ends(&masked, &labels, margin)?;
            let t_fit = std::time::Instant::now();
            let fits = shapes::fit_shapes(&pts, &lab_v, view, &config)?;
            let decisions = shapes::decide(&fits, Some(&ends), view.origin, &config)?;
            let fit_seconds = t_fit.elapsed().as_secs_f64();
            let mut counts = vec![0i64; decisions.len()];
            for &l in &lab_v {
                if l >= 0 {
                    counts[l as usize] += 1;
                }
            }
            Ok::<_, lidar2d_core::Error>((labels, ends, counts, decisions, fits, fit_seconds))
        })
        .py(py)?;
    let (choice, rows, n_size) = decided(py, &decisions, &fits)?;
    Ok((
        PyArray1::from_vec(py, labels),
        PyArray1::from_vec(py, ends),
        PyArray1::from_vec(py, counts),
        choice,
        rows,
        n_size,
        fit_seconds,
    ))
}

/// Beam labels, free ends, cluster sizes, the arrays of [`Decided`] and the wall seconds
/// spent fitting and deciding.
type Perceived<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
    f64,
);
