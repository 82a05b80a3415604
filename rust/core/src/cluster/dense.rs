//! Single linkage on a dense grid, for points whose bounding box holds few enough cells: a
//! counting sort puts the points in cell order and neighbours are found by index.
//!
//! Sparse data (under two points per tolerance square) uses cells a little larger than the
//! tolerance, so that linked points are at most one cell apart: a cell's points are tested
//! against the rest of its cell and the next cell of its column (one contiguous run of the
//! sorted points), then against the three cells of the next column (another run). With at
//! most two cells per point, all cells are walked and the linked pairs collected without a
//! branch per test, then joined; otherwise (scans) the occupied cells are walked through the
//! sorted points and each linked pair joined at once. Denser data uses cells of
//! `small_cell` (see [`super::euclidean_clusters`]), whose points are all linked, and the
//! forward half of the 5 x 5 neighbourhood, skipping cell pairs already in one cluster and
//! stopping at the first linked pair.

use super::union_find::UnionFind;
use super::{finite, SizeLimits};
use crate::se2::floor_i64;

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

    /// Joins every pair. Pairs come grouped by their first point: its root is found once
    /// per group.
    fn join(&self, uf: &mut UnionFind) {
        let (mut last, mut ra) = (u32::MAX, 0);
        for &[a, b] in &self.buf[..self.len] {
            if a != last {
                (last, ra) = (a, uf.find(a));
            }
            let rb = uf.find(b);
            ra = uf.link(ra, rb);
        }
    }
}

/// The bounding box of the finite points, and their number.
struct Bounds {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    n: usize,
}

fn bounds(points: &[[f64; 2]]) -> Bounds {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut n = 0usize;
    for p in points.iter().filter(|p| finite(p)) {
        x0 = if p[0] < x0 { p[0] } else { x0 };
        x1 = if p[0] > x1 { p[0] } else { x1 };
        y0 = if p[1] < y0 { p[1] } else { y0 };
        y1 = if p[1] > y1 { p[1] } else { y1 };
        n += 1;
    }
    Bounds { x0, x1, y0, y1, n }
}

/// The points sorted into the cells of a dense `nx` x `ny` grid (cell `k = gx * ny + gy`).
struct Grid {
    nx: usize,
    ny: usize,
    /// `start[k]..start[k + 1]` are the sorted positions of cell `k`'s points (two entries
    /// more than cells: the counting sort's shifted counts).
    start: Vec<u32>,
    /// Sorted position of each input point, `u32::MAX` for non-finite ones.
    pos: Vec<u32>,
    /// The finite points in sorted order (input order within a cell).
    pts: Vec<[f64; 2]>,
    /// Cell of each sorted point; empty when the grid is walked cell by cell.
    sorted_cell: Vec<u32>,
    /// Cell of each input point (scratch, kept for its allocation).
    cell_ids: Vec<u32>,
}

