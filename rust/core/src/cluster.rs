//! Segmenting scan points into clusters: grid Euclidean clustering (single linkage at a
//! distance tolerance), the paper's K-NN baseline, and jump-distance segmentation of ordered
//! scans with the adaptive breakpoint threshold of Borges and Aldon (2004).
//!
//! Every function returns one label per input point: clusters are numbered `0..C` in the
//! order of their first point, and `-1` marks points that belong to no kept cluster
//! (non-finite points, or clusters outside `[min_size, max_size]`).

use crate::knn::KdTree;
use crate::{invalid, Result};

/// Disjoint sets over `0..n` with path halving; the root of a set is its smallest member,
/// which keeps the structure deterministic.
struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    #[inline]
    fn find(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let grand = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = grand;
            i = grand;
        }
        i
    }

    #[inline]
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// Size limits of kept clusters, in points.
#[derive(Debug, Clone, Copy)]
pub struct SizeLimits {
    /// Smallest kept cluster (>= 1).
    pub min_size: usize,
    /// Largest kept cluster.
    pub max_size: usize,
}

impl Default for SizeLimits {
    fn default() -> Self {
        SizeLimits {
            min_size: 1,
            max_size: usize::MAX,
        }
    }
}

impl SizeLimits {
    fn check(&self) -> Result<()> {
        if self.min_size < 1 {
            return Err(invalid!("min_size must be >= 1, got {}", self.min_size));
        }
        if self.max_size < self.min_size {
            return Err(invalid!(
                "max_size ({}) must be >= min_size ({})",
                self.max_size,
                self.min_size
            ));
        }
        Ok(())
    }
}

/// Labels from cluster roots: `roots[i]` is any per-cluster key (`u32::MAX` for "no
/// cluster"). Clusters are numbered in the order of their first point; clusters whose size
/// is outside `limits` get -1.
fn relabel(roots: &[u32], limits: SizeLimits) -> Vec<i64> {
    let n = roots.len();
    let mut first_label = vec![u32::MAX; n];
    let mut dense = Vec::with_capacity(n);
    let mut sizes: Vec<usize> = Vec::new();
    for &r in roots {
        if r == u32::MAX {
            dense.push(u32::MAX);
            continue;
        }
        let slot = &mut first_label[r as usize];
        if *slot == u32::MAX {
            *slot = sizes.len() as u32;
            sizes.push(0);
        }
        sizes[*slot as usize] += 1;
        dense.push(*slot);
    }
    let mut next = 0i64;
    let final_label: Vec<i64> = sizes
        .iter()
        .map(|&s| {
            if s >= limits.min_size && s <= limits.max_size {
                next += 1;
                next - 1
            } else {
                -1
            }
        })
        .collect();
    dense
        .into_iter()
        .map(|d| {
            if d == u32::MAX {
                -1
            } else {
                final_label[d as usize]
            }
        })
        .collect()
}

/// `t.floor() as i64` without the libm call (the x86-64 baseline has no rounding
/// instruction): exact for every finite `t`, saturating beyond the i64 range like `as`.
#[inline]
fn floor_i64(t: f64) -> i64 {
    let i = t as i64;
    if (i as f64) > t {
        i - 1
    } else {
        i
    }
}

fn finite(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

fn check_tolerance(tolerance: f64) -> Result<()> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(invalid!(
            "tolerance must be finite and > 0, got {tolerance}"
        ));
    }
    Ok(())
}

fn check_len(n: usize) -> Result<()> {
    if n >= u32::MAX as usize {
        return Err(invalid!(
            "at most {} points are supported, got {n}",
            u32::MAX - 1
        ));
    }
    Ok(())
}

/// An occupied grid cell: its coordinates `(cx, cy)` and the range `start..end` of its
/// points in the sorted order.
type Cell = (i64, i64, usize, usize);

/// Points of `points` binned in square cells of side `cell`, sorted by cell: returns the
/// sorted point indices and the occupied cells in (cx, cy) order. Non-finite points are
/// left out.
fn bin_points(points: &[[f64; 2]], cell: f64) -> (Vec<u32>, Vec<Cell>) {
    let mut keyed: Vec<(i64, i64, u32)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| finite(p))
        .map(|(i, p)| (floor_i64(p[0] / cell), floor_i64(p[1] / cell), i as u32))
        .collect();
    if keyed.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
    for k in &keyed {
        x0 = x0.min(k.0);
        x1 = x1.max(k.0);
        y0 = y0.min(k.1);
        y1 = y1.max(k.1);
    }
    let bits = |span: u64| 64 - span.leading_zeros();
    let (bx, by) = (
        bits(x1.wrapping_sub(x0) as u64),
        bits(y1.wrapping_sub(y0) as u64),
    );
    let bi = bits(points.len() as u64);
    if bx + by + bi <= 64 {
        // One u64 per point (cell x, cell y, index): sorting plain integers is several times
        // faster than sorting tuples.
        let mut packed: Vec<u64> = keyed
            .iter()
            .map(|k| {
                ((k.0.wrapping_sub(x0) as u64) << (by + bi))
                    | ((k.1.wrapping_sub(y0) as u64) << bi)
                    | k.2 as u64
            })
            .collect();
        packed.sort_unstable();
        let (imask, ymask) = (
            (1u64 << bi) - 1,
            1u64.checked_shl(by).map_or(u64::MAX, |m| m - 1),
        );
        for (k, v) in keyed.iter_mut().zip(&packed) {
            let cx = x0.wrapping_add(v.checked_shr(by + bi).unwrap_or(0) as i64);
            let cy = y0.wrapping_add(((v >> bi) & ymask) as i64);
            *k = (cx, cy, (v & imask) as u32);
        }
    } else {
        keyed.sort_unstable();
    }
    let mut cells: Vec<Cell> = Vec::new();
    for (j, k) in keyed.iter().enumerate() {
        match cells.last_mut() {
            Some(c) if c.0 == k.0 && c.1 == k.1 => c.3 = j + 1,
            _ => cells.push((k.0, k.1, j, j + 1)),
        }
    }
    (keyed.into_iter().map(|k| k.2).collect(), cells)
}

