//! Log-odds occupancy grid that grows with the map, with a surface layer for perception.
//!
//! Each beam lowers the log-odds of the cells it crosses (an exact grid traversal,
//! Amanatides & Woo 1987) and raises the cell of its end point when the beam hit something;
//! values are clamped so that the map can change its mind. This is the occupancy that
//! localization and saved maps use: a pane of glass or a doorway that some beams pass
//! through stays free.
//!
//! The *surface* layer takes the same beams with another rule, for telling static structure
//! (walls, shelves) apart in perception: a scan updates each cell once (hits first, as
//! Cartographer's range data inserter does), and it does not lower the cells it saw occupied,
//! its hits and the cells between consecutive returns less than [`SURFACE_GAP`] apart. A beam
//! that grazes a wall enters the wall's cells well before it reaches the surface inside them
//! (at 3 degrees incidence, 0.4 m before), at grazing incidence the returns lie several cells
//! apart along the wall, and many beams cross the same few cells: in the log-odds layer a
//! wall that every scan hits is erased by the same scans (an office corridor wall hit 1179
//! times, 4.9 % occupied; warehouse shelves in 4-30 pieces), in the surface layer it stays
//! whole (84 %). See docs/notes/2026-12-17-occupancy-grazing.md.
//!
//! Cell `(i, j)` covers
//! `[i, i + 1) / resolution` in x and `[j, j + 1) / resolution` in y (world frame, m); the grid
//! keeps its lower-left cell index so that growing never shifts a cell.

use crate::{invalid, Result};

/// Log-odds increments and clamps of the occupancy update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Added to a cell holding a beam end point (log-odds of p(hit | occupied) = 0.7: 0.847).
    pub hit: f32,
    /// Added to a cell a beam passes through (p = 0.4: -0.405).
    pub miss: f32,
    /// Lower clamp.
    pub min: f32,
    /// Upper clamp.
    pub max: f32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            hit: 0.847,
            miss: -0.405,
            min: -4.0,
            max: 4.0,
        }
    }
}

/// Consecutive returns closer than this (m) belong to one surface for the surface layer:
/// the cells between them are not lowered by the scan (returns along a wall seen at 3
/// degrees, 10 m away, lie 0.5-1 m apart at the paper's beam spacing).
pub const SURFACE_GAP: f64 = 2.0;
/// Growing margin in cells, so that a moving robot does not reallocate every scan.
const MARGIN: i64 = 64;
/// Most cells one scan may span per axis.
const MAX_SPAN: i64 = 100_000;
/// Most cells the whole grid may hold (1 GiB of log-odds): a larger map comes from runaway
/// poses or a resolution typo, and would exhaust the memory instead of failing.
const MAX_CELLS: i64 = 1 << 28;
/// Cell indices are whole floats below this magnitude, so the i64 arithmetic on them never
/// overflows (shared with the matcher's submaps).
pub(crate) const MAX_CELL_INDEX: f64 = (1u64 << 52) as f64;

/// A 2-D log-odds occupancy grid in the world frame.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    resolution: f64,
    params: Params,
    /// Cell index of the first stored cell.
    lower: [i64; 2],
    width: usize,
    height: usize,
    /// Row-major, `height` rows of `width` cells; row 0 is the lowest y.
    logodds: Vec<f32>,
    /// The surface layer's log-odds, laid out as `logodds`.
    surface: Vec<f32>,
    /// Per cell, the stamp of the last scan that updated its surface cell or saw it
    /// occupied; `stamp` is the current scan's (wrapping, all reset at 0).
    marks: Vec<u8>,
    stamp: u8,
}

