//! The paper's Algorithm 1 (section 2.3, eq. 18-22): a cluster is a wall when the angles
//! between its consecutive point gradients sum to about a right angle or when it has ten
//! points or more, a square otherwise, and a circle when it has one point.
//!
//! What the paper leaves open is chosen as `lidar2d.classify(..., method="paper")` documents:
//! zero-length gradients are dropped, dimensions are the extents of the axis-aligned bounding
//! box, the circle radius is the mean distance to the centroid. Sums run in point order.

use crate::detection::{Detection, Kind};

/// `|total_angle - pi/2|` below which a cluster is a wall (eq. 21's test).
pub const RIGHT_ANGLE_TOLERANCE: f64 = 0.1;

/// Point count from which a cluster is a wall (eq. 22's test).
pub const WALL_POINTS: usize = 10;

/// Eq. 18-21 for one cluster (points in beam order): the sum of the angles between
/// consecutive normalised gradients of its points.
pub fn total_angle(pts: &[[f64; 2]]) -> f64 {
    let mut total = 0.0;
    let mut prev: Option<[f64; 2]> = None;
    for w in pts.windows(2) {
        let g = [w[1][0] - w[0][0], w[1][1] - w[0][1]]; // eq. 18
        let norm = g[0].hypot(g[1]);
        if norm <= 0.0 {
            continue; // a repeated point has no direction
        }
        let u = [g[0] / norm, g[1] / norm]; // eq. 19
        if let Some(p) = prev {
            let dot = (u[0] * p[0] + u[1] * p[1]).clamp(-1.0, 1.0);
            total += dot.acos(); // eq. 20, summed as eq. 21
        }
        prev = Some(u);
    }
    total
}

/// Algorithm 1 on one cluster (points in beam order).
pub fn classify_cluster(pts: &[[f64; 2]]) -> Detection {
    let n = pts.len();
    let total = total_angle(pts);
    let mut det = Detection {
        kind: Kind::Empty,
        center: [f64::NAN; 2],
        size: [0.0; 3],
        n_size: 0,
        residual: 0.0,
        angle: f64::NAN,
        n_points: n,
        occluded: false,
        extra: total,
    };
    if n == 0 {
        return det;
    }
    let sum = pts
        .iter()
        .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
    let mean = [sum[0] / n as f64, sum[1] / n as f64];
    det.center = mean;
    if n == 1 {
        // The "mean circle radius" of a single point: its distance to itself.
        det.kind = Kind::Circle;
        det.size[0] = (pts[0][0] - mean[0]).hypot(pts[0][1] - mean[1]);
        det.n_size = 1;
        return det;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pts {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let ext = [hi[0] - lo[0], hi[1] - lo[1]];
    let wall =
        (total - std::f64::consts::FRAC_PI_2).abs() < RIGHT_ANGLE_TOLERANCE || n >= WALL_POINTS;
    if wall {
        det.kind = Kind::Wall;
        det.size[0] = ext[0].hypot(ext[1]);
        det.n_size = 1;
        det.angle = ext[1].atan2(ext[0]);
    } else {
        det.kind = Kind::Square;
        det.size = [ext[0], ext[1], 0.0];
        det.n_size = 3;
        det.angle = 0.0;
    }
    det
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_angle_and_long_clusters_are_walls() {
        // An L of 3 + 3 points: one right angle between the gradients.
        let l = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]];
        assert!((total_angle(&l) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(classify_cluster(&l).kind, Kind::Wall);
        let zigzag: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, (i % 2) as f64]).collect();
        let d = classify_cluster(&zigzag);
        assert_eq!((d.kind, d.size), (Kind::Square, [5.0, 1.0, 0.0]));
        let long: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, (i % 2) as f64]).collect();
        assert_eq!(classify_cluster(&long).kind, Kind::Wall);
    }

    #[test]
    fn single_points_are_circles_and_repeats_have_no_direction() {
        let d = classify_cluster(&[[1.0, 2.0]]);
        assert_eq!(
            (d.kind, d.center, d.size[0]),
            (Kind::Circle, [1.0, 2.0], 0.0)
        );
        assert_eq!(
            total_angle(&[[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
            0.0
        );
        assert_eq!(classify_cluster(&[]).kind, Kind::Empty);
    }
}
