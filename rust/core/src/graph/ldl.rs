//! Sparse block LDL^T of the normal equations of a graph with 3x3 blocks per node pair:
//! a minimum-degree ordering of the free nodes, the block pattern and its symbolic
//! factorisation (the elimination tree), and the up-looking numeric factorisation and
//! solve of Davis' LDL, one block at a time.

use nalgebra::{Matrix3, Vector3};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// No block (a fixed node, or an absent slot).
pub(super) const NONE: usize = usize::MAX;

/// The sparsity of a graph: which nodes are fixed, and the active edges as
/// `(edge id, from, to)` in id order.
pub(super) struct Pattern<'a> {
    pub(super) fixed: &'a [bool],
    pub(super) edges: &'a [(usize, usize, usize)],
}

/// Block position of each free node in id order (`NONE` for fixed ones) and their count.
fn free_positions(fixed: &[bool]) -> (Vec<usize>, usize) {
    let mut local = vec![NONE; fixed.len()];
    let mut nv = 0;
    for (i, f) in fixed.iter().enumerate() {
        if !f {
            local[i] = nv;
            nv += 1;
        }
    }
    (local, nv)
}

/// A fresh minimum-degree elimination order of the free nodes (node ids).
fn fresh_order(graph: &Pattern<'_>, local: &[usize], nv: usize) -> Vec<usize> {
    let mut adj = vec![Vec::new(); nv];
    for &(_, i, j) in graph.edges {
        let (a, b) = (local[i], local[j]);
        if a != NONE && b != NONE {
            adj[a].push(b);
            adj[b].push(a);
        }
    }
    for l in adj.iter_mut() {
        // Parallel edges would repeat a neighbour.
        l.sort_unstable();
        l.dedup();
    }
    let free: Vec<usize> = (0..graph.fixed.len())
        .filter(|&i| !graph.fixed[i])
        .collect();
    minimum_degree(adj).into_iter().map(|l| free[l]).collect()
}

/// Ordering, block sparsity pattern and symbolic factorisation for one graph structure.
///
/// The normal matrix is stored by 3x3 blocks (one per pair of nodes): the upper block
/// triangle, compressed by block column, each block dense.
#[derive(Debug, Clone)]
pub(super) struct Structure {
    /// Node id -> block position in the elimination order (`NONE` for fixed nodes).
    pub(super) var: Vec<usize>,
    /// Number of free nodes (block columns).
    pub(super) nb: usize,
    /// Upper block triangle: block rows `row_idx[col_ptr[k]..col_ptr[k + 1]]` (sorted, the
    /// diagonal last) of block column `k`.
    pub(super) col_ptr: Vec<usize>,
    pub(super) row_idx: Vec<usize>,
    /// Active edge ids and, per edge, the block slots of `ii`, `ij` (stored at
    /// `(min, max)`, transposed when `var[i] > var[j]`) and `jj`.
    pub(super) edge_ids: Vec<usize>,
    pub(super) edge_slots: Vec<[usize; 3]>,
    /// Block slot of each diagonal block.
    pub(super) diag_slot: Vec<usize>,
    /// Block elimination tree and block column pointers of L.
    pub(super) parent: Vec<usize>,
    pub(super) l_ptr: Vec<usize>,
}

/// Minimum-degree elimination order of an undirected graph given by adjacency lists (no
/// self loops, no duplicates). Ties go to the smaller vertex, so the order is deterministic.
pub(super) fn minimum_degree(mut adj: Vec<Vec<usize>>) -> Vec<usize> {
    let n = adj.len();
    let mut done = vec![false; n];
    let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
        (0..n).map(|v| Reverse((adj[v].len(), v))).collect();
    let mut order = Vec::with_capacity(n);
    // mark[x] == stamp: x is already a neighbour of the vertex being updated.
    let mut mark = vec![usize::MAX; n];
    let mut stamp = 0usize;
    while let Some(Reverse((deg, v))) = heap.pop() {
        if done[v] || deg != adj[v].len() {
            continue;
        }
        done[v] = true;
        order.push(v);
        let nbrs = std::mem::take(&mut adj[v]);
        for &u in &nbrs {
            // adj[u] <- (adj[u] ∪ nbrs) \ {u, v}: eliminating v makes its neighbours a clique.
            let list = &mut adj[u];
            list.retain(|&x| x != v);
            for &x in list.iter() {
                mark[x] = stamp;
            }
            for &x in &nbrs {
                if x != u && mark[x] != stamp {
                    list.push(x);
                }
            }
            stamp += 1;
            heap.push(Reverse((list.len(), u)));
        }
    }
    order
}

