//! Exact nearest-neighbour queries in the plane with a 2-d tree.
//!
//! The tree stores its points reordered in leaf order so that a leaf scan walks contiguous
//! memory; `indices` maps back to the caller's order.

use crate::{invalid, Result};

/// Points per leaf: large enough that a leaf scan (contiguous, branch-light) replaces several
/// levels of traversal; tuned with `cargo bench --bench knn` at k = 1..200.
const LEAF_SIZE: usize = 16;
const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    /// Split value along `axis`; unused for leaves.
    split: f64,
    /// Points `start..end` of the reordered arrays belong to this node.
    start: u32,
    end: u32,
    /// Children as node indices; [`NONE`] for a leaf.
    left: u32,
    right: u32,
    /// Split axis: 0 = x, 1 = y.
    axis: u8,
}

/// A static 2-d tree over a set of points (m, any frame).
#[derive(Debug, Clone)]
pub struct KdTree {
    points: Vec<[f64; 2]>,
    indices: Vec<u32>,
    nodes: Vec<Node>,
}

/// The best `k` candidates so far as (squared distance, index). Candidates are appended
/// unsorted while they do not exceed `bound`, the k-th best distance known; when the buffer
/// reaches `2k`, a quickselect keeps the best `k` and tightens the bound. Each candidate thus
/// costs O(1) amortised, where a sorted buffer costs O(k) per insertion and a heap O(log k).
/// Order is by distance, then by index, so equal distances keep the smaller index.
struct Best<'a> {
    items: &'a mut Vec<(f64, usize)>,
    k: usize,
    bound: f64,
}

fn by_distance_then_index(a: &(f64, usize), b: &(f64, usize)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

impl Best<'_> {
    /// Squared distance a new candidate must not exceed to enter.
    #[inline]
    fn bound(&self) -> f64 {
        self.bound
    }

    #[inline]
    fn offer(&mut self, d2: f64, index: usize) {
        self.items.push((d2, index));
        let n = self.items.len();
        if n == self.k {
            self.bound = self.items.iter().fold(f64::NEG_INFINITY, |m, c| m.max(c.0));
        } else if n == 2 * self.k {
            self.shrink();
        }
    }

    fn shrink(&mut self) {
        if self.items.len() > self.k {
            self.items
                .select_nth_unstable_by(self.k - 1, by_distance_then_index);
            self.items.truncate(self.k);
            self.bound = self.items[self.k - 1].0;
        }
    }

    /// The best `k`, sorted.
    fn finish(mut self) {
        self.shrink();
        self.items.sort_unstable_by(by_distance_then_index);
    }
}

/// Keeps the `k` nearest of `candidates` (by distance, then index), in no order.
pub fn select_nearest(candidates: &mut Vec<(f64, usize)>, k: usize) {
    if candidates.len() > k && k > 0 {
        candidates.select_nth_unstable_by(k - 1, by_distance_then_index);
        candidates.truncate(k);
    }
}

