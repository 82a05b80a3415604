//! Pose-graph optimisation of a CSAIL-sized synthetic Manhattan world (2000 poses, 1000 loop
//! closures), from composed odometry to convergence. `cargo bench -p lidar2d-core --bench graph`.

use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::graph::{EdgeKind, OptimizeOptions, PoseGraph};
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;

mod common;
use common::Rng;

fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (s, c) = a[2].sin_cos();
    [
        a[0] + c * b[0] - s * b[1],
        a[1] + s * b[0] + c * b[1],
        a[2] + b[2],
    ]
}

fn between(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (s, c) = a[2].sin_cos();
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    [c * dx + s * dy, -s * dx + c * dy, b[2] - a[2]]
}

/// The same world as benches/bench_pose_graph.py: a walk on a 1 m grid within +-10 m.
fn manhattan(nodes: usize) -> PoseGraph {
    let sigma = [0.05, 0.05, 0.01];
    let info = [[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 1e4]];
    let mut rng = Rng(1);
    let mut truth = vec![[0.0f64; 3]];
    let mut odo = vec![[0.0f64; 3]];
    let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    cells.insert((0, 0), vec![0]);
    let mut edges = Vec::new();
    let mut loops = 0;
    for k in 1..nodes {
        let prev = truth[k - 1];
        let r = rng.open_unit();
        let mut turn = if r < 0.6 {
            0.0
        } else if r < 0.8 {
            FRAC_PI_2
        } else {
            -FRAC_PI_2
        };
        let mut next = compose(compose(prev, [0.0, 0.0, turn]), [1.0, 0.0, 0.0]);
        for alt in [FRAC_PI_2, -FRAC_PI_2, std::f64::consts::PI] {
            if next[0].abs() <= 10.5 && next[1].abs() <= 10.5 {
                break;
            }
            turn = alt;
            next = compose(compose(prev, [0.0, 0.0, turn]), [1.0, 0.0, 0.0]);
        }
        truth.push(next);
        let noisy = |rng: &mut Rng, z: [f64; 3]| {
            [
                z[0] + rng.normal(sigma[0]),
                z[1] + rng.normal(sigma[1]),
                z[2] + rng.normal(sigma[2]),
            ]
        };
        let z = noisy(&mut rng, between(prev, next));
        odo.push(compose(odo[k - 1], z));
        edges.push((k - 1, k, z, EdgeKind::Odometry));
        let cell = (next[0].round() as i64, next[1].round() as i64);
        let list = cells.entry(cell).or_default();
        if let Some(&i) = list.iter().find(|&&i| k - i >= 20) {
            if loops < 1000 {
                edges.push((
                    i,
                    k,
                    noisy(&mut rng, between(truth[i], next)),
                    EdgeKind::Loop,
                ));
                loops += 1;
            }
        }
        list.push(k);
    }
    let mut g = PoseGraph::new();
    for p in odo {
        g.add_node(p).expect("finite pose");
    }
    for (i, j, z, kind) in edges {
        g.add_edge(i, j, z, info, kind).expect("valid edge");
    }
    g
}

fn bench(c: &mut Criterion) {
    let graph = manhattan(2000);
    c.bench_function("pose_graph_manhattan_2000", |b| {
        b.iter(|| {
            let mut g = graph.clone();
            g.optimize(&OptimizeOptions::default()).expect("optimise")
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