impl Structure {
    /// Builds the structure of `graph`. The previous elimination order is reused, with the nodes added
    /// since appended in id order, while the graph has grown by at most 10 % since it was
    /// computed: the order only affects fill, not the solution, and appended chain nodes
    /// eliminated last add little. Returns the order used and the node count it was made for.
    pub(super) fn build(
        graph: &Pattern<'_>,
        previous: Option<&(Vec<usize>, usize)>,
    ) -> (Structure, (Vec<usize>, usize)) {
        let nodes = graph.fixed.len();
        let (local, nv) = free_positions(graph.fixed);
        let edge_ids: Vec<usize> = graph.edges.iter().map(|e| e.0).collect();
        let (order_nodes, ordered_at) = match previous {
            Some((old, count)) if nodes * 10 <= count * 11 => {
                // Nodes are only ever appended and no ordered node became fixed (fix() drops
                // the order), so the new nodes are exactly the free ones after the largest.
                let next = old.iter().max().map_or(0, |m| m + 1);
                let mut order = old.clone();
                order.extend((next..nodes).filter(|&i| !graph.fixed[i]));
                (order, *count)
            }
            _ => (fresh_order(graph, &local, nv), nodes),
        };
        let mut var = vec![NONE; nodes];
        for (p, &node) in order_nodes.iter().enumerate() {
            var[node] = p;
        }

        // Block pattern of the upper triangle as (col, row) pairs, compressed by column.
        let mut entries: Vec<(usize, usize)> = (0..nv).map(|a| (a, a)).collect();
        for &(_, i, j) in graph.edges {
            let (a, b) = (var[i], var[j]);
            if a != NONE && b != NONE {
                entries.push((a.max(b), a.min(b)));
            }
        }
        entries.sort_unstable();
        entries.dedup();
        let mut col_ptr = vec![0usize; nv + 1];
        for &(c, _) in &entries {
            col_ptr[c + 1] += 1;
        }
        for c in 0..nv {
            col_ptr[c + 1] += col_ptr[c];
        }
        let row_idx: Vec<usize> = entries.iter().map(|&(_, r)| r).collect();
        let slot = |r: usize, c: usize| -> usize {
            let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
            col_ptr[c] + rows.binary_search(&r).expect("block in pattern")
        };
        let diag_slot: Vec<usize> = (0..nv).map(|c| slot(c, c)).collect();
        let edge_slots = graph
            .edges
            .iter()
            .map(|&(_, i, j)| {
                let (a, b) = (var[i], var[j]);
                let ii = if a != NONE { diag_slot[a] } else { NONE };
                let jj = if b != NONE { diag_slot[b] } else { NONE };
                let ij = if a != NONE && b != NONE {
                    slot(a.min(b), a.max(b))
                } else {
                    NONE
                };
                [ii, ij, jj]
            })
            .collect();

        // Symbolic LDL^T by blocks: elimination tree and column counts of L.
        let mut parent = vec![NONE; nv];
        let mut flag = vec![NONE; nv];
        let mut lnz = vec![0usize; nv];
        for k in 0..nv {
            flag[k] = k;
            for &row in &row_idx[col_ptr[k]..col_ptr[k + 1]] {
                let mut i = row;
                while i < k && flag[i] != k {
                    if parent[i] == NONE {
                        parent[i] = k;
                    }
                    lnz[i] += 1;
                    flag[i] = k;
                    i = parent[i];
                }
            }
        }
        let mut l_ptr = vec![0usize; nv + 1];
        for k in 0..nv {
            l_ptr[k + 1] = l_ptr[k] + lnz[k];
        }
        let s = Structure {
            var,
            nb: nv,
            col_ptr,
            row_idx,
            edge_ids,
            edge_slots,
            diag_slot,
            parent,
            l_ptr,
        };
        (s, (order_nodes, ordered_at))
    }
}

