//! SLAM's per-scan front end, in one call: the scan registered against the local map from
//! competing motion guesses, the points of moving objects dropped and the scan registered
//! again without them, and the keyframe decision (steps 4-7 of `lidar2d.Slam.add_scan`,
//! whose docs say why each step is there). One call per scan instead of a dozen keeps
//! Python's per-scan bookkeeping off the hot path and the GIL released for the whole step.
//!
//! Poses are combined here the way `lidar2d.se2` combines them (a composition's angle
//! through `atan2(sin, cos)`, an inverse's angle negated without wrapping), so that every
//! threshold sees the values the Python steps saw before they moved here.

use crate::icp::{self, Alignment, Target};
use crate::localmap::LocalMap;
use crate::se2::transform;
use crate::{invalid, Result};

/// The note of a match kept at the prediction along the direction it could not pin.
pub const DEGENERATE: &str =
    "degenerate geometry (kept the prediction along the unconstrained direction)";

/// Points of moving objects (`lidar2d.slam.config.MovingPointsConfig`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingConfig {
    /// A point this far (m) in front of a keyframe's returns lies in free space.
    pub margin: f64,
    /// More than this fraction of a scan in free space is a wrong pose: nothing is dropped.
    pub max_fraction: f64,
}

/// The settings of [`register`] (`lidar2d.slam.config.ScanMatchingConfig` with the
/// keyframe and moving-point settings the step needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// The fine ICP.
    pub icp: icp::Config,
    /// The coarse pass before it on fast turns and competing guesses.
    pub coarse_icp: icp::Config,
    /// The last pass, from the registered pose, with a tighter kernel: the fine ICP's wide
    /// kernel gives the basin, this one the precision. `None`: the match stands.
    pub polish: Option<icp::Config>,
    /// A predicted turn (rad) above which the coarse pass runs.
    pub coarse_turn: f64,
    /// `(m, rad)`: a match farther from its guess is distrusted; guesses farther apart
    /// compete.
    pub max_correction: (f64, f64),
    /// A match needs this fraction of the scan within the gate (and `min_points`).
    pub min_inlier_fraction: f64,
    /// A match with this fraction of inliers ends the search at its guess.
    pub clean_inlier_fraction: f64,
    /// A later guess leads only with this many times the inliers of the best so far.
    pub outmatch_ratio: f64,
    /// A translational covariance this elongated pins one direction only.
    pub degeneracy_ratio: f64,
    /// Fewer points cannot be matched (nor mapped).
    pub min_points: usize,
    /// Moving points are dropped when set.
    pub moving: Option<MovingConfig>,
    /// The last keyframes that form the local map.
    pub local_map_keyframes: usize,
    /// `(m, rad)`: a scan this far or this turned from the last keyframe is a keyframe.
    pub movement_threshold: (f64, f64),
}

/// What [`register`] found for one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// The world-frame robot pose.
    pub pose: [f64; 3],
    /// Why the pose is the prediction, wholly or along one direction; `None` when matched.
    pub fallback: Option<String>,
    /// `pose` in the frame of the last keyframe.
    pub relative: [f64; 3],
    /// The scan becomes a keyframe.
    pub keyframe: bool,
    /// For a keyframe, per point: still at `pose` (no keyframe of the local map saw
    /// through it); empty otherwise.
    pub still: Vec<bool>,
}

/// The motion predictions of the scan after the one at `last`, the most trusted first: the
/// odometry increment `(before, now)` applied to `last`, constant velocity from `prev`, and
/// standing still at `last`.
pub fn predict(
    last: [f64; 3],
    prev: Option<[f64; 3]>,
    odometry: Option<([f64; 3], [f64; 3])>,
) -> Vec<[f64; 3]> {
    let mut guesses = Vec::with_capacity(3);
    if let Some((before, now)) = odometry {
        guesses.push(compose(last, compose(inverse(before), now)));
    }
    if let Some(prev) = prev {
        guesses.push(compose(last, compose(inverse(prev), last)));
    }
    guesses.push(last);
    guesses
}

