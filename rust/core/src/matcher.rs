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
//!
//! The bounds are summed in integers: every level is also kept as `u16` values rounded up
//! (`ceil(65535 v)`), so a bound is an exact integer sum, never below the true one, and half
//! the memory of `f32`. Only the poses of the base level that pass their bound are scored
//! with the `f32` table itself (summed in `f64` in point order): the reported score.

use crate::grid::MAX_CELL_INDEX;
use crate::se2::{floor_i64, wrap};
use crate::{invalid, Result};

/// A submap prepared for matching: the lookup table and its max-pooled pyramid.
#[derive(Debug, Clone)]
pub struct Submap {
    resolution: f64,
    /// Cell index (world) of stored cell (0, 0); includes the padding.
    lower: [i64; 2],
    width: usize,
    height: usize,
    /// The base table, row-major.
    base: Vec<f32>,
    /// `bounds[h]`: row-major max over the `2^h` block starting at each cell, as
    /// `ceil(QUANTUM * v)`.
    bounds: Vec<Vec<u16>>,
}

/// The integer value of 1 in the bound tables.
const QUANTUM: f64 = 65535.0;
/// Added to every bound (a mean, in [0, 1]) to cover the rounding of the scores it bounds,
/// which are summed in `f64`.
const MARGIN: f64 = 1e-9;
/// Points summed between two checks of whether the rest can still lift a bound over the bar.
const CHUNK: usize = 32;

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
        if let Some(i) = cells
            .iter()
            .position(|c| c[0].abs().max(c[1].abs()) >= MAX_CELL_INDEX)
        {
            return Err(invalid!(
                "points[{i}] is beyond the submap's cell range at {resolution} cells/m"
            ));
        }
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
        // One more zero column and row above the data: with the zero padding below, every
        // border cell of every level is zero, so a read clamped into the table is exact.
        let width = (hi[0] - lo[0] + 2 + pad + reach) as usize;
        let height = (hi[1] - lo[1] + 2 + pad + reach) as usize;
        let base = gaussian_table(&cells, lower, width, height, reach, sigma * resolution);
        // Rounded up, so that every integer bound is at least the scores below it.
        let quantised: Vec<u16> = base.iter().map(|&v| quantise(v)).collect();
        let bounds = max_pyramid(quantised, width, height, depth);
        Ok(Submap {
            resolution,
            lower,
            width,
            height,
            base,
            bounds,
        })
    }

    /// Pyramid depth (levels - 1).
    pub fn depth(&self) -> usize {
        self.bounds.len() - 1
    }

    /// The base lookup table, row-major `(height, width)`, row 0 at the lowest y, and the
    /// world coordinates (m) of its lower-left corner.
    pub fn table(&self) -> (&[f32], usize, usize, [f64; 2]) {
        let o = [
            self.lower[0] as f64 / self.resolution,
            self.lower[1] as f64 / self.resolution,
        ];
        (&self.base, self.width, self.height, o)
    }

    /// True when every point of `rot` at every offset `off + (0..=span, 0..=span)` lands in
    /// the table.
    fn inside(&self, rot: &Rotated, off: [i64; 2], span: i64) -> bool {
        rot.lo[0] + off[0] >= 0
            && rot.lo[1] + off[1] >= 0
            && rot.hi[0] + off[0] + span < self.width as i64
            && rot.hi[1] + off[1] + span < self.height as i64
    }

    /// The score of `rot` at `off`: the mean base-table value under its points, summed in
    /// point order. A point outside the table reads the zero border (clamped), the same zero
    /// as leaving it out.
    fn score(&self, rot: &Rotated, off: [i64; 2]) -> f64 {
        let t = &self.base;
        let mut sum = 0.0f64;
        if self.inside(rot, off, 0) {
            let shift = off[1] * self.width as i64 + off[0];
            for &f in &rot.flat {
                sum += t[(f + shift) as usize] as f64;
            }
        } else {
            let (wm, hm, w) = (
                self.width as i64 - 1,
                self.height as i64 - 1,
                self.width as i64,
            );
            for c in &rot.cells {
                let i = (c[0] + off[0]).clamp(0, wm);
                let j = (c[1] + off[1]).clamp(0, hm);
                sum += t[(j * w + i) as usize] as f64;
            }
        }
        sum / rot.flat.len() as f64
    }

    /// The integer bound sums at `level` of `rot` at the offsets `off + (0 | d, 0 | d)`, in
    /// the order (0, 0), (0, d), (d, 0), (d, d), in one pass over the points; `None` once
    /// none of them can exceed `limit` (the points left add at most [`QUANTUM`] each).
    fn bounds4(
        &self,
        level: usize,
        rot: &Rotated,
        clamp: &Clamp,
        off: [i64; 2],
        d: i64,
        limit: f64,
    ) -> Option<[u64; 4]> {
        let t = &self.bounds[level];
        let w = self.width as i64;
        let mut s = [0u64; 4];
        let mut left = rot.flat.len();
        if self.inside(rot, off, d) {
            let shift = off[1] * w + off[0];
            let (t0, t1, t2, t3) = (
                t,
                &t[(d * w) as usize..],
                &t[d as usize..],
                &t[(d * w + d) as usize..],
            );
            for chunk in rot.flat.chunks(CHUNK) {
                for &f in chunk {
                    let i = (f + shift) as usize;
                    s[0] += t0[i] as u64;
                    s[1] += t1[i] as u64;
                    s[2] += t2[i] as u64;
                    s[3] += t3[i] as u64;
                }
                left -= chunk.len();
                if (s[0].max(s[1]).max(s[2]).max(s[3]) as f64) + left as f64 * QUANTUM <= limit {
                    return None;
                }
            }
        } else {
            // Columns and rows from the clamp maps, at this offset and one step `d` on.
            let (xo, yo) = ((off[0] + clamp.win) as usize, (off[1] + clamp.win) as usize);
            let (c0, c1) = (&clamp.cols[xo..], &clamp.cols[xo + d as usize..]);
            let (r0, r1) = (&clamp.rows[yo..], &clamp.rows[yo + d as usize..]);
            for chunk in rot.rel.chunks(CHUNK) {
                for c in chunk {
                    let (i, j) = (c[0] as usize, c[1] as usize);
                    let (i0, i1, j0, j1) = (c0[i], c1[i], r0[j], r1[j]);
                    s[0] += t[j0 + i0] as u64;
                    s[1] += t[j1 + i0] as u64;
                    s[2] += t[j0 + i1] as u64;
                    s[3] += t[j1 + i1] as u64;
                }
                left -= chunk.len();
                if (s[0].max(s[1]).max(s[2]).max(s[3]) as f64) + left as f64 * QUANTUM <= limit {
                    return None;
                }
            }
        }
        Some(s)
    }

    /// [`Submap::bounds4`] for the single offset `off`.
    fn bound1(
        &self,
        level: usize,
        rot: &Rotated,
        clamp: &Clamp,
        off: [i64; 2],
        limit: f64,
    ) -> Option<u64> {
        let t = &self.bounds[level];
        let w = self.width as i64;
        let mut s = 0u64;
        let mut left = rot.flat.len();
        let inside = self.inside(rot, off, 0);
        let (cols, rows) = (
            &clamp.cols[(off[0] + clamp.win) as usize..],
            &clamp.rows[(off[1] + clamp.win) as usize..],
        );
        for (flat, rel) in rot.flat.chunks(CHUNK).zip(rot.rel.chunks(CHUNK)) {
            if inside {
                let shift = off[1] * w + off[0];
                for &f in flat {
                    s += t[(f + shift) as usize] as u64;
                }
            } else {
                for c in rel {
                    s += t[rows[c[1] as usize] + cols[c[0] as usize]] as u64;
                }
            }
            left -= flat.len();
            if s as f64 + left as f64 * QUANTUM <= limit {
                return None;
            }
        }
        Some(s)
    }

    #[cfg(test)]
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

