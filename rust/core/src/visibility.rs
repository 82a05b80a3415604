//! Free space seen by a scan: what lies in front of a return was empty when the scan was
//! taken. A point another scan saw there belongs to something that moved (a walker) and not
//! to the static map.
//!
//! A [`RangeView`] keeps a scan's returns by bearing in its sensor frame. A point is *seen
//! through* when the view's beams around its bearing all return farther than the point by
//! more than a margin: the nearest of `2 window + 1` neighbouring beams is used, so that a
//! point beside a depth edge (a box in front of a wall) is never taken for free space because
//! one beam slipped past the edge. Beams without a return carry no evidence (sensors report
//! errors that way too), nor do bearings outside the field of view.

use crate::se2::wrap;
use crate::{invalid, Result};
use std::f64::consts::TAU;

/// A scan's returns by bearing, in its sensor frame.
#[derive(Debug, Clone)]
pub struct RangeView {
    /// Beam bearings (rad, sensor frame), ascending, wrapped to [-pi, pi).
    bearings: Vec<f64>,
    /// Per beam: the nearest return among its `2 window + 1` neighbours (m); 0 where any of
    /// them has none (no evidence of free space).
    nearest: Vec<f64>,
    /// Half the largest gap between consecutive bearings: a point farther from every beam
    /// than this is outside the field of view.
    half_gap: f64,
    /// The largest of `nearest`.
    farthest: f64,
    /// The beams cover the full circle: neighbours wrap around.
    full_circle: bool,
    /// `(first bearing, beams per rad)` when the bearings are evenly spaced (every real
    /// sensor): the nearest beam is then found by division, not by search.
    uniform: Option<(f64, f64)>,
    /// Per sector of [`pseudo_angle`] (for an evenly spaced view; empty otherwise): the
    /// largest `nearest` of any beam a bearing in the sector can be given. A point at least
    /// that far (plus the margin) is not seen through, which is most points (they lie on
    /// what the view saw), and the bearing is not computed.
    sector_bound: Vec<f64>,
}

/// Sectors of [`RangeView::sector_bound`]: a few beams each for a 360- or 720-beam scan.
const SECTORS: usize = 256;
/// A sector's beams are those of its bearings widened by this (rad): more than the error of
/// [`bearing`] (1.2e-5 rad) and the rounding of [`pseudo_angle`] and its inverse.
const SECTOR_SLACK: f64 = 1e-4;

