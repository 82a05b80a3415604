//! Exact k-NN: tree build plus one query per point, at k = 1..200.

use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::knn::knn;
use std::hint::black_box;

fn uniform(n: usize, side: f64) -> Vec<[f64; 2]> {
    let mut s = 7u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * side
    };
    (0..n).map(|_| [next(), next()]).collect()
}

fn bench(c: &mut Criterion) {
    for n in [1_000, 10_000] {
        let pts = uniform(n, 100.0);
        for k in [1, 10, 100, 200] {
            c.bench_function(&format!("knn_n{n}_k{k}"), |b| {
                b.iter(|| knn(black_box(&pts), black_box(&pts), k).unwrap())
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