/// The `width x height` table (cells from `lower`) of the Gaussian of `sigma` cells around
/// the `cells` (cell coordinates), its maximum where they overlap; `reach` cells of the
/// kernel on each side. Each occupied cell spreads a precomputed kernel of cell-centre
/// distances: points sharing a cell are one, so no `exp` per point and cell.
fn gaussian_table(
    cells: &[[f64; 2]],
    lower: [i64; 2],
    width: usize,
    height: usize,
    reach: i64,
    sigma: f64,
) -> Vec<f32> {
    let mut occupied = vec![false; width * height];
    for c in cells {
        let (ci, cj) = (
            c[0].floor() as i64 - lower[0],
            c[1].floor() as i64 - lower[1],
        );
        occupied[cj as usize * width + ci as usize] = true;
    }
    let s2 = 2.0 * sigma.powi(2);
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
        for (ky, krow) in kernel.chunks_exact(side).enumerate() {
            let start = (cj + ky - r) * width + ci - r;
            for (cell, &v) in base[start..start + side].iter_mut().zip(krow) {
                *cell = cell.max(v);
            }
        }
    }
    base
}

/// The scan's points under one rotation, as table cells at zero offset.
#[derive(Debug, Clone)]
struct Rotated {
    cells: Vec<[i64; 2]>,
    /// `j * width + i` of each cell.
    flat: Vec<i64>,
    /// Each cell relative to the lowest cell of all rotations (see [`Clamp`]).
    rel: Vec<[u32; 2]>,
    lo: [i64; 2],
    hi: [i64; 2],
}