impl RangeView {
    /// The view of a scan with beams at `angles` (rad, sensor frame, any order) returning
    /// `ranges` (m; non-finite or <= 0 is no return). `window` neighbours on each side enter
    /// each beam's nearest return.
    pub fn new(angles: &[f64], ranges: &[f64], window: usize) -> Result<Self> {
        if angles.len() != ranges.len() {
            return Err(invalid!(
                "angles and ranges must have the same length, got {} and {}",
                angles.len(),
                ranges.len()
            ));
        }
        if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
            return Err(invalid!("angles[{i}] is not finite"));
        }
        let mut beams: Vec<(f64, f64)> = angles
            .iter()
            .zip(ranges)
            .map(|(&a, &r)| (wrap(a), if r.is_finite() && r > 0.0 { r } else { 0.0 }))
            .collect();
        beams.sort_by(|a, b| a.0.total_cmp(&b.0));
        let bearings: Vec<f64> = beams.iter().map(|b| b.0).collect();
        let n = bearings.len();
        let mut widest = 0.0f64;
        for w in bearings.windows(2) {
            widest = widest.max(w[1] - w[0]);
        }
        let closing = if n > 0 {
            bearings[0] + TAU - bearings[n - 1]
        } else {
            TAU
        };
        // The scan closes the circle when its first and last beams are no farther apart
        // than 1.5 typical spacings.
        let spacing = if n > 1 {
            (bearings[n - 1] - bearings[0]) / (n - 1) as f64
        } else {
            TAU
        };
        let full_circle = n > 1 && closing <= 1.5 * spacing;
        let even = n > 1
            && bearings
                .iter()
                .enumerate()
                .all(|(i, &b)| (b - bearings[0] - i as f64 * spacing).abs() <= 1e-3 * spacing);
        if full_circle {
            widest = widest.max(closing);
        }
        let uniform = even.then(|| (bearings[0], 1.0 / spacing));
        let nearest: Vec<f64> = (0..n)
            .map(|i| {
                let mut m = f64::INFINITY;
                for d in 0..=2 * window {
                    let j = i as isize + d as isize - window as isize;
                    let j = if full_circle {
                        j.rem_euclid(n as isize)
                    } else if j < 0 || j >= n as isize {
                        continue;
                    } else {
                        j
                    };
                    m = m.min(beams[j as usize].1);
                }
                m
            })
            .collect();
        let farthest = nearest.iter().copied().fold(0.0, f64::max);
        let sector_bound = match uniform {
            Some((first, per_beam)) => {
                sector_bounds(&nearest, first, per_beam, full_circle, farthest)
            }
            None => Vec::new(),
        };
        Ok(RangeView {
            farthest,
            bearings,
            nearest,
            half_gap: 0.5 * widest,
            full_circle,
            uniform,
            sector_bound,
        })
    }

    /// The nearest return (m) around the bearing of sensor-frame point `q`, and `q`'s distance
    /// from the sensor; `None` outside the field of view or beyond every return.
    fn around(&self, q: [f64; 2]) -> Option<(f64, f64)> {
        let n = self.bearings.len();
        // sqrt of the sum: `hypot`'s overflow care costs more than the whole lookup here
        // (coordinates are bounded far below overflow).
        let d = (q[0] * q[0] + q[1] * q[1]).sqrt();
        if n == 0 || d.is_nan() || d >= self.farthest {
            return None; // nothing that far was seen through (the bearing costs more)
        }
        let a = bearing(q);
        if let Some((first, per_beam)) = self.uniform {
            // The nearest beam by division; around a full circle the index wraps, otherwise
            // beyond the first and last half spacing is outside the field of view.
            // Rounded by a truncating cast of a positive number (`round` is a library call
            // on baseline x86-64): bearings lie within a turn of `first`, so `x > -n`.
            let n_i = n as i64;
            let i = ((a - first) * per_beam + 0.5 + n as f64) as i64 - n_i;
            let i = if self.full_circle {
                (if i >= n_i {
                    i - n_i
                } else if i < 0 {
                    i + n_i
                } else {
                    i
                }) as usize
            } else if i < 0 || i >= n_i {
                return None;
            } else {
                i as usize
            };
            return Some((self.nearest[i], d));
        }
        let above = self.bearings.partition_point(|&b| b < a);
        // The beam nearest in bearing: the first one at or above `a`, or the one before it
        // (around a full circle, the last beam precedes the first).
        let candidates = if self.full_circle {
            [Some(above % n), Some((above + n - 1) % n)]
        } else {
            [(above < n).then_some(above), above.checked_sub(1)]
        };
        let best = candidates
            .into_iter()
            .flatten()
            .map(|i| (i, wrap(a - self.bearings[i]).abs()))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        let (i, gap) = best?;
        (gap <= self.half_gap).then_some((self.nearest[i], d))
    }

    /// True when the scan saw through sensor-frame point `q`: every beam around its bearing
    /// returned from farther than `q` plus `margin` (m).
    pub fn sees_through(&self, q: [f64; 2], margin: f64) -> bool {
        if !self.sector_bound.is_empty() {
            // No beam of q's sector returned from farther: not seen through (a NaN point
            // neither), without its bearing.
            let d = (q[0] * q[0] + q[1] * q[1]).sqrt();
            let sector = ((pseudo_angle(q) * (SECTORS as f64 / 4.0)) as usize).min(SECTORS - 1);
            let below = (d + margin).partial_cmp(&self.sector_bound[sector]);
            if below != Some(std::cmp::Ordering::Less) {
                return false;
            }
        }
        self.around(q).is_some_and(|(r, d)| d + margin < r)
    }

    /// [`RangeView::sees_through`] for each world-frame point, the scan taken from the
    /// world-frame sensor pose `sensor` (finite; a non-finite point is never seen through).
    pub fn seen_through(
        &self,
        sensor: [f64; 3],
        points: &[[f64; 2]],
        margin: f64,
    ) -> Result<Vec<bool>> {
        let mut flags = vec![false; points.len()];
        self.mark_seen_through(sensor, points, margin, &mut flags)?;
        Ok(flags)
    }

    /// Sets the flag of each world-frame point not flagged yet that the scan, taken from
    /// `sensor`, saw through (see [`RangeView::seen_through`]).
    pub fn mark_seen_through(
        &self,
        sensor: [f64; 3],
        points: &[[f64; 2]],
        margin: f64,
        flags: &mut [bool],
    ) -> Result<()> {
        if sensor.iter().any(|v| !v.is_finite()) {
            return Err(invalid!("sensor pose must be finite, got {sensor:?}"));
        }
        // World to sensor frame, the rotation computed once (not per point).
        let (c, s) = (sensor[2].cos(), sensor[2].sin());
        for (f, p) in flags.iter_mut().zip(points) {
            if !*f {
                let (dx, dy) = (p[0] - sensor[0], p[1] - sensor[1]);
                *f = self.sees_through([c * dx + s * dy, -s * dx + c * dy], margin);
            }
        }
        Ok(())
    }
}

