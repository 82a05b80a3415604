//! Iterative closest point in SE(2): point-to-line (default) or point-to-point.
//!
//! Each iteration associates every source point with its nearest target point (a 2-d tree),
//! drops pairs farther apart than the gate, weights the rest with a robust kernel and takes
//! one damped Gauss-Newton step on `(x, y, theta)`. Point-to-line uses the target's normals,
//! estimated once per target from its `k` nearest neighbours (principal axis of their
//! scatter); a point whose nearest target point has no line-like neighbourhood is left out.
//!
//! The covariance is the inverse Gauss-Newton Hessian scaled by the residual variance. The
//! Hessian's eigenvalues are floored before inversion, so a direction the geometry does not
//! constrain (a corridor, one wall) gets a large variance instead of a NaN, and the damped
//! step leaves that direction at the initial guess.

use crate::knn::KdTree;
use crate::{invalid, Result};
use nalgebra::{Matrix3, Vector3};

/// Residual model of the alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Distance from each source point to the tangent line of its matched target point.
    PointToLine,
    /// Euclidean distance between matched points.
    PointToPoint,
}

/// Robust kernel weighting the residuals (Hampel et al.; width in m).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Plain least squares.
    None,
    /// Quadratic below the width, linear above.
    Huber,
    /// `log(1 + (r/c)^2)`: down-weights gross outliers more than Huber.
    Cauchy,
}

/// Parameters of [`align`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Residual model.
    pub method: Method,
    /// Robust kernel.
    pub kernel: Kernel,
    /// Kernel width (m).
    pub kernel_width: f64,
    /// Pairs farther apart than this (m) are outliers and ignored.
    pub max_correspondence_distance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Converged when a step moves less than this (m) and less than this (rad).
    pub tolerance: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            method: Method::PointToLine,
            kernel: Kernel::Cauchy,
            kernel_width: 0.1,
            max_correspondence_distance: 0.5,
            max_iterations: 30,
            tolerance: 1e-6,
        }
    }
}

impl Config {
    fn validate(&self) -> Result<()> {
        if !(self.kernel_width > 0.0 && self.kernel_width.is_finite()) {
            return Err(invalid!("kernel_width must be > 0, got {}", self.kernel_width));
        }
        if !(self.max_correspondence_distance > 0.0) {
            return Err(invalid!(
                "max_correspondence_distance must be > 0, got {}",
                self.max_correspondence_distance
            ));
        }
        if self.max_iterations == 0 {
            return Err(invalid!("max_iterations must be >= 1"));
        }
        if !(self.tolerance >= 0.0) {
            return Err(invalid!("tolerance must be >= 0, got {}", self.tolerance));
        }
        Ok(())
    }
}

/// The result of an alignment: the pose of the source frame in the target frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// `(x, y, theta)` (m, m, rad), theta wrapped to [-pi, pi).
    pub pose: [f64; 3],
    /// Row-major 3x3 covariance of `pose` (m^2, m rad, rad^2).
    pub covariance: [f64; 9],
    /// Root mean square of the unweighted inlier residuals (m).
    pub rmse: f64,
    /// Source points matched within the gate at the final pose.
    pub inliers: usize,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
    /// True when the last step was below the tolerance before the iteration limit.
    pub converged: bool,
}

/// Neighbours used to estimate a normal.
pub const NORMAL_NEIGHBORS: usize = 5;

/// A target cloud prepared for repeated alignments: its 2-d tree and normals.
#[derive(Debug, Clone)]
pub struct Target {
    tree: KdTree,
    points: Vec<[f64; 2]>,
    /// Unit normal per point; `[0, 0]` where the neighbourhood is not line-like.
    normals: Vec<[f64; 2]>,
}

impl Target {
    /// Builds the tree and estimates normals from `k` nearest neighbours (`k >= 2`).
    pub fn new(points: &[[f64; 2]], k: usize) -> Result<Self> {
        if k < 2 {
            return Err(invalid!("normal neighbours must be >= 2, got {k}"));
        }
        let tree = KdTree::new(points)?;
        let normals = points.iter().map(|&p| normal_at(&tree, points, p, k)).collect();
        Ok(Target {
            tree,
            points: points.to_vec(),
            normals,
        })
    }

    /// Number of target points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the target has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The target points (the frame they were given in).
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The unit normals, `[0, 0]` where none could be estimated.
    pub fn normals(&self) -> &[[f64; 2]] {
        &self.normals
    }
}

