//! Correlative scan-to-submap matching by branch and bound (Olson 2009; Hess et al. 2016).
//!
//! A submap is rasterised into a lookup table: each cell holds `exp(-d^2 / 2 sigma^2)` of the
//! distance `d` from its centre to the centre of the nearest cell holding a submap point, in
//! [0, 1]. The score of a pose is
//! the mean table value under the scan's points transformed by it, so 1 means every point
//! sits on a submap point.
//!
//! The search is exhaustive over a window in `(x, y, theta)` but prunes it: table `h` holds in
//! each cell the maximum of the base table over the `2^h x 2^h` block starting there, so a
//! candidate standing for a block of translations has a score no smaller than any pose in its
//! block. Candidates are expanded best first and a branch whose bound cannot beat the best
//! complete match is dropped; the result equals the brute-force maximum over the
//! discretised window.

use crate::{invalid, Result};

/// A submap prepared for matching: the lookup table and its max-pooled pyramid.
#[derive(Debug, Clone)]
pub struct Submap {
    resolution: f64,
    /// Cell index (world) of stored cell (0, 0); includes the padding.
    lower: [i64; 2],
    width: usize,
    height: usize,
    /// `levels[h]`: row-major max over the `2^h` block starting at each cell.
    levels: Vec<Vec<f32>>,
}

impl Submap {
    /// Rasterises `points` (world frame, m) at `resolution` cells/m with a Gaussian of
    /// `sigma` m, and precomputes `depth + 1` pyramid levels (`depth <= 12`).
    pub fn new(points: &[[f64; 2]], resolution: f64, sigma: f64, depth: usize) -> Result<Self> {
        if !(resolution > 0.0 && resolution.is_finite()) {
            return Err(invalid!("resolution must be > 0 cells/m, got {resolution}"));
        }
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(invalid!("sigma must be > 0 m, got {sigma}"));
        }
        if depth > 12 {
            return Err(invalid!("depth must be <= 12, got {depth}"));
        }
        if points.is_empty() {
            return Err(invalid!("the submap needs at least one point"));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid!("points[{i}] is not finite"));
        }
        let reach = (3.0 * sigma * resolution).ceil() as i64;
        // Below the data a block of the pyramid may start up to 2^depth cells early and still
        // cover points, so that side is padded; above it reads outside the table are zero,
        // which is also the pooled value there.
        let pad = (1i64 << depth) + reach;
        let cells: Vec<[f64; 2]> = points
            .iter()
            .map(|p| [p[0] * resolution, p[1] * resolution])
            .collect();
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for c in &cells {
            for k in 0..2 {
                lo[k] = lo[k].min(c[k].floor() as i64);
                hi[k] = hi[k].max(c[k].floor() as i64);
            }
        }
        if (hi[0] - lo[0]).max(hi[1] - lo[1]) > 20_000 {
            return Err(invalid!("the submap spans more than 20000 cells per axis"));
        }
        let lower = [lo[0] - pad, lo[1] - pad];
        let width = (hi[0] - lo[0] + 1 + pad + reach) as usize;
        let height = (hi[1] - lo[1] + 1 + pad + reach) as usize;
        // Each occupied cell spreads a precomputed kernel of cell-centre distances (points
        // sharing a cell are one: no exp per point and cell).
        let mut occupied = vec![false; width * height];
        for c in &cells {
            let (ci, cj) = (
                c[0].floor() as i64 - lower[0],
                c[1].floor() as i64 - lower[1],
            );
            occupied[cj as usize * width + ci as usize] = true;
        }
        let s2 = 2.0 * (sigma * resolution).powi(2);
        let side = (2 * reach + 1) as usize;
        let kernel: Vec<f32> = (0..side * side)
            .map(|k| {
                let (dx, dy) = (
                    (k % side) as f64 - reach as f64,
                    (k / side) as f64 - reach as f64,
                );
                (-(dx * dx + dy * dy) / s2).exp() as f32
            })
            .collect();
        let mut base = vec![0.0f32; width * height];
        let r = reach as usize;
        for idx in (0..occupied.len()).filter(|&i| occupied[i]) {
            let (ci, cj) = (idx % width, idx / width);
            for (k, &v) in kernel.iter().enumerate() {
                let cell = &mut base[(cj + k / side - r) * width + ci + k % side - r];
                if v > *cell {
                    *cell = v;
                }
            }
        }
        let mut levels = vec![base];
        for h in 1..=depth {
            let prev = &levels[h - 1];
            let s = 1usize << (h - 1);
            let mut next = prev.clone();
            for j in 0..height {
                for i in 0..width {
                    let mut m = prev[j * width + i];
                    if i + s < width {
                        m = m.max(prev[j * width + i + s]);
                    }
                    if j + s < height {
                        m = m.max(prev[(j + s) * width + i]);
                        if i + s < width {
                            m = m.max(prev[(j + s) * width + i + s]);
                        }
                    }
                    next[j * width + i] = m;
                }
            }
            levels.push(next);
        }
        Ok(Submap {
            resolution,
            lower,
            width,
            height,
            levels,
        })
    }

    /// Pyramid depth (levels - 1).
    pub fn depth(&self) -> usize {
        self.levels.len() - 1
    }

    /// The base lookup table, row-major `(height, width)`, row 0 at the lowest y, and the
    /// world coordinates (m) of its lower-left corner.
    pub fn table(&self) -> (&[f32], usize, usize, [f64; 2]) {
        let o = [
            self.lower[0] as f64 / self.resolution,
            self.lower[1] as f64 / self.resolution,
        ];
        (&self.levels[0], self.width, self.height, o)
    }

    fn score(&self, level: usize, rot: &Rotated, off: [i64; 2]) -> f64 {
        let t = &self.levels[level];
        let (w, h) = (self.width as i64, self.height as i64);
        let inside = rot.lo[0] + off[0] >= 0
            && rot.lo[1] + off[1] >= 0
            && rot.hi[0] + off[0] < w
            && rot.hi[1] + off[1] < h;
        if inside {
            // Every point lands in the table: flat indices, no per-point bounds logic.
            let shift = off[1] * w + off[0];
            let mut sum = 0.0f64;
            for &f in &rot.flat {
                sum += t[(f + shift) as usize] as f64;
            }
            return sum / rot.cells.len() as f64;
        }
        self.score_clipped(t, &rot.cells, off)
    }

    fn score_clipped(&self, t: &[f32], cells: &[[i64; 2]], off: [i64; 2]) -> f64 {
        let mut sum = 0.0f64;
        for c in cells {
            let (i, j) = (c[0] + off[0], c[1] + off[1]);
            if i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height {
                sum += t[j as usize * self.width + i as usize] as f64;
            }
        }
        sum / cells.len() as f64
    }
}