/// Table columns and rows clamped onto the zero border, for every column and row a search
/// can read: with the cells of a rotation and an offset as indices, a clamped read costs
/// two small lookups instead of two clamps and a multiplication.
#[derive(Debug, Clone)]
struct Clamp {
    /// Half-width of the window (cells): a cell `rel` read at offset `off` is column
    /// `cols[rel[0] + off[0] + win]` and row `rows[rel[1] + off[1] + win]`.
    win: i64,
    /// Clamped columns.
    cols: Vec<usize>,
    /// Clamped rows, premultiplied by the width.
    rows: Vec<usize>,
}

impl Clamp {
    /// For cells of `rotated` in `[lo, hi]` read at offsets in `[-win, win + extra]`.
    fn new(submap: &Submap, rotated: &mut [Rotated], win: i64, extra: i64) -> Self {
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for r in rotated.iter() {
            for k in 0..2 {
                lo[k] = lo[k].min(r.lo[k]);
                hi[k] = hi[k].max(r.hi[k]);
            }
        }
        let (w, h) = (submap.width as i64, submap.height as i64);
        let cols = (lo[0] - win..=hi[0] + win + extra)
            .map(|i| i.clamp(0, w - 1) as usize)
            .collect();
        let rows = (lo[1] - win..=hi[1] + win + extra)
            .map(|j| (j.clamp(0, h - 1) * w) as usize)
            .collect();
        for r in rotated.iter_mut() {
            r.rel = r
                .cells
                .iter()
                .map(|c| [(c[0] - lo[0]) as u32, (c[1] - lo[1]) as u32])
                .collect();
        }
        Clamp { win, cols, rows }
    }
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
            rel: Vec::new(),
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

/// The robot positions a search may return: cells of a submap's table (e.g. the free space
/// of a map), max-pooled like the bounds so that a block holding none is pruned whole.
#[derive(Debug, Clone)]
pub struct Region {
    /// `levels[h][c]`: some allowed cell lies in the `2^h` block starting at cell `c`.
    levels: Vec<Vec<bool>>,
    width: usize,
    height: usize,
    lower: [i64; 2],
}

impl Region {
    /// The cells of `submap`'s table that hold at least one of `positions` (world frame, m);
    /// positions outside the table are left out.
    pub fn new(submap: &Submap, positions: &[[f64; 2]]) -> Result<Self> {
        let (w, h) = (submap.width, submap.height);
        let mut base = vec![false; w * h];
        for (k, p) in positions.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(invalid!("positions[{k}] is not finite"));
            }
            let i = floor_i64(p[0] * submap.resolution) - submap.lower[0];
            let j = floor_i64(p[1] * submap.resolution) - submap.lower[1];
            if i >= 0 && j >= 0 && (i as usize) < w && (j as usize) < h {
                base[j as usize * w + i as usize] = true;
            }
        }
        Ok(Region {
            levels: max_pyramid(base, w, h, submap.depth()),
            width: w,
            height: h,
            lower: submap.lower,
        })
    }

    /// Some allowed cell lies in the `2^level` block starting at table cell `c`.
    fn any(&self, level: usize, c: [i64; 2]) -> bool {
        c[0] >= 0
            && c[1] >= 0
            && (c[0] as usize) < self.width
            && (c[1] as usize) < self.height
            && self.levels[level][c[1] as usize * self.width + c[0] as usize]
    }
}