/// The [`RangeView::sector_bound`] of an evenly spaced view (see [`RangeView::around`] for
/// how a bearing gets its beam). The two sectors at the +-pi seam, where a bearing may wrap
/// to either end, get `farthest` (no shortcut there).
fn sector_bounds(
    nearest: &[f64],
    first: f64,
    per_beam: f64,
    full_circle: bool,
    farthest: f64,
) -> Vec<f64> {
    let n = nearest.len() as i64;
    // The beam of bearing `a` before wrapping, as `around` computes it.
    let beam = |a: f64| ((a - first) * per_beam + 0.5 + n as f64) as i64 - n;
    let edges = sector_edges();
    (0..SECTORS)
        .map(|k| {
            if k == 0 || k == SECTORS - 1 {
                return farthest;
            }
            let lo = beam(edges[k] - SECTOR_SLACK);
            let hi = beam(edges[k + 1] + SECTOR_SLACK);
            (lo..=hi)
                .filter_map(|i| {
                    let i = if full_circle { i.rem_euclid(n) } else { i };
                    (0..n).contains(&i).then(|| nearest[i as usize])
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

/// The bearings (rad) where the sectors begin, and where the last one ends: computed once,
/// not twice per sector of every view (those 512 `atan2` were 40 % of `set_view` on MIT CSAIL).
fn sector_edges() -> &'static [f64; SECTORS + 1] {
    static EDGES: std::sync::OnceLock<[f64; SECTORS + 1]> = std::sync::OnceLock::new();
    EDGES.get_or_init(|| {
        let per = 4.0 / SECTORS as f64;
        std::array::from_fn(|k| angle_of_pseudo(k as f64 * per))
    })
}

/// A cheap stand-in for the bearing of `q`, increasing with it: `[-pi, pi)` onto `[0, 4)`
/// (the point's position along the unit diamond `|x| + |y| = 1`; NaN at the origin).
fn pseudo_angle(q: [f64; 2]) -> f64 {
    let t = q[1] / (q[0].abs() + q[1].abs());
    if q[0] >= 0.0 {
        2.0 + t
    } else if q[1] < 0.0 {
        -t
    } else {
        4.0 - t
    }
}

/// The bearing (rad) whose [`pseudo_angle`] is `p` (in `[0, 4]`).
fn angle_of_pseudo(p: f64) -> f64 {
    let (x, y) = if p < 1.0 {
        (-(1.0 - p), -p)
    } else if p <= 3.0 {
        (1.0 - (p - 2.0).abs(), p - 2.0)
    } else {
        (-(1.0 - (4.0 - p)), 4.0 - p)
    };
    y.atan2(x)
}

/// The bearing `atan2(q.y, q.x)` (rad) within 1.2e-5 rad (Abramowitz and Stegun 4.4.49 on the
/// octant): 1/500 of a 0.5-degree beam spacing, at a third of libm's cost, which was most of
/// a free-space test.
fn bearing(q: [f64; 2]) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (q[0].abs(), q[1].abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 {
        return 0.0;
    }
    let z = lo / hi;
    let z2 = z * z;
    let mut a = z
        * (0.999_866
            + z2 * (-0.330_299_5 + z2 * (0.180_141 + z2 * (-0.085_133 + z2 * 0.020_835_1))));
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if q[0] < 0.0 {
        a = PI - a;
    }
    if q[1] < 0.0 {
        -a
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn circle(n: usize, r: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let angles: Vec<f64> = (0..n).map(|i| -PI + TAU * i as f64 / n as f64).collect();
        let ranges = angles.iter().map(|&a| r(a)).collect();
        (angles, ranges)
    }

    #[test]
    fn points_in_front_of_returns_are_seen_through_and_behind_are_not() {
        // A round room of radius 5 m seen from (1, 0) facing +y.
        let (a, r) = circle(720, |_| 5.0);
        let v = RangeView::new(&a, &r, 2).unwrap();
        let sensor = [1.0, 0.0, PI / 2.0];
        // World (1, 3): 3 m ahead of the sensor, in front of the 5 m wall; (1, 4.8) within
        // the margin of the wall; (1, 7) behind it: hidden, not free; (1, -2) behind the
        // sensor (the circle wraps around).
        let pts = [[1.0, 3.0], [1.0, 4.8], [1.0, 7.0], [1.0, -2.0]];
        assert_eq!(
            v.seen_through(sensor, &pts, 0.3).unwrap(),
            vec![true, false, false, true]
        );
    }

    #[test]
    fn depth_edges_and_missing_returns_carry_no_evidence() {
        // A post 1 m ahead covering bearings within 2 degrees of 0, a wall at 6 m elsewhere;
        // beams between 90 and 100 degrees gave no return.
        let (a, mut r) = circle(720, |a| {
            if a.abs() < 2f64.to_radians() {
                1.0
            } else {
                6.0
            }
        });
        for (ai, ri) in a.iter().zip(r.iter_mut()) {
            if (90f64.to_radians()..100f64.to_radians()).contains(ai) {
                *ri = f64::INFINITY;
            }
        }
        let v = RangeView::new(&a, &r, 2).unwrap();
        // Just beside the post's edge, 3 m out: a neighbouring beam stopped at the post.
        let edge = 2.3f64.to_radians();
        assert!(!v.sees_through([3.0 * edge.cos(), 3.0 * edge.sin()], 0.3));
        let clear = 10f64.to_radians();
        assert!(v.sees_through([3.0 * clear.cos(), 3.0 * clear.sin()], 0.3));
        let blind = 95f64.to_radians();
        assert!(!v.sees_through([3.0 * blind.cos(), 3.0 * blind.sin()], 0.3));
    }

    #[test]
    fn outside_a_partial_field_of_view_nothing_is_seen() {
        // 270 degrees centred ahead: nothing is known behind.
        let n = 541;
        let a: Vec<f64> = (0..n)
            .map(|i| -0.75 * PI + 1.5 * PI * i as f64 / (n - 1) as f64)
            .collect();
        let r = vec![8.0; n];
        let v = RangeView::new(&a, &r, 2).unwrap();
        assert!(v.sees_through([2.0, 0.0], 0.3));
        assert!(!v.sees_through([-2.0, 0.0], 0.3));
        assert!(!v.sees_through([-2.0, 0.1], 0.3));
        assert_eq!(
            v.seen_through([1.0, 0.0, 0.0], &[[3.0, 0.0], [-1.0, 0.0]], 0.3)
                .unwrap(),
            vec![true, false]
        );
    }

    #[test]
    fn evenly_spaced_and_irregular_beams_agree() {
        // The same returns with the beams in another order and one bearing nudged (no
        // longer evenly spaced): the division and the search find the same beams.
        let (a, r) = circle(360, |a| 3.0 + a.sin());
        let even = RangeView::new(&a, &r, 1).unwrap();
        assert!(even.uniform.is_some());
        let (mut a2, mut r2) = (a.clone(), r.clone());
        a2.reverse();
        r2.reverse();
        a2[100] += 2e-5;
        let odd = RangeView::new(&a2, &r2, 1).unwrap();
        assert!(odd.uniform.is_none());
        for i in 0..2000 {
            let t = -PI + TAU * i as f64 / 2000.0;
            for d in [0.5, 1.5, 2.5, 3.9] {
                let q = [d * t.cos(), d * t.sin()];
                assert_eq!(
                    even.sees_through(q, 0.1),
                    odd.sees_through(q, 0.1),
                    "{t} {d}"
                );
            }
        }
    }

    #[test]
    fn the_sector_shortcut_changes_no_answer() {
        // Evenly spaced views (full circle, a partial field of view, gaps without returns)
        // against points everywhere, on and near the sector seams: the shortcut says "not
        // seen through" only where the bearing's beam says so too.
        let mut g = crate::testing::Lcg(5);
        let mut rnd = || g.unit();
        let mut shortcut = 0;
        for (beams, span) in [(360, TAU), (720, TAU), (541, 1.5 * PI), (181, PI)] {
            let angles: Vec<f64> = (0..beams)
                .map(|i| {
                    -0.5 * span
                        + i as f64 * span
                            / if span == TAU {
                                beams as f64
                            } else {
                                (beams - 1) as f64
                            }
                })
                .collect();
            let ranges: Vec<f64> = (0..beams)
                .map(|i| {
                    if i % 37 < 3 {
                        f64::INFINITY
                    } else {
                        0.5 + 8.0 * rnd()
                    }
                })
                .collect();
            let v = RangeView::new(&angles, &ranges, 1).unwrap();
            assert!(!v.sector_bound.is_empty());
            for it in 0..40_000 {
                let a = if it % 4 == 0 {
                    // On a seam of the sectors.
                    angle_of_pseudo((rnd() * SECTORS as f64).floor() * 4.0 / SECTORS as f64)
                        + 1e-7 * (rnd() - 0.5)
                } else {
                    -PI + TAU * rnd()
                };
                let r = 9.0 * rnd();
                let q = [r * a.cos(), r * a.sin()];
                let plain = v.around(q).is_some_and(|(far, d)| d + 0.3 < far);
                assert_eq!(v.sees_through(q, 0.3), plain, "{q:?}");
                let sector = ((pseudo_angle(q) * (SECTORS as f64 / 4.0)) as usize).min(SECTORS - 1);
                shortcut += (r + 0.3 >= v.sector_bound[sector]) as usize;
            }
        }
        assert!(shortcut > 20_000, "{shortcut}");
        for k in 0..=400 {
            let p = k as f64 / 100.0;
            assert!(
                (pseudo_angle([angle_of_pseudo(p).cos(), angle_of_pseudo(p).sin()]) - p).abs()
                    < 1e-9
                    || k == 0
                    || k == 400
            );
        }
    }

    #[test]
    fn bearing_is_atan2_within_its_bound() {
        let mut worst = 0.0f64;
        for i in 0..100_000 {
            let t = -PI + TAU * i as f64 / 100_000.0;
            for r in [1e-3, 1.0, 1e3] {
                let q = [r * t.cos(), r * t.sin()];
                worst = worst.max(wrap(bearing(q) - q[1].atan2(q[0])).abs());
            }
        }
        assert!(worst < 1.2e-5, "{worst}");
        assert_eq!(bearing([0.0, 0.0]), 0.0);
    }

    #[test]
    fn bad_input_is_refused_and_empty_sees_nothing() {
        assert!(RangeView::new(&[0.0], &[], 1).is_err());
        assert!(RangeView::new(&[f64::NAN], &[1.0], 1).is_err());
        let v = RangeView::new(&[], &[], 1).unwrap();
        assert!(!v.sees_through([1.0, 0.0], 0.1));
        assert!(v.seen_through([f64::NAN, 0.0, 0.0], &[], 0.1).is_err());
    }
}
