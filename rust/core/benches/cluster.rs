//! Euclidean and K-NN clustering of a synthetic 720-beam scan (a 10 m x 8 m room with a few
//! objects, the paper's layout), and Euclidean clustering of 100k uniform points.

use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::cluster::{euclidean_clusters, knn_clusters, SizeLimits};
use std::f64::consts::PI;
use std::hint::black_box;

mod common;
use common::uniform;

fn room_scan() -> Vec<[f64; 2]> {
    // Ranges to the walls of a 10 x 8 room seen from (-1, -1), with circles in front.
    let circles = [([1.0, 1.0], 0.2), ([-2.0, 1.5], 0.16), ([2.7, -1.5], 0.5)];
    (0..720)
        .map(|i| {
            let a = -PI + i as f64 * 2.0 * PI / 720.0;
            let (c, s) = (a.cos(), a.sin());
            let o = [-1.0, -1.0];
            let tx = if c > 0.0 {
                (5.0 - o[0]) / c
            } else {
                (-5.0 - o[0]) / c
            };
            let ty = if s > 0.0 {
                (4.0 - o[1]) / s
            } else {
                (-4.0 - o[1]) / s
            };
            let mut t = tx.min(ty);
            for (ctr, r) in circles {
                let d = [ctr[0] - o[0], ctr[1] - o[1]];
                let b = d[0] * c + d[1] * s;
                let disc = b * b - (d[0] * d[0] + d[1] * d[1] - r * r);
                if disc >= 0.0 && b > 0.0 {
                    t = t.min(b - disc.sqrt());
                }
            }
            [o[0] + t * c, o[1] + t * s]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let scan = room_scan();
    let lim = SizeLimits::default();
    c.bench_function("euclidean_scan720", |b| {
        b.iter(|| euclidean_clusters(black_box(&scan), 0.15, lim).unwrap())
    });
    for k in [100, 200] {
        c.bench_function(&format!("knn_clusters_scan720_k{k}"), |b| {
            b.iter(|| knn_clusters(black_box(&scan), k, 0.15, lim).unwrap())
        });
    }
    let pts = uniform(100_000, 100.0, 42);
    c.bench_function("euclidean_uniform100k", |b| {
        b.iter(|| euclidean_clusters(black_box(&pts), 0.3, lim).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