/// Constraints on the position of a match beyond the window.
#[derive(Debug, Clone, Copy, Default)]
pub struct Positions<'a> {
    /// Only positions in these cells (`None`: anywhere in the window). Must be built on the
    /// submap searched.
    pub region: Option<&'a Region>,
    /// Not within these discs `(centre (world frame, m), radius (m))`: the places already
    /// found, when looking for the next best one elsewhere.
    pub exclude: &'a [([f64; 2], f64)],
}

/// The admission test of the search nodes: a node at `level` and offset `off` stands for the
/// positions `initial + (off + [0, 2^level)) / resolution`.
struct Admission<'a> {
    positions: Positions<'a>,
    /// The table cell of `initial`.
    cell: [i64; 2],
    initial: [f64; 2],
    resolution: f64,
}

impl Admission<'_> {
    fn admits(&self, level: usize, off: [i64; 2]) -> bool {
        if let Some(region) = self.positions.region {
            if !region.any(level, [self.cell[0] + off[0], self.cell[1] + off[1]]) {
                return false;
            }
        }
        let span = ((1i64 << level) - 1) as f64 / self.resolution;
        let x0 = self.initial[0] + off[0] as f64 / self.resolution;
        let y0 = self.initial[1] + off[1] as f64 / self.resolution;
        // A block wholly inside an excluded disc: its farthest corner is inside.
        !self.positions.exclude.iter().any(|&(c, r)| {
            let fx = (x0 - c[0]).abs().max((x0 + span - c[0]).abs());
            let fy = (y0 - c[1]).abs().max((y0 + span - c[1]).abs());
            fx * fx + fy * fy <= r * r
        })
    }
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
    match_scan_in(submap, points, initial, window, Positions::default())
}

/// [`match_scan`] over the positions of the window that `positions` admits: a global
/// localization searches the free space of a whole map, and again away from what it found.
pub fn match_scan_in(
    submap: &Submap,
    points: &[[f64; 2]],
    initial: [f64; 3],
    window: &Window,
    positions: Positions<'_>,
) -> Result<Option<Match>> {
    check_search(submap, points, initial, window, &positions)?;
    if points.is_empty() {
        return Ok(None);
    }
    let res = submap.resolution;
    let admission = Admission {
        positions,
        cell: [
            floor_i64(initial[0] * res) - submap.lower[0],
            floor_i64(initial[1] * res) - submap.lower[1],
        ],
        initial: [initial[0], initial[1]],
        resolution: res,
    };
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
    let thetas: Vec<f64> = (-n_rot..=n_rot)
        .map(|k| initial[2] + k as f64 * step)
        .collect();
    let mut rotated = rotations(submap, points, initial, &thetas, win);
    // The coarsest level whose block still fits the window.
    let mut top = submap.depth();
    while top > 0 && (1i64 << top) > 2 * win + 1 {
        top -= 1;
    }
    let block = 1i64 << top;
    let clamp = Clamp::new(submap, &mut rotated, win, block);
    let search = Search {
        submap,
        rotated: &rotated,
        clamp: &clamp,
        admission: &admission,
        win,
    };
    let roots = search.roots(top, window.min_score);
    let best = search.branch(&roots, top, window.min_score);
    Ok(best.map(|c| Match {
        pose: [
            initial[0] + c.off[0] as f64 / res,
            initial[1] + c.off[1] as f64 / res,
            wrap(thetas[c.rotation]),
        ],
        score: c.score,
    }))
}