/// A scan's valid returns (finite, within `min_range..=max_range`) in the robot frame at
/// the scan's time, and their beam indices. `cos` and `sin` are those of the beam angles
/// (sensor frame), `mount` the sensor's pose in the robot frame. With the robot-frame
/// `velocity` `(vx, vy, w)` (m/s, rad/s) and the beams' times relative to the scan's,
/// beam `i` is moved from the pose `(v tau_i, w tau_i)` it was measured from (constant
/// velocity over the few ms of a sweep).
#[allow(clippy::too_many_arguments)]
pub fn robot_points(
    ranges: &[f64],
    cos: &[f64],
    sin: &[f64],
    min_range: f64,
    max_range: f64,
    mount: [f64; 3],
    velocity: Option<([f64; 3], &[f64])>,
) -> Result<(Vec<[f64; 2]>, Vec<usize>)> {
    let n = ranges.len();
    if cos.len() != n || sin.len() != n || velocity.is_some_and(|(_, t)| t.len() != n) {
        return Err(invalid!(
            "ranges, cosines, sines and beam times must have one value per beam"
        ));
    }
    let beams: Vec<usize> = (0..n)
        .filter(|&i| ranges[i].is_finite() && ranges[i] >= min_range && ranges[i] <= max_range)
        .collect();
    let sensor: Vec<[f64; 2]> = beams
        .iter()
        .map(|&i| [ranges[i] * cos[i], ranges[i] * sin[i]])
        .collect();
    let mut points = transform(mount, &sensor);
    if let Some(([vx, vy, w], times)) = velocity {
        for (p, &i) in points.iter_mut().zip(&beams) {
            let tau = times[i];
            let (c, s) = ((w * tau).cos(), (w * tau).sin());
            *p = [
                c * p[0] - s * p[1] + vx * tau,
                s * p[0] + c * p[1] + vy * tau,
            ];
        }
    }
    Ok((points, beams))
}

/// Registers the robot-frame `points` of a scan against the local map of `map`'s last
/// keyframes; `guesses` are its motion predictions, the most trusted first (at least one),
/// `last` the previous scan's pose. `map` holds at least one keyframe.
pub fn register(
    map: &mut LocalMap,
    cfg: &Config,
    points: &[[f64; 2]],
    guesses: &[[f64; 3]],
    last: [f64; 3],
) -> Result<Registration> {
    let (Some(&predicted), Some(keyframe_pose)) = (guesses.first(), map.last_pose()) else {
        return Err(invalid!("register needs a guess and a keyframe"));
    };
    if let Some(g) = guesses.iter().find(|g| g.iter().any(|v| !v.is_finite())) {
        return Err(invalid!("guesses must be finite, got {g:?}"));
    }
    let end = map.len();
    let first = end.saturating_sub(cfg.local_map_keyframes);
    let target = map.target(first, end)?;
    // 4. Register with every point.
    let (mut pose, mut fallback) = if points.len() < cfg.min_points {
        let n = points.len();
        (
            predicted,
            Some(format!(
                "only {n} valid returns; kept the motion prediction"
            )),
        )
    } else if target.len() >= cfg.min_points {
        from_guesses(&target, cfg, points, guesses, last)?
    } else {
        let why = "empty local map; kept the motion prediction";
        (predicted, Some(why.to_string()))
    };
    // 5. Moving points at that pose; when there are any, the still ones again from there.
    let still = still_points(map, cfg, points, pose)?;
    let registered = pose;
    let kept: Vec<[f64; 2]> = points
        .iter()
        .zip(&still)
        .filter_map(|(p, &s)| s.then_some(*p))
        .collect();
    if kept.len() < points.len() && !target.is_empty() && kept.len() >= cfg.min_points {
        let a = icp::align(&kept, &target, pose, &cfg.icp)?;
        if distrust(&a, pose, kept.len(), cfg).is_none() {
            (pose, fallback) = constrain(&a, pose, cfg.degeneracy_ratio);
        }
    }
    // 5b. Polish a full match with the tight kernel (kept unless it loses the match or
    //     finds the geometry degenerate).
    if let (None, Some(polish)) = (&fallback, &cfg.polish) {
        let src: &[[f64; 2]] = if kept.len() >= cfg.min_points {
            &kept
        } else {
            points
        };
        if let Some(p) = polished(&target, cfg, polish, src, pose)? {
            pose = p;
        }
    }
    // 6. Keyframe: moved or turned enough since the last one, with enough still points.
    let rel = compose(inverse(keyframe_pose), pose);
    let (shift, turn) = cfg.movement_threshold;
    let moved = rel[0].hypot(rel[1]) >= shift || rel[2].abs() >= turn;
    let keyframe = moved && kept.len() >= cfg.min_points;
    let still = match (keyframe, pose == registered) {
        (false, _) => Vec::new(),
        (true, true) => still,
        (true, false) => still_points(map, cfg, points, pose)?,
    };
    Ok(Registration {
        pose,
        fallback,
        relative: rel,
        keyframe,
        still,
    })
}