/// Normal of the line through the `k` neighbours of `p`, or zero when they are not collinear
/// enough (the smaller scatter eigenvalue above a quarter of the larger one) or too few.
fn normal_at(tree: &KdTree, points: &[[f64; 2]], p: [f64; 2], k: usize) -> [f64; 2] {
    let nb = tree.nearest(p, k);
    if nb.len() < 3 {
        return [0.0, 0.0];
    }
    let m = nb.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for &(_, i) in &nb {
        mx += points[i][0];
        my += points[i][1];
    }
    mx /= m;
    my /= m;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &(_, i) in &nb {
        let (dx, dy) = (points[i][0] - mx, points[i][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Closed-form eigen decomposition of the symmetric 2x2 scatter.
    let tr = sxx + syy;
    let disc = ((sxx - syy).powi(2) + 4.0 * sxy * sxy).sqrt();
    let (l_big, l_small) = (0.5 * (tr + disc), 0.5 * (tr - disc));
    if l_big <= 0.0 || l_small > 0.25 * l_big {
        return [0.0, 0.0];
    }
    // The normal is the eigenvector of the smaller eigenvalue.
    let (nx, ny) = if sxy.abs() > 1e-300 {
        (sxy, l_small - sxx)
    } else if sxx < syy {
        (1.0, 0.0)
    } else {
        (0.0, 1.0)
    };
    let n = (nx * nx + ny * ny).sqrt();
    [nx / n, ny / n]
}

fn wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

fn weight(kernel: Kernel, c: f64, r: f64) -> f64 {
    match kernel {
        Kernel::None => 1.0,
        Kernel::Huber => {
            let a = r.abs();
            if a <= c {
                1.0
            } else {
                c / a
            }
        }
        Kernel::Cauchy => 1.0 / (1.0 + (r / c).powi(2)),
    }
}

/// Linear system of one linearisation: Hessian, gradient, statistics.
struct System {
    h: Matrix3<f64>,
    g: Vector3<f64>,
    sq: f64,
    weighted_sq: f64,
    rows: usize,
    inliers: usize,
}

fn linearise(source: &[[f64; 2]], target: &Target, pose: [f64; 3], cfg: &Config) -> System {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let gate2 = cfg.max_correspondence_distance.powi(2);
    let mut sys = System {
        h: Matrix3::zeros(),
        g: Vector3::zeros(),
        sq: 0.0,
        weighted_sq: 0.0,
        rows: 0,
        inliers: 0,
    };
    let add_row = |sys: &mut System, j: Vector3<f64>, r: f64| {
        let w = weight(cfg.kernel, cfg.kernel_width, r);
        sys.h += j * j.transpose() * w;
        sys.g += j * (w * r);
        sys.sq += r * r;
        sys.weighted_sq += w * r * r;
        sys.rows += 1;
    };
    for p in source {
        // Rotated source point and the transformed point.
        let (rx, ry) = (c * p[0] - s * p[1], s * p[0] + c * p[1]);
        let q = [rx + pose[0], ry + pose[1]];
        let Some((d2, idx)) = target.tree.nearest_one(q) else {
            continue;
        };
        if d2 > gate2 {
            continue;
        }
        sys.inliers += 1;
        let t = target.points[idx];
        let (ex, ey) = (q[0] - t[0], q[1] - t[1]);
        let n = target.normals[idx];
        if cfg.method == Method::PointToLine {
            // Without a normal a point-to-point row would tie the point to one discrete
            // sample and bias the line fit; such points are left out.
            if n[0] != 0.0 || n[1] != 0.0 {
                let r = n[0] * ex + n[1] * ey;
                let j = Vector3::new(n[0], n[1], n[0] * -ry + n[1] * rx);
                add_row(&mut sys, j, r);
            }
        } else {
            add_row(&mut sys, Vector3::new(1.0, 0.0, -ry), ex);
            add_row(&mut sys, Vector3::new(0.0, 1.0, rx), ey);
        }
    }
    sys
}

/// Smallest Hessian eigenvalue kept, relative to the largest: below it a direction is
/// treated as unconstrained.
const EIGEN_FLOOR: f64 = 1e-6;

/// Inverse of a symmetric positive semi-definite 3x3 matrix with floored eigenvalues.
fn floored_inverse(h: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = h.symmetric_eigen();
    let top = eig.eigenvalues.max().max(1e-12);
    let mut inv = Matrix3::zeros();
    for k in 0..3 {
        let l = eig.eigenvalues[k].max(EIGEN_FLOOR * top);
        let v = eig.eigenvectors.column(k);
        inv += v * v.transpose() / l;
    }
    inv
}

/// Aligns `source` (points in their own frame) to `target`, starting from `initial` (the
/// guessed pose of the source frame in the target frame).
///
/// Errors on non-finite input. An empty source or target, or no pair within the gate, gives
/// an `Alignment` at `initial` with zero inliers, infinite rmse and `converged = false`.
pub fn align(source: &[[f64; 2]], target: &Target, initial: [f64; 3], cfg: &Config) -> Result<Alignment> {
    cfg.validate()?;
    if initial.iter().any(|v| !v.is_finite()) {
        return Err(invalid!("initial must be finite, got {initial:?}"));
    }
    if let Some(i) = source.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(invalid!("source[{i}] is not finite"));
    }
    let mut pose = [initial[0], initial[1], wrap(initial[2])];
    let mut iterations = 0;
    let mut converged = false;
    let mut sys = linearise(source, target, pose, cfg);
    while iterations < cfg.max_iterations && sys.rows >= 3 {
        // Levenberg-style damping keeps unconstrained directions where they are.
        let damping = 1e-9 * sys.h.trace().max(1e-12);
        let a = sys.h + Matrix3::identity() * damping;
        let Some(chol) = a.cholesky() else {
            break;
        };
        let dx = chol.solve(&(-sys.g));
        if dx.iter().any(|v| !v.is_finite()) {
            break;
        }
        // The residuals were linearised in (x, y, theta) directly: the update is additive.
        pose = [pose[0] + dx[0], pose[1] + dx[1], wrap(pose[2] + dx[2])];
        iterations += 1;
        sys = linearise(source, target, pose, cfg);
        if dx[0].hypot(dx[1]) < cfg.tolerance && dx[2].abs() < cfg.tolerance {
            converged = true;
            break;
        }
    }
    let (rmse, covariance) = if sys.inliers == 0 || sys.rows == 0 {
        (f64::INFINITY, [f64::INFINITY, 0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, f64::INFINITY])
    } else {
        let dof = sys.rows.saturating_sub(3).max(1) as f64;
        let var = (sys.weighted_sq / dof).max(1e-12);
        let cov = floored_inverse(&sys.h) * var;
        let mut out = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                out[3 * r + c] = cov[(r, c)];
            }
        }
        ((sys.sq / sys.rows as f64).sqrt(), out)
    };
    Ok(Alignment {
        pose,
        covariance,
        rmse,
        inliers: sys.inliers,
        iterations,
        converged,
    })
}

