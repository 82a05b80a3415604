//! The per-frame perception chain, one call per frame: the scan's valid returns in the robot
//! frame, their clusters, each cluster's free ends and one classified [`Detection`] per
//! cluster ([`perceive_frame`]); the frames of a log on several threads ([`perceive_frames`]).
//! Frames are independent, so the result does not depend on the number of threads.

use crate::cluster::{self, CornerSplit, JumpParams, OccluderSplit, ScanLinks, SizeLimits};
use crate::cputime::thread_seconds;
pub use crate::detection::{Detection, Kind};
use crate::frontend;
use crate::shapes::{self, ClassifierConfig, View};
use crate::{invalid, paper, Result};

/// How clusters are classified.
#[derive(Debug, Clone, Copy)]
pub enum Classifier {
    /// The fitted classifier ([`shapes`]); in the chain, free ends are taken at
    /// `free_end_margin` (m, see [`cluster::free_ends`]).
    Fit {
        /// Its settings.
        config: ClassifierConfig,
        /// Depth jump (m) that frees a cluster's end.
        free_end_margin: f64,
    },
    /// The paper's Algorithm 1 ([`paper`]).
    Paper,
}

/// Classifies every cluster `0..=max(labels)` of `points` seen from `view`. `free_ends`
/// (one per cluster, fitted classifier only) tells wall pieces between occluders from objects.
pub fn classify(
    points: &[[f64; 2]],
    labels: &[i64],
    classifier: &Classifier,
    view: View,
    free_ends: Option<&[i64]>,
) -> Result<Vec<Detection>> {
    match classifier {
        Classifier::Fit { config, .. } => {
            let fits = shapes::fit_shapes(points, labels, view, config)?;
            shapes::decide(&fits, free_ends, view.origin, config)
        }
        Classifier::Paper => Ok(shapes::members(points, labels)?
            .iter()
            .map(|pts| paper::classify_cluster(pts))
            .collect()),
    }
}

/// How a frame's points are clustered.
#[derive(Debug, Clone, Copy)]
pub enum Clustering {
    /// [`cluster::euclidean_clusters`] at `tolerance` (m).
    Euclidean {
        /// Linking distance (m).
        tolerance: f64,
    },
    /// [`cluster::knn_clusters`]: links to the `k` nearest points within `tolerance` (m).
    Knn {
        /// Neighbours per point.
        k: usize,
        /// Linking distance (m).
        tolerance: f64,
    },
    /// [`cluster::jump_segments`] of the ordered scan.
    Jump(JumpParams),
}

/// The settings of the chain, the same for every frame.
#[derive(Debug, Clone, Copy)]
pub struct PerceptionConfig {
    /// The clustering method.
    pub clustering: Clustering,
    /// Smallest kept cluster (points).
    pub min_size: usize,
    /// The classifier.
    pub classifier: Classifier,
    /// Links along the scan joined to a point clustering (Euclidean or K-NN), before the
    /// size limits: surfaces sparser than the clustering distance, and dropout gaps, stay
    /// whole ([`cluster::link_along_scan`]). `None`: the clustering alone.
    pub links: Option<ScanLinks>,
    /// With `links`, stretches of a point cluster seen in front of the rest of it become
    /// clusters of their own before the links ([`cluster::split_occluders`]): a walker
    /// beside a wall. `None`: clusters as the point clustering made them.
    pub occluders: Option<OccluderSplit>,
    /// With `links`, the joined clusters are cut at inside corners, where two surfaces
    /// meet ([`cluster::split_corners`]): a desk against a wall. `None`: no cut.
    pub corners: Option<CornerSplit>,
}

