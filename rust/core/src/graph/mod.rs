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

mod ldl;
mod lm;
mod model;
#[cfg(test)]
mod tests;

use crate::se2::wrap;
use crate::{invalid, Result};
use ldl::{Pattern, Structure};
use model::{chi2, info_matrix, linearize};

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
    pub(crate) fn eval(self, s: f64) -> (f64, f64) {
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

    /// The active edges as `(edge id, from, to)`, in id order.
    fn active_edges(&self) -> Vec<(usize, usize, usize)> {
        self.edges
            .iter()
            .enumerate()
            .filter_map(|(k, e)| e.as_ref().map(|e| (k, e.from, e.to)))
            .collect()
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

    pub(super) fn costs(&self, poses: &[[f64; 3]], kernel: RobustKernel) -> (f64, f64) {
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
            let ends = self.active_edges();
            let pattern = Pattern {
                fixed: &self.fixed,
                edges: &ends,
            };
            let (s, ordering) = Structure::build(&pattern, self.ordering.as_ref());
            self.structure = Some(s);
            self.ordering = Some(ordering);
        }
        let s = self.structure.take().expect("structure built");
        let result = self.levenberg_marquardt(&s, opts, &mut report);
        self.structure = Some(s);
        result.map(|_| report)
    }
}