/// The pose from ICP started at the first guess that gives a trusted match, or the first
/// guess with the reason no match was trusted. When the guesses disagree (odometry that
/// stalled or jumped), a clean-looking match from the first one may still be a wrong
/// local minimum: they all compete then.
fn from_guesses(
    target: &Target,
    cfg: &Config,
    points: &[[f64; 2]],
    guesses: &[[f64; 3]],
    last: [f64; 3],
) -> Result<([f64; 3], Option<String>)> {
    let n = points.len();
    let compete = guesses.len() > 2
        && beyond(
            compose(inverse(guesses[0]), guesses[guesses.len() - 2]),
            cfg,
        );
    let mut reason = String::new();
    let mut best: Option<(usize, [f64; 3], Option<String>)> = None;
    for &guess in guesses {
        // A fast turn moves far points beyond the gate: a coarse pass brings them in first.
        let coarse = compete || compose(inverse(last), guess)[2].abs() > cfg.coarse_turn;
        let a = fine_match(target, cfg, points, guess, coarse)?;
        if let Some(why) = distrust(&a, guess, n, cfg) {
            reason = why;
            continue;
        }
        let (pose, note) = constrain(&a, guess, cfg.degeneracy_ratio);
        // A clean match ends the search; a mediocre one competes with the other guesses.
        if a.inliers as f64 >= cfg.clean_inlier_fraction * n as f64 && !compete {
            return Ok((pose, note));
        }
        // An earlier (more trusted) guess keeps the lead unless clearly out-matched.
        if best
            .as_ref()
            .is_none_or(|b| a.inliers as f64 > cfg.outmatch_ratio * b.0 as f64)
        {
            best = Some((a.inliers, pose, note));
        }
    }
    Ok(match best {
        Some((_, pose, note)) => (pose, note),
        None => (
            guesses[0],
            Some(format!("{reason}; kept the motion prediction")),
        ),
    })
}

/// The fine ICP from `guess`, after a coarse pass with a wide gate when asked (its result
/// is the start only when it matched enough points).
fn fine_match(
    target: &Target,
    cfg: &Config,
    points: &[[f64; 2]],
    guess: [f64; 3],
    coarse: bool,
) -> Result<Alignment> {
    let mut start = guess;
    if coarse {
        let c = icp::align(points, target, guess, &cfg.coarse_icp)?;
        if c.inliers >= (cfg.min_inlier_fraction * points.len() as f64) as usize && finite(c.pose) {
            start = c.pose;
        }
    }
    icp::align(points, target, start, &cfg.icp)
}

/// The pose of `src` polished from the registered `pose` with the `polish` ICP; `None`
/// when that match is distrusted or degenerate (the registered pose stands then).
fn polished(
    target: &Target,
    cfg: &Config,
    polish: &icp::Config,
    src: &[[f64; 2]],
    pose: [f64; 3],
) -> Result<Option<[f64; 3]>> {
    if target.len() < cfg.min_points || src.len() < cfg.min_points {
        return Ok(None);
    }
    let a = icp::align(src, target, pose, polish)?;
    if distrust(&a, pose, src.len(), cfg).is_some() {
        return Ok(None);
    }
    Ok(match constrain(&a, pose, cfg.degeneracy_ratio) {
        (p, None) => Some(p),
        (_, Some(_)) => None,
    })
}

/// Why the match `a` of `n` points from `guess` is not trusted: too few inliers, or too
/// far from the guess; `None` when it is.
fn distrust(a: &Alignment, guess: [f64; 3], n: usize, cfg: &Config) -> Option<String> {
    let needed = cfg
        .min_points
        .max((cfg.min_inlier_fraction * n as f64) as usize);
    if a.inliers < needed || !finite(a.pose) {
        return Some(format!("{} of {n} points matched", a.inliers));
    }
    let jump = compose(inverse(guess), a.pose);
    beyond(jump, cfg).then(|| {
        let (shift, turn) = (jump[0].hypot(jump[1]), jump[2].abs().to_degrees());
        format!("ICP moved {shift:.2} m / {turn:.1} deg from the prediction")
    })
}