/// The scanner of a run of frames: beam angles with their cosines and sines (computed once
/// by the caller), the valid range interval and the mount.
#[derive(Debug, Clone, Copy)]
pub struct Sensor<'a> {
    /// Beam angles (rad, sensor frame).
    pub angles: &'a [f64],
    /// Their cosines.
    pub cos: &'a [f64],
    /// Their sines.
    pub sin: &'a [f64],
    /// Returns in `[min_range, max_range]` (m) are valid.
    pub min_range: f64,
    /// See `min_range`.
    pub max_range: f64,
    /// Sensor pose on the robot: `x`, `y` (m) and the cosine and sine of its angle.
    pub mount: [f64; 4],
    /// Angular step between beams (rad), for the end-point correction of the fits.
    pub beam_step: f64,
}

/// What the chain found in one frame.
#[derive(Debug, Clone)]
pub struct Perceived {
    /// Cluster label per beam (-1: invalid return or no cluster).
    pub labels: Vec<i64>,
    /// One detection per cluster, in label order, in the robot frame.
    pub detections: Vec<Detection>,
    /// CPU seconds spent on the points, the clusters and their free ends.
    pub clustering_seconds: f64,
    /// CPU seconds spent classifying.
    pub classification_seconds: f64,
}

/// One frame of `ranges` (one per beam of `sensor`) through the chain; with `sweep`, the
/// robot's velocity `(vx, vy, w)` (m/s, rad/s, robot frame) during the frame and each
/// beam's time (s) after the frame's, the returns are put where the robot was at the
/// frame's time (as SLAM's front end puts them, [`frontend::robot_points`]).
pub fn perceive_frame(
    ranges: &[f64],
    sensor: &Sensor,
    config: &PerceptionConfig,
    sweep: Option<([f64; 3], &[f64])>,
) -> Result<Perceived> {
    let t0 = thread_seconds();
    let (pts, beams) = match sweep {
        None => cluster::scan_points(
            ranges,
            sensor.cos,
            sensor.sin,
            sensor.min_range,
            sensor.max_range,
            sensor.mount,
        )?,
        Some(motion) => {
            let [x, y, c, s] = sensor.mount;
            frontend::robot_points(
                ranges,
                sensor.cos,
                sensor.sin,
                sensor.min_range,
                sensor.max_range,
                [x, y, s.atan2(c)],
                Some(motion),
            )?
        }
    };
    let limits = SizeLimits {
        min_size: config.min_size,
        max_size: usize::MAX,
    };
    // Invalid returns masked as "no return", as the ordered-scan steps expect.
    let mut masked = vec![f64::INFINITY; ranges.len()];
    for &b in &beams {
        masked[b] = ranges[b];
    }
    // With links, the point clustering keeps every cluster; the limits apply once joined.
    let first = if config.links.is_some() {
        SizeLimits::default()
    } else {
        limits
    };
    let point_labels = match config.clustering {
        Clustering::Euclidean { tolerance } => {
            let labels = cluster::euclidean_clusters(&pts, tolerance, first)?;
            link(&pts, &beams, ranges, labels, config, limits, sensor)?
        }
        Clustering::Knn { k, tolerance } => {
            let labels = cluster::knn_clusters(&pts, k, tolerance, first)?;
            link(&pts, &beams, ranges, labels, config, limits, sensor)?
        }
        Clustering::Jump(params) => {
            let per_beam = cluster::jump_segments(&masked, sensor.angles, params, limits)?;
            beams.iter().map(|&b| per_beam[b]).collect()
        }
    };
    let mut labels = vec![-1i64; ranges.len()];
    for (&b, &l) in beams.iter().zip(&point_labels) {
        labels[b] = l;
    }
    let ends = match config.classifier {
        Classifier::Fit {
            free_end_margin, ..
        } => Some(cluster::free_ends(&masked, &labels, free_end_margin)?),
        Classifier::Paper => None,
    };
    let t1 = thread_seconds();
    let view = View {
        origin: [sensor.mount[0], sensor.mount[1]],
        beam_step: sensor.beam_step,
    };
    let detections = classify(
        &pts,
        &point_labels,
        &config.classifier,
        view,
        ends.as_deref(),
    )?;
    Ok(Perceived {
        labels,
        detections,
        clustering_seconds: t1 - t0,
        classification_seconds: thread_seconds() - t1,
    })
}

