//! Tests of ICP against known transforms, and of its nearest-point searches against the k-d tree.
use super::buckets::Buckets;
use super::target::{dist2, CLEAR_MARGIN};
use super::*;
use crate::knn::KdTree;
use crate::se2::{inverse, transform};

/// A closed room with a few boxes, sampled densely: well conditioned in x, y and theta.
fn room() -> Vec<[f64; 2]> {
    let mut pts = Vec::new();
    let n = 200;
    for i in 0..n {
        let t = i as f64 / n as f64;
        pts.push([-4.0 + 8.0 * t, -3.0]);
        pts.push([-4.0 + 8.0 * t, 3.0]);
        pts.push([-4.0, -3.0 + 6.0 * t]);
        pts.push([4.0, -3.0 + 6.0 * t]);
        pts.push([1.0 + 0.5 * t, 1.0]);
        pts.push([1.0, 1.0 + 0.5 * t]);
    }
    pts
}

#[test]
fn recovers_known_transform_both_methods() {
    let target = room();
    // Point-to-point has local minima one sample spacing (4 cm) apart, so it starts closer.
    for (method, truth) in [
        (Method::PointToLine, [0.12, -0.08, 0.05]),
        (Method::PointToPoint, [0.01, -0.008, 0.004]),
    ] {
        // Source points in the source frame: target points seen from `truth`.
        let source = transform(inverse(truth), &target);
        let cfg = Config {
            method,
            max_iterations: 100,
            ..Config::default()
        };
        let a = icp(&source, &target, [0.0, 0.0, 0.0], &cfg).unwrap();
        for (got, want) in a.pose.iter().zip(truth) {
            assert!((got - want).abs() < 1e-6, "{method:?} {a:?}");
        }
        assert!(a.converged);
        assert_eq!(a.inliers, source.len());
    }
}

#[test]
fn coarse_start_reaches_the_same_solution() {
    let target = room();
    let truth = [0.12, -0.08, 0.05];
    let source = transform(inverse(truth), &target);
    for stride in [1, 3, 6] {
        let cfg = Config {
            coarse_stride: stride,
            max_iterations: 100,
            ..Config::default()
        };
        let a = icp(&source, &target, [0.0; 3], &cfg).unwrap();
        for (got, want) in a.pose.iter().zip(truth) {
            assert!((got - want).abs() < 1e-9, "stride {stride}: {a:?}");
        }
        assert!(a.converged && a.inliers == source.len());
    }
    let bad = Config {
        coarse_stride: 0,
        ..Config::default()
    };
    assert!(icp(&source, &target, [0.0; 3], &bad).is_err());
}

#[test]
fn one_wall_gives_large_variance_along_it() {
    let wall: Vec<[f64; 2]> = (0..300).map(|i| [i as f64 * 0.02, 1.0]).collect();
    let source = transform([-0.1, -0.02, 0.0], &wall);
    let a = icp(&source, &wall, [0.0, 0.0, 0.0], &Config::default()).unwrap();
    assert!(a.pose.iter().all(|v| v.is_finite()));
    assert!((a.pose[1] - 0.02).abs() < 1e-6);
    // Along the wall (x) the variance dwarfs the one across it (y).
    assert!(a.covariance[0] > 1e3 * a.covariance[4]);
}

#[test]
fn buckets_find_the_same_nearest_point_as_the_tree() {
    let pts = room();
    let tree = KdTree::new(&pts).unwrap();
    let b = Buckets::new(&pts);
    let mut g = crate::testing::Lcg(1);
    for _ in 0..2000 {
        let x = g.unit() * 12.0 - 6.0;
        let y = g.unit() * 10.0 - 5.0;
        let want = tree.nearest_one([x, y]).filter(|c| c.0 <= 0.25);
        let got = b
            .nearest([x, y], 0.5)
            .map(|(d2, k)| (d2, b.ids[k] as usize));
        assert_eq!(got, want, "{x} {y}");
    }
}

