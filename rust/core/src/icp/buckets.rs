//! The uniform bucket grid behind the nearest-point search of an ICP target.

use crate::se2::floor_i64;

/// Nearest-neighbour lookup for correspondences: the points bucketed in a uniform grid
/// (compressed rows) and stored in cell order, so that the cells of one grid row are one
/// contiguous run of points. Searched ring by ring outwards from the query's cell; within
/// the ICP gate this visits a handful of points with no allocation, several times faster
/// than a general k-NN query.
#[derive(Debug, Clone)]
pub(super) struct Buckets {
    pub(super) lower: [f64; 2],
    pub(super) cell: f64,
    pub(super) dims: [i64; 2],
    /// `start[c]..start[c + 1]` indexes `pts` and `ids` for cell `c`.
    pub(super) start: Vec<u32>,
    /// The points in cell order.
    pub(super) pts: Vec<[f64; 2]>,
    /// `ids[k]`: the index in the caller's array of `pts[k]`.
    pub(super) ids: Vec<u32>,
}

/// Bucket size (m) of a compact target: a fine grid visits fewer points per query.
const FINE_BUCKET: f64 = 0.05;
/// Bucket size (m) of a sparse one (whose fine grid would be mostly empty cells, costly to
/// build); grown for very large targets so the grid stays below ~4M cells.
const BUCKET: f64 = 0.1;
/// A target gets the fine grid while it has at most this many cells per point.
const FINE_CELLS_PER_POINT: f64 = 32.0;

