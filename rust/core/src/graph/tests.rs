//! Tests of the pose graph: Jacobians, the retraction, the sparse solve, optima.
use super::ldl::{minimum_degree, Factor, Pattern, Structure};
use super::model::{linearize, retract};
use super::*;
use crate::se2::compose;
use nalgebra::Matrix3;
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
    assert!((r[0] - 1.0).abs() < 1e-15 && (r[1] - 2.0).abs() < 1e-15 && (r[2] - 0.8).abs() < 1e-15);
    let a = retract(&[0.0; 3], &[2.0, 0.0, 1.0]);
    assert!(
        (a[0] - 2.0 * 1f64.sin()).abs() < 1e-12 && (a[1] - 2.0 * (1.0 - 1f64.cos())).abs() < 1e-12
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
    let ends = g.active_edges();
    let pattern = Pattern {
        fixed: &g.fixed,
        edges: &ends,
    };
    let (s, _) = Structure::build(&pattern, None);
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
