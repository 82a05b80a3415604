//! SE(2) pose graph: nodes are robot poses `(x, y, theta)` in the world frame, edges are
//! measured relative poses `z_ij ≈ X_i^-1 X_j` with a 3x3 information matrix.
//!
//! Optimisation is Levenberg-Marquardt on the sum of (robustified) squared Mahalanobis
//! errors. The edge error is the g2o one, `e = (R_z^T (R_i^T (t_j - t_i) - t_z),
//! wrap(theta_j - theta_i - theta_z))`, with analytic Jacobians; a step moves each pose on
//! the SE(2) manifold, `X <- X · Exp(delta)` with `delta` in the node's own frame (as GTSAM
//! does), which needs fewer iterations than adding `delta` to `(x, y, theta)`. The
//! normal equations are solved by a sparse LDL^T factorisation by 3x3 blocks (the up-looking
//! algorithm of Davis' LDL, one block per pair of nodes) after a minimum-degree ordering of
//! the node graph. The symbolic factorisation is cached until the graph's structure changes;
//! the ordering is reused while the graph grows by less than 10 %. Robust kernels are applied
//! by iteratively reweighted least squares: each linearisation weighs an edge by
//! `rho'(chi2)`.

use crate::se2::wrap;
use crate::{invalid, Result};
use nalgebra::{Matrix3, Vector3};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

const NONE: usize = usize::MAX;

/// What an edge stands for; the optimiser treats both alike, callers use it to manage closures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeKind {
    /// Consecutive poses linked by odometry or scan matching.
    Odometry,
    /// A loop closure between poses far apart in time.
    Loop,
}

/// Robust kernel `rho(s)` of the squared Mahalanobis error `s = e^T Omega e`; the width
/// `delta` is in units of the Mahalanobis distance `sqrt(s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustKernel {
    /// `rho(s) = s`.
    None,
    /// `rho(s) = s` for `s <= delta^2`, else `2 delta sqrt(s) - delta^2`.
    Huber(f64),
    /// `rho(s) = delta^2 ln(1 + s / delta^2)`.
    Cauchy(f64),
}

impl RobustKernel {
    /// `(rho(s), rho'(s))`.
    fn eval(self, s: f64) -> (f64, f64) {
        match self {
            RobustKernel::None => (s, 1.0),
            RobustKernel::Huber(d) => {
                if s <= d * d {
                    (s, 1.0)
                } else {
                    let r = s.sqrt();
                    (2.0 * d * r - d * d, d / r)
                }
            }
            RobustKernel::Cauchy(d) => {
                let d2 = d * d;
                (d2 * (s / d2).ln_1p(), 1.0 / (1.0 + s / d2))
            }
        }
    }
}

/// A relative-pose constraint between two nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// First node id.
    pub from: usize,
    /// Second node id.
    pub to: usize,
    /// Measured `X_from^-1 X_to` as `(dx, dy, dtheta)` (m, m, rad), in the frame of `from`.
    pub measurement: [f64; 3],
    /// Symmetric positive-definite information matrix (inverse covariance), row-major.
    pub information: [[f64; 3]; 3],
    /// Odometry or loop closure.
    pub kind: EdgeKind,
}

/// Settings of [`PoseGraph::optimize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizeOptions {
    /// Upper bound on linearisations.
    pub max_iterations: usize,
    /// Robust kernel applied to every edge.
    pub kernel: RobustKernel,
    /// Stop when an accepted step lowers the cost by less than this fraction of it.
    pub relative_tolerance: f64,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            kernel: RobustKernel::None,
            relative_tolerance: 1e-9,
        }
    }
}

/// What [`PoseGraph::optimize`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizeReport {
    /// Sum over edges of `e^T Omega e` before optimising (no kernel).
    pub initial_error: f64,
    /// The same sum after optimising.
    pub final_error: f64,
    /// The robustified cost `sum rho(e^T Omega e)` before.
    pub initial_cost: f64,
    /// The robustified cost after.
    pub final_cost: f64,
    /// Linearisations performed.
    pub iterations: usize,
    /// Whether a stopping criterion (small relative decrease or no further decrease) was met
    /// before `max_iterations`.
    pub converged: bool,
}

