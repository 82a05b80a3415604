//! Does a scan at a pose agree with the map? Two measures, because they fail differently:
//!
//! * agreement: the fraction of the scan's points within `inlier_distance` of an occupied
//!   cell. People and unmapped objects lower it; so does being in the wrong place.
//! * contradiction: the fraction of beams (at most [`MAX_RAYS`] of them, evenly spread)
//!   that, by the map, cross a wall more than `ray_tolerance` before their measured end. People cannot cause that (they shorten
//!   beams, never lengthen them), a wrong pose does: it tells a crowded scan from a
//!   kidnapped robot. Beams are marched through the distance field by sphere tracing.

use super::{check_points, transform, DistanceField};
use crate::{invalid, Result};

/// At most this many beams, evenly spread, are traced: the contradiction is a fraction, and
/// 200 beams give it to within about 2 % (binomial) at the thresholds that matter.
const MAX_RAYS: usize = 200;

/// Settings of [`check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckConfig {
    /// A point this close (m) to an occupied cell centre agrees with the map.
    pub inlier_distance: f64,
    /// A beam crossing the map's walls less than this (m) before its end point is no
    /// contradiction (grazing beams, the map's own cell size and errors).
    pub ray_tolerance: f64,
}

/// The result of [`check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// Fraction of the points near an occupied cell, in [0, 1] (0 without points).
    pub agreement: f64,
    /// Fraction of the beams longer than `ray_tolerance` that cross a wall, in [0, 1].
    pub contradiction: f64,
}

/// How well `points` (robot frame, m), measured from the sensor at `origin` (robot frame),
/// agree with the map when the robot is at `pose` (field frame).
pub fn check(
    field: &DistanceField,
    points: &[[f64; 2]],
    origin: [f64; 2],
    pose: [f64; 3],
    config: &CheckConfig,
) -> Result<Agreement> {
    check_points(points, pose)?;
    if !(origin[0].is_finite() && origin[1].is_finite()) {
        return Err(invalid!("origin must be finite, got {origin:?}"));
    }
    if !(config.inlier_distance > 0.0 && config.ray_tolerance >= 0.0) {
        return Err(invalid!(
            "inlier_distance must be > 0 and ray_tolerance >= 0"
        ));
    }
    if points.is_empty() {
        return Ok(Agreement {
            agreement: 0.0,
            contradiction: 0.0,
        });
    }
    let cs = (pose[2].cos(), pose[2].sin());
    let o = transform(pose, cs, origin);
    let cell = 1.0 / field.resolution();
    // A ray passing within half a cell of an occupied cell's centre passes through that
    // cell; no occupied cell lies within `d - cell / sqrt(2)` of a point at distance `d`.
    let (hit, margin, min_step) = (
        0.5 * cell,
        std::f64::consts::FRAC_1_SQRT_2 * cell,
        0.5 * cell,
    );
    let (mut near, mut crossed, mut beams) = (0usize, 0usize, 0usize);
    let stride = points.len().div_ceil(MAX_RAYS);
    for (k, &p) in points.iter().enumerate() {
        let q = transform(pose, cs, p);
        if field.distance(q) <= config.inlier_distance {
            near += 1;
        }
        if k % stride != 0 {
            continue;
        }
        let (dx, dy) = (q[0] - o[0], q[1] - o[1]);
        let length = dx.hypot(dy);
        let free = length - config.ray_tolerance;
        if free <= 0.0 {
            continue;
        }
        beams += 1;
        let (ux, uy) = (dx / length, dy / length);
        // Sphere tracing on the uncapped distance: long strides through open space.
        let mut t = 0.0;
        while t < free {
            let d = field.clearance([o[0] + t * ux, o[1] + t * uy]);
            if d <= hit {
                crossed += 1;
                break;
            }
            t += (d - margin).max(min_step);
        }
    }
    Ok(Agreement {
        agreement: near as f64 / points.len() as f64,
        contradiction: if beams == 0 {
            0.0
        } else {
            crossed as f64 / beams as f64
        },
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::room;
    use super::*;

    fn scan_from(pose: [f64; 3], world: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let (c, s) = (pose[2].cos(), pose[2].sin());
        world
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
                [c * dx + s * dy, -s * dx + c * dy]
            })
            .collect()
    }

    /// The room's surface points a robot at `at` sees (the box hides what lies behind it).
    fn visible(at: [f64; 2], surface: &[[f64; 2]], field: &DistanceField) -> Vec<[f64; 2]> {
        let cfg = CheckConfig {
            inlier_distance: 0.05,
            ray_tolerance: 0.1,
        };
        surface
            .iter()
            .filter(|&&p| {
                let pts = [[p[0] - at[0], p[1] - at[1]]];
                check(field, &pts, [0.0, 0.0], [at[0], at[1], 0.0], &cfg)
                    .unwrap()
                    .contradiction
                    == 0.0
            })
            .copied()
            .collect()
    }

    #[test]
    fn the_true_pose_agrees_and_a_wrong_one_contradicts() {
        let (field, surface) = room();
        let cfg = CheckConfig {
            inlier_distance: 0.1,
            ray_tolerance: 0.3,
        };
        let truth = [-2.0, -1.5, 0.4];
        let seen = visible([truth[0], truth[1]], &surface, &field);
        assert!(seen.len() > 1000 && seen.len() < surface.len());
        let scan = scan_from(truth, &seen);
        let ok = check(&field, &scan, [0.0, 0.0], truth, &cfg).unwrap();
        assert!(ok.agreement > 0.99 && ok.contradiction < 0.01, "{ok:?}");
        // Kidnapped: the same scan placed 2.5 m away runs its beams through the walls (of the
        // 200 beams traced, many more than at the true pose).
        let wrong = [0.5, 0.5, 0.4];
        let bad = check(&field, &scan, [0.0, 0.0], wrong, &cfg).unwrap();
        assert!(bad.agreement < 0.5 && bad.contradiction > 0.15, "{bad:?}");
    }

    #[test]
    fn people_lower_agreement_without_contradiction() {
        let (field, surface) = room();
        let cfg = CheckConfig {
            inlier_distance: 0.1,
            ray_tolerance: 0.3,
        };
        let truth = [-2.0, -1.5, 0.0];
        let mut world = visible([truth[0], truth[1]], &surface, &field);
        // Half the beams blocked by people 1 m from the robot.
        for p in world.iter_mut().step_by(2) {
            let (dx, dy) = (p[0] - truth[0], p[1] - truth[1]);
            let n = dx.hypot(dy);
            *p = [truth[0] + dx / n, truth[1] + dy / n];
        }
        let a = check(&field, &scan_from(truth, &world), [0.0, 0.0], truth, &cfg).unwrap();
        assert!(
            (a.agreement - 0.5).abs() < 0.02 && a.contradiction == 0.0,
            "{a:?}"
        );
        assert!(
            check(&field, &[], [0.0, 0.0], truth, &cfg)
                .unwrap()
                .agreement
                == 0.0
        );
        assert!(check(&field, &[[0.0, 0.0]], [f64::NAN, 0.0], truth, &cfg).is_err());
    }
}
