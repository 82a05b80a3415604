//! Exact nearest-neighbour queries in the plane with a 2-d tree.
//!
//! The tree stores its points reordered in leaf order so that a leaf scan walks contiguous
//! memory; `indices` maps back to the caller's order.

use crate::{invalid, Result};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const LEAF_SIZE: usize = 12;

#[derive(Debug, Clone)]
struct Node {
    /// Points `start..end` of the reordered arrays belong to this node.
    start: usize,
    end: usize,
    /// Split axis (0 = x, 1 = y) and value; unused for leaves.
    axis: usize,
    split: f64,
    /// Children as node indices; `usize::MAX` for a leaf.
    left: usize,
    right: usize,
}

/// A static 2-d tree over a set of points (m, any frame).
#[derive(Debug, Clone)]
pub struct KdTree {
    points: Vec<[f64; 2]>,
    indices: Vec<usize>,
    nodes: Vec<Node>,
}

/// A candidate neighbour ordered by squared distance, then by index so that ties are
/// resolved deterministically (the smaller original index wins).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    dist2: f64,
    index: usize,
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        self.dist2
            .total_cmp(&other.dist2)
            .then(self.index.cmp(&other.index))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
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
        let mut tree = KdTree {
            points: points.to_vec(),
            indices: (0..points.len()).collect(),
            nodes: Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1),
        };
        if !points.is_empty() {
            tree.build(0, points.len());
        }
        Ok(tree)
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn build(&mut self, start: usize, end: usize) -> usize {
        let id = self.nodes.len();
        self.nodes.push(Node {
            start,
            end,
            axis: 0,
            split: 0.0,
            left: usize::MAX,
            right: usize::MAX,
        });
        if end - start <= LEAF_SIZE {
            return id;
        }
        // Split the axis of widest spread at the median.
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &self.points[start..end] {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let axis = usize::from(hi[1] - lo[1] > hi[0] - lo[0]);
        let mid = start + (end - start) / 2;
        // Sort points and indices together by a permutation of the slice.
        let mut order: Vec<usize> = (start..end).collect();
        order.select_nth_unstable_by(mid - start, |&i, &j| {
            self.points[i][axis].total_cmp(&self.points[j][axis])
        });
        let pts: Vec<[f64; 2]> = order.iter().map(|&i| self.points[i]).collect();
        let idx: Vec<usize> = order.iter().map(|&i| self.indices[i]).collect();
        self.points[start..end].copy_from_slice(&pts);
        self.indices[start..end].copy_from_slice(&idx);
        let split = self.points[mid][axis];
        let left = self.build(start, mid);
        let right = self.build(mid, end);
        let node = &mut self.nodes[id];
        node.axis = axis;
        node.split = split;
        node.left = left;
        node.right = right;
        id
    }

    /// The `k` nearest neighbours of `query`, nearest first, as (squared distance, index into
    /// the points given to [`KdTree::new`]). Returns fewer than `k` when the tree is smaller.
    /// Equal distances are ordered by index.
    pub fn nearest(&self, query: [f64; 2], k: usize) -> Vec<(f64, usize)> {
        let mut heap = BinaryHeap::with_capacity(k + 1);
        if k > 0 && !self.is_empty() {
            self.search(0, query, k, &mut heap);
        }
        heap.into_sorted_vec()
            .into_iter()
            .map(|c| (c.dist2, c.index))
            .collect()
    }

    /// The nearest neighbour of `query` as (squared distance, index), `None` if empty.
    pub fn nearest_one(&self, query: [f64; 2]) -> Option<(f64, usize)> {
        self.nearest(query, 1).into_iter().next()
    }

    fn search(&self, node: usize, q: [f64; 2], k: usize, heap: &mut BinaryHeap<Candidate>) {
        let n = &self.nodes[node];
        if n.left == usize::MAX {
            for i in n.start..n.end {
                let p = self.points[i];
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                let c = Candidate {
                    dist2: dx * dx + dy * dy,
                    index: self.indices[i],
                };
                if heap.len() < k {
                    heap.push(c);
                } else if c < *heap.peek().expect("heap holds k > 0 items") {
                    heap.pop();
                    heap.push(c);
                }
            }
            return;
        }
        let diff = q[n.axis] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.search(near, q, k, heap);
        // `<=` keeps candidates on the plane, so ties with equal distance are not lost.
        if heap.len() < k || diff * diff <= heap.peek().map_or(f64::INFINITY, |c| c.dist2) {
            self.search(far, q, k, heap);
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
        let n = &self.nodes[node];
        if n.left == usize::MAX {
            for i in n.start..n.end {
                let p = self.points[i];
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                if dx * dx + dy * dy <= r2 {
                    out.push(self.indices[i]);
                }
            }
            return;
        }
        let diff = q[n.axis] - n.split;
        if diff < 0.0 || diff * diff <= r2 {
            self.collect_within(n.left, q, r2, out);
        }
        if diff >= 0.0 || diff * diff <= r2 {
            self.collect_within(n.right, q, r2, out);
        }
    }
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
    for &q in queries {
        for (d2, i) in tree.nearest(q, k) {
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
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| [next() * 10.0, next() * 10.0]).collect()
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