impl Buckets {
    pub(super) fn new(points: &[[f64; 2]]) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let fine_cells =
            ((hi[0] - lo[0]) / FINE_BUCKET + 1.0) * ((hi[1] - lo[1]) / FINE_BUCKET + 1.0);
        let cell = if fine_cells <= FINE_CELLS_PER_POINT * points.len() as f64 {
            FINE_BUCKET
        } else {
            BUCKET.max(extent / 2048.0)
        };
        let dims = [
            ((hi[0] - lo[0]) / cell) as i64 + 1,
            ((hi[1] - lo[1]) / cell) as i64 + 1,
        ];
        let n_cells = (dims[0] * dims[1]) as usize;
        let key = |p: &[f64; 2]| {
            let i = (((p[0] - lo[0]) / cell) as i64).clamp(0, dims[0] - 1);
            let j = (((p[1] - lo[1]) / cell) as i64).clamp(0, dims[1] - 1);
            (j * dims[0] + i) as usize
        };
        // A counting sort in one array: cell c counted at c + 2, summed (a running total in a
        // register, not a chain through memory), then each point placed at `start[c + 1]`,
        // which it advances: afterwards `start[c]` is where cell c begins.
        let mut start = vec![0u32; n_cells + 2];
        let cells: Vec<usize> = points.iter().map(key).collect();
        for &c in &cells {
            start[c + 2] += 1;
        }
        let mut total = 0;
        for v in start.iter_mut() {
            total += *v;
            *v = total;
        }
        let mut ids = vec![0u32; points.len()];
        let mut pts = vec![[0.0; 2]; points.len()];
        for (idx, (p, &c)) in points.iter().zip(&cells).enumerate() {
            let at = start[c + 1] as usize;
            ids[at] = idx as u32;
            pts[at] = *p;
            start[c + 1] += 1;
        }
        start.truncate(n_cells + 1);
        Buckets {
            lower: lo,
            cell,
            dims,
            start,
            pts,
            ids,
        }
    }

    /// The points of cells `i0..=i1` of row `j` (clipped to the grid) as a range of `pts`.
    #[inline]
    pub(super) fn row_span(&self, j: i64, i0: i64, i1: i64) -> std::ops::Range<usize> {
        let (a, b) = (i0.max(0), i1.min(self.dims[0] - 1));
        if j < 0 || j >= self.dims[1] || a > b {
            return 0..0;
        }
        let row = j * self.dims[0];
        self.start[(row + a) as usize] as usize..self.start[(row + b + 1) as usize] as usize
    }

    /// Nearest point within `gate` of `q` as (squared distance, position in `pts`); ties go
    /// to the smaller caller index.
    pub(super) fn nearest(&self, q: [f64; 2], gate: f64) -> Option<(f64, usize)> {
        let (ui, uj) = (
            (q[0] - self.lower[0]) / self.cell,
            (q[1] - self.lower[1]) / self.cell,
        );
        // `floor` is a libm call without SSE4.1; a query outside the i64 range (where the
        // saturated value differs from the float one) is rejected below either way.
        let (fi, fj) = (floor_i64(ui) as f64, floor_i64(uj) as f64);
        let rings = -floor_i64(-(gate / self.cell)) + 1;
        // A query farther than the gate outside the grid has no neighbour (and this keeps
        // the cell arithmetic far from overflow).
        let r = rings as f64;
        if !(fi >= -r - 1.0
            && fj >= -r - 1.0
            && fi <= self.dims[0] as f64 + r
            && fj <= self.dims[1] as f64 + r)
        {
            return None;
        }
        let (ci, cj) = (fi as i64, fj as i64);
        let (ui, uj) = (ui - fi, uj - fj);
        let margin = ui.min(1.0 - ui).min(uj).min(1.0 - uj).max(0.0);
        let gate2 = gate * gate;
        // Best squared distance (the gate until a point is found), its caller index and position.
        let mut best = (gate2, u32::MAX, usize::MAX);
        let scan = |best: &mut (f64, u32, usize), span: std::ops::Range<usize>| {
            for k in span {
                let p = self.pts[k];
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                let id = self.ids[k];
                if d2 < best.0 || (d2 == best.0 && id < best.1) {
                    *best = (d2, id, k);
                }
            }
        };
        for r in 0..=rings {
            // The ring's top and bottom rows are whole runs; the rows between contribute their
            // two end cells.
            scan(&mut best, self.row_span(cj - r, ci - r, ci + r));
            if r > 0 {
                scan(&mut best, self.row_span(cj + r, ci - r, ci + r));
                for j in (cj - r + 1)..(cj + r) {
                    scan(&mut best, self.row_span(j, ci - r, ci - r));
                    scan(&mut best, self.row_span(j, ci + r, ci + r));
                }
            }
            // Cells of ring r + 1 lie at least r cells plus the query's distance to the
            // nearest side of its own cell away.
            let reach = (r as f64 + margin) * self.cell;
            if best.2 != usize::MAX && best.0 <= reach * reach {
                break;
            }
        }
        let (bd, _, bk) = best;
        (bk != usize::MAX).then_some((bd, bk))
    }

    /// The `k` nearest points of `q` as (squared distance, caller index), ordered by distance
    /// then index: the same list as [`KdTree::nearest`].
    pub(super) fn nearest_k(&self, q: [f64; 2], k: usize, out: &mut Vec<(f64, usize)>) {
        out.clear();
        if k == 0 || self.pts.is_empty() {
            return;
        }
        let fi = ((q[0] - self.lower[0]) / self.cell).floor();
        let fj = ((q[1] - self.lower[1]) / self.cell).floor();
        let (ci, cj) = (fi as i64, fj as i64);
        let (ui, uj) = (
            (q[0] - self.lower[0]) / self.cell - fi,
            (q[1] - self.lower[1]) / self.cell - fj,
        );
        let margin = ui.min(1.0 - ui).min(uj).min(1.0 - uj).max(0.0);
        let last = self.dims[0].max(self.dims[1]) + ci.abs().max(cj.abs()) + 1;
        // `out` is kept as the k best candidates so far, ordered by (distance, index).
        let push = |out: &mut Vec<(f64, usize)>, span: std::ops::Range<usize>| {
            for i in span {
                let p = self.pts[i];
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                // Farther than the k-th best: out (a tie needs the index comparison below).
                if out.len() == k && d2 > out[k - 1].0 {
                    continue;
                }
                let c = (d2, self.ids[i] as usize);
                // (distance, index) order; the distances are finite and >= 0.
                let before =
                    |a: &(f64, usize), b: &(f64, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
                if out.len() == k {
                    if !before(&c, &out[k - 1]) {
                        continue;
                    }
                    out[k - 1] = c;
                } else {
                    out.push(c);
                }
                // Insertion into the short sorted list, from its end.
                let mut at = out.len() - 1;
                while at > 0 && before(&c, &out[at - 1]) {
                    out.swap(at, at - 1);
                    at -= 1;
                }
            }
        };
        for r in 0..=last {
            push(out, self.row_span(cj - r, ci - r, ci + r));
            if r > 0 {
                push(out, self.row_span(cj + r, ci - r, ci + r));
                for j in (cj - r + 1)..(cj + r) {
                    push(out, self.row_span(j, ci - r, ci - r));
                    push(out, self.row_span(j, ci + r, ci + r));
                }
            }
            // Strictly inside the next ring's reach: a tie on its border is still visited.
            let reach = (r as f64 + margin) * self.cell;
            if out.len() == k && out[k - 1].0 < reach * reach {
                return;
            }
        }
    }
}
