//! One Gauss-Newton linearisation of the ICP residuals (nearest points, robust weights,
//! the 3x3 normal equations) and its damped step.

use super::target::{Seed, Target, NONE};
use super::{Config, Kernel, Method};
use nalgebra::{Matrix3, Vector3};

pub(super) fn weight(kernel: Kernel, c: f64, r: f64) -> f64 {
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
pub(super) struct System {
    pub(super) h: Matrix3<f64>,
    /// Upper triangle of `h` while accumulating: (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
    pub(super) hu: [f64; 6],
    pub(super) g: Vector3<f64>,
    pub(super) sq: f64,
    pub(super) weighted_sq: f64,
    pub(super) rows: usize,
    pub(super) inliers: usize,
}

/// `seeds[i]`: where the nearest-point search for `source[i]` starts (its nearest target
/// point at the previous pose, `NONE` at first) and where it last had no target point near
/// (see [`Seed`]); updated at `pose`.
pub(super) fn linearise(
    source: &[[f64; 2]],
    target: &Target,
    pose: [f64; 3],
    cfg: &Config,
    seeds: &mut [Seed],
) -> System {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let mut sys = System {
        h: Matrix3::zeros(),
        hu: [0.0; 6],
        g: Vector3::zeros(),
        sq: 0.0,
        weighted_sq: 0.0,
        rows: 0,
        inliers: 0,
    };
    let add_row = |sys: &mut System, j: Vector3<f64>, r: f64| {
        let w = weight(cfg.kernel, cfg.kernel_width, r);
        // The symmetric outer product j j^T w, one triangle.
        let hu = &mut sys.hu;
        hu[0] += j[0] * j[0] * w;
        hu[1] += j[0] * j[1] * w;
        hu[2] += j[0] * j[2] * w;
        hu[3] += j[1] * j[1] * w;
        hu[4] += j[1] * j[2] * w;
        hu[5] += j[2] * j[2] * w;
        sys.g += j * (w * r);
        sys.sq += r * r;
        sys.weighted_sq += w * r * r;
        sys.rows += 1;
    };
    // The nearest point of the previous source point: a close start for a point without
    // a match of its own yet (consecutive beams of a scan are close).
    let mut last = NONE;
    for (p, seed) in source.iter().zip(seeds.iter_mut()) {
        // Rotated source point and the transformed point.
        let (rx, ry) = (c * p[0] - s * p[1], s * p[0] + c * p[1]);
        let q = [rx + pose[0], ry + pose[1]];
        if seed.hint == NONE {
            seed.hint = last;
        }
        let found = target.nearest(q, cfg.max_correspondence_distance, seed);
        if seed.hint != NONE {
            last = seed.hint;
        }
        let Some((_, k)) = found else {
            continue;
        };
        sys.inliers += 1;
        let t = target.buckets.pts[k];
        let (ex, ey) = (q[0] - t[0], q[1] - t[1]);
        let n = target.cell_normals[k];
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
    let u = sys.hu;
    sys.h = Matrix3::new(u[0], u[1], u[2], u[1], u[3], u[4], u[2], u[4], u[5]);
    sys
}

/// Smallest Hessian eigenvalue kept, relative to the largest: below it a direction is
/// treated as unconstrained.
const EIGEN_FLOOR: f64 = 1e-6;

/// Inverse of a symmetric positive semi-definite 3x3 matrix with floored eigenvalues.
pub(super) fn floored_inverse(h: &Matrix3<f64>) -> Matrix3<f64> {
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

/// The damped Gauss-Newton step of `sys`; `None` when it cannot be solved.
pub(super) fn gauss_newton_step(sys: &System) -> Option<Vector3<f64>> {
    // Levenberg-style damping keeps unconstrained directions where they are.
    let damping = 1e-9 * sys.h.trace().max(1e-12);
    let a = sys.h + Matrix3::identity() * damping;
    let dx = a.cholesky()?.solve(&(-sys.g));
    dx.iter().all(|v| v.is_finite()).then_some(dx)
}
