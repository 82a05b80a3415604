//! Clusters cut where two surfaces meet at an inside corner, seen from the sensor.
//!
//! The outline of one convex object (a box, a post, a walker) seen from the sensor only
//! turns towards it. Where the outline turns away, as at a room's corner or where a desk's
//! side meets the wall the desk stands against, two surfaces meet: a desk 5 cm from a wall
//! is within the clustering distance of it, so without a cut desk and wall are one cluster,
//! a wall to the classifier.

use super::ordered::{check_scan_order, cluster_count};
use crate::shapes::{cross, dot, norm, sub};
use crate::{invalid, Result};

/// Settings of [`split_corners`].
#[derive(Debug, Clone, Copy)]
pub struct CornerSplit {
    /// Returns farther than this (m) from the chord of a piece of outline make a corner
    /// (the tolerance of the Douglas-Peucker simplification): a few range noise deviations.
    pub tolerance: f64,
    /// Shortest leg (m) on either side of a cut corner.
    pub min_leg: f64,
    /// Fewest returns on either side of a cut corner.
    pub min_points: usize,
    /// Smallest turn (rad) between the legs of a cut corner.
    pub min_turn: f64,
    /// Longest run of missing beams (dropouts) between the returns at a cut corner.
    pub max_gap: usize,
    /// Longest step (m) between consecutive returns of a leg: a leg is one surface, not a
    /// depth jump to another one (the clustering distance).
    pub max_step: f64,
    /// Whether the last and first beams are neighbours (a full turn).
    pub wrap: bool,
}

/// Gives a label of its own to each piece of a cluster between inside corners: corners of
/// its outline (the returns `points[i]` with label `labels[i]`, -1 none, in scan order:
/// `beams[i]` increasing, out of `n_beams`) where the outline turns away from `origin`
/// (the sensor), with legs of at least `split.min_leg` and
/// `split.min_points` returns turning by at least `split.min_turn`, next to a corner that
/// turns the other way (towards the sensor: a box's corner beyond the desk's side).
///
/// The corners are those of the outline's Douglas-Peucker simplification at
/// `split.tolerance`, so range noise does not make corners. The corner's own return goes
/// with the leg whose line passes nearer to it. Labels are renumbered in the order of
/// their first point (clusters keep their order).
pub fn split_corners(
    points: &[[f64; 2]],
    beams: &[usize],
    n_beams: usize,
    labels: &[i64],
    origin: [f64; 2],
    split: CornerSplit,
) -> Result<Vec<i64>> {
    let n = points.len();
    check_scan_order(n, beams, n_beams, labels)?;
    let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
    if !(split.tolerance.is_finite() && split.tolerance > 0.0) {
        return Err(invalid!(
            "tolerance must be finite and > 0, got {}",
            split.tolerance
        ));
    }
    if !finite_nonneg(split.min_leg)
        || !finite_nonneg(split.min_turn)
        || !finite_nonneg(split.max_step)
    {
        return Err(invalid!(
            "min_leg, min_turn and max_step must be finite and >= 0, got {}, {} and {}",
            split.min_leg,
            split.min_turn,
            split.max_step
        ));
    }
    if !(origin[0].is_finite() && origin[1].is_finite()) {
        return Err(invalid!("origin must be finite, got {origin:?}"));
    }
    let n_c = cluster_count(labels, n, "returns")?;
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n_c];
    for (i, &l) in labels.iter().enumerate() {
        if l >= 0 {
            members[l as usize].push(i);
        }
    }
    // Piece ids: a cluster's first piece keeps its label, later pieces take fresh ones.
    let mut piece: Vec<usize> = labels.iter().map(|&l| l.max(0) as usize).collect();
    let mut fresh = n_c;
    for idx in members
        .iter_mut()
        .filter(|m| m.len() >= 2 * split.min_points.max(1))
    {
        in_scan_order(idx, beams, n_beams, split.wrap);
        for (k, to_next) in cuts(points, beams, n_beams, idx, origin, &split) {
            // Every return from the cut on, up to the next cut, is the next piece.
            let from = if to_next { k } else { k + 1 };
            let old = piece[idx[from]];
            for &i in &idx[from..] {
                if piece[i] != old {
                    break;
                }
                piece[i] = fresh;
            }
            fresh += 1;
        }
    }
    // Renumbered in the order of first points, as every clustering labels.
    let mut new_id = vec![-1i64; fresh];
    let mut next = 0i64;
    Ok(labels
        .iter()
        .zip(&piece)
        .map(|(&l, &p)| {
            if l < 0 {
                return -1;
            }
            if new_id[p] < 0 {
                new_id[p] = next;
                next += 1;
            }
            new_id[p]
        })
        .collect())
}