/// Ordering, block sparsity pattern and symbolic factorisation for one graph structure.
///
/// The normal matrix is stored by 3x3 blocks (one per pair of nodes): the upper block
/// triangle, compressed by block column, each block dense.
#[derive(Debug, Clone)]
struct Structure {
    /// Node id -> block position in the elimination order (`NONE` for fixed nodes).
    var: Vec<usize>,
    /// Number of free nodes (block columns).
    nb: usize,
    /// Upper block triangle: block rows `row_idx[col_ptr[k]..col_ptr[k + 1]]` (sorted, the
    /// diagonal last) of block column `k`.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Active edge ids and, per edge, the block slots of `ii`, `ij` (stored at
    /// `(min, max)`, transposed when `var[i] > var[j]`) and `jj`.
    edge_ids: Vec<usize>,
    edge_slots: Vec<[usize; 3]>,
    /// Block slot of each diagonal block.
    diag_slot: Vec<usize>,
    /// Block elimination tree and block column pointers of L.
    parent: Vec<usize>,
    l_ptr: Vec<usize>,
}

/// An SE(2) pose graph.
#[derive(Debug, Clone, Default)]
pub struct PoseGraph {
    poses: Vec<[f64; 3]>,
    fixed: Vec<bool>,
    edges: Vec<Option<Edge>>,
    structure: Option<Structure>,
    /// The last elimination order (free node ids) and, for when to redo it, the node count
    /// when minimum degree last ran.
    ordering: Option<(Vec<usize>, usize)>,
}

fn finite3(v: &[f64; 3], name: &str) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid!("{name} must be finite, got {v:?}"))
    }
}

/// The edge error `e` and its Jacobians with respect to perturbations `delta` of the poses of
/// `from` and `to` in their own frames, `X <- X · Exp(delta)`.
fn linearize(
    xi: &[f64; 3],
    xj: &[f64; 3],
    z: &[f64; 3],
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (si, ci) = xi[2].sin_cos();
    let (sz, cz) = z[2].sin_cos();
    let (dx, dy) = (xj[0] - xi[0], xj[1] - xi[1]);
    let d0 = ci * dx + si * dy;
    let d1 = -si * dx + ci * dy;
    let (u0, u1) = (d0 - z[0], d1 - z[1]);
    let e = Vector3::new(
        cz * u0 + sz * u1,
        -sz * u0 + cz * u1,
        wrap(xj[2] - xi[2] - z[2]),
    );
    // A node's own-frame translation moves its world position by R_i: for i the translational
    // block is -R_z^T R_i^T R_i = -R_z^T, for j it is R_z^T R_i^T R_j = R(theta_j - theta_i - theta_z).
    // d(e_t)/d(theta_i) = R_z^T (d1, -d0); rotations do not move the node's position.
    let g0 = cz * d1 - sz * d0;
    let g1 = -sz * d1 - cz * d0;
    let (sf, cf) = (xj[2] - xi[2] - z[2]).sin_cos();
    let a = Matrix3::new(-cz, -sz, g0, sz, -cz, g1, 0.0, 0.0, -1.0);
    let b = Matrix3::new(cf, -sf, 0.0, sf, cf, 0.0, 0.0, 0.0, 1.0);
    (e, a, b)
}

/// `X · Exp(delta)`: the SE(2) exponential of a twist `delta = (vx, vy, omega)` given in the
/// frame of `X`, composed onto it.
fn retract(x: &[f64; 3], delta: &[f64]) -> [f64; 3] {
    let (vx, vy, w) = (delta[0], delta[1], delta[2]);
    // V(w) = [[sin w / w, -(1 - cos w) / w], [(1 - cos w) / w, sin w / w]], by series near 0.
    let (a, b) = if w.abs() < 1e-6 {
        (1.0 - w * w / 6.0, w / 2.0)
    } else {
        (w.sin() / w, (1.0 - w.cos()) / w)
    };
    let (tx, ty) = (a * vx - b * vy, b * vx + a * vy);
    let (s, c) = x[2].sin_cos();
    [
        x[0] + c * tx - s * ty,
        x[1] + s * tx + c * ty,
        wrap(x[2] + w),
    ]
}