/// The scan's points under one rotation, as table cells at zero offset.
#[derive(Debug, Clone)]
struct Rotated {
    cells: Vec<[i64; 2]>,
    /// `j * width + i` of each cell.
    flat: Vec<i64>,
    lo: [i64; 2],
    hi: [i64; 2],
}

impl Rotated {
    fn new(cells: Vec<[i64; 2]>, width: usize) -> Self {
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for c in &cells {
            for k in 0..2 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        let flat = cells.iter().map(|c| c[1] * width as i64 + c[0]).collect();
        Rotated {
            cells,
            flat,
            lo,
            hi,
        }
    }
}

/// The search window and pruning threshold of [`match_scan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Half-width of the translation window (m).
    pub linear: f64,
    /// Half-width of the rotation window (rad).
    pub angular: f64,
    /// Rotation step (rad); 0 derives it so that the farthest point moves one cell.
    pub angular_step: f64,
    /// Only matches scoring above this (mean table value, [0, 1]) are reported.
    pub min_score: f64,
}

/// A match: the scan's pose in the world frame and its score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// `(x, y, theta)` (m, m, rad).
    pub pose: [f64; 3],
    /// Mean lookup value under the scan's points, in [0, 1].
    pub score: f64,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    rotation: usize,
    off: [i64; 2],
    score: f64,
}

