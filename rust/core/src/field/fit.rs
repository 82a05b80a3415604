//! Scan-to-map alignment: point-to-line Gauss-Newton against the map's wall cells, each
//! point paired with the wall cell nearest to it by the field's table (re-paired every
//! iteration, as ICP does, without its tree search).
//!
//! A point on a line-like wall has its offset from the wall's line as residual; one near a
//! corner or post the full offset to the cell's centre. A Cauchy kernel of width `kernel_width` weighs
//! large residuals down, and a point farther than the field's `max_distance` from every wall
//! is left out, so the people in a scan do not move the pose.

use super::{check_points, transform, DistanceField};
use crate::{invalid, Result};

/// Settings of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitConfig {
    /// Scale (m) of the Cauchy kernel: a point this far from the map weighs half.
    pub kernel_width: f64,
    /// Gauss-Newton iteration limit.
    pub max_iterations: usize,
    /// Converged once a step moves less than this (m, and rad at 1 m).
    pub tolerance: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            kernel_width: 0.05,
            max_iterations: 30,
            tolerance: 1e-4,
        }
    }
}

/// The result of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// The scan's pose `(x, y, theta)` in the field's frame (m, m, rad).
    pub pose: [f64; 3],
    /// Covariance of `pose`: the inverse Gauss-Newton Hessian scaled by the weighted residual
    /// variance; infinite on the diagonal when the points do not constrain the pose.
    pub covariance: [[f64; 3]; 3],
    /// Iterations taken.
    pub iterations: usize,
    /// The last step fell below the tolerance.
    pub converged: bool,
}

/// The normal equations at `pose`: `(H, g, sum of weights, weighted squared residuals)`.
fn normal_equations(
    field: &DistanceField,
    points: &[[f64; 2]],
    pose: [f64; 3],
    c2: f64,
) -> ([[f64; 3]; 3], [f64; 3], f64, f64) {
    let cs = (pose[2].cos(), pose[2].sin());
    let mut h = [[0.0f64; 3]; 3];
    let mut g = [0.0f64; 3];
    let (mut wsum, mut wr2) = (0.0, 0.0);
    let gate2 = field.max_distance() * field.max_distance();
    let mut add = |j: [f64; 3], r: f64, w: f64| {
        for a in 0..3 {
            g[a] += w * j[a] * r;
            for b in a..3 {
                h[a][b] += w * j[a] * j[b];
            }
        }
    };
    for &p in points {
        let q = transform(pose, cs, p);
        let Some(near) = field.nearest(q) else {
            continue;
        };
        let (ex, ey) = (q[0] - near.center[0], q[1] - near.center[1]);
        let e2 = ex * ex + ey * ey;
        if e2 > gate2 {
            continue;
        }
        // d q / d theta = R' p.
        let (dqx, dqy) = (-cs.1 * p[0] - cs.0 * p[1], cs.0 * p[0] - cs.1 * p[1]);
        let n = near.normal;
        if n != [0.0, 0.0] {
            let r = n[0] * (q[0] - near.anchor[0]) + n[1] * (q[1] - near.anchor[1]);
            let w = 1.0 / (1.0 + r * r / c2);
            add([n[0], n[1], n[0] * dqx + n[1] * dqy], r, w);
            wsum += w;
            wr2 += w * r * r;
        } else {
            let w = 1.0 / (1.0 + e2 / c2);
            add([1.0, 0.0, dqx], ex, w);
            add([0.0, 1.0, dqy], ey, w);
            wsum += 2.0 * w;
            wr2 += w * e2;
        }
    }
    let (h01, h02, h12) = (h[0][1], h[0][2], h[1][2]);
    h[1][0] = h01;
    h[2][0] = h02;
    h[2][1] = h12;
    (h, g, wsum, wr2)
}

/// Inverse of a symmetric 3x3 matrix, `None` when (nearly) singular.
fn inverse3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |a: usize, b: usize, x: usize, y: usize| m[a][b] * m[x][y] - m[a][y] * m[x][b];
    let cof = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[1][0] + m[0][2] * cof[2][0];
    let scale = m.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    if det.is_nan() || det.abs() <= 1e-12 * scale.powi(3) || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            inv[a][b] = cof[a][b] / det;
        }
    }
    Some(inv)
}

