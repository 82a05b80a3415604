//! The paper's K-NN clustering baseline.

use super::union_find::UnionFind;
use super::{check_input, finite, relabel, SizeLimits};
use crate::knn::{select_nearest, KdTree};
use crate::{invalid, Result};

/// The paper's K-NN clustering baseline: each finite point is linked to those of its `k`
/// nearest other points that lie within `tolerance` (inclusive, squared test as in
/// [`super::euclidean_clusters`]); clusters are the connected components of these (undirected)
/// links. When `k >= N - 1` every other point is a candidate and the result equals
/// [`super::euclidean_clusters`]. Neighbour ties at equal distance are broken by the smaller index.
pub fn knn_clusters(
    points: &[[f64; 2]],
    k: usize,
    tolerance: f64,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    check_input(points.len(), tolerance, limits)?;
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
    // The search of each point starts bounded by the previous point's: the kk nearest of
    // `p` lie within `r` of it (`r` an upper bound of its kk-th distance), so the kk nearest
    // of `q` lie within `r + |p - q|` (triangle inequality). Points in beam order are close,
    // so the bound stays tight. The small factor keeps rounding from cutting a point at
    // exactly that distance.
    let mut prev: Option<([f64; 2], f64)> = None;
    for (a, &q) in pts.iter().enumerate() {
        let bound = prev.map_or(f64::INFINITY, |(p, r)| {
            let r = r + (p[0] - q[0]).hypot(p[1] - q[1]);
            r * r * (1.0 + 1e-9)
        });
        let reach = tree.nearest_candidates_into(q, kk, bound, &mut buf);
        prev = Some((q, reach.sqrt()));
        // The candidates hold every point closer than `reach`, and at least the kk nearest.
        // When at most kk of them lie within the tolerance, all of those are among the kk
        // nearest and no selection is needed; otherwise keep exactly the kk nearest.
        if buf.iter().filter(|c| c.0 <= tol2).count() > kk {
            select_nearest(&mut buf, kk);
        }
        for &(d2, b) in &buf {
            if d2 <= tol2 && b != a {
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
