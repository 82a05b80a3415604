//! Exact k-NN: tree build plus one query per point, at k = 1..200.

use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::knn::knn;
use std::hint::black_box;

mod common;
use common::uniform;

fn bench(c: &mut Criterion) {
    for n in [1_000, 10_000] {
        let pts = uniform(n, 100.0, 7);
        for k in [1, 10, 100, 200] {
            c.bench_function(&format!("knn_n{n}_k{k}"), |b| {
                b.iter(|| knn(black_box(&pts), black_box(&pts), k).unwrap())
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
