//! Linear assignment: the minimum-cost matching of the rows of a rectangular cost matrix to
//! its columns, by shortest augmenting paths with dual potentials (the Jonker-Volgenant
//! family, in the form of Crouse 2016 that scipy's `linear_sum_assignment` also uses).
//!
//! The tracker calls it once per frame with tracks as rows and detections as columns.

use crate::{invalid, Result};

/// Minimum-cost assignment of a `rows x cols` row-major `cost` matrix. Every row is matched
/// when `rows <= cols`, every column otherwise. `+inf` entries are forbidden pairs; the
/// problem is infeasible (an error) when they leave no complete matching.
///
/// Returns the matched `(row, col)` pairs sorted by row.
pub fn linear_assignment(cost: &[f64], rows: usize, cols: usize) -> Result<Vec<(usize, usize)>> {
    if cost.len() != rows * cols {
        return Err(invalid!(
            "cost must have rows * cols = {} entries, got {}",
            rows * cols,
            cost.len()
        ));
    }
    if let Some(i) = cost
        .iter()
        .position(|c| c.is_nan() || *c == f64::NEG_INFINITY)
    {
        return Err(invalid!("cost[{}, {}] is {}", i / cols, i % cols, cost[i]));
    }
    if rows == 0 || cols == 0 {
        return Ok(Vec::new());
    }
    // Work with at most as many rows as columns.
    let transpose = rows > cols;
    let (nr, nc) = if transpose {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let at = |i: usize, j: usize| {
        if transpose {
            cost[j * cols + i]
        } else {
            cost[i * cols + j]
        }
    };
    let mut u = vec![0.0; nr];
    let mut v = vec![0.0; nc];
    let mut col4row = vec![usize::MAX; nr];
    let mut row4col = vec![usize::MAX; nc];
    let mut path = vec![usize::MAX; nc];
    let mut spc = vec![f64::INFINITY; nc];
    let mut in_sr = vec![false; nr];
    let mut in_sc = vec![false; nc];
    let mut remaining = Vec::with_capacity(nc);
    for cur in 0..nr {
        // Dijkstra-like search for the cheapest augmenting path from row `cur`.
        spc.fill(f64::INFINITY);
        in_sr.fill(false);
        in_sc.fill(false);
        remaining.clear();
        remaining.extend((0..nc).rev());
        let mut min_val = 0.0;
        let mut i = cur;
        let sink = loop {
            in_sr[i] = true;
            let mut best = usize::MAX;
            let mut lowest = f64::INFINITY;
            for (it, &j) in remaining.iter().enumerate() {
                let r = min_val + at(i, j) - u[i] - v[j];
                if r < spc[j] {
                    path[j] = i;
                    spc[j] = r;
                }
                if spc[j] < lowest || (spc[j] == lowest && row4col[j] == usize::MAX) {
                    lowest = spc[j];
                    best = it;
                }
            }
            min_val = lowest;
            if !min_val.is_finite() {
                return Err(invalid!(
                    "cost matrix is infeasible: forbidden pairs leave no complete matching"
                ));
            }
            let j = remaining.swap_remove(best);
            in_sc[j] = true;
            if row4col[j] == usize::MAX {
                break j;
            }
            i = row4col[j];
        };
        u[cur] += min_val;
        for r in 0..nr {
            if in_sr[r] && r != cur {
                u[r] += min_val - spc[col4row[r]];
            }
        }
        for c in 0..nc {
            if in_sc[c] {
                v[c] -= min_val - spc[c];
            }
        }
        let mut j = sink;
        loop {
            let r = path[j];
            row4col[j] = r;
            std::mem::swap(&mut col4row[r], &mut j);
            if r == cur {
                break;
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = col4row
        .iter()
        .enumerate()
        .map(|(r, &c)| if transpose { (c, r) } else { (r, c) })
        .collect();
    pairs.sort_unstable();
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(cost: &[f64], rows: usize, cols: usize) -> f64 {
        // Minimum over injective maps rows -> cols (rows <= cols), by recursion.
        fn go(cost: &[f64], cols: usize, r: usize, rows: usize, used: &mut Vec<bool>) -> f64 {
            if r == rows {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..cols {
                if !used[c] {
                    used[c] = true;
                    best = best.min(cost[r * cols + c] + go(cost, cols, r + 1, rows, used));
                    used[c] = false;
                }
            }
            best
        }
        go(cost, cols, 0, rows, &mut vec![false; cols])
    }

    #[test]
    fn matches_brute_force() {
        let mut g = crate::testing::Lcg(1);
        let mut next = || ((g.next_u64() >> 33) % 10) as f64;
        for (rows, cols) in [(1, 1), (3, 3), (4, 6), (6, 4), (5, 5), (2, 7)] {
            for _ in 0..20 {
                let cost: Vec<f64> = (0..rows * cols).map(|_| next()).collect();
                let pairs = linear_assignment(&cost, rows, cols).unwrap();
                assert_eq!(pairs.len(), rows.min(cols));
                let total: f64 = pairs.iter().map(|&(r, c)| cost[r * cols + c]).sum();
                let want = if rows <= cols {
                    brute(&cost, rows, cols)
                } else {
                    let t: Vec<f64> = (0..cols * rows)
                        .map(|k| cost[(k % rows) * cols + k / rows])
                        .collect();
                    brute(&t, cols, rows)
                };
                assert_eq!(total, want);
            }
        }
    }

    #[test]
    fn forbidden_pairs_and_errors() {
        let inf = f64::INFINITY;
        let pairs = linear_assignment(&[inf, 1.0, 2.0, inf], 2, 2).unwrap();
        assert_eq!(pairs, vec![(0, 1), (1, 0)]);
        assert!(linear_assignment(&[inf, inf, 1.0, 1.0], 2, 2).is_err());
        assert!(linear_assignment(&[f64::NAN], 1, 1).is_err());
        assert!(linear_assignment(&[1.0], 1, 2).is_err());
        assert!(linear_assignment(&[], 0, 3).unwrap().is_empty());
    }
}
