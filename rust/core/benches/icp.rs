//! ICP of two 720-point scans, 0.15 m / 3 deg apart, started at the identity: an easy pair
//! (exact ranges in a room with a block) and the noisy pair of `benches/bench_icp.py` (a room
//! with clutter, 1 cm range noise).
use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::icp::{align, Config, Target, NORMAL_NEIGHBORS};
use std::hint::black_box;

mod common;
use common::Rng;

/// Rectangle `(x0, y0, x1, y1)` as its four sides.
fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> [[f64; 4]; 4] {
    [
        [x0, y0, x1, y0],
        [x1, y0, x1, y1],
        [x1, y1, x0, y1],
        [x0, y1, x0, y0],
    ]
}

/// Robot-frame end points of 720 beams cast from `pose` against `segs`, plus Gaussian range
/// noise of `sigma` m (a fixed generator: the same scans every run).
fn scan(segs: &[[f64; 4]], pose: [f64; 3], sigma: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng(seed);
    (0..720)
        .filter_map(|k| {
            let a = -std::f64::consts::PI + k as f64 * std::f64::consts::PI / 360.0;
            let (dx, dy) = ((pose[2] + a).cos(), (pose[2] + a).sin());
            let mut best = f64::INFINITY;
            for s in segs {
                let (ex, ey) = (s[2] - s[0], s[3] - s[1]);
                let (wx, wy) = (s[0] - pose[0], s[1] - pose[1]);
                let den = dx * ey - dy * ex;
                if den.abs() < 1e-12 {
                    continue;
                }
                let t = (wx * ey - wy * ex) / den;
                let u = (wx * dy - wy * dx) / den;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    best = best.min(t);
                }
            }
            let noise = rng.normal(sigma);
            best.is_finite()
                .then(|| [(best + noise) * a.cos(), (best + noise) * a.sin()])
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (p0, p1) = ([0.5, 0.3, 0.2], [0.62, 0.38, 0.2 + 3f64.to_radians()]);
    let easy: Vec<[f64; 4]> = [rect(-6.0, -4.0, 6.0, 4.0), rect(-2.0, -1.0, 2.0, 1.0)].concat();
    let mut noisy: Vec<[f64; 4]> = [
        rect(-6.0, -4.0, 6.0, 4.0),
        rect(-2.0, -1.0, 2.0, 1.0),
        rect(3.5, 2.0, 4.0, 2.5),
        rect(-4.5, -3.0, -4.0, -2.5),
    ]
    .concat();
    noisy.extend([
        [-6.0, 0.5, -4.5, 0.5],
        [4.0, -4.0, 4.0, -2.5],
        [-1.0, 2.5, 1.5, 3.2],
    ]);
    let cfg = Config::default();
    for (name, segs, sigma) in [("easy", &easy, 0.0), ("noisy", &noisy, 0.01)] {
        let target = scan(segs, p0, sigma, 1);
        let source = scan(segs, p1, sigma, 2);
        c.bench_function(
            &format!("icp 720 point-to-line {name}, target built"),
            |b| {
                b.iter(|| {
                    let t = Target::new(black_box(&target), NORMAL_NEIGHBORS).unwrap();
                    align(black_box(&source), &t, [0.0; 3], &cfg).unwrap()
                })
            },
        );
        let t = Target::new(&target, NORMAL_NEIGHBORS).unwrap();
        let a = align(&source, &t, [0.0; 3], &cfg).unwrap();
        println!("{name}: {} iterations, pose {:?}", a.iterations, a.pose);
        c.bench_function(
            &format!("icp 720 point-to-line {name}, prepared target"),
            |b| b.iter(|| align(black_box(&source), &t, [0.0; 3], &cfg).unwrap()),
        );
        c.bench_function(
            &format!("icp target build {name} (grid + normals) 720"),
            |b| b.iter(|| Target::new(black_box(&target), NORMAL_NEIGHBORS).unwrap()),
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