/// `step` moves or turns more than `max_correction`.
fn beyond(step: [f64; 3], cfg: &Config) -> bool {
    let (top_shift, top_turn) = cfg.max_correction;
    step[0].hypot(step[1]) > top_shift || step[2].abs() > top_turn
}

/// The match's pose, except along a direction the scan does not constrain (a corridor, one
/// wall), where the guess is kept; with a note when so.
fn constrain(a: &Alignment, guess: [f64; 3], ratio: f64) -> ([f64; 3], Option<String>) {
    let (small, big, [wx, wy]) = translation_axes(&a.covariance);
    // Python's max(small, 1e-12): a NaN `small` stays NaN (and nothing is constrained).
    let floor = if 1e-12 > small { 1e-12 } else { small };
    let elongated = big.partial_cmp(&(ratio * floor)) == Some(std::cmp::Ordering::Greater);
    if !elongated {
        return (a.pose, None);
    }
    let mut pose = a.pose;
    let along = wx * (pose[0] - guess[0]) + wy * (pose[1] - guess[1]);
    pose[0] -= wx * along;
    pose[1] -= wy * along;
    (pose, Some(DEGENERATE.to_string()))
}

/// The eigenvalues `(small, big)` (m^2) of the translational block of a row-major 3x3
/// covariance and the unit eigenvector of the big one (`lidar2d.Alignment.translation_axes`).
fn translation_axes(cov: &[f64; 9]) -> (f64, f64, [f64; 2]) {
    let (a, b, c) = (cov[0], cov[1], cov[4]);
    let half = 0.5 * (a - c);
    let root = half.hypot(b);
    let big = 0.5 * (a + c) + root;
    // The small one from the determinant: no cancellation when the two differ a lot.
    let small = if big > 0.0 {
        (a * c - b * b) / big
    } else {
        0.5 * (a + c) - root
    };
    let vec = if b == 0.0 {
        if a >= c {
            [1.0, 0.0]
        } else {
            [0.0, 1.0]
        }
    } else {
        // Of the two equivalent forms, the one whose components do not cancel.
        let (x, y) = if a >= c { (big - c, b) } else { (b, big - a) };
        let n = x.hypot(y);
        [x / n, y / n]
    };
    (small, big, vec)
}

/// Per point of the scan at world `pose`: no keyframe of the local map saw through it. All
/// of them when moving points are kept, without points, or when more than `max_fraction`
/// would go (a wrong pose, not a crowd).
fn still_points(
    map: &LocalMap,
    cfg: &Config,
    points: &[[f64; 2]],
    pose: [f64; 3],
) -> Result<Vec<bool>> {
    let (k, n) = (map.len(), points.len());
    let Some(moving) = cfg.moving.filter(|_| k > 0 && n > 0) else {
        return Ok(vec![true; n]);
    };
    let first = k.saturating_sub(cfg.local_map_keyframes);
    let seen = map.seen_through(first, k, &transform(pose, points), moving.margin)?;
    let gone = seen.iter().filter(|&&s| s).count();
    if gone as f64 > moving.max_fraction * n as f64 {
        return Ok(vec![true; n]);
    }
    Ok(seen.into_iter().map(|s| !s).collect())
}