impl OccupancyGrid {
    /// An empty grid with `resolution` cells per metre.
    pub fn new(resolution: f64, params: Params) -> Result<Self> {
        if !(resolution > 0.0 && resolution.is_finite()) {
            return Err(invalid!("resolution must be > 0 cells/m, got {resolution}"));
        }
        if !(params.hit > 0.0 && params.miss < 0.0 && params.min < 0.0 && params.max > 0.0) {
            return Err(invalid!(
                "log-odds must satisfy hit > 0 > miss and min < 0 < max, got {params:?}"
            ));
        }
        Ok(OccupancyGrid {
            resolution,
            params,
            lower: [0, 0],
            width: 0,
            height: 0,
            logodds: Vec::new(),
            surface: Vec::new(),
            marks: Vec::new(),
            stamp: 0,
        })
    }

    /// A grid holding `logodds` (row-major, `height` rows of `width`, row 0 at the lowest y)
    /// whose first cell has cell index `lower`: a map read from a file. Its surface layer
    /// starts as the same log-odds (a file holds no other).
    pub fn from_logodds(
        resolution: f64,
        params: Params,
        lower: [i64; 2],
        width: usize,
        height: usize,
        logodds: Vec<f32>,
    ) -> Result<Self> {
        let mut grid = OccupancyGrid::new(resolution, params)?;
        if logodds.len() != width * height {
            return Err(invalid!(
                "log-odds must hold {width} x {height} cells, got {}",
                logodds.len()
            ));
        }
        if let Some(i) = logodds
            .iter()
            .position(|v| !(v.is_finite() && (params.min..=params.max).contains(v)))
        {
            return Err(invalid!(
                "log-odds[{i}] = {} is outside the clamp [{}, {}]",
                logodds[i],
                params.min,
                params.max
            ));
        }
        grid.lower = lower;
        grid.width = width;
        grid.height = height;
        grid.surface = logodds.clone();
        grid.marks = vec![0; logodds.len()];
        grid.logodds = logodds;
        Ok(grid)
    }