/// Rotates a cluster's returns (increasing indices) to start after the largest gap in its
/// beams around the circle (with `wrap`), where its outline is open.
fn in_scan_order(idx: &mut [usize], beams: &[usize], n_beams: usize, wrap: bool) {
    if !wrap {
        return;
    }
    let m = idx.len();
    let gap = |w: usize| (beams[idx[(w + 1) % m]] + n_beams - beams[idx[w]]) % n_beams;
    if let Some(w) = (0..m).max_by_key(|&w| gap(w)) {
        idx.rotate_left((w + 1) % m);
    }
}

/// How the outline turns at a corner of its simplification, seen from the sensor.
#[derive(Clone, Copy, PartialEq)]
enum Turn {
    /// Away from the sensor: two surfaces meet (a room's corner, a desk's side at the wall).
    Inside,
    /// Towards it: a convex object's corner (a box's, or a round object's outline).
    Outside,
    /// Too shallow, or legs too short or broken by missing beams to tell.
    Unclear,
}

/// The inside corners of the outline `idx` (returns in scan order) to cut at: per corner
/// its position in `idx` and whether the corner's return goes with the next leg. An inside
/// corner is cut when a corner next to it along the outline turns outside: what lies
/// beyond the inside corner has a corner of its own, a box's side and face (a desk against
/// a wall), not a straight piece of the same building (a wall between a room's corner and
/// a doorway, which alone would look like a box's face).
fn cuts(
    points: &[[f64; 2]],
    beams: &[usize],
    n_beams: usize,
    idx: &[usize],
    origin: [f64; 2],
    split: &CornerSplit,
) -> Vec<(usize, bool)> {
    let p = |k: usize| points[idx[k]];
    let corners = simplify(idx.len(), &p, split.tolerance);
    let consecutive = |a: usize, b: usize| {
        (beams[idx[b]] + n_beams - beams[idx[a]]) % n_beams <= split.max_gap + 1
    };
    let surface = |a: usize, b: usize| (a..b).all(|i| dist(p(i), p(i + 1)) <= split.max_step);
    let turn = |a: usize, k: usize, b: usize| {
        let (pa, pk, pb) = (p(a), p(k), p(b));
        let legs_ok = k - a >= split.min_points
            && b - k >= split.min_points
            && dist(pa, pk) >= split.min_leg
            && dist(pk, pb) >= split.min_leg
            && surface(a, k)
            && surface(k, b);
        let (u, v) = (sub(pk, pa), sub(pb, pk));
        if !legs_ok
            || !consecutive(k - 1, k)
            || !consecutive(k, k + 1)
            || cross(u, v).abs().atan2(dot(u, v)) < split.min_turn
        {
            Turn::Unclear
        } else if cross(u, v) * cross(sub(p(k - 1), origin), sub(p(k + 1), origin)) > 0.0 {
            // The outline turns the way the beams sweep past the corner: seen from the
            // sensor, a convex outline turns against its sweep, two surfaces meeting with it.
            Turn::Inside
        } else {
            Turn::Outside
        }
    };
    let turns: Vec<Turn> = corners.windows(3).map(|w| turn(w[0], w[1], w[2])).collect();
    let mut out = Vec::new();
    for (j, w) in corners.windows(3).enumerate() {
        let outside_next = |t: Option<&Turn>| t == Some(&Turn::Outside);
        let beside = outside_next(j.checked_sub(1).and_then(|i| turns.get(i)))
            || outside_next(turns.get(j + 1));
        if turns[j] == Turn::Inside && beside {
            let (a, k, b) = (w[0], w[1], w[2]);
            // The corner's return goes with the leg whose line (from its far end to the
            // return beside the corner) passes nearer to it.
            let to_next = line_distance(p(k + 1), p(b), p(k)) < line_distance(p(a), p(k - 1), p(k));
            out.push((k, to_next));
        }
    }
    out
}

