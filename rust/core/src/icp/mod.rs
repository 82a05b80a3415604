//! Iterative closest point in SE(2): point-to-line (default) or point-to-point.
//!
//! Each iteration associates every source point with its nearest target point (exact, ties
//! to the smaller index like `knn::KdTree`), drops pairs farther apart than the gate, weights
//! the rest with a robust kernel and takes one damped Gauss-Newton step on `(x, y, theta)`.
//! Point-to-line uses the target's normals, estimated once per target from its `k` nearest
//! neighbours (principal axis of their scatter); a point whose nearest target point has no
//! line-like neighbourhood is left out.
//!
//! The nearest-point search starts from the point's match of the previous iteration (or the
//! previous source point's) and walks along the target's k-NN lists; a query within half the
//! list radius of the point reached is certified exactly (no other point can be closer), and
//! only the rest fall back to a bucket grid searched ring by ring. Near convergence almost
//! every query is certified in one step. From a far start, the first iterations use every
//! `coarse_stride`-th source point only (see [`align`]).
//!
//! The covariance is the inverse Gauss-Newton Hessian scaled by the residual variance. The
//! Hessian's eigenvalues are floored before inversion, so a direction the geometry does not
//! constrain (a corridor, one wall) gets a large variance instead of a NaN, and the damped
//! step leaves that direction at the initial guess.

mod buckets;
mod solver;
mod target;
#[cfg(test)]
mod tests;

pub use target::{Target, NORMAL_NEIGHBORS};

use crate::se2::wrap;
use crate::{invalid, Result};
use solver::{floored_inverse, gauss_newton_step, linearise, System};
use target::Seed;

/// Default [`Config::coarse_stride`].
pub const COARSE_STRIDE: usize = 6;
/// The coarse subset needs this many points (so a 6 stride needs 384 source points).
const COARSE_MIN_POINTS: usize = 64;
/// The coarse start is kept only when its first step is at least this long (m or rad):
/// from a close start the full-resolution path is cheap anyway.
const COARSE_FIRST_STEP: f64 = 0.01;
/// The coarse iterations stop once a step is below this (m and rad).
const COARSE_UNTIL: f64 = 0.005;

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
    /// Coarse start: while the steps are large, iterate on every `coarse_stride`-th source
    /// point only (see [`align`]); 1 turns it off.
    pub coarse_stride: usize,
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
            coarse_stride: COARSE_STRIDE,
        }
    }
}

