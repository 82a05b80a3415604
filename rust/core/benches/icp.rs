//! ICP of two 720-point scans of a room with clutter, 0.15 m / 3 deg apart.
use criterion::{criterion_group, criterion_main, Criterion};
use lidar2d_core::icp::{align, Config, Target, NORMAL_NEIGHBORS};
use std::hint::black_box;

fn scan(pose: [f64; 3]) -> Vec<[f64; 2]> {
    // Beams cast against an axis-aligned 12 x 8 m room and a 4 x 2 m block at its centre.
    let segs: [[f64; 4]; 8] = [
        [-6.0, -4.0, 6.0, -4.0],
        [6.0, -4.0, 6.0, 4.0],
        [6.0, 4.0, -6.0, 4.0],
        [-6.0, 4.0, -6.0, -4.0],
        [-2.0, -1.0, 2.0, -1.0],
        [2.0, -1.0, 2.0, 1.0],
        [2.0, 1.0, -2.0, 1.0],
        [-2.0, 1.0, -2.0, -1.0],
    ];
    (0..720)
        .filter_map(|k| {
            let a = -std::f64::consts::PI + k as f64 * std::f64::consts::PI / 360.0;
            let (dx, dy) = ((pose[2] + a).cos(), (pose[2] + a).sin());
            let mut best = f64::INFINITY;
            for s in &segs {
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
            best.is_finite().then(|| [best * a.cos(), best * a.sin()])
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let target = scan([0.5, 0.3, 0.2]);
    let source = scan([0.62, 0.38, 0.2 + 3f64.to_radians()]);
    let cfg = Config::default();
    c.bench_function("icp 720 point-to-line, target built", |b| {
        b.iter(|| {
            let t = Target::new(black_box(&target), NORMAL_NEIGHBORS).unwrap();
            align(black_box(&source), &t, [0.0; 3], &cfg).unwrap()
        })
    });
    let t = Target::new(&target, NORMAL_NEIGHBORS).unwrap();
    c.bench_function("icp 720 point-to-line, prepared target", |b| {
        b.iter(|| align(black_box(&source), &t, [0.0; 3], &cfg).unwrap())
    });
    c.bench_function("icp target build (tree + normals) 720", |b| {
        b.iter(|| Target::new(black_box(&target), NORMAL_NEIGHBORS).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
