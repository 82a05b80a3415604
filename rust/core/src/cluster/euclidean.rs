//! Euclidean clustering: single linkage at a distance tolerance on a grid of cells.

use super::dense::dense_labels;
use super::union_find::UnionFind;
use super::{check_cell_range, check_input, finite, relabel, SizeLimits};
use crate::se2::floor_i64;
use crate::Result;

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
/// exact to 1e-9 relative: points farther than 2^21 tolerances from the origin are refused
/// (move them near it first; `lidar2d.euclidean_clusters` centres them). Non-finite points
/// get -1.
pub fn euclidean_clusters(
    points: &[[f64; 2]],
    tolerance: f64,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    check_input(points.len(), tolerance, limits)?;
    check_cell_range(points, tolerance)?;
    let cell = tolerance / std::f64::consts::SQRT_2 * (1.0 - 1e-9);
    if let Some(labels) = dense_labels(points, tolerance, cell, limits) {
        return Ok(labels);
    }
    Ok(sorted_cell_labels(points, tolerance, cell, limits))
}

/// Single linkage over the occupied cells of side `cell` found by sorting their keys, for
/// points whose bounding box is too large for a dense grid.
fn sorted_cell_labels(
    points: &[[f64; 2]],
    tolerance: f64,
    cell: f64,
    limits: SizeLimits,
) -> Vec<i64> {
    let tol2 = tolerance * tolerance;
    let (order, cells) = bin_points(points, cell);
    let pts: Vec<[f64; 2]> = order.iter().map(|&i| points[i as usize]).collect();
    let mut uf = UnionFind::new(cells.len());
    // Bounding box of each cell's points: cell pairs farther apart than the tolerance are
    // rejected without testing their points.
    let boxes = cell_boxes(&pts, &cells);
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
    let roots = point_roots(points.len(), &order, &cells, &mut uf);
    relabel(&roots, limits)
}

/// The bounding box `[x0, x1, y0, y1]` of each cell's points.
fn cell_boxes(pts: &[[f64; 2]], cells: &[Cell]) -> Vec<[f64; 4]> {
    cells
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
        .collect()
}

/// The root key of each of `n` points from the sets of their cells: the smallest original
/// index in the set (`u32::MAX` for points in no cell).
fn point_roots(n: usize, order: &[u32], cells: &[Cell], uf: &mut UnionFind) -> Vec<u32> {
    let mut min_index = vec![u32::MAX; cells.len()];
    for (c, &(_, _, s, e)) in cells.iter().enumerate() {
        let r = uf.find(c as u32) as usize;
        let m = order[s..e].iter().copied().min().unwrap_or(u32::MAX);
        min_index[r] = min_index[r].min(m);
    }
    let mut roots = vec![u32::MAX; n];
    for (c, &(_, _, s, e)) in cells.iter().enumerate() {
        let key = min_index[uf.find(c as u32) as usize];
        for &i in &order[s..e] {
            roots[i as usize] = key;
        }
    }
    roots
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