fn finite(p: [f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// `a ⊕ b` as `lidar2d.se2.compose`.
fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (c, s) = (a[2].cos(), a[2].sin());
    let t = a[2] + b[2];
    [
        a[0] + c * b[0] - s * b[1],
        a[1] + s * b[0] + c * b[1],
        t.sin().atan2(t.cos()),
    ]
}

/// `a^-1` as `lidar2d.se2.inverse`.
fn inverse(a: [f64; 3]) -> [f64; 3] {
    let (c, s) = (a[2].cos(), a[2].sin());
    [-(c * a[0] + s * a[1]), s * a[0] - c * a[1], -a[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se2::to_frame;
    use crate::visibility::RangeView;
    use std::f64::consts::{PI, TAU};

    /// The returns of a 4 m x 3 m room (walls at x = +-2, y = +-1.5, plus a walker where
    /// given) seen by 720 beams from `pose`: angles, ranges and the robot-frame points.
    fn room(pose: [f64; 3], walker: Option<[f64; 2]>) -> (Vec<f64>, Vec<f64>, Vec<[f64; 2]>) {
        let angles: Vec<f64> = (0..720).map(|i| -PI + i as f64 * TAU / 720.0).collect();
        let mut ranges = Vec::new();
        for &a in &angles {
            let (dx, dy) = ((pose[2] + a).cos(), (pose[2] + a).sin());
            let mut r = f64::INFINITY;
            for (d, lim, o) in [(dx, 2.0, pose[0]), (dy, 1.5, pose[1])] {
                if d != 0.0 {
                    r = r.min(((lim * d.signum()) - o) / d);
                }
            }
            if let Some(w) = walker {
                // A 0.3 m wide walker: the beam's closest approach to its centre.
                let (wx, wy) = (w[0] - pose[0], w[1] - pose[1]);
                let along = wx * dx + wy * dy;
                if along > 0.0 && (wx * dy - wy * dx).abs() < 0.15 {
                    r = r.min(along);
                }
            }
            ranges.push(r);
        }
        let pts = angles
            .iter()
            .zip(&ranges)
            .map(|(a, r)| [r * a.cos(), r * a.sin()])
            .collect();
        (angles, ranges, pts)
    }

    fn config(moving: bool) -> Config {
        let icp = icp::Config {
            kernel_width: 0.2,
            max_correspondence_distance: 0.3,
            max_iterations: 20,
            tolerance: 1e-5,
            ..icp::Config::default()
        };
        Config {
            icp,
            polish: None,
            coarse_icp: icp::Config {
                kernel_width: 0.5,
                max_correspondence_distance: 0.9,
                max_iterations: 10,
                tolerance: 1e-4,
                ..icp
            },
            coarse_turn: 5f64.to_radians(),
            max_correction: (0.3, 15f64.to_radians()),
            min_inlier_fraction: 0.5,
            clean_inlier_fraction: 0.9,
            outmatch_ratio: 1.05,
            degeneracy_ratio: 100.0,
            min_points: 20,
            moving: moving.then_some(MovingConfig {
                margin: 0.3,
                max_fraction: 0.5,
            }),
            local_map_keyframes: 10,
            movement_threshold: (0.2, 10f64.to_radians()),
        }
    }

    fn map_at(pose: [f64; 3]) -> LocalMap {
        let (angles, ranges, pts) = room(pose, None);
        let mut map = LocalMap::new(0.05).unwrap();
        map.push(pts, pose).unwrap();
        map.set_view(0, RangeView::new(&angles, &ranges, 2).unwrap(), [0.0; 3])
            .unwrap();
        map
    }

    #[test]
    fn registers_from_a_wrong_guess_and_decides_the_keyframe() {
        let mut map = map_at([0.0; 3]);
        let truth = [0.25, 0.1, 0.05];
        let (_, _, pts) = room(truth, None);
        let guess = [0.2, 0.14, 0.03];
        let r = register(&mut map, &config(true), &pts, &[guess], [0.0; 3]).unwrap();
        assert!(r.fallback.is_none(), "{:?}", r.fallback);
        for (got, want) in r.pose.iter().zip(truth) {
            assert!((got - want).abs() < 1e-3, "{:?}", r.pose);
        }
        // 0.27 m from the keyframe: a keyframe, every point still.
        assert!(r.keyframe && r.still.len() == pts.len() && r.still.iter().all(|&s| s));
        // A small step is no keyframe.
        let (_, _, near) = room([0.05, 0.0, 0.0], None);
        let r = register(
            &mut map,
            &config(true),
            &near,
            &[[0.05, 0.0, 0.0]],
            [0.0; 3],
        )
        .unwrap();
        assert!(!r.keyframe && r.still.is_empty());
    }

    #[test]
    fn the_tight_polish_lets_clutter_near_a_wall_pull_less() {
        // A board 13 cm in front of the wall x = 2 in the new scan only: within the gate
        // and the wide kernel, so it pulls the match towards the board.
        let mut map = map_at([0.0; 3]);
        let truth = [0.25, 0.1, 0.05];
        let (_, _, mut pts) = room(truth, None);
        let board: Vec<[f64; 2]> = (0..120).map(|i| [1.87, -0.6 + 0.01 * i as f64]).collect();
        pts.extend(to_frame(truth, &board));
        let mut error = |polish: Option<icp::Config>| {
            let cfg = Config {
                polish,
                ..config(false)
            };
            let r = register(&mut map, &cfg, &pts, &[[0.22, 0.12, 0.04]], [0.0; 3]).unwrap();
            assert!(r.fallback.is_none(), "{:?}", r.fallback);
            (r.pose[0] - truth[0]).hypot(r.pose[1] - truth[1])
        };
        let tight = icp::Config {
            kernel_width: 0.05,
            ..config(false).icp
        };
        let (wide, polished) = (error(None), error(Some(tight)));
        assert!(
            wide > 2e-3 && polished < 0.5 * wide,
            "wide {wide}, polished {polished}"
        );
    }

    #[test]
    fn a_walker_in_free_space_is_dropped_and_does_not_pull() {
        let mut map = map_at([0.0; 3]);
        let truth = [0.3, 0.0, 0.0];
        let (_, _, pts) = room(truth, Some([1.2, 0.0]));
        let r = register(
            &mut map,
            &config(true),
            &pts,
            &[[0.28, 0.02, 0.0]],
            [0.0; 3],
        )
        .unwrap();
        assert!(r.keyframe);
        let world = transform(r.pose, &pts);
        let walker: Vec<bool> = world
            .iter()
            .map(|p| (p[0] - 1.2).hypot(p[1]) < 0.3)
            .collect();
        assert!(walker.iter().filter(|&&w| w).count() >= 5);
        for (w, s) in walker.iter().zip(&r.still) {
            assert_eq!(*w, !*s);
        }
        assert!((r.pose[0] - truth[0]).abs() < 2e-3 && r.pose[1].abs() < 2e-3);
        // Kept, the walker's points are all still.
        let r = register(
            &mut map,
            &config(false),
            &pts,
            &[[0.28, 0.02, 0.0]],
            [0.0; 3],
        )
        .unwrap();
        assert!(r.still.iter().all(|&s| s));
    }

    #[test]
    fn falls_back_on_the_prediction_and_says_why() {
        let mut map = map_at([0.0; 3]);
        let guess = [0.1, 0.0, 0.0];
        let few = room(guess, None).2[..10].to_vec();
        let r = register(&mut map, &config(true), &few, &[guess], [0.0; 3]).unwrap();
        assert_eq!(r.pose, guess);
        assert_eq!(
            r.fallback.as_deref(),
            Some("only 10 valid returns; kept the motion prediction")
        );
        // Points of another room entirely: nothing matches.
        let far: Vec<[f64; 2]> = room(guess, None)
            .2
            .iter()
            .map(|p| [p[0] * 3.0, p[1] * 3.0])
            .collect();
        let r = register(&mut map, &config(true), &far, &[guess], [0.0; 3]).unwrap();
        assert_eq!(r.pose, guess);
        assert!(r
            .fallback
            .unwrap()
            .ends_with("points matched; kept the motion prediction"));
        assert!(register(&mut map, &config(true), &few, &[], [0.0; 3]).is_err());
        assert!(register(
            &mut map,
            &config(true),
            &few,
            &[[f64::NAN, 0.0, 0.0]],
            [0.0; 3]
        )
        .is_err());
        let mut empty = LocalMap::new(0.05).unwrap();
        assert!(register(&mut empty, &config(true), &few, &[guess], [0.0; 3]).is_err());
    }

    #[test]
    fn a_corridor_keeps_the_guess_along_it() {
        // Two long walls along x, seen with 3 mm of range noise: nothing pins x.
        let wall = |y: f64| (0..400).map(move |i| [-10.0 + i as f64 * 0.05, y]);
        let world: Vec<[f64; 2]> = wall(1.0).chain(wall(-1.0)).collect();
        let mut map = LocalMap::new(0.05).unwrap();
        map.push(world.clone(), [0.0; 3]).unwrap();
        let truth = [0.0, 0.05, 0.0];
        let noisy: Vec<[f64; 2]> = world
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0], p[1] + 0.003 * (i as f64 * 1.7).sin()])
            .collect();
        let pts = to_frame(truth, &noisy);
        let guess = [0.12, 0.0, 0.0];
        let r = register(&mut map, &config(false), &pts, &[guess], [0.0; 3]).unwrap();
        assert_eq!(r.fallback.as_deref(), Some(DEGENERATE));
        assert!((r.pose[0] - guess[0]).abs() < 1e-9, "{:?}", r.pose);
        assert!((r.pose[1] - truth[1]).abs() < 1e-3, "{:?}", r.pose);
    }
}