/// Aligns `points` (robot frame, m) to the field's walls starting at `initial` (field frame).
pub fn fit(
    field: &DistanceField,
    points: &[[f64; 2]],
    initial: [f64; 3],
    config: &FitConfig,
) -> Result<Fit> {
    check_points(points, initial)?;
    if !(config.kernel_width > 0.0 && config.kernel_width.is_finite()) {
        return Err(invalid!(
            "kernel_width must be > 0 m, got {}",
            config.kernel_width
        ));
    }
    let c2 = config.kernel_width * config.kernel_width;
    let mut pose = initial;
    let mut iterations = 0;
    let mut converged = false;
    let (mut h, mut g, mut wsum, mut wr2) = normal_equations(field, points, pose, c2);
    while iterations < config.max_iterations {
        let Some(inv) = inverse3(&h) else {
            break;
        };
        iterations += 1;
        let step: [f64; 3] =
            std::array::from_fn(|a| -(0..3).map(|b| inv[a][b] * g[b]).sum::<f64>());
        pose = [pose[0] + step[0], pose[1] + step[1], pose[2] + step[2]];
        (h, g, wsum, wr2) = normal_equations(field, points, pose, c2);
        if step[0].hypot(step[1]).max(step[2].abs()) < config.tolerance {
            converged = true;
            break;
        }
    }
    pose[2] = wrap(pose[2]);
    let covariance = match inverse3(&h) {
        Some(inv) if wsum > 3.0 => {
            let var = wr2 / (wsum - 3.0);
            inv.map(|row| row.map(|v| v * var))
        }
        _ => {
            let mut c = [[0.0; 3]; 3];
            (0..3).for_each(|a| c[a][a] = f64::INFINITY);
            c
        }
    };
    Ok(Fit {
        pose,
        covariance,
        iterations,
        converged,
    })
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::super::tests::room;
    use super::*;
    use crate::testing::Lcg;

    fn to_robot(pose: [f64; 3], pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let (c, s) = (pose[2].cos(), pose[2].sin());
        pts.iter()
            .map(|p| {
                let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
                [c * dx + s * dy, -s * dx + c * dy]
            })
            .collect()
    }

    #[test]
    fn recovers_an_offset_pose() {
        let (field, surface) = room();
        let truth = [0.4, -1.2, 0.3];
        let scan = to_robot(truth, &surface);
        for start in [[0.55, -1.0, 0.35], [0.2, -1.4, 0.2], truth] {
            let f = fit(&field, &scan, start, &FitConfig::default()).unwrap();
            assert!(f.converged, "{start:?}");
            assert!((f.pose[0] - truth[0]).abs() < 0.01, "{:?}", f.pose);
            assert!((f.pose[1] - truth[1]).abs() < 0.01, "{:?}", f.pose);
            assert!((f.pose[2] - truth[2]).abs() < 0.003, "{:?}", f.pose);
            assert!(f.covariance[0][0] > 0.0 && f.covariance[0][0] < 1e-4);
        }
    }

    #[test]
    fn points_off_the_map_do_not_pull() {
        let (field, surface) = room();
        let truth = [-1.0, 0.5, -0.2];
        let mut scan = to_robot(truth, &surface);
        // A crowd: a third as many points again, all at least a metre from every wall.
        let mut rng = Lcg(3);
        let crowd: Vec<[f64; 2]> = rng
            .points(scan.len() / 3, -2.5, 2.0)
            .into_iter()
            .map(|p| [p[0], p[1] - 1.0])
            .collect();
        scan.extend(to_robot(truth, &crowd));
        let f = fit(&field, &scan, [-0.9, 0.6, -0.15], &FitConfig::default()).unwrap();
        assert!((f.pose[0] - truth[0]).abs() < 0.01 && (f.pose[1] - truth[1]).abs() < 0.01);
    }

    #[test]
    fn no_constraint_and_bad_input() {
        let (field, _) = room();
        let far = vec![[0.0, 0.0]; 10];
        let f = fit(&field, &far, [0.0, 0.0, 0.0], &FitConfig::default()).unwrap();
        assert!(f.covariance[0][0].is_infinite());
        assert_eq!(f.pose, [0.0, 0.0, 0.0]);
        assert!(fit(&field, &[[f64::NAN, 0.0]], [0.0; 3], &FitConfig::default()).is_err());
        assert!(fit(
            &field,
            &far,
            [f64::INFINITY, 0.0, 0.0],
            &FitConfig::default()
        )
        .is_err());
    }
}