impl Grid {
    /// Counting sort of `points` into cells of side `cell` over `b`; `None` when the grid
    /// would hold more than `max(8 N, 4096)` cells. `with_cells` keeps each sorted point's
    /// cell (for walks through the sorted points).
    fn sort(
        points: &[[f64; 2]],
        b: &Bounds,
        cell: f64,
        sc: &mut Scratch,
        with_cells: impl Fn(usize) -> bool,
    ) -> Option<Grid> {
        // Multiplying by the inverse instead of dividing moves a coordinate by under 1e-15
        // relative, far inside the cells' 1e-9 margin.
        let inv = 1.0 / cell;
        let (x0, y0) = (floor_i64(b.x0 * inv), floor_i64(b.y0 * inv));
        let nx = floor_i64(b.x1 * inv).checked_sub(x0)?.checked_add(1)? as u64;
        let ny = floor_i64(b.y1 * inv).checked_sub(y0)?.checked_add(1)? as u64;
        if nx.checked_mul(ny)? > (8 * points.len()).max(4096) as u64 {
            return None;
        }
        let (nx, ny) = (nx as usize, ny as usize);
        let n_cells = nx * ny;
        // Cell index per point (u32::MAX: not finite; the clamp is only a guard), counted at
        // start[k + 2]; the scatter below bumps start[k + 1], which leaves start[k] at the
        // first sorted position of cell k. Points keep their input order within a cell.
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
        // Running sum in a register: `start[k] += start[k - 1]` would wait on a
        // store-to-load round trip per cell.
        let mut acc = 0u32;
        for v in start.iter_mut() {
            acc += *v;
            *v = acc;
        }
        let m = b.n;
        let keep_cells = with_cells(n_cells);
        // Every entry of `pos`, `pts` and `sorted_cell` is written below: stale contents
        // are fine.
        let mut pos = resized(std::mem::take(&mut sc.pos), points.len(), 0);
        let mut pts = resized(std::mem::take(&mut sc.pts), m, [0.0; 2]);
        let mut sorted_cell = resized(
            std::mem::take(&mut sc.sorted_cell),
            if keep_cells { m } else { 0 },
            0u32,
        );
        for (i, &k) in cell_ids.iter().enumerate() {
            if k != u32::MAX {
                let slot = &mut start[k as usize + 1];
                let j = *slot as usize;
                *slot += 1;
                pos[i] = j as u32;
                pts[j] = points[i];
                if keep_cells {
                    sorted_cell[j] = k;
                }
            } else {
                pos[i] = u32::MAX;
            }
        }
        Some(Grid {
            nx,
            ny,
            start,
            pos,
            pts,
            sorted_cell,
            cell_ids,
        })
    }

    /// The two runs of sorted points a point of sparse cell `k = (gx, gy)` (points up to
    /// `e`) is tested against: this cell and the next one up end at `up_end` (a cell's own
    /// pairs and the (0, 1) pairs); the next column, rows `gy - 1 ..= gy + 1`, is `lo..hi`.
    #[inline]
    fn runs(&self, gx: usize, gy: usize, k: usize, e: usize) -> (usize, usize, usize) {
        let (start, nx, ny) = (&self.start, self.nx, self.ny);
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
    }

    /// Every cell of the sparse grid in index order, its linked pairs collected in `pairs`.
    fn collect_sparse_pairs(&self, tol2: f64, pairs: &mut Pairs) {
        let pts = &self.pts;
        for gx in 0..self.nx {
            let col0 = gx * self.ny;
            for gy in 0..self.ny {
                let k = col0 + gy;
                let (s, e) = (self.start[k] as usize, self.start[k + 1] as usize);
                if s < e {
                    let (up_end, lo, hi) = self.runs(gx, gy, k, e);
                    for a in s..e {
                        pairs.push_run(pts[a], tol2, a, a + 1, &pts[a + 1..up_end]);
                        pairs.push_run(pts[a], tol2, a, lo, &pts[lo..hi]);
                    }
                }
            }
        }
    }

    /// Calls `f(gx, gy, k, s, e)` for each occupied cell `k = (gx, gy)` holding the sorted
    /// points `s..e`, in index order (needs `sorted_cell`).
    #[inline]
    fn for_each_occupied(&self, mut f: impl FnMut(usize, usize, usize, usize, usize)) {
        let m = self.pts.len();
        let (mut s, mut gx, mut col0) = (0usize, 0usize, 0usize);
        while s < m {
            let k = self.sorted_cell[s] as usize;
            let e = self.start[k + 1] as usize;
            // Cells come in increasing index: advance the column instead of dividing.
            while k >= col0 + self.ny {
                col0 += self.ny;
                gx += 1;
            }
            f(gx, k - col0, k, s, e);
            s = e;
        }
    }

    /// The sparse grid through its occupied cells (few, mostly clustered points: a scan),
    /// each linked pair joined at once with the first point's root cached, which is faster
    /// here than collecting pairs.
    fn link_sparse(&self, tol2: f64, uf: &mut UnionFind) {
        let pts = &self.pts;
        self.for_each_occupied(|gx, gy, k, s, e| {
            let (up_end, lo, hi) = self.runs(gx, gy, k, e);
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
                            ra = uf.link(ra, rb);
                        }
                    }
                }
            }
        });
    }

    /// The dense grid: a cell's points are one set; cells are joined over the forward half
    /// of the 5 x 5 neighbourhood, skipping pairs already in one set and stopping at the
    /// first linked pair of points.
    fn link_dense(&self, tol2: f64, uf: &mut UnionFind) {
        let (pts, start, nx, ny) = (&self.pts, &self.start, self.nx, self.ny);
        self.for_each_occupied(|gx, gy, _, s, e| {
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
                let (ra, rb) = (uf.find(s as u32), uf.find(ns as u32));
                if ra != rb
                    && pts[s..e].iter().any(|p| {
                        pts[ns..ne].iter().any(|q| {
                            let (ddx, ddy) = (p[0] - q[0], p[1] - q[1]);
                            ddx * ddx + ddy * ddy <= tol2
                        })
                    })
                {
                    uf.link(ra, rb);
                }
            }
        });
    }
}