/// Finds the best pose of `points` (robot frame, m) in `submap` within `window` around
/// `initial` (world frame). Returns `None` when nothing scores above `window.min_score`.
pub fn match_scan(
    submap: &Submap,
    points: &[[f64; 2]],
    initial: [f64; 3],
    window: &Window,
) -> Result<Option<Match>> {
    if initial.iter().any(|v| !v.is_finite()) {
        return Err(invalid!("initial must be finite, got {initial:?}"));
    }
    if !(window.linear >= 0.0 && window.linear.is_finite()) {
        return Err(invalid!(
            "linear window must be >= 0 m, got {}",
            window.linear
        ));
    }
    if !(window.angular >= 0.0 && window.angular <= std::f64::consts::PI) {
        return Err(invalid!(
            "angular window must be in [0, pi], got {}",
            window.angular
        ));
    }
    if !(window.angular_step >= 0.0 && window.angular_step.is_finite()) {
        return Err(invalid!(
            "angular step must be >= 0, got {}",
            window.angular_step
        ));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("points[{i}] is not finite"));
    }
    if points.is_empty() {
        return Ok(None);
    }
    let res = submap.resolution;
    let reach = points
        .iter()
        .map(|p| p[0].hypot(p[1]))
        .fold(0.0, f64::max)
        .max(1.0 / res);
    let step = if window.angular_step > 0.0 {
        window.angular_step
    } else {
        // The rotation that moves a point at `reach` by one cell (law of cosines).
        (1.0 - 0.5 / (reach * res).powi(2))
            .clamp(-1.0, 1.0)
            .acos()
            .max(1e-4)
    };
    let n_rot = (window.angular / step).ceil() as i64;
    let win = (window.linear * res).ceil() as i64;
    if (2 * n_rot + 1) * (2 * win + 1) > 2_000_000_000 {
        return Err(invalid!(
            "the search window is too large for this resolution"
        ));
    }
    // Discretised points of every rotation, as stored-grid cell indices at zero offset.
    let thetas: Vec<f64> = (-n_rot..=n_rot)
        .map(|k| initial[2] + k as f64 * step)
        .collect();
    let rotated: Vec<Rotated> = thetas
        .iter()
        .map(|&th| {
            let (c, s) = (th.cos(), th.sin());
            let cells = points
                .iter()
                .map(|p| {
                    let x = (initial[0] + c * p[0] - s * p[1]) * res;
                    let y = (initial[1] + s * p[0] + c * p[1]) * res;
                    [
                        floor_i64(x) - submap.lower[0],
                        floor_i64(y) - submap.lower[1],
                    ]
                })
                .collect();
            Rotated::new(cells, submap.width)
        })
        .collect();
    // The coarsest level whose block still fits the window.
    let mut top = submap.depth();
    while top > 0 && (1i64 << top) > 2 * win + 1 {
        top -= 1;
    }
    let block = 1i64 << top;
    let mut roots = Vec::new();
    for (r, cells) in rotated.iter().enumerate() {
        let mut ix = -win;
        while ix <= win {
            let mut iy = -win;
            while iy <= win {
                let off = [ix, iy];
                let score = submap.score(top, cells, off);
                roots.push(Candidate {
                    rotation: r,
                    off,
                    score,
                });
                iy += block;
            }
            ix += block;
        }
    }
    sort_desc(&mut roots);
    let best = branch(submap, &rotated, &roots, top, win, window.min_score);
    Ok(best.map(|c| Match {
        pose: [
            initial[0] + c.off[0] as f64 / res,
            initial[1] + c.off[1] as f64 / res,
            wrap(thetas[c.rotation]),
        ],
        score: c.score,
    }))
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn sort_desc(c: &mut [Candidate]) {
    c.sort_unstable_by(|a, b| b.score.total_cmp(&a.score));
}