impl Config {
    /// Errors naming the first setting out of its range.
    pub fn validate(&self) -> Result<()> {
        if !(self.kernel_width > 0.0 && self.kernel_width.is_finite()) {
            return Err(invalid!(
                "kernel_width must be > 0, got {}",
                self.kernel_width
            ));
        }
        if self.max_correspondence_distance.is_nan() || self.max_correspondence_distance <= 0.0 {
            return Err(invalid!(
                "max_correspondence_distance must be > 0, got {}",
                self.max_correspondence_distance
            ));
        }
        if self.max_iterations == 0 {
            return Err(invalid!("max_iterations must be >= 1"));
        }
        if self.tolerance.is_nan() || self.tolerance < 0.0 {
            return Err(invalid!("tolerance must be >= 0, got {}", self.tolerance));
        }
        if self.coarse_stride == 0 {
            return Err(invalid!("coarse_stride must be >= 1"));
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

/// Aligns `source` (points in their own frame) to `target`, starting from `initial` (the
/// guessed pose of the source frame in the target frame).
///
/// Coarse start: with at least `64 * coarse_stride` source points, the first step is taken on
/// every `coarse_stride`-th point; if it moves 1 cm or 0.01 rad or more, such steps go on
/// until one is below 5 mm and 5 mrad, then the full set iterates to the tolerance (all of
/// them count as iterations). A closer start takes the full-resolution path from `initial`.
///
/// Errors on non-finite input. An empty source or target, or no pair within the gate, gives
/// an `Alignment` at `initial` with zero inliers, infinite rmse and `converged = false`.
pub fn align(
    source: &[[f64; 2]],
    target: &Target,
    initial: [f64; 3],
    cfg: &Config,
) -> Result<Alignment> {
    cfg.validate()?;
    if initial.iter().any(|v| !v.is_finite()) {
        return Err(invalid!("initial must be finite, got {initial:?}"));
    }
    if let Some(i) = source
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("source[{i}] is not finite"));
    }
    let mut pose = [initial[0], initial[1], wrap(initial[2])];
    let mut seeds = vec![Seed::NEW; source.len()];
    // 1. Coarse start on a subset of the points while the steps are large.
    let mut iterations = coarse_start(source, target, cfg, &mut pose, &mut seeds);
    // 2. Refine on every point down to the tolerance.
    let (sys, converged) = refine(source, target, cfg, &mut pose, &mut seeds, &mut iterations);
    // 3. The residual and the covariance at the final pose.
    let (rmse, covariance) = residual_and_covariance(&sys);
    Ok(Alignment {
        pose,
        covariance,
        rmse,
        inliers: sys.inliers,
        iterations,
        converged,
    })
}

/// `pose` moved by the step `dx`: the residuals were linearised in `(x, y, theta)` directly,
/// so the update is additive.
fn step(pose: [f64; 3], dx: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [pose[0] + dx[0], pose[1] + dx[1], wrap(pose[2] + dx[2])]
}

/// The coarse start: far from the solution most points need a ring search and the steps only
/// have to bring the pose close, so every `coarse_stride`-th point does. Moves `pose`, seeds
/// `seeds` with the subset's nearest points, and returns the iterations taken (0 for a
/// close start, which takes the plain full-resolution path from `initial`).
fn coarse_start(
    source: &[[f64; 2]],
    target: &Target,
    cfg: &Config,
    pose: &mut [f64; 3],
    seeds: &mut [Seed],
) -> usize {
    let stride = cfg.coarse_stride;
    if stride <= 1 || source.len() < COARSE_MIN_POINTS * stride {
        return 0;
    }
    let coarse: Vec<[f64; 2]> = source.iter().step_by(stride).copied().collect();
    let mut cm = vec![Seed::NEW; coarse.len()];
    let mut iterations = 0;
    let mut cs = linearise(&coarse, target, *pose, cfg, &mut cm);
    while iterations < cfg.max_iterations && cs.rows >= 3 {
        let Some(dx) = gauss_newton_step(&cs) else {
            break;
        };
        let (dt, dr) = (dx[0].hypot(dx[1]), dx[2].abs());
        if iterations == 0 && dt < COARSE_FIRST_STEP && dr < COARSE_FIRST_STEP {
            break;
        }
        *pose = step(*pose, &dx);
        iterations += 1;
        if dt < COARSE_UNTIL && dr < COARSE_UNTIL {
            break;
        }
        cs = linearise(&coarse, target, *pose, cfg, &mut cm);
    }
    if iterations > 0 {
        // The nearest points only: the coarse pass's gate is wider than the fine one's.
        for (i, m) in cm.iter().enumerate() {
            seeds[i * stride].hint = m.hint;
        }
    }
    iterations
}

/// Gauss-Newton on every source point from `pose` until a step is below the tolerance or
/// the iterations run out; the system at the final pose and whether it converged.
fn refine(
    source: &[[f64; 2]],
    target: &Target,
    cfg: &Config,
    pose: &mut [f64; 3],
    seeds: &mut [Seed],
    iterations: &mut usize,
) -> (System, bool) {
    let mut sys = linearise(source, target, *pose, cfg, seeds);
    while *iterations < cfg.max_iterations && sys.rows >= 3 {
        let Some(dx) = gauss_newton_step(&sys) else {
            break;
        };
        *pose = step(*pose, &dx);
        *iterations += 1;
        sys = linearise(source, target, *pose, cfg, seeds);
        if dx[0].hypot(dx[1]) < cfg.tolerance && dx[2].abs() < cfg.tolerance {
            return (sys, true);
        }
    }
    (sys, false)
}

/// The rmse of the inlier residuals and the row-major covariance (the floored inverse
/// Hessian scaled by the residual variance); infinite without any inlier.
fn residual_and_covariance(sys: &System) -> (f64, [f64; 9]) {
    if sys.inliers == 0 || sys.rows == 0 {
        let inf = f64::INFINITY;
        return (inf, [inf, 0.0, 0.0, 0.0, inf, 0.0, 0.0, 0.0, inf]);
    }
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
}

/// One-shot [`align`] that builds the target first.
pub fn icp(
    source: &[[f64; 2]],
    target: &[[f64; 2]],
    initial: [f64; 3],
    cfg: &Config,
) -> Result<Alignment> {
    let t = Target::new(target, NORMAL_NEIGHBORS)?;
    align(source, &t, initial, cfg)
}
