//! The SE(2) edge model: the g2o error of a relative-pose measurement, its Jacobians on
//! the manifold, and the retraction `X <- X · Exp(delta)`.

use crate::se2::wrap;
use nalgebra::{Matrix3, Vector3};

/// The edge error `e` and its Jacobians with respect to perturbations `delta` of the poses of
/// `from` and `to` in their own frames, `X <- X · Exp(delta)`.
pub(super) fn linearize(
    xi: &[f64; 3],
    xj: &[f64; 3],
    z: &[f64; 3],
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (si, ci) = xi[2].sin_cos();
    let (sz, cz) = z[2].sin_cos();
    let (dx, dy) = (xj[0] - xi[0], xj[1] - xi[1]);
    let d0 = ci * dx + si * dy;
    let d1 = -si * dx + ci * dy;
    let (u0, u1) = (d0 - z[0], d1 - z[1]);
    let e = Vector3::new(
        cz * u0 + sz * u1,
        -sz * u0 + cz * u1,
        wrap(xj[2] - xi[2] - z[2]),
    );
    // A node's own-frame translation moves its world position by R_i: for i the translational
    // block is -R_z^T R_i^T R_i = -R_z^T, for j it is R_z^T R_i^T R_j = R(theta_j - theta_i - theta_z).
    // d(e_t)/d(theta_i) = R_z^T (d1, -d0); rotations do not move the node's position.
    let g0 = cz * d1 - sz * d0;
    let g1 = -sz * d1 - cz * d0;
    let (sf, cf) = (xj[2] - xi[2] - z[2]).sin_cos();
    let a = Matrix3::new(-cz, -sz, g0, sz, -cz, g1, 0.0, 0.0, -1.0);
    let b = Matrix3::new(cf, -sf, 0.0, sf, cf, 0.0, 0.0, 0.0, 1.0);
    (e, a, b)
}

/// `X · Exp(delta)`: the SE(2) exponential of a twist `delta = (vx, vy, omega)` given in the
/// frame of `X`, composed onto it.
pub(super) fn retract(x: &[f64; 3], delta: &[f64]) -> [f64; 3] {
    let (vx, vy, w) = (delta[0], delta[1], delta[2]);
    // V(w) = [[sin w / w, -(1 - cos w) / w], [(1 - cos w) / w, sin w / w]], by series near 0.
    let (a, b) = if w.abs() < 1e-6 {
        (1.0 - w * w / 6.0, w / 2.0)
    } else {
        (w.sin() / w, (1.0 - w.cos()) / w)
    };
    let (tx, ty) = (a * vx - b * vy, b * vx + a * vy);
    let (s, c) = x[2].sin_cos();
    [
        x[0] + c * tx - s * ty,
        x[1] + s * tx + c * ty,
        wrap(x[2] + w),
    ]
}

pub(super) fn chi2(e: &Vector3<f64>, info: &Matrix3<f64>) -> f64 {
    (e.transpose() * info * e)[(0, 0)]
}

pub(super) fn info_matrix(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}