    /// Cells per metre.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// `(width, height)` in cells.
    pub fn shape(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// World coordinates (m) of the lower-left corner of the stored grid.
    pub fn origin(&self) -> [f64; 2] {
        [
            self.lower[0] as f64 / self.resolution,
            self.lower[1] as f64 / self.resolution,
        ]
    }

    /// Row-major log-odds, `height` rows of `width`, row 0 at the lowest y.
    pub fn logodds(&self) -> &[f32] {
        &self.logodds
    }

    /// Row-major log-odds of the surface layer (see the module docs), laid out as
    /// [`Self::logodds`].
    pub fn surface(&self) -> &[f32] {
        &self.surface
    }

    /// Resets every cell of both layers to unknown (log-odds 0), keeping the extent.
    pub fn clear(&mut self) {
        self.logodds.iter_mut().for_each(|v| *v = 0.0);
        self.surface.iter_mut().for_each(|v| *v = 0.0);
    }

    fn cell(&self, p: [f64; 2]) -> [i64; 2] {
        [
            (p[0] * self.resolution).floor() as i64,
            (p[1] * self.resolution).floor() as i64,
        ]
    }

    /// Grows the grid so that cells `lo..=hi` are stored; errs beyond [`MAX_CELLS`].
    fn reserve(&mut self, lo: [i64; 2], hi: [i64; 2]) -> Result<()> {
        let (w, h) = (self.width as i64, self.height as i64);
        let inside = self.width > 0
            && lo[0] >= self.lower[0]
            && lo[1] >= self.lower[1]
            && hi[0] < self.lower[0] + w
            && hi[1] < self.lower[1] + h;
        if inside {
            return Ok(());
        }
        // Grow only the sides that overflow, each by a margin beyond the new extent.
        let (mut nlo, mut nhi) = if self.width == 0 {
            (lo, hi)
        } else {
            (self.lower, [self.lower[0] + w - 1, self.lower[1] + h - 1])
        };
        for k in 0..2 {
            if self.width == 0 || lo[k] < nlo[k] {
                nlo[k] = lo[k] - MARGIN;
            }
            if self.width == 0 || hi[k] > nhi[k] {
                nhi[k] = hi[k] + MARGIN;
            }
        }
        let (nw, nh) = (nhi[0] - nlo[0] + 1, nhi[1] - nlo[1] + 1);
        if nw.saturating_mul(nh) > MAX_CELLS {
            return Err(invalid!(
                "the map would grow to {nw} x {nh} cells, more than {MAX_CELLS}: the poses run \
                 away, or the resolution ({} cells/m) is too fine for the area",
                self.resolution
            ));
        }
        let (nw, nh) = (nw as usize, nh as usize);
        let (dx, dy) = (
            (self.lower[0] - nlo[0]) as usize,
            (self.lower[1] - nlo[1]) as usize,
        );
        let (w, h) = (self.width, self.height);
        let regrow = |old: &[f32]| {
            let mut data = vec![0.0f32; nw * nh];
            for row in 0..h {
                let start = (row + dy) * nw + dx;
                data[start..start + w].copy_from_slice(&old[row * w..(row + 1) * w]);
            }
            data
        };
        self.logodds = regrow(&self.logodds);
        self.surface = regrow(&self.surface);
        // Marks only matter within one scan, and a scan grows the grid before it marks.
        self.marks = vec![0; nw * nh];
        self.lower = nlo;
        self.width = nw;
        self.height = nh;
        Ok(())
    }

    fn index(&self, c: [i64; 2]) -> usize {
        let i = (c[0] - self.lower[0]) as usize;
        let j = (c[1] - self.lower[1]) as usize;
        j * self.width + i
    }

    fn add(&mut self, c: [i64; 2], delta: f32) {
        let i = self.index(c);
        let v = &mut self.logodds[i];
        *v = (*v + delta).clamp(self.params.min, self.params.max);
    }

    /// Adds `delta` to surface cell `c` unless this scan already updated or marked it; marks it.
    fn add_surface_once(&mut self, c: [i64; 2], delta: f32) {
        let i = self.index(c);
        if self.marks[i] != self.stamp {
            self.marks[i] = self.stamp;
            let v = &mut self.surface[i];
            *v = (*v + delta).clamp(self.params.min, self.params.max);
        }
    }

    fn mark(&mut self, c: [i64; 2]) {
        let i = self.index(c);
        self.marks[i] = self.stamp;
    }

    /// Integrates one scan: beams from `origin` (the sensor position, world frame, m) to each
    /// of `ends` (world frame, m). `hits[i]` says whether beam `i` ended on an obstacle; a
    /// beam without a return (ended at the maximum range) only clears cells.
    pub fn insert_scan(
        &mut self,
        origin: [f64; 2],
        ends: &[[f64; 2]],
        hits: &[bool],
    ) -> Result<()> {
        if ends.len() != hits.len() {
            return Err(invalid!(
                "ends and hits must have the same length, got {} and {}",
                ends.len(),
                hits.len()
            ));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(invalid!("origin must be finite, got {origin:?}"));
        }
        if let Some(i) = ends
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid!("ends[{i}] is not finite"));
        }
        let r = self.resolution;
        let outside = |p: &[f64; 2]| (p[0] * r).abs().max((p[1] * r).abs()) >= MAX_CELL_INDEX;
        if let Some(p) = std::iter::once(&origin).chain(ends).find(|p| outside(p)) {
            return Err(invalid!(
                "point {p:?} is beyond the grid's cell range at {r} cells/m"
            ));
        }
        let o = self.cell(origin);
        let (mut lo, mut hi) = (o, o);
        for &e in ends {
            let c = self.cell(e);
            lo = [lo[0].min(c[0]), lo[1].min(c[1])];
            hi = [hi[0].max(c[0]), hi[1].max(c[1])];
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        if span > MAX_SPAN {
            return Err(invalid!(
                "the scan spans {span} cells; the grid is limited to {MAX_SPAN} per axis"
            ));
        }
        self.reserve(lo, hi)?;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.marks.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        // Surface layer: hits first, then the cells between consecutive returns of one
        // surface are marked with them, so that the beams below do not lower them.
        let (hit, miss) = (self.params.hit, self.params.miss);
        for (&e, _) in ends.iter().zip(hits).filter(|(_, &h)| h) {
            self.add_surface_once(self.cell(e), hit);
        }
        for (w, h) in ends.windows(2).zip(hits.windows(2)) {
            let (a, b) = ([w[0][0] * r, w[0][1] * r], [w[1][0] * r, w[1][1] * r]);
            if h[0] && h[1] && (a[0] - b[0]).hypot(a[1] - b[1]) <= SURFACE_GAP * r {
                traverse(a, b, |c| self.mark(c));
            }
        }
        let start = [origin[0] * r, origin[1] * r];
        for (&e, &hit) in ends.iter().zip(hits) {
            let end = [e[0] * r, e[1] * r];
            let target = self.cell(e);
            traverse(start, end, |c| {
                if c != target {
                    self.add(c, self.params.miss);
                }
                self.add_surface_once(c, miss);
            });
            self.add(
                target,
                if hit {
                    self.params.hit
                } else {
                    self.params.miss
                },
            );
        }
        Ok(())
    }