impl KdTree {
    /// Builds the tree. Every coordinate must be finite.
    pub fn new(points: &[[f64; 2]]) -> Result<Self> {
        if let Some(i) = points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid!("points[{i}] is not finite"));
        }
        if points.len() >= NONE as usize {
            return Err(invalid!("at most {} points are supported", NONE - 1));
        }
        let mut items: Vec<([f64; 2], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, &p)| (p, i as u32))
            .collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1);
        if !items.is_empty() {
            build(&mut items, 0, &mut nodes);
        }
        Ok(KdTree {
            points: items.iter().map(|t| t.0).collect(),
            indices: items.iter().map(|t| t.1).collect(),
            nodes,
        })
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The `k` nearest neighbours of `query`, nearest first, as (squared distance, index into
    /// the points given to [`KdTree::new`]). Returns fewer than `k` when the tree is smaller.
    /// Equal distances are ordered by index.
    pub fn nearest(&self, query: [f64; 2], k: usize) -> Vec<(f64, usize)> {
        let mut out = Vec::with_capacity(2 * k);
        self.nearest_into(query, k, &mut out);
        out
    }

    /// [`KdTree::nearest`] into a reused buffer (cleared first).
    pub fn nearest_into(&self, query: [f64; 2], k: usize, out: &mut Vec<(f64, usize)>) {
        out.clear();
        if k == 0 || self.is_empty() {
            return;
        }
        let mut best = Best {
            items: out,
            k,
            bound: f64::INFINITY,
        };
        self.search(0, query, [0.0, 0.0], 0.0, &mut best);
        best.finish();
    }

    /// Candidates for the `k` nearest neighbours of `query`, in no order: every point
    /// closer than the returned squared distance (at least the `k` nearest, ties by index
    /// as in [`KdTree::nearest`]; [`select_nearest`] keeps exactly those), for callers that
    /// need them only when few. `bound` is a squared distance within which at least `k`
    /// points are known to lie (`inf`: none known); it prunes the search from the start.
    /// The returned squared distance bounds the `k`-th nearest from above.
    pub fn nearest_candidates_into(
        &self,
        query: [f64; 2],
        k: usize,
        bound: f64,
        out: &mut Vec<(f64, usize)>,
    ) -> f64 {
        out.clear();
        if k == 0 || self.is_empty() {
            return bound;
        }
        let mut best = Best {
            items: out,
            k,
            bound,
        };
        self.search(0, query, [0.0, 0.0], 0.0, &mut best);
        best.bound
    }

    /// The nearest neighbour of `query` as (squared distance, index), `None` if empty.
    pub fn nearest_one(&self, query: [f64; 2]) -> Option<(f64, usize)> {
        self.nearest(query, 1).into_iter().next()
    }

    /// Depth-first search with the incremental lower bound of Arya and Mount: `off[a]` is the
    /// query's offset from the node's cell along axis `a` and `rd` their squared sum, a lower
    /// bound of the distance to any point of the node.
    fn search(&self, node: usize, q: [f64; 2], mut off: [f64; 2], rd: f64, best: &mut Best<'_>) {
        let n = self.nodes[node];
        if n.left == NONE {
            let (s, e) = (n.start as usize, n.end as usize);
            for (p, &i) in self.points[s..e].iter().zip(&self.indices[s..e]) {
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                let d2 = dx * dx + dy * dy;
                if d2 <= best.bound() {
                    best.offer(d2, i as usize);
                }
            }
            return;
        }
        let a = n.axis as usize;
        let diff = q[a] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.search(near as usize, q, off, rd, best);
        let far_rd = rd - off[a] * off[a] + diff * diff;
        // `<=` keeps candidates on the plane, so ties with equal distance are not lost.
        if far_rd <= best.bound() {
            off[a] = diff;
            self.search(far as usize, q, off, far_rd, best);
        }
    }

    /// Indices of all points within `radius` (inclusive) of `query`, in no particular order.
    pub fn within(&self, query: [f64; 2], radius: f64, out: &mut Vec<usize>) {
        out.clear();
        if !self.is_empty() {
            self.collect_within(0, query, radius * radius, out);
        }
    }

    fn collect_within(&self, node: usize, q: [f64; 2], r2: f64, out: &mut Vec<usize>) {
        let n = self.nodes[node];
        if n.left == NONE {
            let (s, e) = (n.start as usize, n.end as usize);
            for (p, &i) in self.points[s..e].iter().zip(&self.indices[s..e]) {
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                if dx * dx + dy * dy <= r2 {
                    out.push(i as usize);
                }
            }
            return;
        }
        let diff = q[n.axis as usize] - n.split;
        if diff < 0.0 || diff * diff <= r2 {
            self.collect_within(n.left as usize, q, r2, out);
        }
        if diff >= 0.0 || diff * diff <= r2 {
            self.collect_within(n.right as usize, q, r2, out);
        }
    }
}