/// The checks of [`match_scan_in`]'s arguments.
fn check_search(
    submap: &Submap,
    points: &[[f64; 2]],
    initial: [f64; 3],
    window: &Window,
    positions: &Positions<'_>,
) -> Result<()> {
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
    if window.min_score.is_nan() {
        return Err(invalid!("min_score must be a number, got NaN"));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("points[{i}] is not finite"));
    }
    if let Some(i) = positions
        .exclude
        .iter()
        .position(|(c, r)| !(c[0].is_finite() && c[1].is_finite() && r.is_finite()))
    {
        return Err(invalid!("exclude[{i}] is not finite"));
    }
    if let Some(region) = positions.region {
        if region.lower != submap.lower
            || region.width != submap.width
            || region.levels.len() != submap.bounds.len()
        {
            return Err(invalid!("the region was built on another submap"));
        }
    }
    Ok(())
}

/// The points of every rotation `thetas` about `initial`, as stored-grid cell indices at
/// zero offset.
fn rotations(
    submap: &Submap,
    points: &[[f64; 2]],
    initial: [f64; 3],
    thetas: &[f64],
    win: i64,
) -> Vec<Rotated> {
    let res = submap.resolution;
    // Every read is at a total offset in [-win, win]: a cell farther outside the table than
    // that reads zero everywhere, and is kept just beyond it so the clamp maps stay small.
    let far = 2 * win + 2;
    let (xs, ys) = (
        (-far, submap.width as i64 + far),
        (-far, submap.height as i64 + far),
    );
    thetas
        .iter()
        .map(|&th| {
            let (c, s) = (th.cos(), th.sin());
            let cells = points
                .iter()
                .map(|p| {
                    let x = (initial[0] + c * p[0] - s * p[1]) * res;
                    let y = (initial[1] + s * p[0] + c * p[1]) * res;
                    [
                        floor_i64(x)
                            .saturating_sub(submap.lower[0])
                            .clamp(xs.0, xs.1),
                        floor_i64(y)
                            .saturating_sub(submap.lower[1])
                            .clamp(ys.0, ys.1),
                    ]
                })
                .collect();
            Rotated::new(cells, submap.width)
        })
        .collect()
}

/// The largest integer bound sum at which `rot` cannot score above `bar`.
fn prune_limit(bar: f64, rot: &Rotated) -> f64 {
    (bar - MARGIN) * rot.flat.len() as f64 * QUANTUM
}

/// The candidate of rotation `r` at `off` on `level` from its bound sum, or `None` when it
/// cannot beat `bar`. Its score is the bound above the base level, the exact score on it.
fn candidate(
    submap: &Submap,
    rotated: &[Rotated],
    level: usize,
    r: usize,
    off: [i64; 2],
    sum: u64,
    bar: f64,
) -> Option<Candidate> {
    let rot = &rotated[r];
    if sum as f64 <= prune_limit(bar, rot) {
        return None;
    }
    let score = if level == 0 {
        submap.score(rot, off)
    } else {
        sum as f64 / (QUANTUM * rot.flat.len() as f64) + MARGIN
    };
    (score > bar).then_some(Candidate {
        rotation: r,
        off,
        score,
    })
}

fn sort_desc(c: &mut [Candidate]) {
    c.sort_unstable_by(|a, b| b.score.total_cmp(&a.score));
}

/// What the branch and bound reads, besides the nodes.
struct Search<'a> {
    submap: &'a Submap,
    rotated: &'a [Rotated],
    clamp: &'a Clamp,
    admission: &'a Admission<'a>,
    win: i64,
}

