//! Correlative branch-and-bound loop-closure search: 150 scan points, 8 m / 30 deg window.
use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::matcher::{match_scan, Submap, Window};
use std::hint::black_box;

fn room() -> Vec<[f64; 2]> {
    let mut pts = Vec::new();
    for i in 0..600 {
        let t = i as f64 / 600.0;
        pts.push([-8.0 + 16.0 * t, -5.0]);
        pts.push([-8.0 + 16.0 * t, 5.0]);
        pts.push([-8.0, -5.0 + 10.0 * t]);
        pts.push([8.0, -5.0 + 10.0 * t]);
        pts.push([1.0 + 2.0 * t, 1.0]);
        pts.push([-3.0, -3.0 + 2.0 * t]);
    }
    pts
}

fn bench(c: &mut Criterion) {
    let map = room();
    let truth: [f64; 3] = [1.5, -0.7, 0.2];
    let (cs, sn) = (truth[2].cos(), truth[2].sin());
    let scan: Vec<[f64; 2]> = map
        .iter()
        .step_by(24)
        .map(|p| {
            let (dx, dy) = (p[0] - truth[0], p[1] - truth[1]);
            [cs * dx + sn * dy, -sn * dx + cs * dy]
        })
        .collect();
    c.bench_function("submap build 16x10 m at 10 cells/m, depth 7", |b| {
        b.iter(|| Submap::new(black_box(&map), 10.0, 0.15, 7).unwrap())
    });
    let sub = Submap::new(&map, 10.0, 0.15, 7).unwrap();
    let w = Window {
        linear: 8.0,
        angular: 30f64.to_radians(),
        angular_step: 0.0,
        min_score: 320.0 / 720.0,
    };
    c.bench_function("branch and bound 150 points, 8 m / 30 deg", |b| {
        b.iter(|| match_scan(&sub, black_box(&scan), [0.0; 3], &w).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
