//! Levenberg-Marquardt on the robustified cost of a [`PoseGraph`], with Nielsen's damping
//! update, and the assembly of its normal equations (IRLS weights of the robust kernel).

use super::ldl::{Factor, Structure, NONE};
use super::model::{chi2, info_matrix, linearize, retract};
use super::{OptimizeOptions, OptimizeReport, PoseGraph, RobustKernel};
use crate::Result;
use nalgebra::Matrix3;

/// Damped steps tried per linearisation before giving up.
const MAX_DAMPING_TRIES: usize = 12;

/// The Levenberg-Marquardt damping `lambda` added to the diagonal of the normal matrix.
struct Damping {
    lambda: f64,
    /// A floor that keeps every pivot positive, also for nodes no edge constrains.
    lambda_min: f64,
    /// Growth factor of `lambda` after a rejected step (doubles at each rejection).
    nu: f64,
}

impl Damping {
    /// The first damping: a small fraction of the largest diagonal entry of `h`.
    fn initial(s: &Structure, h: &[Matrix3<f64>]) -> Damping {
        let max_diag = s
            .diag_slot
            .iter()
            .fold(0.0f64, |a, &k| a.max(h[k].diagonal().max()));
        Damping {
            lambda: 1e-5 * max_diag.max(1e-12),
            lambda_min: 1e-14 * max_diag.max(1e-12),
            nu: 2.0,
        }
    }

    fn rejected(&mut self) {
        self.lambda *= self.nu;
        self.nu *= 2.0;
    }

    /// Nielsen's update with a floor of 1/10 (not 1/3): long chains have soft modes
    /// (eigenvalues far below max diag(H)) that a slowly shrinking lambda keeps damped for
    /// many iterations.
    fn accepted(&mut self, rho: f64) {
        self.lambda =
            (self.lambda * 0.1f64.max(1.0 - (2.0 * rho - 1.0).powi(3))).max(self.lambda_min);
        self.nu = 2.0;
    }
}

/// The buffers of one optimisation, sized for one structure.
struct Workspace {
    h: Vec<Matrix3<f64>>,
    damped: Vec<Matrix3<f64>>,
    g: Vec<f64>,
    dx: Vec<f64>,
    factor: Factor,
    trial: Vec<[f64; 3]>,
}

/// What one linearisation's damped steps ended with.
enum Outcome {
    /// A step lowered the cost; `converged` when it lowered it by too little to go on.
    Accepted { converged: bool },
    /// No damping gave a decrease: the poses are a minimum.
    Stuck,
}

impl PoseGraph {
    pub(super) fn levenberg_marquardt(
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
        let mut ws = Workspace {
            h: vec![Matrix3::zeros(); nnz],
            damped: vec![Matrix3::zeros(); nnz],
            g: vec![0.0; n],
            dx: vec![0.0; n],
            factor: Factor::new(s),
            trial: self.poses.clone(),
        };
        let mut cost = rep.initial_cost;
        let mut damping: Option<Damping> = None;
        while rep.iterations < opts.max_iterations {
            rep.iterations += 1;
            self.assemble(s, opts.kernel, &mut ws.h, &mut ws.g);
            let d = damping.get_or_insert_with(|| Damping::initial(s, &ws.h));
            match self.damped_step(s, opts, &mut ws, d, &mut cost) {
                Outcome::Accepted { converged: false } => {}
                Outcome::Accepted { converged: true } | Outcome::Stuck => {
                    rep.converged = true;
                    break;
                }
            }
        }
        let (plain, robust) = self.costs(&self.poses, opts.kernel);
        rep.final_error = plain;
        rep.final_cost = robust;
        Ok(())
    }

    /// Tries damped Gauss-Newton steps from the current linearisation, raising the damping
    /// until one lowers `cost` (the poses then take it) or the model predicts no decrease.
    fn damped_step(
        &mut self,
        s: &Structure,
        opts: &OptimizeOptions,
        ws: &mut Workspace,
        d: &mut Damping,
        cost: &mut f64,
    ) -> Outcome {
        for _ in 0..MAX_DAMPING_TRIES {
            ws.damped.copy_from_slice(&ws.h);
            for &k in &s.diag_slot {
                for i in 0..3 {
                    ws.damped[k][(i, i)] += d.lambda;
                }
            }
            if !ws.factor.factor(s, &ws.damped) {
                d.rejected();
                continue;
            }
            for (dx, gi) in ws.dx.iter_mut().zip(&ws.g) {
                *dx = -gi;
            }
            ws.factor.solve(s, &mut ws.dx);
            for (node, p) in self.poses.iter().enumerate() {
                let v = s.var[node];
                ws.trial[node] = if v == NONE {
                    *p
                } else {
                    retract(p, &ws.dx[3 * v..3 * v + 3])
                };
            }
            let (_, new_cost) = self.costs(&ws.trial, opts.kernel);
            let predicted: f64 = ws
                .dx
                .iter()
                .zip(&ws.g)
                .map(|(dx, gi)| dx * (d.lambda * dx - gi))
                .sum();
            let rho = (*cost - new_cost) / predicted;
            if new_cost.is_finite() && predicted > 0.0 && rho > 0.0 {
                let decrease = *cost - new_cost;
                std::mem::swap(&mut self.poses, &mut ws.trial);
                *cost = new_cost;
                d.accepted(rho);
                // chi2 is dimensionless, so an absolute floor is meaningful; steps below
                // 1e-12 (m or rad) change nothing a caller can see.
                let step = ws.dx.iter().fold(0.0f64, |a, dx| a.max(dx.abs()));
                let converged = decrease <= opts.relative_tolerance * (*cost + decrease)
                    || *cost < 1e-20
                    || step < 1e-12;
                return Outcome::Accepted { converged };
            }
            if predicted.is_nan() || predicted <= 1e-15 * cost.max(1e-300) {
                // The model predicts no decrease: the current poses are a minimum.
                return Outcome::Stuck;
            }
            d.rejected();
        }
        Outcome::Stuck
    }

    /// Gauss-Newton normal equations `H` (upper triangle, values in pattern order) and
    /// gradient `g = J^T W Omega e`, with IRLS weights `rho'(chi2)` at the current poses.
    pub(super) fn assemble(
        &self,
        s: &Structure,
        kernel: RobustKernel,
        h: &mut [Matrix3<f64>],
        g: &mut [f64],
    ) {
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