/// `labels` (of the returns `pts` on `beams` of the frame's `ranges`) split at occluders,
/// joined by links along the scan and cut at inside corners as `config` says, else as
/// they are.
fn link(
    pts: &[[f64; 2]],
    beams: &[usize],
    ranges: &[f64],
    labels: Vec<i64>,
    config: &PerceptionConfig,
    limits: SizeLimits,
    sensor: &Sensor,
) -> Result<Vec<i64>> {
    let Some(links) = config.links else {
        return Ok(labels);
    };
    let labels = match config.occluders {
        Some(split) => {
            let r: Vec<f64> = beams.iter().map(|&b| ranges[b]).collect();
            cluster::split_occluders(pts, beams, ranges.len(), &r, &labels, split)?
        }
        None => labels,
    };
    let labels = cluster::link_along_scan(pts, beams, ranges.len(), &labels, links, limits)?;
    match config.corners {
        Some(split) => {
            let origin = [sensor.mount[0], sensor.mount[1]];
            cluster::split_corners(pts, beams, ranges.len(), &labels, origin, split)
        }
        None => Ok(labels),
    }
}

/// Every frame of `ranges` (`frames x beams`, row-major) through the chain on up to
/// `threads` threads (each takes a contiguous block of frames), in frame order; `sweeps`:
/// per frame the robot's velocity during it, and the beams' times (see [`perceive_frame`]).
pub fn perceive_frames(
    ranges: &[f64],
    sensor: &Sensor,
    config: &PerceptionConfig,
    threads: usize,
    sweeps: Option<(&[[f64; 3]], &[f64])>,
) -> Result<Vec<Perceived>> {
    let beams = sensor.angles.len();
    if beams == 0 || ranges.len() % beams != 0 {
        return Err(invalid!(
            "ranges must hold whole frames of {beams} beams, got {} values",
            ranges.len()
        ));
    }
    let frames: Vec<&[f64]> = ranges.chunks_exact(beams).collect();
    if let Some((velocities, times)) = sweeps {
        if velocities.len() != frames.len() || times.len() != beams {
            return Err(invalid!(
                "sweeps need one velocity per frame ({}) and one time per beam ({beams})",
                frames.len()
            ));
        }
    }
    let sweep = |f: usize| sweeps.map(|(v, t)| (v[f], t));
    // A thread per block of at least a few frames: starting one costs tens of microseconds.
    const MIN_FRAMES_PER_THREAD: usize = 16;
    let threads = threads
        .clamp(1, frames.len().div_ceil(MIN_FRAMES_PER_THREAD).max(1))
        .min(frames.len().max(1));
    if threads <= 1 {
        return frames
            .iter()
            .enumerate()
            .map(|(f, r)| perceive_frame(r, sensor, config, sweep(f)))
            .collect();
    }
    let block = frames.len().div_ceil(threads);
    let parts: Vec<Result<Vec<Perceived>>> = std::thread::scope(|s| {
        let handles: Vec<_> = frames
            .chunks(block)
            .enumerate()
            .map(|(k, chunk)| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .enumerate()
                        .map(|(j, r)| perceive_frame(r, sensor, config, sweep(k * block + j)))
                        .collect::<Result<Vec<_>>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a perception thread panicked"))
            .collect()
    });
    let mut out = Vec::with_capacity(frames.len());
    for part in parts {
        out.extend(part?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::BoxModel;
    use std::f64::consts::PI;

    /// A 360-beam scan of a 6 m x 4 m room with a pole of radius 0.2 m, `offset` m along x.
    fn room(offset: f64) -> Vec<f64> {
        (0..360)
            .map(|i| {
                let a = -PI + i as f64 * PI / 180.0;
                let (c, s) = (a.cos(), a.sin());
                let wall = ((3.0 / c.abs()).min(2.0 / s.abs())).min(10.0);
                let d = [1.5 + offset, 0.5];
                let b = d[0] * c + d[1] * s;
                let disc = b * b - (d[0] * d[0] + d[1] * d[1] - 0.04);
                let pole = if disc >= 0.0 && b > 0.0 {
                    b - disc.sqrt()
                } else {
                    f64::INFINITY
                };
                wall.min(pole)
            })
            .collect()
    }

    fn run(clustering: Clustering, classifier: Classifier, threads: usize) -> Vec<Perceived> {
        let angles: Vec<f64> = (0..360).map(|i| -PI + i as f64 * PI / 180.0).collect();
        let cos: Vec<f64> = angles.iter().map(|a| a.cos()).collect();
        let sin: Vec<f64> = angles.iter().map(|a| a.sin()).collect();
        let sensor = Sensor {
            angles: &angles,
            cos: &cos,
            sin: &sin,
            min_range: 0.1,
            max_range: 8.0,
            mount: [0.0, 0.0, 1.0, 0.0],
            beam_step: PI / 180.0,
        };
        let config = PerceptionConfig {
            clustering,
            min_size: 3,
            classifier,
            links: None,
            occluders: None,
            corners: None,
        };
        let ranges: Vec<f64> = (0..40).flat_map(|f| room(0.01 * f as f64)).collect();
        perceive_frames(&ranges, &sensor, &config, threads, None).unwrap()
    }

    const FIT: Classifier = Classifier::Fit {
        config: ClassifierConfig {
            range_noise: 0.01,
            max_box_side: 1.5,
            max_radius: 0.5,
            min_box_side: 0.4,
            boxes: BoxModel::Square,
            measured_end_gap: 0.1,
        },
        free_end_margin: 0.1,
    };

    #[test]
    fn the_pole_is_a_circle_and_threads_change_nothing() {
        let euclid = Clustering::Euclidean { tolerance: 0.15 };
        let one = run(euclid, FIT, 1);
        let three = run(euclid, FIT, 3);
        assert_eq!(one.len(), 40);
        for (a, b) in one.iter().zip(&three) {
            // Debug text compares NaN angles as equal.
            assert_eq!(a.labels, b.labels);
            assert_eq!(format!("{:?}", a.detections), format!("{:?}", b.detections));
        }
        let circles: Vec<&Detection> = one[0]
            .detections
            .iter()
            .filter(|d| d.kind == Kind::Circle)
            .collect();
        assert_eq!(circles.len(), 1);
        assert!((circles[0].size[0] - 0.2).abs() < 0.01, "{:?}", circles[0]);
        // The same clusters with K-NN over every neighbour and with jump segments; the
        // paper's rule on the same clusters.
        let knn = run(
            Clustering::Knn {
                k: 360,
                tolerance: 0.15,
            },
            FIT,
            2,
        );
        assert_eq!(knn[5].labels, one[5].labels);
        let paper = run(euclid, Classifier::Paper, 1);
        assert_eq!(paper[5].labels, one[5].labels);
        assert!(paper[5].detections.iter().all(|d| d.kind != Kind::Empty));
    }

    #[test]
    fn rejects_partial_frames() {
        let angles = [0.0, 1.0];
        let sensor = Sensor {
            angles: &angles,
            cos: &angles,
            sin: &angles,
            min_range: 0.0,
            max_range: 1.0,
            mount: [0.0, 0.0, 1.0, 0.0],
            beam_step: 1.0,
        };
        let config = PerceptionConfig {
            clustering: Clustering::Euclidean { tolerance: 0.1 },
            min_size: 1,
            classifier: Classifier::Paper,
            links: None,
            occluders: None,
            corners: None,
        };
        assert!(perceive_frames(&[1.0, 1.0, 1.0], &sensor, &config, 1, None).is_err());
        assert!(perceive_frames(&[], &sensor, &config, 4, None)
            .unwrap()
            .is_empty());
    }
}