fn chi2(e: &Vector3<f64>, info: &Matrix3<f64>) -> f64 {
    (e.transpose() * info * e)[(0, 0)]
}

fn info_matrix(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

/// Minimum-degree elimination order of an undirected graph given by adjacency lists (no
/// self loops, no duplicates). Ties go to the smaller vertex, so the order is deterministic.
fn minimum_degree(mut adj: Vec<Vec<usize>>) -> Vec<usize> {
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
    /// Builds the structure. The previous elimination order is reused, with the nodes added
    /// since appended in id order, while the graph has grown by at most 10 % since it was
    /// computed: the order only affects fill, not the solution, and appended chain nodes
    /// eliminated last add little. Returns the order used and the node count it was made for.
    fn build(
        g: &PoseGraph,
        previous: Option<&(Vec<usize>, usize)>,
    ) -> (Structure, (Vec<usize>, usize)) {
        let nodes = g.poses.len();
        let mut local = vec![NONE; nodes];
        let mut nv = 0;
        for (i, f) in g.fixed.iter().enumerate() {
            if !f {
                local[i] = nv;
                nv += 1;
            }
        }
        let edge_ids: Vec<usize> = g
            .edges
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_some())
            .map(|(k, _)| k)
            .collect();
        let ends = |k: usize| {
            let e = g.edges[k].as_ref().expect("active edge");
            (e.from, e.to)
        };
        let (order_nodes, ordered_at) = match previous {
            Some((old, count)) if nodes * 10 <= count * 11 => {
                // Nodes are only ever appended and no ordered node became fixed (fix() drops
                // the order), so the new nodes are exactly the free ones after the largest.
                let next = old.iter().max().map_or(0, |m| m + 1);
                let mut order = old.clone();
                order.extend((next..nodes).filter(|&i| !g.fixed[i]));
                (order, *count)
            }
            _ => {
                let mut adj = vec![Vec::new(); nv];
                for &k in &edge_ids {
                    let (i, j) = ends(k);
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
                let free: Vec<usize> = (0..nodes).filter(|&i| !g.fixed[i]).collect();
                (
                    minimum_degree(adj).into_iter().map(|l| free[l]).collect(),
                    nodes,
                )
            }
        };
        let mut var = vec![NONE; nodes];
        for (p, &node) in order_nodes.iter().enumerate() {
            var[node] = p;
        }

        // Block pattern of the upper triangle as (col, row) pairs, compressed by column.
        let mut entries: Vec<(usize, usize)> = (0..nv).map(|a| (a, a)).collect();
        for &k in &edge_ids {
            let (i, j) = ends(k);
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
        let edge_slots = edge_ids
            .iter()
            .map(|&k| {
                let (i, j) = ends(k);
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
struct Factor {
    li: Vec<usize>,
    lx: Vec<Matrix3<f64>>,
    d_inv: Vec<Matrix3<f64>>,
    y: Vec<Matrix3<f64>>,
    pattern: Vec<usize>,
    flag: Vec<usize>,
    lnz: Vec<usize>,
}

impl Factor {
    fn new(s: &Structure) -> Factor {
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
    fn factor(&mut self, s: &Structure, ax: &[Matrix3<f64>]) -> bool {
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
    fn solve(&self, s: &Structure, x: &mut [f64]) {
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

impl PoseGraph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the graph has no nodes.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Number of edges not removed.
    pub fn num_edges(&self) -> usize {
        self.edges.iter().filter(|e| e.is_some()).count()
    }

    /// Adds a node at `pose` (world frame) and returns its id. Node 0 is fixed (the gauge).
    pub fn add_node(&mut self, pose: [f64; 3]) -> Result<usize> {
        finite3(&pose, "pose")?;
        self.poses.push([pose[0], pose[1], wrap(pose[2])]);
        self.fixed.push(self.poses.len() == 1);
        self.structure = None;
        Ok(self.poses.len() - 1)
    }

    /// Moves node `i` to `pose` (world frame).
    pub fn set_pose(&mut self, i: usize, pose: [f64; 3]) -> Result<()> {
        self.check_node(i, "i")?;
        finite3(&pose, "pose")?;
        self.poses[i] = [pose[0], pose[1], wrap(pose[2])];
        Ok(())
    }

    /// Holds node `i` fixed during optimisation.
    pub fn fix(&mut self, i: usize) -> Result<()> {
        self.check_node(i, "i")?;
        if !self.fixed[i] {
            self.fixed[i] = true;
            self.structure = None;
            self.ordering = None;
        }
        Ok(())
    }

    /// Whether node `i` is fixed.
    pub fn is_fixed(&self, i: usize) -> bool {
        self.fixed.get(i).copied().unwrap_or(false)
    }

    /// All node poses.
    pub fn poses(&self) -> &[[f64; 3]] {
        &self.poses
    }

    /// Edges by id; `None` for removed ones.
    pub fn edges(&self) -> &[Option<Edge>] {
        &self.edges
    }

    fn check_node(&self, i: usize, name: &str) -> Result<()> {
        if i < self.poses.len() {
            Ok(())
        } else {
            Err(invalid!(
                "{name} = {i} is not a node id (the graph has {} nodes)",
                self.poses.len()
            ))
        }
    }

    /// Adds the constraint `X_from^-1 X_to ≈ measurement` with an SPD `information` matrix
    /// and returns its edge id (ids are never reused).
    pub fn add_edge(
        &mut self,
        from: usize,
        to: usize,
        measurement: [f64; 3],
        information: [[f64; 3]; 3],
        kind: EdgeKind,
    ) -> Result<usize> {
        self.check_node(from, "i")?;
        self.check_node(to, "j")?;
        if from == to {
            return Err(invalid!(
                "an edge needs two different nodes, got i = j = {from}"
            ));
        }
        finite3(&measurement, "measurement")?;
        let m = info_matrix(&information);
        if !m.iter().all(|v| v.is_finite()) {
            return Err(invalid!("information must be finite"));
        }
        let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if (m - m.transpose()).iter().any(|v| v.abs() > 1e-9 * scale) {
            return Err(invalid!("information must be symmetric"));
        }
        if m.cholesky().is_none() {
            return Err(invalid!("information must be positive definite"));
        }
        self.edges.push(Some(Edge {
            from,
            to,
            measurement,
            information,
            kind,
        }));
        self.structure = None;
        Ok(self.edges.len() - 1)
    }

    /// Removes edge `e`; its id stays unused.
    pub fn remove_edge(&mut self, e: usize) -> Result<()> {
        match self.edges.get_mut(e) {
            Some(slot @ Some(_)) => {
                *slot = None;
                self.structure = None;
                Ok(())
            }
            _ => Err(invalid!("edge {e} does not exist or was removed")),
        }
    }

    /// `e^T Omega e` of every edge by id at the current poses (NaN for removed edges).
    pub fn edge_errors(&self) -> Vec<f64> {
        self.edges
            .iter()
            .map(|e| match e {
                Some(e) => {
                    let (r, _, _) =
                        linearize(&self.poses[e.from], &self.poses[e.to], &e.measurement);
                    chi2(&r, &info_matrix(&e.information))
                }
                None => f64::NAN,
            })
            .collect()
    }

    fn costs(&self, poses: &[[f64; 3]], kernel: RobustKernel) -> (f64, f64) {
        let (mut plain, mut robust) = (0.0, 0.0);
        for e in self.edges.iter().flatten() {
            let (r, _, _) = linearize(&poses[e.from], &poses[e.to], &e.measurement);
            let s = chi2(&r, &info_matrix(&e.information));
            plain += s;
            robust += kernel.eval(s).0;
        }
        (plain, robust)
    }

    /// Levenberg-Marquardt on the robustified cost; moves the non-fixed poses in place.
    pub fn optimize(&mut self, opts: &OptimizeOptions) -> Result<OptimizeReport> {
        match opts.kernel {
            RobustKernel::Huber(d) | RobustKernel::Cauchy(d) if !(d > 0.0 && d.is_finite()) => {
                return Err(invalid!("kernel_width must be > 0, got {d}"))
            }
            _ => {}
        }
        if opts.relative_tolerance.is_nan() || opts.relative_tolerance < 0.0 {
            return Err(invalid!("relative_tolerance must be >= 0"));
        }
        let (initial_error, initial_cost) = self.costs(&self.poses, opts.kernel);
        let mut report = OptimizeReport {
            initial_error,
            final_error: initial_error,
            initial_cost,
            final_cost: initial_cost,
            iterations: 0,
            converged: false,
        };
        if self.structure.is_none() {
            let (s, ordering) = Structure::build(self, self.ordering.as_ref());
            self.structure = Some(s);
            self.ordering = Some(ordering);
        }
        let s = self.structure.take().expect("structure built");
        let result = self.levenberg_marquardt(&s, opts, &mut report);
        self.structure = Some(s);
        result.map(|_| report)
    }

    fn levenberg_marquardt(
        &mut self,
        s: &Structure,
        opts: &OptimizeOptions,
        rep: &mut OptimizeReport,
    ) -> Result<()> {
        let n = 3 * s.nb;
        if n == 0 || s.edge_ids.is_empty() {
            rep.converged = true;
            return Ok(());
        }
        let nnz = s.col_ptr[s.nb];
        let mut h = vec![Matrix3::zeros(); nnz];
        let mut damped = vec![Matrix3::zeros(); nnz];
        let mut g = vec![0.0; n];
        let mut dx = vec![0.0; n];
        let mut factor = Factor::new(s);
        let mut trial = self.poses.clone();
        let mut cost = rep.initial_cost;
        let mut lambda = -1.0;
        let mut lambda_min = 0.0;
        let mut nu = 2.0;
        while rep.iterations < opts.max_iterations {
            rep.iterations += 1;
            self.assemble(s, opts.kernel, &mut h, &mut g);
            if lambda < 0.0 {
                let max_diag = s
                    .diag_slot
                    .iter()
                    .fold(0.0f64, |a, &k| a.max(h[k].diagonal().max()));
                lambda = 1e-5 * max_diag.max(1e-12);
                // Keeps every pivot positive, also for nodes no edge constrains.
                lambda_min = 1e-14 * max_diag.max(1e-12);
            }
            let mut accepted = false;
            for _ in 0..12 {
                damped.copy_from_slice(&h);
                for &k in &s.diag_slot {
                    for d in 0..3 {
                        damped[k][(d, d)] += lambda;
                    }
                }
                if !factor.factor(s, &damped) {
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                }
                for (d, gi) in dx.iter_mut().zip(&g) {
                    *d = -gi;
                }
                factor.solve(s, &mut dx);
                for (node, p) in self.poses.iter().enumerate() {
                    let v = s.var[node];
                    trial[node] = if v == NONE {
                        *p
                    } else {
                        retract(p, &dx[3 * v..3 * v + 3])
                    };
                }
                let (_, new_cost) = self.costs(&trial, opts.kernel);
                let predicted: f64 = dx.iter().zip(&g).map(|(d, gi)| d * (lambda * d - gi)).sum();
                let rho = (cost - new_cost) / predicted;
                if new_cost.is_finite() && predicted > 0.0 && rho > 0.0 {
                    let decrease = cost - new_cost;
                    std::mem::swap(&mut self.poses, &mut trial);
                    cost = new_cost;
                    // Nielsen's update with a floor of 1/10 (not 1/3): long chains have soft
                    // modes (eigenvalues far below max diag(H)) that a slowly shrinking
                    // lambda keeps damped for many iterations.
                    lambda = (lambda * 0.1f64.max(1.0 - (2.0 * rho - 1.0).powi(3))).max(lambda_min);
                    nu = 2.0;
                    accepted = true;
                    // chi2 is dimensionless, so an absolute floor is meaningful; steps below
                    // 1e-12 (m or rad) change nothing a caller can see.
                    let step = dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
                    if decrease <= opts.relative_tolerance * (cost + decrease)
                        || cost < 1e-20
                        || step < 1e-12
                    {
                        rep.converged = true;
                    }
                    break;
                }
                if predicted.is_nan() || predicted <= 1e-15 * cost.max(1e-300) {
                    // The model predicts no decrease: the current poses are a minimum.
                    break;
                }
                lambda *= nu;
                nu *= 2.0;
            }
            if !accepted || rep.converged {
                rep.converged = true;
                break;
            }
        }
        let (plain, robust) = self.costs(&self.poses, opts.kernel);
        rep.final_error = plain;
        rep.final_cost = robust;
        Ok(())
    }

    /// Gauss-Newton normal equations `H` (upper triangle, values in pattern order) and
    /// gradient `g = J^T W Omega e`, with IRLS weights `rho'(chi2)` at the current poses.
    fn assemble(&self, s: &Structure, kernel: RobustKernel, h: &mut [Matrix3<f64>], g: &mut [f64]) {
        h.iter_mut().for_each(|v| *v = Matrix3::zeros());
        g.iter_mut().for_each(|v| *v = 0.0);
        for (slots, &k) in s.edge_slots.iter().zip(&s.edge_ids) {
            let e = self.edges[k].as_ref().expect("active edge");
            let (r, a, b) = linearize(&self.poses[e.from], &self.poses[e.to], &e.measurement);
            let info = info_matrix(&e.information);
            let w = kernel.eval(chi2(&r, &info)).1;
            let wi = info * w;
            let at = a.transpose() * wi;
            let bt = b.transpose() * wi;
            let (hii, hij, hjj) = (at * a, at * b, bt * b);
            let (gi, gj) = (at * r, bt * r);
            let (va, vb) = (s.var[e.from], s.var[e.to]);
            if slots[0] != NONE {
                h[slots[0]] += hii;
            }
            if slots[1] != NONE {
                // The block at (min, max): H_ij when i comes first in the order, else H_ji.
                h[slots[1]] += if va < vb { hij } else { hij.transpose() };
            }
            if slots[2] != NONE {
                h[slots[2]] += hjj;
            }
            if va != NONE {
                for p in 0..3 {
                    g[3 * va + p] += gi[p];
                }
            }
            if vb != NONE {
                for p in 0..3 {
                    g[3 * vb + p] += gj[p];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se2::compose;
    use std::f64::consts::PI;

    const EYE: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    #[test]
    fn jacobians_match_finite_differences_on_the_manifold() {
        let xi = [0.3, -1.2, 0.8];
        let xj = [2.0, 0.5, -2.9];
        let z = [1.1, 0.4, 2.5];
        let (e0, a, b) = linearize(&xi, &xj, &z);
        let h = 1e-6;
        for k in 0..3 {
            let mut delta = [0.0; 3];
            delta[k] = h;
            let (e1, _, _) = linearize(&retract(&xi, &delta), &xj, &z);
            let (e2, _, _) = linearize(&xi, &retract(&xj, &delta), &z);
            for r in 0..3 {
                assert!(((e1[r] - e0[r]) / h - a[(r, k)]).abs() < 1e-5, "A[{r},{k}]");
                assert!(((e2[r] - e0[r]) / h - b[(r, k)]).abs() < 1e-5, "B[{r},{k}]");
            }
        }
    }

    #[test]
    fn retract_is_the_exponential_map() {
        // A pure rotation turns in place; a twist with both parts follows a circular arc:
        // Exp(v, 0, w) ends at (v sin w / w, v (1 - cos w) / w, w).
        let x = [1.0, 2.0, 0.5];
        let r = retract(&x, &[0.0, 0.0, 0.3]);
        assert!(
            (r[0] - 1.0).abs() < 1e-15 && (r[1] - 2.0).abs() < 1e-15 && (r[2] - 0.8).abs() < 1e-15
        );
        let a = retract(&[0.0; 3], &[2.0, 0.0, 1.0]);
        assert!(
            (a[0] - 2.0 * 1f64.sin()).abs() < 1e-12
                && (a[1] - 2.0 * (1.0 - 1f64.cos())).abs() < 1e-12
        );
        let tiny = retract(&[0.0; 3], &[1.0, 0.0, 1e-8]);
        assert!((tiny[0] - 1.0).abs() < 1e-12 && (tiny[1] - 0.5e-8).abs() < 1e-15);
    }

    #[test]
    fn chain_reaches_the_measurements() {
        let mut g = PoseGraph::new();
        let z = [1.0, 0.2, 0.3];
        let mut truth = [0.0; 3];
        g.add_node(truth).unwrap();
        for i in 1..6 {
            truth = compose(truth, z);
            g.add_node([i as f64, 0.0, 0.0]).unwrap();
            g.add_edge(i - 1, i, z, EYE, EdgeKind::Odometry).unwrap();
        }
        let rep = g.optimize(&OptimizeOptions::default()).unwrap();
        assert!(rep.converged && rep.final_error < 1e-18, "{rep:?}");
        let last = g.poses()[5];
        for k in 0..3 {
            assert!((last[k] - truth[k]).abs() < 1e-9);
        }
    }

    #[test]
    fn two_measurements_average_by_information() {
        // One free node seen from the fixed origin twice: the optimum is the
        // information-weighted mean of the two measurements.
        let mut g = PoseGraph::new();
        g.add_node([0.0; 3]).unwrap();
        g.add_node([5.0, 5.0, 1.0]).unwrap();
        let w1 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let w2 = [[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]];
        g.add_edge(0, 1, [1.0, 0.0, 0.1], w1, EdgeKind::Odometry)
            .unwrap();
        g.add_edge(0, 1, [2.0, 1.0, 0.2], w2, EdgeKind::Loop)
            .unwrap();
        g.optimize(&OptimizeOptions::default()).unwrap();
        let p = g.poses()[1];
        assert!((p[2] - 0.175).abs() < 1e-9, "{p:?}");
        // With node 0 at the origin, chi2_k = w_k (|t - t_k|^2 + (theta - theta_k)^2) since
        // R_z^T preserves norms: the optimum is the weighted mean of the measured translations.
        assert!((p[0] - (1.0 + 3.0 * 2.0) / 4.0).abs() < 1e-9, "{p:?}");
        assert!((p[1] - (0.0 + 3.0 * 1.0) / 4.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn sparse_ldl_matches_a_dense_solve() {
        // A random graph with loops; compare the sparse solve of the normal equations with a
        // dense one built from the same assembled upper triangle.
        let mut g = crate::testing::Lcg(7);
        let mut rnd = || g.unit();
        let mut g = PoseGraph::new();
        for _ in 0..40 {
            g.add_node([10.0 * rnd(), 10.0 * rnd(), 6.0 * rnd() - 3.0])
                .unwrap();
        }
        for i in 1..40 {
            g.add_edge(i - 1, i, [1.0, 0.1, 0.2], EYE, EdgeKind::Odometry)
                .unwrap();
        }
        for _ in 0..40 {
            let (i, j) = ((rnd() * 40.0) as usize, (rnd() * 40.0) as usize);
            if i != j {
                let info = [[2.0, 0.3, 0.1], [0.3, 3.0, 0.2], [0.1, 0.2, 4.0]];
                g.add_edge(i, j, [rnd(), rnd(), rnd()], info, EdgeKind::Loop)
                    .unwrap();
            }
        }
        let (s, _) = Structure::build(&g, None);
        let n = 3 * s.nb;
        let mut h = vec![Matrix3::zeros(); s.col_ptr[s.nb]];
        let mut grad = vec![0.0; n];
        g.assemble(&s, RobustKernel::None, &mut h, &mut grad);
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for c in 0..s.nb {
            let rows = s.col_ptr[c]..s.col_ptr[c + 1];
            for (&r, block) in s.row_idx[rows.clone()].iter().zip(&h[rows]) {
                for (a, b) in (0..3).flat_map(|a| (0..3).map(move |b| (a, b))) {
                    dense[(3 * r + a, 3 * c + b)] = block[(a, b)];
                    dense[(3 * c + b, 3 * r + a)] = block[(a, b)];
                }
            }
        }
        let mut f = Factor::new(&s);
        assert!(f.factor(&s, &h));
        let mut x = grad.clone();
        f.solve(&s, &mut x);
        let expect = dense
            .lu()
            .solve(&nalgebra::DVector::from_vec(grad))
            .unwrap();
        for k in 0..n {
            assert!(
                (x[k] - expect[k]).abs() < 1e-8 * (1.0 + expect[k].abs()),
                "{k}: {} vs {}",
                x[k],
                expect[k]
            );
        }
    }

    #[test]
    fn reused_order_gives_the_same_optimum() {
        // Growing a ring node by node with an optimisation after each step reuses stale
        // orders; the result must equal a fresh optimisation of the final graph.
        let step = [1.0, 0.0, 2.0 * PI / 60.0];
        let mut inc = PoseGraph::new();
        let mut pose = [0.0; 3];
        inc.add_node(pose).unwrap();
        for k in 1..60 {
            pose = compose(pose, [1.05, 0.02, step[2] * 1.01]);
            inc.add_node(pose).unwrap();
            inc.add_edge(k - 1, k, step, EYE, EdgeKind::Odometry)
                .unwrap();
            if k % 7 == 0 && k > 14 {
                inc.add_edge(k - 14, k, [0.0; 3], EYE, EdgeKind::Loop).ok();
                inc.remove_edge(inc.edges().len() - 1).unwrap();
            }
            inc.optimize(&OptimizeOptions::default()).unwrap();
        }
        inc.add_edge(59, 0, step, EYE, EdgeKind::Loop).unwrap();
        let mut fresh = PoseGraph::new();
        for p in inc.poses() {
            fresh.add_node(*p).unwrap();
        }
        for e in inc.edges().iter().flatten() {
            fresh
                .add_edge(e.from, e.to, e.measurement, e.information, e.kind)
                .unwrap();
        }
        let a = inc.optimize(&OptimizeOptions::default()).unwrap();
        let b = fresh.optimize(&OptimizeOptions::default()).unwrap();
        assert!((a.final_error - b.final_error).abs() < 1e-9, "{a:?} {b:?}");
        assert!(a.final_error < 1e-12, "{a:?}");
        for (p, q) in inc.poses().iter().zip(fresh.poses()) {
            for k in 0..3 {
                assert!((p[k] - q[k]).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn minimum_degree_is_a_permutation() {
        let adj = vec![vec![1, 2, 3], vec![0], vec![0, 3], vec![0, 2]];
        let mut o = minimum_degree(adj);
        assert_eq!(o[0], 1);
        o.sort_unstable();
        assert_eq!(o, vec![0, 1, 2, 3]);
    }

    #[test]
    fn bad_input_is_rejected() {
        let mut g = PoseGraph::new();
        assert!(g.add_node([f64::NAN, 0.0, 0.0]).is_err());
        g.add_node([0.0; 3]).unwrap();
        g.add_node([1.0, 0.0, 0.0]).unwrap();
        assert!(g.add_edge(0, 2, [0.0; 3], EYE, EdgeKind::Odometry).is_err());
        assert!(g.add_edge(1, 1, [0.0; 3], EYE, EdgeKind::Odometry).is_err());
        let neg = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(g.add_edge(0, 1, [0.0; 3], neg, EdgeKind::Odometry).is_err());
        let asym = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(g
            .add_edge(0, 1, [0.0; 3], asym, EdgeKind::Odometry)
            .is_err());
        let e = g
            .add_edge(0, 1, [1.0, 0.0, 0.0], EYE, EdgeKind::Odometry)
            .unwrap();
        g.remove_edge(e).unwrap();
        assert!(g.remove_edge(e).is_err());
        assert_eq!(g.num_edges(), 0);
        let opts = OptimizeOptions {
            kernel: RobustKernel::Cauchy(0.0),
            ..Default::default()
        };
        assert!(g.optimize(&opts).is_err());
    }
}
