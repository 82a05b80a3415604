//! Ray casting on the paper's scene: the scan fast path, the per-ray path, and how both
//! scale with the number of static shapes.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lidar2d_core::world::{Circle, ShapeSpec, World};
use std::f64::consts::{PI, TAU};
use std::hint::black_box;

fn paper_world(extra_boxes: usize) -> World {
    let seg = |a: [f64; 2], b: [f64; 2]| ShapeSpec::Segment { a, b };
    let mut shapes = vec![
        (0, seg([-5.0, -4.0], [5.0, -4.0])),
        (1, seg([5.0, -4.0], [5.0, 4.0])),
        (2, seg([5.0, 4.0], [-5.0, 4.0])),
        (3, seg([-5.0, 4.0], [-5.0, -4.0])),
        (
            4,
            ShapeSpec::Box {
                center: [3.7, -2.5],
                size: [1.1, 1.1],
                angle: 0.0,
            },
        ),
        (
            5,
            ShapeSpec::Box {
                center: [-3.6, 2.0],
                size: [0.8, 0.8],
                angle: 0.35,
            },
        ),
        (
            6,
            ShapeSpec::Circle {
                center: [0.0, 2.6],
                radius: 0.25,
            },
        ),
    ];
    // Clutter: small boxes on a grid in the upper half of the room.
    for k in 0..extra_boxes {
        let (i, j) = ((k % 40) as f64, (k / 40) as f64);
        let center = [-4.5 + 0.23 * i, 0.5 + 0.2 * (j % 16.0)];
        shapes.push((
            7 + k as i64,
            ShapeSpec::Box {
                center,
                size: [0.05, 0.05],
                angle: 0.1 * i,
            },
        ));
    }
    World::new(&shapes).expect("valid scene")
}

fn frames(n: usize) -> (Vec<[f64; 3]>, Vec<Circle>) {
    let poses = (0..n)
        .map(|k| {
            let t = k as f64 / n as f64;
            [-2.3 + 4.6 * t, -2.9 + 2.5 * t, TAU * t - PI]
        })
        .collect();
    let dynamic = (0..n)
        .flat_map(|k| {
            let t = k as f64 / n as f64;
            [
                Circle {
                    id: 7,
                    center: [-1.0 + t, 0.5],
                    radius: 0.16,
                },
                Circle {
                    id: 8,
                    center: [2.0, 2.0 - t],
                    radius: 0.2,
                },
            ]
        })
        .collect();
    (poses, dynamic)
}

fn bench(c: &mut Criterion) {
    let beams: Vec<f64> = (0..720).map(|k| -PI + k as f64 * TAU / 720.0).collect();
    let n = 100;
    let (poses, dynamic) = frames(n);
    let mut g = c.benchmark_group("raycast");
    g.throughput(Throughput::Elements((n * beams.len()) as u64));
    for extra in [0_usize, 100, 1000] {
        let w = paper_world(extra);
        g.bench_with_input(BenchmarkId::new("scan_batch", 7 + extra), &w, |b, w| {
            b.iter(|| black_box(w.scan_batch(&poses, &beams, 18.0, &dynamic).expect("ok")))
        });
        let origins: Vec<[f64; 2]> = poses
            .iter()
            .flat_map(|p| std::iter::repeat_n([p[0], p[1]], beams.len()))
            .collect();
        let angles: Vec<f64> = poses
            .iter()
            .flat_map(|p| beams.iter().map(move |a| a + p[2]))
            .collect();
        g.bench_with_input(BenchmarkId::new("per_ray", 7 + extra), &w, |b, w| {
            b.iter(|| {
                black_box(
                    w.raycast(&origins, &angles, 18.0, &dynamic[..2])
                        .expect("ok"),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