impl Search<'_> {
    /// The search tree's roots: every rotation at every block offset of level `top` that
    /// can beat `bar`, best first.
    fn roots(&self, top: usize, bar: f64) -> Vec<Candidate> {
        let (submap, rotated, clamp, admission, win) = (
            self.submap,
            self.rotated,
            self.clamp,
            self.admission,
            self.win,
        );
        let block = 1i64 << top;
        // Root offsets along each axis; bounded four at a time (2 x 2 neighbours one block
        // apart) and listed in the order of the axes, so the sort sees them in a fixed order.
        let axis: Vec<i64> = (0..)
            .map(|k| -win + k * block)
            .take_while(|&o| o <= win)
            .collect();
        let m = axis.len();
        let mut grid: Vec<Option<Candidate>> = vec![None; m * m];
        let mut roots = Vec::with_capacity(rotated.len() * m * m);
        for (r, rot) in rotated.iter().enumerate() {
            grid.iter_mut().for_each(|g| *g = None);
            for a in (0..m).step_by(2) {
                for b in (0..m).step_by(2) {
                    let off = [axis[a], axis[b]];
                    if a + 1 < m && b + 1 < m {
                        let sums =
                            submap.bounds4(top, rot, clamp, off, block, prune_limit(bar, rot));
                        for (k, (da, db)) in
                            [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().enumerate()
                        {
                            let o = [axis[a + da], axis[b + db]];
                            grid[(a + da) * m + b + db] = sums
                                .filter(|_| admission.admits(top, o))
                                .and_then(|s| candidate(submap, rotated, top, r, o, s[k], bar));
                        }
                    } else {
                        for (da, db) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                            if a + da < m && b + db < m {
                                let o = [axis[a + da], axis[b + db]];
                                grid[(a + da) * m + b + db] = admission
                                    .admits(top, o)
                                    .then(|| {
                                        submap.bound1(top, rot, clamp, o, prune_limit(bar, rot))
                                    })
                                    .flatten()
                                    .and_then(|s| candidate(submap, rotated, top, r, o, s, bar));
                            }
                        }
                    }
                }
            }
            roots.extend(grid.iter().flatten());
        }
        sort_desc(&mut roots);
        roots
    }

    /// Depth-first branch and bound over `candidates` (sorted, best first) at `level`.
    fn branch(&self, candidates: &[Candidate], level: usize, min_score: f64) -> Option<Candidate> {
        let (submap, rotated, clamp, win) = (self.submap, self.rotated, self.clamp, self.win);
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
            let (r, rot) = (c.rotation, &rotated[c.rotation]);
            // At most four children, in the order (0, 0), (0, half), (half, 0), (half, half);
            // on the stack (this runs for every expanded node). Those that cannot beat the bar
            // or hold no admitted position are left out.
            let deltas = [[0, 0], [0, half], [half, 0], [half, half]];
            let mut children = [*c; 4];
            let mut n = 0;
            let limit = prune_limit(bar, rot);
            let admitted = |off: [i64; 2]| self.admission.admits(level - 1, off);
            if c.off[0] + half <= win && c.off[1] + half <= win {
                if let Some(s) = submap.bounds4(level - 1, rot, clamp, c.off, half, limit) {
                    for (k, d) in deltas.into_iter().enumerate() {
                        let off = [c.off[0] + d[0], c.off[1] + d[1]];
                        let child = admitted(off)
                            .then(|| candidate(submap, rotated, level - 1, r, off, s[k], bar))
                            .flatten();
                        if let Some(child) = child {
                            children[n] = child;
                            n += 1;
                        }
                    }
                }
            } else {
                for d in deltas {
                    let off = [c.off[0] + d[0], c.off[1] + d[1]];
                    if off[0] > win || off[1] > win || !admitted(off) {
                        continue;
                    }
                    let child = submap
                        .bound1(level - 1, rot, clamp, off, limit)
                        .and_then(|s| candidate(submap, rotated, level - 1, r, off, s, bar));
                    if let Some(child) = child {
                        children[n] = child;
                        n += 1;
                    }
                }
            }
            let children = &mut children[..n];
            sort_desc(children);
            if let Some(found) = self.branch(children, level - 1, bar) {
                bar = found.score;
                best = Some(found);
            }
        }
        best
    }
}