/// Forward half of the 5 x 5 cell neighbourhood: each unordered pair of cells is visited once.
const FORWARD_5X5: [(i64, i64); 12] = [
    (0, 1),
    (0, 2),
    (1, -2),
    (1, -1),
    (1, 0),
    (1, 1),
    (1, 2),
    (2, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (2, 2),
];
/// Working arrays of [`dense_labels`], kept per thread between calls: reusing them saves
/// the page faults of fresh allocations (a tenth of the time on 100k points). They hold about
/// 60 bytes per point of the largest input seen by the thread.
#[derive(Default)]
struct Scratch {
    start: Vec<u32>,
    cell_ids: Vec<u32>,
    pos: Vec<u32>,
    pts: Vec<[f64; 2]>,
    sorted_cell: Vec<u32>,
    parent: Vec<u32>,
    pairs: Vec<[u32; 2]>,
    size: Vec<u32>,
    label: Vec<i64>,
}

thread_local! {
    static SCRATCH: std::cell::Cell<Scratch> = std::cell::Cell::new(Scratch::default());
}

/// `v` with length `n`, keeping its allocation and old contents (new entries are `x`).
fn resized<T: Copy>(mut v: Vec<T>, n: usize, x: T) -> Vec<T> {
    v.resize(n, x);
    v
}

/// `v` emptied and refilled with `n` copies of `x`, keeping its allocation.
fn reuse<T: Copy>(mut v: Vec<T>, n: usize, x: T) -> Vec<T> {
    v.clear();
    v.resize(n, x);
    v
}

/// Pairs of sorted point indices, `buf[..len]`; the rest of `buf` is scratch.
struct Pairs {
    buf: Vec<[u32; 2]>,
    len: usize,
}

impl Pairs {
    /// Appends `(a, first + off)` for every point `run[off]` within `sqrt(tol2)` of `p`.
    #[inline]
    fn push_run(&mut self, p: [f64; 2], tol2: f64, a: usize, first: usize, run: &[[f64; 2]]) {
        if self.len + run.len() > self.buf.len() {
            let grown = (2 * self.buf.len()).max(self.len + run.len());
            self.buf.resize(grown, [0; 2]);
        }
        let out = &mut self.buf[self.len..self.len + run.len()];
        // Every candidate is written at the next free slot; only linked ones advance it.
        let mut n = 0;
        for (off, q) in run.iter().enumerate() {
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            out[n] = [a as u32, (first + off) as u32];
            n += usize::from(dx * dx + dy * dy <= tol2);
        }
        self.len += n;
    }
}

/// Single linkage on a dense grid, when the bounding box of the points holds few enough cells:
/// a counting sort puts the points in cell order and neighbours are found by index. Returns
/// the labels (as [`relabel`] numbers them); `None` when the grid would be too large.
///
/// Sparse data (under two points per tolerance square) uses cells a little larger than the
/// tolerance, so that linked points are at most one cell apart: a cell's points are tested
/// against the rest of its cell and the next cell of its column (one contiguous run of the
/// sorted points), then against the three cells of the next column (another run). With at
/// most two cells per point, all cells are walked and the linked pairs collected without a
/// branch per test, then joined; otherwise (scans) the occupied cells are walked through the
/// sorted points and each linked pair joined at once. Denser
/// data uses cells of `small_cell` (see [`euclidean_clusters`]), whose points are all
/// linked, and the forward half of the 5 x 5 neighbourhood, skipping cell pairs already in
/// one cluster and stopping at the first linked pair.
fn dense_labels(
    points: &[[f64; 2]],
    tolerance: f64,
    small_cell: f64,
    limits: SizeLimits,
) -> Option<Vec<i64>> {
    let tol2 = tolerance * tolerance;
    let (mut fx0, mut fx1, mut fy0, mut fy1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut n_finite = 0usize;
    for p in points.iter().filter(|p| finite(p)) {
        fx0 = if p[0] < fx0 { p[0] } else { fx0 };
        fx1 = if p[0] > fx1 { p[0] } else { fx1 };
        fy0 = if p[1] < fy0 { p[1] } else { fy0 };
        fy1 = if p[1] > fy1 { p[1] } else { fy1 };
        n_finite += 1;
    }
    if n_finite == 0 {
        return Some(vec![-1; points.len()]);
    }
    let area = ((fx1 - fx0).max(tolerance) * (fy1 - fy0).max(tolerance)).max(tol2);
    let sparse = n_finite as f64 * tol2 / area < 2.0;
    let cell = if sparse {
        tolerance * (1.0 + 1e-9)
    } else {
        small_cell
    };
    // Multiplying by the inverse instead of dividing moves a coordinate by under 1e-15
    // relative, far inside the cells' 1e-9 margin.
    let inv = 1.0 / cell;
    let (x0, y0) = (floor_i64(fx0 * inv), floor_i64(fy0 * inv));
    let nx = floor_i64(fx1 * inv).checked_sub(x0)?.checked_add(1)? as u64;
    let ny = floor_i64(fy1 * inv).checked_sub(y0)?.checked_add(1)? as u64;
    if nx.checked_mul(ny)? > (8 * points.len()).max(4096) as u64 {
        return None;
    }
    let (nx, ny) = (nx as usize, ny as usize);
    let n_cells = nx * ny;
    // Cell index per point (u32::MAX: not finite; the clamp is only a guard), counted at
    // start[k + 2]; the scatter below bumps start[k + 1], which leaves start[k] at the first
    // sorted position of cell k. Points keep their input order within a cell.
    let mut sc = SCRATCH.take();
    let mut start = reuse(std::mem::take(&mut sc.start), n_cells + 2, 0u32);
    let mut cell_ids = std::mem::take(&mut sc.cell_ids);
    cell_ids.clear();
    cell_ids.extend(points.iter().map(|p| {
        if finite(p) {
            let gx = (floor_i64(p[0] * inv) - x0).clamp(0, nx as i64 - 1) as usize;
            let gy = (floor_i64(p[1] * inv) - y0).clamp(0, ny as i64 - 1) as usize;
            let k = gx * ny + gy;
            start[k + 2] += 1;
            k as u32
        } else {
            u32::MAX
        }
    }));
    // Running sum in a register: `start[k] += start[k - 1]` would wait on a store-to-load
    // round trip per cell.
    let mut acc = 0u32;
    for v in start.iter_mut() {
        acc += *v;
        *v = acc;
    }
    let m = n_finite;
    // Every entry of `pos`, `pts` and `sorted_cell` is written below: stale contents are fine.
    let mut pos = resized(std::mem::take(&mut sc.pos), points.len(), 0);
    let mut pts = resized(std::mem::take(&mut sc.pts), m, [0.0; 2]);
    // Sparse grids with few empty cells are walked cell by cell; the others through the
    // sorted points, which need each one's cell.
    let walk_cells = sparse && n_cells <= 2 * m;
    let mut sorted_cell = resized(
        std::mem::take(&mut sc.sorted_cell),
        if walk_cells { 0 } else { m },
        0u32,
    );
    for (i, &k) in cell_ids.iter().enumerate() {
        if k != u32::MAX {
            let slot = &mut start[k as usize + 1];
            let j = *slot as usize;
            *slot += 1;
            pos[i] = j as u32;
            pts[j] = points[i];
            if !walk_cells {
                sorted_cell[j] = k;
            }
        } else {
            pos[i] = u32::MAX;
        }
    }
    let start_all = start;
    let start = &start_all[..n_cells + 1];
    let mut parent = std::mem::take(&mut sc.parent);
    parent.clear();
    parent.extend(0..m as u32);
    let mut uf = UnionFind { parent };
    // Linked pairs of the sparse grid, collected without a branch per test and joined after
    // the walk: a mispredicted branch per tested pair cost more than the tests themselves.
    let mut pairs = Pairs {
        buf: resized(
            std::mem::take(&mut sc.pairs),
            if walk_cells { 2 * m + 64 } else { 0 },
            [0; 2],
        ),
        len: 0,
    };
    // A cell of the sparse grid: this cell and the next one up (a cell's own pairs and the
    // (0, 1) pairs), then the next column, rows gy - 1 ..= gy + 1: two runs of sorted points.
    // The two runs of a sparse cell: this cell and the next one up (a cell's own pairs and
    // the (0, 1) pairs) end at `up_end`; the next column, rows gy - 1 ..= gy + 1, is `lo..hi`.
    let runs = |gx: usize, gy: usize, k: usize, e: usize| {
        let up_end = if gy + 1 < ny {
            start[k + 2] as usize
        } else {
            e
        };
        let (lo, hi) = if gx + 1 < nx {
            (
                start[k + ny - usize::from(gy > 0)] as usize,
                start[k + ny + 1 + usize::from(gy + 1 < ny)] as usize,
            )
        } else {
            (0, 0)
        };
        (up_end, lo, hi)
    };
    if walk_cells {
        for gx in 0..nx {
            let col0 = gx * ny;
            for gy in 0..ny {
                let k = col0 + gy;
                let (s, e) = (start[k] as usize, start[k + 1] as usize);
                if s < e {
                    let (up_end, lo, hi) = runs(gx, gy, k, e);
                    for a in s..e {
                        pairs.push_run(pts[a], tol2, a, a + 1, &pts[a + 1..up_end]);
                        pairs.push_run(pts[a], tol2, a, lo, &pts[lo..hi]);
                    }
                }
            }
        }
    }
    let mut s = if walk_cells { m } else { 0 };
    let (mut gx, mut col0) = (0usize, 0usize);
    while s < m {
        let k = sorted_cell[s] as usize;
        let e = start[k + 1] as usize;
        // Cells come in increasing index: advance the column instead of dividing.
        while k >= col0 + ny {
            col0 += ny;
            gx += 1;
        }
        let gy = k - col0;
        if sparse {
            // Few, mostly clustered points (a scan): testing and linking at once, with a's
            // root cached, is faster here than collecting pairs.
            let (up_end, lo, hi) = runs(gx, gy, k, e);
            for a in s..e {
                let mut ra = u32::MAX;
                for (first, run) in [(a + 1, &pts[a + 1..up_end]), (lo, &pts[lo..hi])] {
                    for (off, q) in run.iter().enumerate() {
                        let (dx, dy) = (pts[a][0] - q[0], pts[a][1] - q[1]);
                        if dx * dx + dy * dy <= tol2 {
                            if ra == u32::MAX {
                                ra = uf.find(a as u32);
                            }
                            let rb = uf.find((first + off) as u32);
                            if rb != ra {
                                let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                                uf.parent[hi as usize] = lo;
                                ra = lo;
                            }
                        }
                    }
                }
            }
        } else {
            for j in s + 1..e {
                uf.parent[j] = s as u32;
            }
            for &(dx, dy) in &FORWARD_5X5 {
                let (hx, hy) = (gx as i64 + dx, gy as i64 + dy);
                if hx >= nx as i64 || hy < 0 || hy >= ny as i64 {
                    continue;
                }
                let kn = hx as usize * ny + hy as usize;
                let (ns, ne) = (start[kn] as usize, start[kn + 1] as usize);
                if ns == ne {
                    continue;
                }
                // One set per cell: skip cells already in one cluster, else look for any
                // linked pair.
                let (ra, rb) = (uf.find(s as u32), uf.find(ns as u32));
                if ra != rb
                    && pts[s..e].iter().any(|p| {
                        pts[ns..ne].iter().any(|q| {
                            let (ddx, ddy) = (p[0] - q[0], p[1] - q[1]);
                            ddx * ddx + ddy * ddy <= tol2
                        })
                    })
                {
                    uf.union(ra, rb);
                }
            }
        }
        s = e;
    }
    // Pairs come grouped by their first point: its root is found once per group.
    let (mut last, mut ra) = (u32::MAX, 0);
    for &[a, b] in &pairs.buf[..pairs.len] {
        if a != last {
            (last, ra) = (a, uf.find(a));
        }
        let rb = uf.find(b);
        if rb != ra {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            uf.parent[hi as usize] = lo;
            ra = lo;
        }
    }
    // Sizes per root, then labels in order of each cluster's first point.
    let mut size = reuse(std::mem::take(&mut sc.size), m, 0u32);
    // A parent never has a larger index than its child (roots are the smallest members and
    // path halving only moves pointers down), so one forward pass flattens every path.
    for j in 0..m {
        let r = uf.parent[uf.parent[j] as usize];
        uf.parent[j] = r;
        size[r as usize] += 1;
    }
    const UNSET: i64 = -2;
    let mut label = reuse(std::mem::take(&mut sc.label), m, UNSET);
    let mut next = 0i64;
    let labels = pos
        .iter()
        .map(|&j| {
            if j == u32::MAX {
                return -1;
            }
            let r = uf.parent[j as usize] as usize;
            if label[r] == UNSET {
                let sz = size[r] as usize;
                label[r] = if sz >= limits.min_size && sz <= limits.max_size {
                    next += 1;
                    next - 1
                } else {
                    -1
                };
            }
            label[r]
        })
        .collect();
    SCRATCH.set(Scratch {
        start: start_all,
        cell_ids,
        pos,
        pts,
        sorted_cell,
        parent: uf.parent,
        pairs: pairs.buf,
        size,
        label,
    });
    Some(labels)
}

/// Euclidean clustering: single linkage at `tolerance` (m). Two points are linked when
/// `dx*dx + dy*dy <= tolerance*tolerance`, the test of scikit-learn's tree-based
/// `DBSCAN(eps=tolerance, min_samples=1)`, so pairs at exactly the tolerance are linked.
///
/// Points are binned in square cells of side a little under `tolerance / sqrt(2)` (by a
/// relative 1e-9), so that any two points of one cell are linked without a test; cells are
/// merged with union-find, comparing each cell with the cells up to two columns and rows
/// away and skipping pairs of cells already in one cluster, with an early exit at the first
/// linked pair. Dense data thus costs about one test per cell pair. When the points' bounding
/// box holds at most `max(8 N, 4096)` cells the grid is a dense array filled by a counting
/// sort (O(N)); otherwise occupied cells are found by sorting their keys (O(N log N)). The in-cell guarantee relies on `x / cell` being
/// exact to 1e-9 relative, i.e. on coordinates within about 1e6 tolerances of the origin.
/// Non-finite points get -1.
pub fn euclidean_clusters(
    points: &[[f64; 2]],
    tolerance: f64,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    check_tolerance(tolerance)?;
    limits.check()?;
    check_len(points.len())?;
    let cell = tolerance / std::f64::consts::SQRT_2 * (1.0 - 1e-9);
    let tol2 = tolerance * tolerance;
    if let Some(labels) = dense_labels(points, tolerance, cell, limits) {
        return Ok(labels);
    }
    let (order, cells) = bin_points(points, cell);
    let pts: Vec<[f64; 2]> = order.iter().map(|&i| points[i as usize]).collect();
    let mut uf = UnionFind::new(cells.len());
    // Bounding box of each cell's points: cell pairs farther apart than the tolerance are
    // rejected without testing their points.
    let boxes: Vec<[f64; 4]> = cells
        .iter()
        .map(|&(_, _, s, e)| {
            pts[s..e]
                .iter()
                .fold([f64::MAX, f64::MIN, f64::MAX, f64::MIN], |b, p| {
                    [
                        b[0].min(p[0]),
                        b[1].max(p[0]),
                        b[2].min(p[1]),
                        b[3].max(p[1]),
                    ]
                })
        })
        .collect();
    let linked = |a: usize, b: usize| {
        let (ba, bb) = (boxes[a], boxes[b]);
        let gx = (bb[0] - ba[1]).max(ba[0] - bb[1]).max(0.0);
        let gy = (bb[2] - ba[3]).max(ba[2] - bb[3]).max(0.0);
        if gx * gx + gy * gy > tol2 {
            return false;
        }
        let ((sa, ea), (sb, eb)) = ((cells[a].2, cells[a].3), (cells[b].2, cells[b].3));
        pts[sa..ea].iter().any(|p| {
            pts[sb..eb].iter().any(|q| {
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                dx * dx + dy * dy <= tol2
            })
        })
    };
    let try_link = |uf: &mut UnionFind, a: usize, b: usize| {
        let (ra, rb) = (uf.find(a as u32), uf.find(b as u32));
        if ra != rb && linked(a, b) {
            uf.union(ra, rb);
        }
    };
    // Cells are visited in (cx, cy) order, so the first candidate cell of each of the next
    // two columns only moves forward: one pointer per column offset, no search.
    let mut first = [0usize; 2];
    for ci in 0..cells.len() {
        let (cx, cy) = (cells[ci].0, cells[ci].1);
        // Same column: the next cells up to two rows above.
        let mut j = ci + 1;
        while j < cells.len() && cells[j].0 == cx && cells[j].1 <= cy.saturating_add(2) {
            try_link(&mut uf, ci, j);
            j += 1;
        }
        // The next two columns, rows cy - 2 ..= cy + 2.
        for (dx, j0) in (1i64..=2).zip(first.iter_mut()) {
            let Some(nx) = cx.checked_add(dx) else {
                break;
            };
            let lo = (nx, cy.saturating_sub(2));
            while *j0 < cells.len() && (cells[*j0].0, cells[*j0].1) < lo {
                *j0 += 1;
            }
            let mut j = *j0;
            while j < cells.len() && cells[j].0 == nx && cells[j].1 <= cy.saturating_add(2) {
                try_link(&mut uf, ci, j);
                j += 1;
            }
        }
    }
    // Every point takes its cell's root, keyed by the smallest original index of the set.
    let mut min_index = vec![u32::MAX; cells.len()];
    for (c, &(_, _, s, e)) in cells.iter().enumerate() {
        let r = uf.find(c as u32) as usize;
        let m = order[s..e].iter().copied().min().unwrap_or(u32::MAX);
        min_index[r] = min_index[r].min(m);
    }
    let mut roots = vec![u32::MAX; points.len()];
    for (c, &(_, _, s, e)) in cells.iter().enumerate() {
        let key = min_index[uf.find(c as u32) as usize];
        for &i in &order[s..e] {
            roots[i as usize] = key;
        }
    }
    Ok(relabel(&roots, limits))
}

/// Valid returns of an ordered scan as points in the robot frame, with the precomputed
/// cosines and sines of the beam angles and of the sensor mount angle: returns the points
/// (`x + c (r cos a) - s (r sin a)`, `y + s (r cos a) + c (r sin a)`, evaluated left to
/// right) and the beam index of each. A return is valid when finite and within
/// `[min_range, max_range]`.
pub fn scan_points(
    ranges: &[f64],
    cos_a: &[f64],
    sin_a: &[f64],
    min_range: f64,
    max_range: f64,
    mount: [f64; 4],
) -> Result<(Vec<[f64; 2]>, Vec<usize>)> {
    if cos_a.len() != ranges.len() || sin_a.len() != ranges.len() {
        return Err(invalid!(
            "ranges, cosines and sines must have the same length, got {}, {} and {}",
            ranges.len(),
            cos_a.len(),
            sin_a.len()
        ));
    }
    let [x, y, c, s] = mount;
    let mut pts = Vec::with_capacity(ranges.len());
    let mut beams = Vec::with_capacity(ranges.len());
    for (i, &r) in ranges.iter().enumerate() {
        if r.is_finite() && r >= min_range && r <= max_range {
            let (px, py) = (r * cos_a[i], r * sin_a[i]);
            pts.push([x + c * px - s * py, y + s * px + c * py]);
            beams.push(i);
        }
    }
    Ok((pts, beams))
}

/// The paper's K-NN clustering baseline: each finite point is linked to those of its `k`
/// nearest other points that lie within `tolerance` (inclusive, squared test as in
/// [`euclidean_clusters`]); clusters are the connected components of these (undirected)
/// links. When `k >= N - 1` every other point is a candidate and the result equals
/// [`euclidean_clusters`]. Neighbour ties at equal distance are broken by the smaller index.
pub fn knn_clusters(
    points: &[[f64; 2]],
    k: usize,
    tolerance: f64,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    check_tolerance(tolerance)?;
    limits.check()?;
    check_len(points.len())?;
    if k < 1 {
        return Err(invalid!("k must be >= 1, got {k}"));
    }
    let index: Vec<u32> = (0..points.len() as u32)
        .filter(|&i| finite(&points[i as usize]))
        .collect();
    let pts: Vec<[f64; 2]> = index.iter().map(|&i| points[i as usize]).collect();
    let tree = KdTree::new(&pts)?;
    let tol2 = tolerance * tolerance;
    let mut uf = UnionFind::new(pts.len());
    let kk = (k + 1).min(pts.len());
    let mut buf = Vec::with_capacity(2 * kk);
    for (a, &q) in pts.iter().enumerate() {
        tree.nearest_into(q, kk, &mut buf);
        for &(d2, b) in &buf {
            if d2 > tol2 {
                break;
            }
            if b != a {
                uf.union(a as u32, b as u32);
            }
        }
    }
    let mut roots = vec![u32::MAX; points.len()];
    for (a, &i) in index.iter().enumerate() {
        // The root is the smallest compact index of the set, whose original index is also
        // the set's smallest, since `index` is increasing.
        roots[i as usize] = index[uf.find(a as u32) as usize];
    }
    Ok(relabel(&roots, limits))
}

/// Parameters of the adaptive breakpoint detector (Borges and Aldon 2004).
#[derive(Debug, Clone, Copy)]
pub struct JumpParams {
    /// Worst incidence angle (rad) of a surface still seen as continuous, `0 < lambda < pi`.
    pub lambda: f64,
    /// Range noise standard deviation (m); the threshold adds `3 * sigma`.
    pub sigma: f64,
    /// Whether the scan covers a full turn, so that the last and first beams are neighbours.
    pub wrap: bool,
}

/// Jump-distance segmentation of an ordered scan. Consecutive valid returns `p_{n-1}`, `p_n`
/// (ranges `r`, beam angles `phi`) stay in one segment when
/// `|p_n - p_{n-1}| <= r_{n-1} * sin(dphi) / sin(lambda - dphi) + 3 sigma` with
/// `dphi = |phi_n - phi_{n-1}|` (the Borges-Aldon adaptive threshold, where the smaller range
/// is used as `r_{n-1}` so the test is symmetric); a gap `dphi >= lambda` always breaks.
/// Invalid beams (non-finite or non-positive range) get -1 and are skipped, so a dropout
/// does not split a surface. With `wrap`, the last and first valid returns are tested too.
pub fn jump_segments(
    ranges: &[f64],
    angles: &[f64],
    params: JumpParams,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    if ranges.len() != angles.len() {
        return Err(invalid!(
            "ranges and angles must have the same length, got {} and {}",
            ranges.len(),
            angles.len()
        ));
    }
    check_len(ranges.len())?;
    if !(params.lambda > 0.0 && params.lambda < std::f64::consts::PI) {
        return Err(invalid!("lambda must be in (0, pi), got {}", params.lambda));
    }
    if !(params.sigma.is_finite() && params.sigma >= 0.0) {
        return Err(invalid!(
            "sigma must be finite and >= 0, got {}",
            params.sigma
        ));
    }
    if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
        return Err(invalid!("angles[{i}] is not finite"));
    }
    limits.check()?;
    let valid: Vec<usize> = (0..ranges.len())
        .filter(|&i| ranges[i].is_finite() && ranges[i] > 0.0)
        .collect();
    let continuous = |i: usize, j: usize| {
        let (ri, rj) = (ranges[i], ranges[j]);
        let (ai, aj) = (angles[i], angles[j]);
        // Angular gap on the circle, so that wrap-around pairs are measured correctly.
        let mut dphi = (aj - ai).abs() % (2.0 * std::f64::consts::PI);
        if dphi > std::f64::consts::PI {
            dphi = 2.0 * std::f64::consts::PI - dphi;
        }
        if dphi >= params.lambda {
            return false;
        }
        let dmax = ri.min(rj) * dphi.sin() / (params.lambda - dphi).sin() + 3.0 * params.sigma;
        let (dx, dy) = (rj * aj.cos() - ri * ai.cos(), rj * aj.sin() - ri * ai.sin());
        (dx * dx + dy * dy).sqrt() <= dmax
    };
    let mut roots = vec![u32::MAX; ranges.len()];
    let mut root = u32::MAX;
    for (w, &i) in valid.iter().enumerate() {
        if w == 0 || !continuous(valid[w - 1], i) {
            root = i as u32;
        }
        roots[i] = root;
    }
    if params.wrap && valid.len() > 1 {
        let (first, last) = (valid[0], valid[valid.len() - 1]);
        let last_root = roots[last];
        if last_root != roots[first] && continuous(last, first) {
            // The last segment is the start of the first one.
            for &i in valid.iter().rev() {
                if roots[i] != last_root {
                    break;
                }
                roots[i] = roots[first];
            }
        }
    }
    Ok(relabel(&roots, limits))
}

/// How many ends (0, 1 or 2) of each cluster `0..=max(labels)` of an ordered scan are free.
///
/// A cluster's ends are its first and last beams around the circle, the largest cyclic gap
/// between its beams being its outside. An end is free when the beam beyond it has no
/// return (non-finite range) or returns more than `margin` (m) farther: the outline really
/// ends there, rather than being hidden by something closer or continuing into another
/// surface. `labels[i] < 0` marks beams in no cluster.
pub fn free_ends(ranges: &[f64], labels: &[i64], margin: f64) -> Result<Vec<i64>> {
    if ranges.len() != labels.len() {
        return Err(invalid!(
            "ranges and labels must have the same length, got {} and {}",
            ranges.len(),
            labels.len()
        ));
    }
    if !(margin.is_finite() && margin > 0.0) {
        return Err(invalid!("margin must be finite and > 0, got {margin}"));
    }
    let b = ranges.len();
    let n_c = labels
        .iter()
        .copied()
        .max()
        .map_or(0, |m| (m + 1).max(0) as usize);
    if n_c > b {
        return Err(invalid!("labels must be < the number of beams"));
    }
    // Beams of each cluster in increasing order, by a counting sort.
    let mut start = vec![0usize; n_c + 1];
    for &l in labels.iter().filter(|&&l| l >= 0) {
        start[l as usize + 1] += 1;
    }
    for c in 0..n_c {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut beams = vec![0usize; start[n_c]];
    for (i, &l) in labels.iter().enumerate().filter(|(_, &l)| l >= 0) {
        beams[fill[l as usize]] = i;
        fill[l as usize] += 1;
    }
    let free = |end: usize, beyond: usize| {
        let r = ranges[beyond];
        !r.is_finite() || r > ranges[end] + margin
    };
    Ok((0..n_c)
        .map(|c| {
            let bs = &beams[start[c]..start[c + 1]];
            let Some(&last) = bs.last() else {
                return 0;
            };
            // Largest cyclic gap: after `hi` comes `lo`, the cluster's outside between them.
            let (mut hi, mut lo, mut gap) = (last, bs[0], bs[0] + b - last);
            for w in bs.windows(2) {
                if w[1] - w[0] > gap {
                    (hi, lo, gap) = (w[0], w[1], w[1] - w[0]);
                }
            }
            i64::from(free(lo, (lo + b - 1) % b)) + i64::from(free(hi, (hi + 1) % b))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_single_linkage(points: &[[f64; 2]], tol: f64) -> Vec<i64> {
        let n = points.len();
        let mut uf = UnionFind::new(n);
        for a in 0..n {
            for b in a + 1..n {
                let (dx, dy) = (points[a][0] - points[b][0], points[a][1] - points[b][1]);
                if dx * dx + dy * dy <= tol * tol {
                    uf.union(a as u32, b as u32);
                }
            }
        }
        let roots: Vec<u32> = (0..n as u32).map(|i| uf.find(i)).collect();
        relabel(&roots, SizeLimits::default())
    }

    fn lcg(n: usize, seed: u64, scale: f64) -> Vec<[f64; 2]> {
        crate::testing::Lcg(seed).points(n, -scale / 2.0, scale)
    }

    #[test]
    fn euclidean_matches_brute_force() {
        for seed in 0..20 {
            let pts = lcg(300, seed, 10.0);
            for tol in [0.1, 0.37, 1.0] {
                let got = euclidean_clusters(&pts, tol, SizeLimits::default()).unwrap();
                assert_eq!(
                    got,
                    brute_single_linkage(&pts, tol),
                    "seed {seed} tol {tol}"
                );
            }
        }
    }

    #[test]
    fn pairs_exactly_at_the_tolerance_are_linked() {
        // 3-4-5 triangle scaled to the exact binary fractions 0.375, 0.5, 0.625.
        let pts = [[0.0, 0.0], [0.375, 0.5], [5.0, 5.0], [5.625, 5.0]];
        let got = euclidean_clusters(&pts, 0.625, SizeLimits::default()).unwrap();
        assert_eq!(got, vec![0, 0, 1, 1]);
        let got = euclidean_clusters(&pts, 0.624, SizeLimits::default()).unwrap();
        assert_eq!(got, vec![0, 1, 2, 3]);
    }

    #[test]
    fn labels_follow_first_points_and_sizes_filter() {
        let pts = [
            [10.0, 0.0],
            [0.0, 0.0],
            [10.1, 0.0],
            [f64::NAN, 0.0],
            [0.05, 0.0],
            [10.2, 0.0],
        ];
        let got = euclidean_clusters(&pts, 0.11, SizeLimits::default()).unwrap();
        assert_eq!(got, vec![0, 1, 0, -1, 1, 0]);
        let limits = SizeLimits {
            min_size: 3,
            max_size: 10,
        };
        let got = euclidean_clusters(&pts, 0.11, limits).unwrap();
        assert_eq!(got, vec![0, -1, 0, -1, -1, 0]);
    }

    #[test]
    fn knn_with_large_k_equals_euclidean() {
        let pts = lcg(200, 5, 5.0);
        let e = euclidean_clusters(&pts, 0.4, SizeLimits::default()).unwrap();
        let k = knn_clusters(&pts, 500, 0.4, SizeLimits::default()).unwrap();
        assert_eq!(e, k);
        // With k = 1 a point links only to its nearest neighbour: never more merging.
        let k1 = knn_clusters(&pts, 1, 0.4, SizeLimits::default()).unwrap();
        let clusters = |l: &[i64]| l.iter().max().map_or(0, |m| m + 1);
        assert!(clusters(&k1) >= clusters(&e));
    }

    #[test]
    fn jump_segments_split_at_a_depth_jump_and_wrap() {
        let n = 360;
        let angles: Vec<f64> = (0..n)
            .map(|i| -std::f64::consts::PI + i as f64 * 2.0 * std::f64::consts::PI / n as f64)
            .collect();
        let mut ranges = vec![3.0; n];
        for r in &mut ranges[100..120] {
            *r = 1.5;
        }
        ranges[200] = f64::INFINITY;
        let params = JumpParams {
            lambda: 10f64.to_radians(),
            sigma: 0.01,
            wrap: true,
        };
        let got = jump_segments(&ranges, &angles, params, SizeLimits::default()).unwrap();
        assert_eq!(got[0], 0);
        assert_eq!(got[100], 1);
        assert_eq!(got[120], 0);
        assert_eq!(got[200], -1);
        assert_eq!(got[n - 1], 0);
        let no_wrap = JumpParams {
            wrap: false,
            ..params
        };
        let got = jump_segments(&ranges, &angles, no_wrap, SizeLimits::default()).unwrap();
        assert_eq!((got[0], got[100], got[120], got[n - 1]), (0, 1, 2, 2));
    }

    #[test]
    fn free_ends_of_occluded_and_free_clusters() {
        let r = [5.0, 5.0, 5.0, 2.0, 2.0, 2.0, 5.0, 5.0, 1.0, 1.0, 5.0, 5.0];
        let l = [0, 0, 0, 1, 1, 1, 0, 0, 2, 2, 0, 0];
        assert_eq!(free_ends(&r, &l, 0.1).unwrap(), vec![0, 2, 2]);
        // A cluster across the wrap-around, and one beam with no return beside it.
        let r = [2.0, 2.0, 5.0, 5.0, f64::INFINITY, 5.0, 2.0, 2.0];
        let l = [0, 0, 1, 1, -1, 1, 0, 0];
        assert_eq!(free_ends(&r, &l, 0.1).unwrap(), vec![2, 0]);
        assert!(free_ends(&r, &l[..3], 0.1).is_err());
        assert!(free_ends(&r, &l, 0.0).is_err());
    }

    #[test]
    fn scan_points_keeps_valid_returns_in_the_robot_frame() {
        let ranges = [1.0, f64::INFINITY, 0.05, 2.0, 11.0];
        let angles = [0.0f64, 0.5, 1.0, std::f64::consts::FRAC_PI_2, 2.0];
        let (cos_a, sin_a): (Vec<f64>, Vec<f64>) =
            angles.iter().map(|a| (a.cos(), a.sin())).unzip();
        // Sensor at (0.5, -0.25) turned by 90 degrees: (u, v) -> (0.5 - v, -0.25 + u).
        let mount = [0.5, -0.25, 0.0, 1.0];
        let (pts, beams) = scan_points(&ranges, &cos_a, &sin_a, 0.1, 10.0, mount).unwrap();
        assert_eq!(beams, vec![0, 3]);
        let want = [[0.5, 0.75], [-1.5, -0.25]];
        for (p, w) in pts.iter().zip(want) {
            assert!(
                (p[0] - w[0]).abs() < 1e-12 && (p[1] - w[1]).abs() < 1e-12,
                "{p:?} vs {w:?}"
            );
        }
        assert!(scan_points(&ranges, &cos_a[..2], &sin_a, 0.1, 10.0, mount).is_err());
    }

    #[test]
    fn dense_grid_runs_at_the_grid_edges_match_brute_force() {
        // Points on a few grid lines of the tolerance (first and last rows and columns),
        // sparse and dense, so neighbour runs are clipped at every edge.
        for (n, side) in [(40usize, 1.0), (400, 1.0), (60, 3.0)] {
            let mut pts = lcg(n, 7, side);
            pts.extend([
                [0.0, 0.0],
                [side, side],
                [0.0, side],
                [side, 0.0],
                [0.3, 0.0],
                [0.0, 0.3],
            ]);
            for tol in [0.1, 0.3] {
                let got = euclidean_clusters(&pts, tol, SizeLimits::default()).unwrap();
                assert_eq!(
                    got,
                    brute_single_linkage(&pts, tol),
                    "n {n} side {side} tol {tol}"
                );
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        let l = SizeLimits::default();
        assert!(euclidean_clusters(&[[0.0, 0.0]], 0.0, l).is_err());
        assert!(euclidean_clusters(&[[0.0, 0.0]], f64::NAN, l).is_err());
        assert!(knn_clusters(&[[0.0, 0.0]], 0, 1.0, l).is_err());
        let bad = SizeLimits {
            min_size: 0,
            max_size: 1,
        };
        assert!(euclidean_clusters(&[[0.0, 0.0]], 1.0, bad).is_err());
        assert!(euclidean_clusters(&[], 1.0, l).unwrap().is_empty());
        assert_eq!(
            euclidean_clusters(&[[1.0, 1.0]; 4], 1.0, l).unwrap(),
            vec![0; 4]
        );
    }
}
