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

fn finite(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

fn check_tolerance(tolerance: f64) -> Result<()> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(invalid!("tolerance must be finite and > 0, got {tolerance}"));
    }
    Ok(())
}

fn check_len(n: usize) -> Result<()> {
    if n >= u32::MAX as usize {
        return Err(invalid!("at most {} points are supported, got {n}", u32::MAX - 1));
    }
    Ok(())
}

/// Euclidean clustering: single linkage at `tolerance` (m). Two points are linked when
/// `dx*dx + dy*dy <= tolerance*tolerance`, the test of scikit-learn's tree-based
/// `DBSCAN(eps=tolerance, min_samples=1)`, so pairs at exactly the tolerance are linked.
///
/// Points are binned in square cells slightly larger than the tolerance (by a relative 1e-9,
/// so that rounding in `x / cell` can never separate two linked points by two cells); each
/// cell is compared with itself and four of its neighbours, and linked pairs are merged with
/// union-find. Non-finite points get -1.
pub fn euclidean_clusters(
    points: &[[f64; 2]],
    tolerance: f64,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    check_tolerance(tolerance)?;
    limits.check()?;
    check_len(points.len())?;
    let cell = tolerance * (1.0 + 1e-9);
    let tol2 = tolerance * tolerance;
    // (cell x, cell y, point index), sorted so that a cell's points are contiguous and
    // cells are in column-major order.
    let mut keyed: Vec<(i64, i64, u32)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| finite(p))
        .map(|(i, p)| {
            (
                (p[0] / cell).floor() as i64,
                (p[1] / cell).floor() as i64,
                i as u32,
            )
        })
        .collect();
    keyed.sort_unstable();
    let pts: Vec<[f64; 2]> = keyed.iter().map(|k| points[k.2 as usize]).collect();
    // Cells as (cx, cy, start, end) into `keyed`.
    let mut cells: Vec<(i64, i64, usize, usize)> = Vec::new();
    for (j, k) in keyed.iter().enumerate() {
        match cells.last_mut() {
            Some(c) if c.0 == k.0 && c.1 == k.1 => c.3 = j + 1,
            _ => cells.push((k.0, k.1, j, j + 1)),
        }
    }
    // Union-find over sorted positions; mapped back to point indices at the end.
    let mut uf = UnionFind::new(pts.len());
    let link = |uf: &mut UnionFind, a: usize, b: usize| {
        let (p, q) = (pts[a], pts[b]);
        let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
        if dx * dx + dy * dy <= tol2 {
            uf.union(a as u32, b as u32);
        }
    };
    for (ci, &(cx, cy, s, e)) in cells.iter().enumerate() {
        for a in s..e {
            for b in a + 1..e {
                link(&mut uf, a, b);
            }
        }
        // Neighbours: (cx, cy + 1), then (cx + 1, cy - 1 ..= cy + 1).
        if let Some(&(nx, ny, ns, ne)) = cells.get(ci + 1) {
            if nx == cx && ny == cy + 1 {
                for a in s..e {
                    for b in ns..ne {
                        link(&mut uf, a, b);
                    }
                }
            }
        }
        let Some(cx1) = cx.checked_add(1) else {
            continue;
        };
        let lo = cells.partition_point(|c| (c.0, c.1) < (cx1, cy.saturating_sub(1)));
        for &(nx, ny, ns, ne) in &cells[lo..] {
            if nx != cx1 || ny > cy.saturating_add(1) {
                break;
            }
            for a in s..e {
                for b in ns..ne {
                    link(&mut uf, a, b);
                }
            }
        }
    }
    // Root of each original point, keyed by the smallest original index of its set.
    let mut min_index = vec![u32::MAX; pts.len()];
    for (j, k) in keyed.iter().enumerate() {
        let r = uf.find(j as u32) as usize;
        min_index[r] = min_index[r].min(k.2);
    }
    let mut roots = vec![u32::MAX; points.len()];
    for (j, k) in keyed.iter().enumerate() {
        let r = uf.find(j as u32) as usize;
        roots[k.2 as usize] = min_index[r];
    }
    Ok(relabel(&roots, limits))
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
    let mut buf = Vec::with_capacity(kk);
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
        return Err(invalid!("sigma must be finite and >= 0, got {}", params.sigma));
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
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| [next() * scale - scale / 2.0, next() * scale - scale / 2.0])
            .collect()
    }

    #[test]
    fn euclidean_matches_brute_force() {
        for seed in 0..20 {
            let pts = lcg(300, seed, 10.0);
            for tol in [0.1, 0.37, 1.0] {
                let got = euclidean_clusters(&pts, tol, SizeLimits::default()).unwrap();
                assert_eq!(got, brute_single_linkage(&pts, tol), "seed {seed} tol {tol}");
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
        let pts = [[10.0, 0.0], [0.0, 0.0], [10.1, 0.0], [f64::NAN, 0.0], [0.05, 0.0], [10.2, 0.0]];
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
        let no_wrap = JumpParams { wrap: false, ..params };
        let got = jump_segments(&ranges, &angles, no_wrap, SizeLimits::default()).unwrap();
        assert_eq!((got[0], got[100], got[120], got[n - 1]), (0, 1, 2, 2));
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
        assert_eq!(euclidean_clusters(&[[1.0, 1.0]; 4], 1.0, l).unwrap(), vec![0; 4]);
    }
}