/// Depth-first branch and bound over `candidates` (sorted, best first) at `level`.
fn branch(
    submap: &Submap,
    rotated: &[Rotated],
    candidates: &[Candidate],
    level: usize,
    win: i64,
    min_score: f64,
) -> Option<Candidate> {
    let mut best: Option<Candidate> = None;
    let mut bar = min_score;
    for c in candidates {
        if c.score <= bar {
            break;
        }
        if level == 0 {
            // Sorted: the first one above the bar is the best of this list.
            return Some(*c);
        }
        let half = 1i64 << (level - 1);
        // At most four children: on the stack (this runs for every expanded node).
        let mut children = [*c; 4];
        let mut n = 0;
        for dx in [0, half] {
            for dy in [0, half] {
                let off = [c.off[0] + dx, c.off[1] + dy];
                if off[0] > win || off[1] > win {
                    continue;
                }
                let score = submap.score(level - 1, &rotated[c.rotation], off);
                children[n] = Candidate {
                    rotation: c.rotation,
                    off,
                    score,
                };
                n += 1;
            }
        }
        let children = &mut children[..n];
        sort_desc(children);
        if let Some(found) = branch(submap, rotated, children, level - 1, win, bar) {
            bar = found.score;
            best = Some(found);
        }
    }
    best
}

/// `x.floor() as i64` (the same value, saturating alike, NaN to 0) without the libm call
/// that `floor` is without SSE4.1.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(((t as f64) > x) as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> Vec<[f64; 2]> {
        let mut pts = Vec::new();
        for i in 0..400 {
            let t = i as f64 / 400.0;
            pts.push([-5.0 + 10.0 * t, -4.0]);
            pts.push([-5.0 + 10.0 * t, 4.0]);
            pts.push([-5.0, -4.0 + 8.0 * t]);
            pts.push([5.0, -4.0 + 8.0 * t]);
            pts.push([1.0 + t, 1.0]);
            pts.push([-2.0, -2.0 + 1.5 * t]);
        }
        pts
    }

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
    fn finds_true_pose_and_equals_brute_force() {
        let map = room();
        let sub = Submap::new(&map, 10.0, 0.1, 6).unwrap();
        let truth = [0.8, -0.5, 0.1];
        let scan: Vec<[f64; 2]> = to_robot(truth, &map).into_iter().step_by(7).collect();
        let w = Window {
            linear: 1.5,
            angular: 0.2,
            angular_step: 0.02,
            min_score: 0.0,
        };
        let m = match_scan(&sub, &scan, [0.0, 0.0, 0.0], &w)
            .unwrap()
            .unwrap();
        assert!((m.pose[0] - truth[0]).abs() < 0.1 + 1e-9);
        assert!((m.pose[1] - truth[1]).abs() < 0.1 + 1e-9);
        assert!((m.pose[2] - truth[2]).abs() < 0.02 + 1e-9);
        // Brute force over the same discretisation.
        let res = 10.0;
        let mut best = 0.0f64;
        for k in -10..=10 {
            let th = k as f64 * 0.02;
            let (c, s) = (th.cos(), th.sin());
            let cells: Vec<[i64; 2]> = scan
                .iter()
                .map(|p| {
                    [
                        ((c * p[0] - s * p[1]) * res).floor() as i64 - sub.lower[0],
                        ((s * p[0] + c * p[1]) * res).floor() as i64 - sub.lower[1],
                    ]
                })
                .collect();
            for ix in -15..=15 {
                for iy in -15..=15 {
                    best = best.max(sub.score_clipped(&sub.levels[0], &cells, [ix, iy]));
                }
            }
        }
        assert!((m.score - best).abs() < 1e-12, "{} vs {best}", m.score);
    }

    #[test]
    fn threshold_prunes_everything() {
        let sub = Submap::new(&room(), 10.0, 0.1, 6).unwrap();
        let far: Vec<[f64; 2]> = (0..50).map(|i| [100.0 + i as f64, 100.0]).collect();
        let w = Window {
            linear: 1.0,
            angular: 0.1,
            angular_step: 0.0,
            min_score: 0.3,
        };
        assert!(match_scan(&sub, &far, [0.0; 3], &w).unwrap().is_none());
        assert!(Submap::new(&[], 10.0, 0.1, 3).is_err());
        assert!(match_scan(&sub, &[[f64::NAN, 0.0]], [0.0; 3], &w).is_err());
    }
}