/// `base` and `depth` max-pooled levels of it: level `h` holds in each cell the maximum of
/// `base` over the `2^h x 2^h` block starting there (outside the table counts as the
/// default, zero).
fn max_pyramid<T: Copy + Ord + Default>(
    base: Vec<T>,
    width: usize,
    height: usize,
    depth: usize,
) -> Vec<Vec<T>> {
    let mut levels = vec![base];
    let mut across = vec![T::default(); width * height];
    for h in 1..=depth {
        let prev = &levels[h - 1];
        let s = 1usize << (h - 1);
        // The max of the four 2^(h-1) blocks starting at (i, j), (i + s, j), (i, j + s),
        // (i + s, j + s), taken along rows and then along columns.
        for (src, dst) in prev.chunks_exact(width).zip(across.chunks_exact_mut(width)) {
            let n = width.saturating_sub(s);
            for i in 0..n {
                dst[i] = src[i].max(src[i + s]);
            }
            dst[n..].copy_from_slice(&src[n..]);
        }
        let mut next = across.clone();
        for j in 0..height.saturating_sub(s) {
            let (lo, hi) = next.split_at_mut((j + s) * width);
            for (a, &b) in lo[j * width..(j + 1) * width].iter_mut().zip(&hi[..width]) {
                *a = (*a).max(b);
            }
        }
        levels.push(next);
    }
    levels
}