/// Block LDL^T factor `A = L D L^T` (L unit lower by 3x3 blocks, D block diagonal) with the
/// symbolic data of a [`Structure`], and its workspace.
pub(super) struct Factor {
    li: Vec<usize>,
    lx: Vec<Matrix3<f64>>,
    d_inv: Vec<Matrix3<f64>>,
    y: Vec<Matrix3<f64>>,
    pattern: Vec<usize>,
    flag: Vec<usize>,
    lnz: Vec<usize>,
}

impl Factor {
    pub(super) fn new(s: &Structure) -> Factor {
        let nnz = s.l_ptr[s.nb];
        Factor {
            li: vec![0; nnz],
            lx: vec![Matrix3::zeros(); nnz],
            d_inv: vec![Matrix3::zeros(); s.nb],
            y: vec![Matrix3::zeros(); s.nb],
            pattern: vec![0; s.nb],
            flag: vec![NONE; s.nb],
            lnz: vec![0; s.nb],
        }
    }

    /// Up-looking factorisation (Davis' LDL by blocks): row k of L from a sparse triangular
    /// solve along the elimination tree. Returns `false` if a diagonal block is not positive
    /// definite.
    pub(super) fn factor(&mut self, s: &Structure, ax: &[Matrix3<f64>]) -> bool {
        let n = s.nb;
        for k in 0..n {
            self.y[k] = Matrix3::zeros();
            let mut top = n;
            self.flag[k] = k;
            self.lnz[k] = 0;
            let rows = s.col_ptr[k]..s.col_ptr[k + 1];
            for (&row, block) in s.row_idx[rows.clone()].iter().zip(&ax[rows]) {
                let mut i = row;
                self.y[i] += block;
                let mut len = 0;
                while self.flag[i] != k {
                    self.pattern[len] = i;
                    len += 1;
                    self.flag[i] = k;
                    i = s.parent[i];
                }
                while len > 0 {
                    top -= 1;
                    len -= 1;
                    self.pattern[top] = self.pattern[len];
                }
            }
            let mut dk = self.y[k];
            self.y[k] = Matrix3::zeros();
            while top < n {
                let i = self.pattern[top];
                let yi = self.y[i];
                self.y[i] = Matrix3::zeros();
                let end = s.l_ptr[i] + self.lnz[i];
                for p in s.l_ptr[i]..end {
                    let r = self.li[p];
                    self.y[r] -= self.lx[p] * yi;
                }
                let l_ki = yi.transpose() * self.d_inv[i];
                dk -= l_ki * yi;
                self.li[end] = k;
                self.lx[end] = l_ki;
                self.lnz[i] += 1;
                top += 1;
            }
            let dk = (dk + dk.transpose()) * 0.5;
            match dk.cholesky() {
                Some(c) if dk.iter().all(|v| v.is_finite()) => self.d_inv[k] = c.inverse(),
                _ => return false,
            }
        }
        true
    }

    /// Solves `L D L^T x = rhs` in place (`x` by blocks of 3).
    pub(super) fn solve(&self, s: &Structure, x: &mut [f64]) {
        let mut z: Vec<Vector3<f64>> = x.chunks_exact(3).map(Vector3::from_column_slice).collect();
        for j in 0..s.nb {
            let zj = z[j];
            for p in s.l_ptr[j]..s.l_ptr[j + 1] {
                z[self.li[p]] -= self.lx[p] * zj;
            }
        }
        for (zj, d) in z.iter_mut().zip(&self.d_inv) {
            *zj = d * *zj;
        }
        for j in (0..s.nb).rev() {
            let mut zj = z[j];
            for p in s.l_ptr[j]..s.l_ptr[j + 1] {
                zj -= self.lx[p].transpose() * z[self.li[p]];
            }
            z[j] = zj;
        }
        for (out, v) in x.chunks_exact_mut(3).zip(&z) {
            out.copy_from_slice(v.as_slice());
        }
    }
}