/// Single linkage at `tolerance` on a dense grid (see the module docs); `small_cell` is the
/// cell of dense data, whose points are all linked. Returns the labels as
/// [`super::relabel`] numbers them; `None` when the grid would be too large.
pub(super) fn dense_labels(
    points: &[[f64; 2]],
    tolerance: f64,
    small_cell: f64,
    limits: SizeLimits,
) -> Option<Vec<i64>> {
    let tol2 = tolerance * tolerance;
    let b = bounds(points);
    if b.n == 0 {
        return Some(vec![-1; points.len()]);
    }
    let m = b.n;
    let area = ((b.x1 - b.x0).max(tolerance) * (b.y1 - b.y0).max(tolerance)).max(tol2);
    let sparse = m as f64 * tol2 / area < 2.0;
    let cell = if sparse {
        tolerance * (1.0 + 1e-9)
    } else {
        small_cell
    };
    let mut sc = SCRATCH.take();
    // Sparse grids with few empty cells are walked cell by cell; the others through the
    // sorted points, which need each one's cell.
    let walk_cells = |n_cells: usize| sparse && n_cells <= 2 * m;
    let Some(grid) = Grid::sort(points, &b, cell, &mut sc, |n| !walk_cells(n)) else {
        SCRATCH.set(sc);
        return None;
    };
    let mut uf = UnionFind::reusing(std::mem::take(&mut sc.parent), m);
    let by_cells = walk_cells(grid.nx * grid.ny);
    // Linked pairs of the sparse grid, collected without a branch per test and joined after
    // the walk: a mispredicted branch per tested pair cost more than the tests themselves.
    let mut pairs = Pairs {
        buf: resized(
            std::mem::take(&mut sc.pairs),
            if by_cells { 2 * m + 64 } else { 0 },
            [0; 2],
        ),
        len: 0,
    };
    if by_cells {
        grid.collect_sparse_pairs(tol2, &mut pairs);
        pairs.join(&mut uf);
    } else if sparse {
        grid.link_sparse(tol2, &mut uf);
    } else {
        grid.link_dense(tol2, &mut uf);
    }
    uf.flatten();
    let mut size = reuse(std::mem::take(&mut sc.size), m, 0u32);
    for &r in &uf.parent {
        size[r as usize] += 1;
    }
    let mut label = reuse(std::mem::take(&mut sc.label), m, UNSET);
    let labels = labels_by_first_point(&grid.pos, &uf.parent, &size, &mut label, limits);
    SCRATCH.set(Scratch {
        start: grid.start,
        cell_ids: grid.cell_ids,
        pos: grid.pos,
        pts: grid.pts,
        sorted_cell: grid.sorted_cell,
        parent: uf.parent,
        pairs: pairs.buf,
        size,
        label,
    });
    Some(labels)
}

/// A root without a label yet.
const UNSET: i64 = -2;

/// Labels of the input points in order of each cluster's first point, from the sorted
/// position `pos` of each point and the flattened `root` of each sorted point; clusters
/// whose `size` is outside `limits` get -1. `label` holds [`UNSET`] per root.
fn labels_by_first_point(
    pos: &[u32],
    root: &[u32],
    size: &[u32],
    label: &mut [i64],
    limits: SizeLimits,
) -> Vec<i64> {
    let mut next = 0i64;
    pos.iter()
        .map(|&j| {
            if j == u32::MAX {
                return -1;
            }
            let r = root[j as usize] as usize;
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
        .collect()
}