    /// Occupancy probabilities `1 - 1 / (1 + exp(l))`, row-major like [`Self::logodds`].
    pub fn probabilities(&self) -> Vec<f64> {
        self.logodds
            .iter()
            .map(|&l| 1.0 - 1.0 / (1.0 + (l as f64).exp()))
            .collect()
    }
}

/// Visits every cell the segment `a -> b` (in cell units) passes through, from `a`'s cell to
/// `b`'s cell inclusive.
pub fn traverse(a: [f64; 2], b: [f64; 2], mut visit: impl FnMut([i64; 2])) {
    let mut c = [a[0].floor() as i64, a[1].floor() as i64];
    let end = [b[0].floor() as i64, b[1].floor() as i64];
    let d = [b[0] - a[0], b[1] - a[1]];
    let mut step = [0i64; 2];
    let mut t_max = [f64::INFINITY; 2];
    let mut t_delta = [f64::INFINITY; 2];
    for k in 0..2 {
        if d[k] > 0.0 {
            step[k] = 1;
            t_max[k] = (c[k] as f64 + 1.0 - a[k]) / d[k];
            t_delta[k] = 1.0 / d[k];
        } else if d[k] < 0.0 {
            step[k] = -1;
            t_max[k] = (a[k] - c[k] as f64) / -d[k];
            t_delta[k] = -1.0 / d[k];
        }
    }
    // The number of cells is known in advance: a safe bound even with rounding at corners.
    let n = (end[0] - c[0]).abs() + (end[1] - c[1]).abs();
    visit(c);
    for _ in 0..n {
        let k = usize::from(t_max[1] < t_max[0]);
        c[k] += step[k];
        t_max[k] += t_delta[k];
        visit(c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traversal_is_connected_and_ends_at_target() {
        let cases = [
            ([0.5, 0.5], [7.3, 2.9]),
            ([3.2, -1.7], [-4.6, 5.5]),
            ([1.0, 1.0], [1.0, 9.0]),
        ];
        for (a, b) in cases {
            let mut cells = Vec::new();
            traverse(a, b, |c| cells.push(c));
            assert_eq!(cells[0], [a[0].floor() as i64, a[1].floor() as i64]);
            assert_eq!(
                *cells.last().unwrap(),
                [b[0].floor() as i64, b[1].floor() as i64]
            );
            for w in cells.windows(2) {
                assert_eq!((w[0][0] - w[1][0]).abs() + (w[0][1] - w[1][1]).abs(), 1);
            }
        }
    }

    #[test]
    fn beam_clears_path_and_marks_hit_and_grows() {
        let mut g = OccupancyGrid::new(10.0, Params::default()).unwrap();
        g.insert_scan([0.05, 0.05], &[[2.05, 0.05]], &[true])
            .unwrap();
        let (w0, _) = g.shape();
        g.insert_scan([0.05, 0.05], &[[-30.05, 0.05]], &[false])
            .unwrap();
        assert!(g.shape().0 > w0);
        let (w, _) = g.shape();
        let o = g.origin();
        let at = |x: f64, y: f64| {
            let i = ((x - o[0]) * 10.0).floor() as usize;
            let j = ((y - o[1]) * 10.0).floor() as usize;
            g.probabilities()[j * w + i]
        };
        assert!(at(2.05, 0.05) > 0.69);
        assert!(at(1.05, 0.05) < 0.41);
        assert!(at(-20.05, 0.05) < 0.41);
        assert!(at(-30.05, 0.05) < 0.41);
        assert_eq!(at(1.05, 1.05), 0.5);
    }

    #[test]
    fn from_logodds_keeps_cells_and_grows() {
        let cells = vec![0.0, 4.0, -4.0, 1.0, 0.0, 0.0];
        let mut g =
            OccupancyGrid::from_logodds(10.0, Params::default(), [-1, -2], 3, 2, cells.clone())
                .unwrap();
        assert_eq!(g.logodds(), &cells[..]);
        assert_eq!(g.origin(), [-0.1, -0.2]);
        // A beam away from the stored cells grows the grid and keeps them.
        g.insert_scan([0.55, 0.55], &[[0.55, 2.05]], &[true])
            .unwrap();
        let (w, _) = g.shape();
        let o = g.origin();
        let at = |x: f64, y: f64| {
            let i = ((x - o[0]) * 10.0).floor() as usize;
            let j = ((y - o[1]) * 10.0).floor() as usize;
            g.logodds()[j * w + i]
        };
        assert_eq!(at(0.05, -0.15), 4.0);
        assert_eq!(at(-0.05, -0.05), 1.0);
        assert!(at(0.55, 2.05) > 0.0);
        let p = Params::default();
        assert!(OccupancyGrid::from_logodds(10.0, p, [0, 0], 2, 2, vec![0.0; 3]).is_err());
        assert!(OccupancyGrid::from_logodds(10.0, p, [0, 0], 1, 1, vec![f32::NAN]).is_err());
        assert!(OccupancyGrid::from_logodds(10.0, p, [0, 0], 1, 1, vec![5.0]).is_err());
    }

    #[test]
    fn refuses_runaway_extents_instead_of_exhausting_memory() {
        let mut g = OccupancyGrid::new(20.0, Params::default()).unwrap();
        g.insert_scan([0.0, 0.0], &[[1.0, 0.0]], &[true]).unwrap();
        // Each scan is small, but together they would need 4e10 cells.
        let far = g.insert_scan([4000.0, 4000.0], &[[4001.0, 4000.0]], &[true]);
        assert!(matches!(far, Err(crate::Error::InvalidInput(_))));
        // Cell indices that an i64 cannot hold exactly, then ones it cannot hold at all.
        for origin in [[1e15, 0.0], [1e300, 0.0], [-1e300, 0.0]] {
            let e = g.insert_scan(origin, &[[0.0, 0.0]], &[true]);
            assert!(
                matches!(e, Err(crate::Error::InvalidInput(_))),
                "{origin:?}"
            );
        }
        assert_eq!(
            g.shape(),
            OccupancyGrid::new(20.0, Params::default())
                .map(|mut h| {
                    h.insert_scan([0.0, 0.0], &[[1.0, 0.0]], &[true]).unwrap();
                    h.shape()
                })
                .unwrap()
        );
    }

    /// One scan's sensor origin, beam ends and hit flags.
    type Beams = ([f64; 2], Vec<[f64; 2]>, Vec<bool>);

    /// Beams every half degree from a robot driving along a wall 1.04 m away (inside a
    /// 5 cm cell row), keyframes every 0.5 m, ranges off by up to 1 cm (a fixed pattern), as
    /// a grid's `(origin, ends, hits)` scans.
    fn grazing_scans() -> Vec<Beams> {
        (0..17)
            .map(|k| {
                let o = [-4.0 + 0.5 * k as f64, 0.0];
                let ends: Vec<[f64; 2]> = (1..360)
                    .map(|b| {
                        let a = (0.5 * b as f64).to_radians();
                        let noise = 0.01 * ((b * 7919 + k * 31) % 21) as f64 / 10.0 - 0.01;
                        let r = (1.04 / a.sin() + noise).min(18.0);
                        [o[0] + r * a.cos(), o[1] + r * a.sin()]
                    })
                    .collect();
                let hits = ends.iter().map(|e| (e[1] - 1.04).abs() < 0.02).collect();
                (o, ends, hits)
            })
            .collect()
    }

    #[test]
    fn the_log_odds_layer_is_the_per_beam_update() {
        // The surface layer must not change what localization reads: every beam lowers
        // each cell it crosses and then sets its end cell, in order, with clamps.
        let p = Params::default();
        let mut g = OccupancyGrid::new(10.0, p).unwrap();
        let scans = grazing_scans();
        for (o, ends, hits) in &scans {
            g.insert_scan(*o, ends, hits).unwrap();
        }
        let (w, _) = g.shape();
        let lower = g.lower;
        let mut expected = vec![0.0f32; g.logodds().len()];
        let mut add = |c: [i64; 2], d: f32| {
            let i = ((c[1] - lower[1]) as usize) * w + (c[0] - lower[0]) as usize;
            expected[i] = (expected[i] + d).clamp(p.min, p.max);
        };
        for (o, ends, hits) in &scans {
            for (e, &hit) in ends.iter().zip(hits) {
                let target = [(e[0] * 10.0).floor() as i64, (e[1] * 10.0).floor() as i64];
                traverse(
                    [o[0] * 10.0, o[1] * 10.0],
                    [e[0] * 10.0, e[1] * 10.0],
                    |c| {
                        if c != target {
                            add(c, p.miss);
                        }
                    },
                );
                add(target, if hit { p.hit } else { p.miss });
            }
        }
        assert_eq!(g.logodds(), &expected[..]);
        assert_ne!(g.logodds(), g.surface());
    }

    #[test]
    fn grazing_beams_do_not_erase_a_wall_in_the_surface_layer() {
        let mut g = OccupancyGrid::new(20.0, Params::default()).unwrap();
        for (o, ends, hits) in grazing_scans() {
            g.insert_scan(o, &ends, &hits).unwrap();
        }
        let (w, _) = g.shape();
        let o = g.origin();
        let row = ((1.04 - o[1]) * 20.0).floor() as usize;
        let occupied = |layer: &[f32]| {
            // The wall's row or a row either side, as range noise spreads the returns.
            let seen = (-80..80).filter(|&x| {
                let col = ((x as f64 * 0.05 + 0.025 - o[0]) * 20.0) as usize;
                (row - 1..=row + 1).any(|r| layer[r * w + col] > 1.0)
            });
            seen.count() as f64 / 160.0
        };
        // Gaps in the log-odds layer cut the wall into pieces; the surface layer has none.
        assert!(occupied(g.logodds()) < 0.95, "{}", occupied(g.logodds()));
        assert_eq!(occupied(g.surface()), 1.0);
    }

    #[test]
    fn clamps() {
        let mut g = OccupancyGrid::new(5.0, Params::default()).unwrap();
        for _ in 0..100 {
            g.insert_scan([0.1, 0.1], &[[1.1, 0.1]], &[true]).unwrap();
        }
        let m = g.logodds().iter().cloned().fold(f32::MIN, f32::max);
        assert_eq!(m, Params::default().max);
    }
}