/// `ceil(QUANTUM * v)` for `v` in [0, 1], without the libm call that `ceil` is without
/// SSE4.1.
#[inline]
fn quantise(v: f32) -> u16 {
    let x = (v as f64 * QUANTUM).clamp(0.0, QUANTUM);
    let t = x as u16;
    t + ((t as f64) < x) as u16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se2::to_frame;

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

    #[test]
    fn finds_true_pose_and_equals_brute_force() {
        let map = room();
        let sub = Submap::new(&map, 10.0, 0.1, 6).unwrap();
        let truth = [0.8, -0.5, 0.1];
        let scan: Vec<[f64; 2]> = to_frame(truth, &map).into_iter().step_by(7).collect();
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
                    best = best.max(sub.score_clipped(&sub.base, &cells, [ix, iy]));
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
        let nan = Window {
            min_score: f64::NAN,
            ..w
        };
        assert!(match_scan(&sub, &far, [0.0; 3], &nan).is_err());
    }

    /// Brute force over the discretisation of `match_scan` (same rotations, every offset).
    fn brute_force(
        sub: &Submap,
        scan: &[[f64; 2]],
        initial: [f64; 3],
        step: f64,
        n_rot: i64,
        win: i64,
    ) -> f64 {
        brute_force_where(sub, scan, initial, step, n_rot, win, |_| true)
    }

    /// [`brute_force`] over the positions `admit` accepts.
    fn brute_force_where(
        sub: &Submap,
        scan: &[[f64; 2]],
        initial: [f64; 3],
        step: f64,
        n_rot: i64,
        win: i64,
        admit: impl Fn([f64; 2]) -> bool,
    ) -> f64 {
        let res = sub.resolution;
        let mut best = 0.0f64;
        for k in -n_rot..=n_rot {
            let th = initial[2] + k as f64 * step;
            let (c, s) = (th.cos(), th.sin());
            let cells: Vec<[i64; 2]> = scan
                .iter()
                .map(|p| {
                    let x = ((initial[0] + c * p[0] - s * p[1]) * res)
                        .floor()
                        .clamp(-1e12, 1e12);
                    let y = ((initial[1] + s * p[0] + c * p[1]) * res)
                        .floor()
                        .clamp(-1e12, 1e12);
                    [x as i64 - sub.lower[0], y as i64 - sub.lower[1]]
                })
                .collect();
            for ix in -win..=win {
                for iy in -win..=win {
                    let at = [initial[0] + ix as f64 / res, initial[1] + iy as f64 / res];
                    if admit(at) {
                        best = best.max(sub.score_clipped(&sub.base, &cells, [ix, iy]));
                    }
                }
            }
        }
        best
    }

    #[test]
    fn equals_brute_force_with_points_off_the_table() {
        // A small submap and a window wider than it: most offsets put points outside the
        // table (the clamped reads), and a few points lie absurdly far away.
        let map: Vec<[f64; 2]> = room()
            .into_iter()
            .filter(|p| p[0] < -1.0 && p[1] < 0.5)
            .collect();
        let truth = [-0.3, 0.4, -0.05];
        let mut scan: Vec<[f64; 2]> = to_frame(truth, &room()).into_iter().step_by(11).collect();
        scan.push([1e7, -3e6]);
        scan.push([-1e300, 1e300]);
        for depth in [0, 2, 3, 5] {
            let sub = Submap::new(&map, 10.0, 0.12, depth).unwrap();
            for (initial, min_score) in [([0.0, 0.0, 0.0], 0.0), ([0.2, -0.1, 0.03], 0.05)] {
                let w = Window {
                    linear: 2.0,
                    angular: 0.06,
                    angular_step: 0.02,
                    min_score,
                };
                let m = match_scan(&sub, &scan, initial, &w).unwrap().unwrap();
                let best = brute_force(&sub, &scan, initial, 0.02, 3, 20);
                assert!(
                    (m.score - best).abs() < 1e-12,
                    "depth {depth}: {} vs {best}",
                    m.score
                );
                // A bar at the best score leaves nothing above it.
                let w = Window {
                    min_score: best,
                    ..w
                };
                assert!(match_scan(&sub, &scan, initial, &w).unwrap().is_none());
            }
        }
    }

    #[test]
    fn positions_restrict_the_search_exactly() {
        let map = room();
        let sub = Submap::new(&map, 10.0, 0.1, 6).unwrap();
        let truth = [0.8, -0.5, 0.1];
        let scan: Vec<[f64; 2]> = to_frame(truth, &map).into_iter().step_by(7).collect();
        let initial = [0.05, 0.02, 0.04];
        let w = Window {
            linear: 1.5,
            angular: 0.1,
            angular_step: 0.02,
            min_score: 0.0,
        };
        let best = match_scan(&sub, &scan, initial, &w).unwrap().unwrap();
        // Away from the best match: the best of the rest, and never inside the disc.
        let disc = [([best.pose[0], best.pose[1]], 0.45)];
        let other = match_scan_in(
            &sub,
            &scan,
            initial,
            &w,
            Positions {
                region: None,
                exclude: &disc,
            },
        )
        .unwrap()
        .unwrap();
        let inside = |p: [f64; 2]| (p[0] - disc[0].0[0]).hypot(p[1] - disc[0].0[1]) <= 0.45;
        assert!(!inside([other.pose[0], other.pose[1]]));
        let expected = brute_force_where(&sub, &scan, initial, 0.02, 5, 15, |p| !inside(p));
        assert!((other.score - expected).abs() < 1e-12 && other.score < best.score);
        // Only in a region of allowed cells (a 0.6 m square away from the truth).
        let allowed: Vec<[f64; 2]> = (0..36)
            .map(|k| {
                [
                    -1.0 + 0.1 * (k % 6) as f64 + 0.05,
                    0.3 + 0.1 * (k / 6) as f64 + 0.05,
                ]
            })
            .collect();
        let region = Region::new(&sub, &allowed).unwrap();
        let only = Positions {
            region: Some(&region),
            exclude: &[],
        };
        let m = match_scan_in(&sub, &scan, initial, &w, only)
            .unwrap()
            .unwrap();
        let in_square = |p: [f64; 2]| {
            let (i, j) = ((p[0] * 10.0).floor(), (p[1] * 10.0).floor());
            (-10.0..=-5.0).contains(&i) && (3.0..=8.0).contains(&j)
        };
        assert!(in_square([m.pose[0], m.pose[1]]), "{:?}", m.pose);
        let expected = brute_force_where(&sub, &scan, initial, 0.02, 5, 15, in_square);
        assert!(
            (m.score - expected).abs() < 1e-12,
            "{} vs {expected}",
            m.score
        );
        // A region of another submap is refused.
        let left: Vec<[f64; 2]> = map.iter().filter(|p| p[0] < 0.0).copied().collect();
        let small = Submap::new(&left, 10.0, 0.1, 6).unwrap();
        let foreign = Region::new(&small, &allowed).unwrap();
        let bad = Positions {
            region: Some(&foreign),
            exclude: &[],
        };
        assert!(match_scan_in(&sub, &scan, initial, &w, bad).is_err());
    }
}
