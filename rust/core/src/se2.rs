//! SE(2) geometry shared by the whole core: angle wrapping, flooring of coordinates to cells,
//! and rigid transforms of poses `(x, y, theta)` (m, m, rad) and points `[x, y]` (m).
//!
//! The one copy of each: the transforms keep the operation order of
//! `lidar2d.se2.transform_points` (no fused multiply-add), so Rust and Python give the same
//! bits.

use std::f64::consts::{PI, TAU};

/// `a` wrapped into `[-pi, pi)`. `pi` itself (and a remainder that rounds up to a full turn)
/// maps to `-pi`; a non-finite angle gives NaN rather than an invented value.
#[inline]
pub fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w >= PI {
        -PI
    } else {
        w
    }
}

/// `x.floor() as i64`: the same value, saturating at the ends of the i64 range and NaN to 0
/// like `as`, without the libm call that `floor` is without SSE4.1 (the x86-64 baseline).
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    // `saturating_sub`: at i64::MIN (x below about -9.2e18) there is nothing lower to step to.
    t.saturating_sub(((t as f64) > x) as i64)
}

/// Point `p` mapped from a frame into its parent, the frame's pose in the parent being `pose`.
#[inline]
pub fn transform_point(pose: [f64; 3], p: [f64; 2]) -> [f64; 2] {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]]
}

/// `points` mapped from a frame into its parent (see [`transform_point`]).
pub fn transform(pose: [f64; 3], points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let (x, y) = (pose[0], pose[1]);
    let (c, s) = (pose[2].cos(), pose[2].sin());
    points
        .iter()
        .map(|p| [x + c * p[0] - s * p[1], y + s * p[0] + c * p[1]])
        .collect()
}

/// `points` of the parent frame expressed in the frame whose pose is `pose` (the inverse of
/// [`transform`]).
pub fn to_frame(pose: [f64; 3], points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
            [c * dx + s * dy, -s * dx + c * dy]
        })
        .collect()
}

/// The composition `a ⊕ b`: pose `b` (given in the frame of `a`) in the parent frame.
pub fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let [x, y] = transform_point(a, [b[0], b[1]]);
    [x, y, wrap(a[2] + b[2])]
}

/// The inverse pose `a^-1`: the parent frame's pose in the frame of `a`.
pub fn inverse(a: [f64; 3]) -> [f64; 3] {
    let (c, s) = (a[2].cos(), a[2].sin());
    [-(c * a[0] + s * a[1]), s * a[0] - c * a[1], wrap(-a[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_stays_in_the_half_open_interval() {
        let edges = [
            PI,
            -PI,
            TAU,
            -TAU,
            3.0 * PI,
            -3.0 * PI,
            PI - 1e-15,
            -PI - 4.5e-16,
            -PI + 4.5e-16,
            1e-300,
            -1e-300,
            0.0,
            1e6,
            -1e6,
            1e17,
        ];
        for a in edges {
            let w = wrap(a);
            assert!((-PI..PI).contains(&w), "wrap({a}) = {w}");
            // The same direction: the difference is a whole number of turns.
            let turns = (a - w) / TAU;
            if a.abs() < 1e6 {
                assert!((turns - turns.round()).abs() < 1e-9, "wrap({a}) = {w}");
            }
        }
        assert_eq!(wrap(PI), -PI);
        assert_eq!(wrap(-PI), -PI);
        assert_eq!(wrap(0.5), (0.5 + PI).rem_euclid(TAU) - PI);
        for a in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(wrap(a).is_nan(), "wrap({a})");
        }
    }

    #[test]
    fn floor_i64_is_floor_as_i64_everywhere() {
        let xs = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999_999,
            -2.000_001,
            1e15 + 0.5,
            -1e15 - 0.5,
            -9.0e18,
            -9.223_372_036_854_775e18,
            -9.3e18,
            -1e19,
            1e19,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        for x in xs {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn transforms_round_trip() {
        let pose = [1.5, -2.0, 2.5];
        let pts = [[0.0, 0.0], [1.0, 2.0], [-3.0, 0.25]];
        let back = to_frame(pose, &transform(pose, &pts));
        for (a, b) in pts.iter().zip(&back) {
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        }
        assert_eq!(transform(pose, &pts)[1], transform_point(pose, pts[1]));
        let id = compose(pose, inverse(pose));
        assert!(id.iter().all(|v| v.abs() < 1e-12), "{id:?}");
        let c = compose([1.0, 0.0, PI / 2.0], [1.0, 0.0, PI]);
        assert!((c[0] - 1.0).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12);
        assert!((c[2] + PI / 2.0).abs() < 1e-12);
    }
}