/// The corners (positions `0..m`, first and last included, increasing) of the
/// Douglas-Peucker simplification at `tolerance` of the polyline `p(0), ..., p(m - 1)`.
fn simplify(m: usize, p: &impl Fn(usize) -> [f64; 2], tolerance: f64) -> Vec<usize> {
    let mut keep = vec![false; m];
    keep[0] = true;
    keep[m - 1] = true;
    let mut stack = vec![(0usize, m - 1)];
    while let Some((a, b)) = stack.pop() {
        let far = (a + 1..b)
            .map(|k| (k, line_distance(p(a), p(b), p(k))))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((k, d)) = far {
            if d > tolerance {
                keep[k] = true;
                stack.push((a, k));
                stack.push((k, b));
            }
        }
    }
    (0..m).filter(|&k| keep[k]).collect()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    norm(sub(a, b))
}

/// Which side of the line from `a` to `b` the point `q` lies on (the sign), times the
/// line's length.
fn side(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    cross(sub(b, a), sub(q, a))
}

/// Distance (m) of `q` from the line through `a` and `b` (from `a` when they coincide).
fn line_distance(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    let l = dist(a, b);
    if l < 1e-12 {
        dist(a, q)
    } else {
        side(a, b, q).abs() / l
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::euclidean_clusters;
    use crate::cluster::SizeLimits;
    use crate::testing::Lcg;
    use std::f64::consts::PI;

    const SPLIT: CornerSplit = CornerSplit {
        tolerance: 0.05,
        min_leg: 0.15,
        min_points: 3,
        min_turn: PI / 6.0,
        max_gap: 3,
        max_step: 0.15,
        wrap: true,
    };

    /// The returns of `beams` beams around `origin` on the nearest of `segments`, with
    /// uniform range noise of `noise` (m): points, their beams and hit segments.
    fn scan(
        segments: &[[[f64; 2]; 2]],
        origin: [f64; 2],
        beams: usize,
        noise: f64,
    ) -> (Vec<[f64; 2]>, Vec<usize>, Vec<usize>) {
        let mut rng = Lcg(7);
        let mut out = (Vec::new(), Vec::new(), Vec::new());
        for b in 0..beams {
            let a = -PI + 2.0 * PI * b as f64 / beams as f64;
            let d = [a.cos(), a.sin()];
            let nearest = segments
                .iter()
                .enumerate()
                .filter_map(|(s, &[p, q])| {
                    // origin + t d = p + u (q - p), t > 0, 0 <= u <= 1.
                    let e = sub(q, p);
                    let den = cross(d, e);
                    let w = sub(p, origin);
                    let (t, u) = (cross(w, e) / den, cross(w, d) / den);
                    (den.abs() > 1e-12 && t > 0.0 && (0.0..=1.0).contains(&u)).then_some((t, s))
                })
                .min_by(|x, y| x.0.total_cmp(&y.0));
            if let Some((t, s)) = nearest {
                let r = t + noise * (2.0 * rng.unit() - 1.0);
                out.0.push([origin[0] + r * d[0], origin[1] + r * d[1]]);
                out.1.push(b);
                out.2.push(s);
            }
        }
        out
    }

    fn rectangle(x0: f64, y0: f64, x1: f64, y1: f64) -> [[[f64; 2]; 2]; 4] {
        [
            [[x0, y0], [x1, y0]],
            [[x1, y0], [x1, y1]],
            [[x1, y1], [x0, y1]],
            [[x0, y1], [x0, y0]],
        ]
    }

    #[test]
    fn a_desk_against_a_wall_is_cut_from_it_at_the_inside_corner() {
        // A wall at y = 3 and a 1 m x 0.7 m desk 5 cm in front of it, seen from (-0.5,
        // 1.5): its front and left side, the side's last return within 0.15 m of the wall.
        let mut world = vec![[[-3.0, 3.0], [3.0, 3.0]]];
        world.extend(rectangle(0.5, 2.25, 1.5, 2.95));
        let origin = [-0.5, 1.5];
        let (pts, beams, hit) = scan(&world, origin, 720, 0.0);
        let joined = euclidean_clusters(&pts, 0.15, SizeLimits::default()).unwrap();
        assert!(joined.iter().all(|&l| l == 0), "one Euclidean cluster");
        let out = split_corners(&pts, &beams, 720, &joined, origin, SPLIT).unwrap();
        let label_of = |on_desk: bool| {
            let mut ls: Vec<i64> = (0..pts.len())
                .filter(|&i| (hit[i] > 0) == on_desk)
                .map(|i| out[i])
                .collect();
            ls.dedup();
            ls
        };
        let (desk, wall) = (label_of(true), label_of(false));
        assert_eq!((desk.len(), wall.len()), (1, 1), "{desk:?} {wall:?}");
        assert_ne!(desk, wall);
        // Labels in the order of first points, as the clusterings give them.
        assert_eq!(out[0], 0);
        assert!(out.iter().all(|&l| l == 0 || l == 1));
        // The same with range noise of 2 cm and a tolerance for it.
        let (pts, beams, hit) = scan(&world, origin, 720, 0.02);
        let split = CornerSplit {
            tolerance: 0.09,
            ..SPLIT
        };
        let joined = vec![0i64; pts.len()];
        let out = split_corners(&pts, &beams, 720, &joined, origin, split).unwrap();
        let wrong = (0..pts.len())
            .filter(|&i| (out[i] == out[0]) != ((hit[i] > 0) == (hit[0] > 0)))
            .count();
        assert!(wrong <= 1, "{wrong} returns on the wrong side of the cut");
    }

    #[test]
    fn inside_corners_between_straight_walls_and_convex_outlines_are_not_cut() {
        // A room's corner, and the end of a corridor (its end wall and a 0.7 m piece of
        // side wall up to a doorway), with 2 cm of range noise: no corner beyond them
        // turns towards the sensor, so they stay one cluster, as does a lone box.
        let corridor = [
            [[-1.0, -1.2], [-1.0, 1.2]],
            [[-1.0, 1.2], [-0.3, 1.2]],
            [[-1.0, -1.2], [3.0, -1.2]],
        ];
        let boxes = rectangle(1.0, 1.0, 2.0, 1.6);
        let split = CornerSplit {
            tolerance: 0.09,
            ..SPLIT
        };
        for (world, noise) in [
            (&corridor[..], 0.0),
            (&corridor[..], 0.02),
            (&corridor[..2], 0.02),
            (&boxes[..], 0.02),
        ] {
            let (pts, beams, _) = scan(world, [0.0, 0.0], 800, noise);
            let one = vec![0i64; pts.len()];
            let out = split_corners(&pts, &beams, 800, &one, [0.0, 0.0], split).unwrap();
            assert_eq!(out, one);
        }
        // Without the wrap, a cluster across the scan's edge is two pieces of outline.
        let (pts, beams, _) = scan(&corridor, [0.0, 0.0], 800, 0.0);
        let one = vec![0i64; pts.len()];
        let split = CornerSplit {
            wrap: false,
            ..SPLIT
        };
        assert_eq!(
            split_corners(&pts, &beams, 800, &one, [0.0, 0.0], split).unwrap(),
            one
        );
    }

    #[test]
    fn rejects_bad_input() {
        let pts = [[1.0, 0.0], [1.0, 0.1]];
        let (beams, labels) = ([0usize, 1], [0i64, 0]);
        let ok = |s: CornerSplit| split_corners(&pts, &beams, 4, &labels, [0.0, 0.0], s);
        assert!(ok(SPLIT).is_ok());
        assert!(ok(CornerSplit {
            tolerance: 0.0,
            ..SPLIT
        })
        .is_err());
        assert!(ok(CornerSplit {
            max_step: f64::NAN,
            ..SPLIT
        })
        .is_err());
        assert!(split_corners(&pts, &[1, 0], 4, &labels, [0.0, 0.0], SPLIT).is_err());
        assert!(split_corners(&pts, &beams, 4, &[0], [0.0, 0.0], SPLIT).is_err());
        assert!(split_corners(&pts, &beams, 4, &labels, [f64::NAN, 0.0], SPLIT).is_err());
        assert!(split_corners(&pts, &beams, 4, &[0, 5], [0.0, 0.0], SPLIT).is_err());
    }
}