#[test]
fn warm_search_finds_the_ring_search_answer_from_any_start() {
    // Noisy room points plus duplicates and an isolated point: certified walks must give
    // exactly the ring search's answer, whatever the start.
    let mut g = crate::testing::Lcg(7);
    let mut rnd = || g.unit();
    let mut pts: Vec<[f64; 2]> = room()
        .iter()
        .map(|p| [p[0] + 0.01 * (rnd() - 0.5), p[1] + 0.01 * (rnd() - 0.5)])
        .collect();
    pts.extend([[0.0, 0.0]; 8]);
    pts.push([30.0, -20.0]);
    let t = Target::new(&pts, NORMAL_NEIGHBORS).unwrap();
    let n = t.len();
    let mut walked = 0;
    for it in 0..20000 {
        // Queries near the points (as in ICP) or anywhere.
        let q = if it % 2 == 0 {
            let p = pts[(rnd() * n as f64) as usize];
            [p[0] + 0.06 * (rnd() - 0.5), p[1] + 0.06 * (rnd() - 0.5)]
        } else {
            [rnd() * 12.0 - 6.0, rnd() * 10.0 - 5.0]
        };
        // Starts: anywhere, or near the answer (as in late ICP iterations).
        let want = t.buckets.nearest(q, 0.5);
        let start = match want {
            Some((_, k)) if rnd() < 0.5 => {
                t.near[k * t.stride + (rnd() * t.stride as f64) as usize]
            }
            _ => (rnd() * n as f64) as u32,
        };
        let mut seed = Seed {
            hint: start,
            ..Seed::NEW
        };
        let got = t.nearest(q, 0.5, &mut seed);
        assert_eq!(got, want, "{q:?} from {start}");
        walked += t.walk(q, start as usize).is_some() as usize;
        if let Some((_, k)) = got {
            assert_eq!(seed.hint as usize, k);
        }
    }
    // The test exercised the walk, not only the fallback.
    assert!(walked > 2000, "{walked}");
    // Every point with the duplicates (whose lists do not all hold themselves).
    for (k, &p) in t.buckets.pts.iter().enumerate() {
        let mut seed = Seed {
            hint: ((k * 7919) % n) as u32,
            ..Seed::NEW
        };
        assert_eq!(t.nearest(p, 0.5, &mut seed), t.buckets.nearest(p, 0.5));
    }
    // A tiny target: the lists hold every point.
    let tiny = Target::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]], NORMAL_NEIGHBORS).unwrap();
    for q in [[0.4, 0.1], [5.0, 5.0], [0.0, 1.0]] {
        let mut seed = Seed {
            hint: 2,
            ..Seed::NEW
        };
        assert_eq!(
            tiny.nearest(q, 10.0, &mut seed),
            tiny.buckets.nearest(q, 10.0)
        );
    }
}

#[test]
fn a_seed_keeps_the_ring_search_answer_along_a_path() {
    // Queries moving in small and large steps (as a source point does over ICP iterations)
    // from far outside the target into it and out again, each path with one seed: every
    // answer is the ring search's, whether it was skipped as clear or searched.
    let mut g = crate::testing::Lcg(11);
    let mut rnd = || g.unit();
    let t = Target::new(&room(), NORMAL_NEIGHBORS).unwrap();
    let (mut skipped, mut matched) = (0, 0);
    for path in 0..400 {
        let mut seed = Seed::NEW;
        let mut q = [rnd() * 16.0 - 8.0, rnd() * 14.0 - 7.0];
        let heading = rnd() * std::f64::consts::TAU;
        for _ in 0..60 {
            let step = [0.001, 0.01, 0.03, 0.08][(rnd() * 4.0) as usize];
            let a = heading + 0.5 * (rnd() - 0.5);
            q = [q[0] + step * a.cos(), q[1] + step * a.sin()];
            let clear = seed.clear;
            let got = t.nearest(q, 0.3, &mut seed);
            assert_eq!(got, t.buckets.nearest(q, 0.3), "path {path} at {q:?}");
            skipped += (dist2(clear, q) < CLEAR_MARGIN * CLEAR_MARGIN * (1.0 - 1e-9)) as usize;
            matched += got.is_some() as usize;
        }
    }
    assert!(skipped > 1000 && matched > 1000, "{skipped} {matched}");
}

#[test]
fn bucket_knn_equals_the_tree() {
    let mut pts = room();
    pts.extend([[0.0, 0.0], [0.0, 0.0], [30.0, -20.0]]);
    let tree = KdTree::new(&pts).unwrap();
    let b = Buckets::new(&pts);
    let mut out = Vec::new();
    for (n, &q) in pts.iter().enumerate().step_by(7) {
        for k in [1, 5, 12] {
            b.nearest_k(q, k, &mut out);
            assert_eq!(out, tree.nearest(q, k), "point {n}, k {k}");
        }
    }
    b.nearest_k([500.0, 500.0], 3, &mut out);
    assert_eq!(out, tree.nearest([500.0, 500.0], 3));
}

#[test]
fn empty_and_bad_input() {
    let t = Target::new(&[], NORMAL_NEIGHBORS).unwrap();
    let a = align(&[[1.0, 1.0]], &t, [0.0, 0.0, 0.0], &Config::default()).unwrap();
    assert_eq!(a.inliers, 0);
    assert!(!a.converged);
    assert!(icp(&[[f64::NAN, 0.0]], &room(), [0.0; 3], &Config::default()).is_err());
    assert!(icp(
        &room(),
        &room(),
        [f64::INFINITY, 0.0, 0.0],
        &Config::default()
    )
    .is_err());
}