/// One-shot [`align`] that builds the target first.
pub fn icp(source: &[[f64; 2]], target: &[[f64; 2]], initial: [f64; 3], cfg: &Config) -> Result<Alignment> {
    let t = Target::new(target, NORMAL_NEIGHBORS)?;
    align(source, &t, initial, cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed room with a few boxes, sampled densely: well conditioned in x, y and theta.
    fn room() -> Vec<[f64; 2]> {
        let mut pts = Vec::new();
        let n = 200;
        for i in 0..n {
            let t = i as f64 / n as f64;
            pts.push([-4.0 + 8.0 * t, -3.0]);
            pts.push([-4.0 + 8.0 * t, 3.0]);
            pts.push([-4.0, -3.0 + 6.0 * t]);
            pts.push([4.0, -3.0 + 6.0 * t]);
            pts.push([1.0 + 0.5 * t, 1.0]);
            pts.push([1.0, 1.0 + 0.5 * t]);
        }
        pts
    }

    fn transform(pose: [f64; 3], pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let (c, s) = (pose[2].cos(), pose[2].sin());
        pts.iter()
            .map(|p| [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]])
            .collect()
    }

    fn inverse(p: [f64; 3]) -> [f64; 3] {
        let (c, s) = (p[2].cos(), p[2].sin());
        [-(c * p[0] + s * p[1]), s * p[0] - c * p[1], -p[2]]
    }

    #[test]
    fn recovers_known_transform_both_methods() {
        let target = room();
        // Point-to-point has local minima one sample spacing (4 cm) apart, so it starts closer.
        for (method, truth) in [
            (Method::PointToLine, [0.12, -0.08, 0.05]),
            (Method::PointToPoint, [0.01, -0.008, 0.004]),
        ] {
            // Source points in the source frame: target points seen from `truth`.
            let source = transform(inverse(truth), &target);
            let cfg = Config {
                method,
                max_iterations: 100,
                ..Config::default()
            };
            let a = icp(&source, &target, [0.0, 0.0, 0.0], &cfg).unwrap();
            for k in 0..3 {
                assert!((a.pose[k] - truth[k]).abs() < 1e-6, "{method:?} {a:?}");
            }
            assert!(a.converged);
            assert_eq!(a.inliers, source.len());
        }
    }

    #[test]
    fn one_wall_gives_large_variance_along_it() {
        let wall: Vec<[f64; 2]> = (0..300).map(|i| [i as f64 * 0.02, 1.0]).collect();
        let source = transform([-0.1, -0.02, 0.0], &wall);
        let a = icp(&source, &wall, [0.0, 0.0, 0.0], &Config::default()).unwrap();
        assert!(a.pose.iter().all(|v| v.is_finite()));
        assert!((a.pose[1] - 0.02).abs() < 1e-6);
        // Along the wall (x) the variance dwarfs the one across it (y).
        assert!(a.covariance[0] > 1e3 * a.covariance[4]);
    }

    #[test]
    fn empty_and_bad_input() {
        let t = Target::new(&[], NORMAL_NEIGHBORS).unwrap();
        let a = align(&[[1.0, 1.0]], &t, [0.0, 0.0, 0.0], &Config::default()).unwrap();
        assert_eq!(a.inliers, 0);
        assert!(!a.converged);
        assert!(icp(&[[f64::NAN, 0.0]], &room(), [0.0; 3], &Config::default()).is_err());
        assert!(icp(&room(), &room(), [f64::INFINITY, 0.0, 0.0], &Config::default()).is_err());
    }
}