/// Builds the subtree of `items` (which start at `offset` in the final order) and returns
/// its node index. Splits the axis of widest spread at the median.
fn build(items: &mut [([f64; 2], u32)], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let id = nodes.len() as u32;
    nodes.push(Node {
        split: 0.0,
        start: offset as u32,
        end: (offset + items.len()) as u32,
        left: NONE,
        right: NONE,
        axis: 0,
    });
    if items.len() <= LEAF_SIZE {
        return id;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (p, _) in items.iter() {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let axis = usize::from(hi[1] - lo[1] > hi[0] - lo[0]);
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |x, y| x.0[axis].total_cmp(&y.0[axis]));
    let split = items[mid].0[axis];
    let (l, r) = items.split_at_mut(mid);
    let left = build(l, offset, nodes);
    let right = build(r, offset + mid, nodes);
    let node = &mut nodes[id as usize];
    node.axis = axis as u8;
    node.split = split;
    node.left = left;
    node.right = right;
    id
}

/// Exact k nearest neighbours of every query among `points`.
///
/// Returns row-major `(distances, indices)` of shape `(queries.len(), k)`, nearest first.
/// Errors when `k` is 0 or larger than the number of points, or any coordinate is not finite.
pub fn knn(points: &[[f64; 2]], queries: &[[f64; 2]], k: usize) -> Result<(Vec<f64>, Vec<usize>)> {
    if k == 0 {
        return Err(invalid!("k must be >= 1, got 0"));
    }
    if k > points.len() {
        return Err(invalid!(
            "k = {k} is larger than the number of points ({})",
            points.len()
        ));
    }
    if let Some(i) = queries
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("queries[{i}] is not finite"));
    }
    let tree = KdTree::new(points)?;
    let mut dist = Vec::with_capacity(queries.len() * k);
    let mut idx = Vec::with_capacity(queries.len() * k);
    let mut buf = Vec::with_capacity(2 * k);
    for &q in queries {
        tree.nearest_into(q, k, &mut buf);
        for &(d2, i) in &buf {
            dist.push(d2.sqrt());
            idx.push(i);
        }
    }
    Ok((dist, idx))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg_points(n: usize, seed: u64) -> Vec<[f64; 2]> {
        crate::testing::Lcg(seed).points(n, 0.0, 10.0)
    }

    fn brute(points: &[[f64; 2]], q: [f64; 2], k: usize) -> Vec<(f64, usize)> {
        let mut all: Vec<(f64, usize)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2), i))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all
    }

    #[test]
    fn matches_brute_force() {
        let pts = lcg_points(500, 7);
        let tree = KdTree::new(&pts).unwrap();
        for q in lcg_points(50, 9) {
            for k in [1, 5, 37, 500] {
                assert_eq!(tree.nearest(q, k), brute(&pts, q, k));
            }
        }
    }

    #[test]
    fn duplicates_are_ordered_by_index() {
        let pts = vec![[1.0, 1.0]; 40];
        let tree = KdTree::new(&pts).unwrap();
        let got: Vec<usize> = tree.nearest([1.0, 1.0], 5).iter().map(|c| c.1).collect();
        assert_eq!(got, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn within_matches_brute_force() {
        let pts = lcg_points(400, 3);
        let tree = KdTree::new(&pts).unwrap();
        let mut out = Vec::new();
        for q in lcg_points(20, 4) {
            let r = 1.3_f64;
            tree.within(q, r, &mut out);
            out.sort();
            let want: Vec<usize> = (0..pts.len())
                .filter(|&i| (pts[i][0] - q[0]).powi(2) + (pts[i][1] - q[1]).powi(2) <= r * r)
                .collect();
            assert_eq!(out, want);
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(KdTree::new(&[[f64::NAN, 0.0]]).is_err());
        assert!(knn(&[[0.0, 0.0]], &[[0.0, 0.0]], 0).is_err());
        assert!(knn(&[[0.0, 0.0]], &[[0.0, 0.0]], 2).is_err());
    }
}
