//! Unit tests of the clustering methods against brute force and each other.

use super::union_find::UnionFind;
use super::*;

fn brute_single_linkage(points: &[[f64; 2]], tol: f64) -> Vec<i64> {
    let n = points.len();
    let mut uf = UnionFind::new(n);
    for a in 0..n {
        for b in a + 1..n {
            let (dx, dy) = (points[a][0] - points[b][0], points[a][1] - points[b][1]);
            if dx * dx + dy * dy <= tol * tol {
                uf.union(a as u32, b as u32);
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|i| uf.find(i)).collect();
    relabel(&roots, SizeLimits::default())
}

fn lcg(n: usize, seed: u64, scale: f64) -> Vec<[f64; 2]> {
    crate::testing::Lcg(seed).points(n, -scale / 2.0, scale)
}

#[test]
fn euclidean_matches_brute_force() {
    for seed in 0..20 {
        let pts = lcg(300, seed, 10.0);
        for tol in [0.1, 0.37, 1.0] {
            let got = euclidean_clusters(&pts, tol, SizeLimits::default()).unwrap();
            assert_eq!(
                got,
                brute_single_linkage(&pts, tol),
                "seed {seed} tol {tol}"
            );
        }
    }
}

#[test]
fn pairs_exactly_at_the_tolerance_are_linked() {
    // 3-4-5 triangle scaled to the exact binary fractions 0.375, 0.5, 0.625.
    let pts = [[0.0, 0.0], [0.375, 0.5], [5.0, 5.0], [5.625, 5.0]];
    let got = euclidean_clusters(&pts, 0.625, SizeLimits::default()).unwrap();
    assert_eq!(got, vec![0, 0, 1, 1]);
    let got = euclidean_clusters(&pts, 0.624, SizeLimits::default()).unwrap();
    assert_eq!(got, vec![0, 1, 2, 3]);
}

#[test]
fn labels_follow_first_points_and_sizes_filter() {
    let pts = [
        [10.0, 0.0],
        [0.0, 0.0],
        [10.1, 0.0],
        [f64::NAN, 0.0],
        [0.05, 0.0],
        [10.2, 0.0],
    ];
    let got = euclidean_clusters(&pts, 0.11, SizeLimits::default()).unwrap();
    assert_eq!(got, vec![0, 1, 0, -1, 1, 0]);
    let limits = SizeLimits {
        min_size: 3,
        max_size: 10,
    };
    let got = euclidean_clusters(&pts, 0.11, limits).unwrap();
    assert_eq!(got, vec![0, -1, 0, -1, -1, 0]);
}

#[test]
fn knn_with_large_k_equals_euclidean() {
    let pts = lcg(200, 5, 5.0);
    let e = euclidean_clusters(&pts, 0.4, SizeLimits::default()).unwrap();
    let k = knn_clusters(&pts, 500, 0.4, SizeLimits::default()).unwrap();
    assert_eq!(e, k);
    // With k = 1 a point links only to its nearest neighbour: never more merging.
    let k1 = knn_clusters(&pts, 1, 0.4, SizeLimits::default()).unwrap();
    let clusters = |l: &[i64]| l.iter().max().map_or(0, |m| m + 1);
    assert!(clusters(&k1) >= clusters(&e));
}

#[test]
fn jump_segments_split_at_a_depth_jump_and_wrap() {
    let n = 360;
    let angles: Vec<f64> = (0..n)
        .map(|i| -std::f64::consts::PI + i as f64 * 2.0 * std::f64::consts::PI / n as f64)
        .collect();
    let mut ranges = vec![3.0; n];
    for r in &mut ranges[100..120] {
        *r = 1.5;
    }
    ranges[200] = f64::INFINITY;
    let params = JumpParams {
        lambda: 10f64.to_radians(),
        sigma: 0.01,
        wrap: true,
    };
    let got = jump_segments(&ranges, &angles, params, SizeLimits::default()).unwrap();
    assert_eq!(got[0], 0);
    assert_eq!(got[100], 1);
    assert_eq!(got[120], 0);
    assert_eq!(got[200], -1);
    assert_eq!(got[n - 1], 0);
    let no_wrap = JumpParams {
        wrap: false,
        ..params
    };
    let got = jump_segments(&ranges, &angles, no_wrap, SizeLimits::default()).unwrap();
    assert_eq!((got[0], got[100], got[120], got[n - 1]), (0, 1, 2, 2));
}

#[test]
fn free_ends_of_occluded_and_free_clusters() {
    let r = [5.0, 5.0, 5.0, 2.0, 2.0, 2.0, 5.0, 5.0, 1.0, 1.0, 5.0, 5.0];
    let l = [0, 0, 0, 1, 1, 1, 0, 0, 2, 2, 0, 0];
    assert_eq!(free_ends(&r, &l, 0.1).unwrap(), vec![0, 2, 2]);
    // A cluster across the wrap-around, and one beam with no return beside it.
    let r = [2.0, 2.0, 5.0, 5.0, f64::INFINITY, 5.0, 2.0, 2.0];
    let l = [0, 0, 1, 1, -1, 1, 0, 0];
    assert_eq!(free_ends(&r, &l, 0.1).unwrap(), vec![2, 0]);
    assert!(free_ends(&r, &l[..3], 0.1).is_err());
    assert!(free_ends(&r, &l, 0.0).is_err());
}

#[test]
fn scan_points_keeps_valid_returns_in_the_robot_frame() {
    let ranges = [1.0, f64::INFINITY, 0.05, 2.0, 11.0];
    let angles = [0.0f64, 0.5, 1.0, std::f64::consts::FRAC_PI_2, 2.0];
    let (cos_a, sin_a): (Vec<f64>, Vec<f64>) = angles.iter().map(|a| (a.cos(), a.sin())).unzip();
    // Sensor at (0.5, -0.25) turned by 90 degrees: (u, v) -> (0.5 - v, -0.25 + u).
    let mount = [0.5, -0.25, 0.0, 1.0];
    let (pts, beams) = scan_points(&ranges, &cos_a, &sin_a, 0.1, 10.0, mount).unwrap();
    assert_eq!(beams, vec![0, 3]);
    let want = [[0.5, 0.75], [-1.5, -0.25]];
    for (p, w) in pts.iter().zip(want) {
        assert!(
            (p[0] - w[0]).abs() < 1e-12 && (p[1] - w[1]).abs() < 1e-12,
            "{p:?} vs {w:?}"
        );
    }
    assert!(scan_points(&ranges, &cos_a[..2], &sin_a, 0.1, 10.0, mount).is_err());
}

#[test]
fn dense_grid_runs_at_the_grid_edges_match_brute_force() {
    // Points on a few grid lines of the tolerance (first and last rows and columns),
    // sparse and dense, so neighbour runs are clipped at every edge.
    for (n, side) in [(40usize, 1.0), (400, 1.0), (60, 3.0)] {
        let mut pts = lcg(n, 7, side);
        pts.extend([
            [0.0, 0.0],
            [side, side],
            [0.0, side],
            [side, 0.0],
            [0.3, 0.0],
            [0.0, 0.3],
        ]);
        for tol in [0.1, 0.3] {
            let got = euclidean_clusters(&pts, tol, SizeLimits::default()).unwrap();
            assert_eq!(
                got,
                brute_single_linkage(&pts, tol),
                "n {n} side {side} tol {tol}"
            );
        }
    }
}

#[test]
fn rejects_bad_input() {
    let l = SizeLimits::default();
    assert!(euclidean_clusters(&[[0.0, 0.0]], 0.0, l).is_err());
    assert!(euclidean_clusters(&[[0.0, 0.0]], f64::NAN, l).is_err());
    assert!(knn_clusters(&[[0.0, 0.0]], 0, 1.0, l).is_err());
    let bad = SizeLimits {
        min_size: 0,
        max_size: 1,
    };
    assert!(euclidean_clusters(&[[0.0, 0.0]], 1.0, bad).is_err());
    assert!(euclidean_clusters(&[], 1.0, l).unwrap().is_empty());
    assert_eq!(
        euclidean_clusters(&[[1.0, 1.0]; 4], 1.0, l).unwrap(),
        vec![0; 4]
    );
}

/// Clusters of the K-NN graph by brute force: each point linked to its `k` nearest others
/// (its `k + 1` nearest by (distance, index), itself included) within `tol`.
fn brute_knn_clusters(points: &[[f64; 2]], k: usize, tol: f64) -> Vec<i64> {
    let n = points.len();
    let mut uf = UnionFind::new(n);
    for a in 0..n {
        let mut d: Vec<(f64, usize)> = (0..n)
            .map(|b| {
                let (dx, dy) = (points[a][0] - points[b][0], points[a][1] - points[b][1]);
                (dx * dx + dy * dy, b)
            })
            .collect();
        d.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        for &(d2, b) in &d[..(k + 1).min(n)] {
            if d2 <= tol * tol && b != a {
                uf.union(a as u32, b as u32);
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|i| uf.find(i)).collect();
    relabel(&roots, SizeLimits::default())
}

#[test]
fn knn_matches_brute_force_with_ties() {
    // Random points, and points on a grid (many equal distances), in scan-like order.
    for seed in 0..6 {
        let mut pts = lcg(150, seed, 4.0);
        pts.sort_by(|p, q| p[1].atan2(p[0]).total_cmp(&q[1].atan2(q[0])));
        let grid: Vec<[f64; 2]> = (0..120)
            .map(|i| [(i % 12) as f64 * 0.1, (i / 12) as f64 * 0.1])
            .collect();
        for (k, tol) in [(1, 0.5), (5, 0.3), (20, 0.25), (60, 1.0)] {
            for p in [&pts, &grid] {
                let got = knn_clusters(p, k, tol, SizeLimits::default()).unwrap();
                assert_eq!(
                    got,
                    brute_knn_clusters(p, k, tol),
                    "seed {seed} k {k} tol {tol}"
                );
            }
        }
    }
}

/// A straight run of returns `spacing` m apart along x with the beams `dropped` missing,
/// as (points, beams): one beam per step.
fn ordered_run(n: usize, spacing: f64, dropped: &[usize]) -> (Vec<[f64; 2]>, Vec<usize>) {
    (0..n)
        .filter(|b| !dropped.contains(b))
        .map(|b| ([b as f64 * spacing, 2.0], b))
        .unzip()
}

#[test]
fn links_along_the_scan_bridge_dropouts_at_the_surfaces_spacing() {
    let links = ScanLinks {
        max_gap: 3,
        spacing_ratio: 1.5,
        sigma: 0.0,
        wrap: false,
        sparse_length: f64::INFINITY,
    };
    let keep3 = SizeLimits {
        min_size: 3,
        max_size: usize::MAX,
    };
    // Returns 0.1 m apart with gaps of 1, 2 and 3 beams: a fixed 0.15 m cuts four pieces.
    let (pts, beams) = ordered_run(40, 0.1, &[5, 12, 13, 25, 26, 27]);
    let alone = euclidean_clusters(&pts, 0.15, SizeLimits::default()).unwrap();
    assert_eq!(alone.iter().max(), Some(&3));
    let joined = link_along_scan(&pts, &beams, 40, &alone, links, keep3).unwrap();
    assert!(joined.iter().all(|&l| l == 0));
    // Four missing beams end the surface.
    let (pts, beams) = ordered_run(40, 0.1, &[20, 21, 22, 23]);
    let alone = euclidean_clusters(&pts, 0.15, SizeLimits::default()).unwrap();
    let joined = link_along_scan(&pts, &beams, 40, &alone, links, keep3).unwrap();
    assert_eq!(joined, alone);
    // A turn of 90 degrees is not a continuation: two sparse faces of a box meeting at a
    // corner 0.2 m apart stay two pieces.
    let mut pts: Vec<[f64; 2]> = (0..10).map(|i| [i as f64 * 0.2, 0.0]).collect();
    pts.extend((1..10).map(|i| [1.8, i as f64 * 0.2]));
    let beams: Vec<usize> = (0..pts.len()).collect();
    let faces: Vec<i64> = (0..pts.len()).map(|i| i64::from(i >= 10)).collect();
    let joined = link_along_scan(&pts, &beams, pts.len(), &faces, links, keep3).unwrap();
    assert_eq!(joined, faces);
    // Links never make a cluster of parts that are all below min_size.
    let sparse: Vec<[f64; 2]> = (0..4).map(|i| [i as f64 * 0.3, 0.0]).collect();
    let alone = vec![0, 1, 2, 3];
    let none = link_along_scan(&sparse, &[0, 1, 2, 3], 4, &alone, links, keep3).unwrap();
    assert_eq!(none, vec![-1; 4]);
    assert!(link_along_scan(&sparse, &[0, 2, 1, 3], 4, &alone, links, keep3).is_err());
}

#[test]
fn a_chain_of_single_returns_longer_than_any_box_is_kept() {
    // A wall 1 m to the side seen by beams 0.5 degrees apart from 6 m on: its returns lie
    // 0.2 m to 2 m apart, each its own cluster at the clustering distance.
    let step = 0.5f64.to_radians();
    let pts: Vec<[f64; 2]> = (0..12)
        .map(|k| {
            let a = (1.0f64 / 6.0).atan() - k as f64 * step;
            [1.0 / a.tan(), 1.0]
        })
        .take_while(|p| p[0] < 18.0)
        .collect();
    let n = pts.len();
    assert!(n >= 5, "{n}");
    let beams: Vec<usize> = (0..n).collect();
    let alone = euclidean_clusters(&pts, 0.15, SizeLimits::default()).unwrap();
    assert_eq!(alone, (0..n as i64).collect::<Vec<_>>());
    let keep3 = SizeLimits {
        min_size: 3,
        max_size: usize::MAX,
    };
    let mut links = ScanLinks {
        max_gap: 3,
        spacing_ratio: 1.5,
        sigma: 0.01,
        wrap: false,
        sparse_length: f64::INFINITY,
    };
    let none = link_along_scan(&pts, &beams, n, &alone, links, keep3).unwrap();
    assert_eq!(none, vec![-1; n]);
    links.sparse_length = 1.725;
    let wall = link_along_scan(&pts, &beams, n, &alone, links, keep3).unwrap();
    assert_eq!(wall, vec![0; n]);
    // A box's far face: three returns 0.3 m apart (0.6 m) stays out; so do two returns
    // 2 m apart, fewer than min_size.
    let face: Vec<[f64; 2]> = (0..3).map(|i| [i as f64 * 0.3, 0.0]).collect();
    let out = link_along_scan(&face, &[0, 1, 2], 3, &[0, 1, 2], links, keep3).unwrap();
    assert_eq!(out, vec![-1; 3]);
    let two = [[0.0, 0.0], [2.0, 0.0]];
    let out = link_along_scan(&two, &[0, 1], 2, &[0, 1], links, keep3).unwrap();
    assert_eq!(out, vec![-1; 2]);
    links.sparse_length = -1.0;
    assert!(link_along_scan(&pts, &beams, n, &alone, links, keep3).is_err());
}

#[test]
fn a_stretch_in_front_of_the_rest_of_its_cluster_is_cut_out() {
    // Beams 0-9 on a wall at 3 m, 10-13 on a walker at 2.8 m, 14-19 the wall again, one
    // cluster; beam 16 dropped. In a second cluster, a piece at the wall's range between
    // two nearer stretches (beams 22-24 behind 20-21 and 25-26) keeps its label; the
    // stretch 20-21 in front of it does not, nor 25-26 once the scan wraps to beam 0.
    let mut ranges = vec![3.0; 27];
    for (b, r) in ranges.iter_mut().enumerate() {
        match b {
            10..=13 => *r = 2.8,
            20 | 21 | 25 | 26 => *r = 2.5,
            _ => {}
        }
    }
    let beams: Vec<usize> = (0..27).filter(|&b| b != 16).collect();
    let r: Vec<f64> = beams.iter().map(|&b| ranges[b]).collect();
    let labels: Vec<i64> = beams.iter().map(|&b| i64::from(b >= 20)).collect();
    // Returns 1 cm apart along their beams' arc: a jump of 0.2 m is 0.2 m in the plane.
    let pts: Vec<[f64; 2]> = beams
        .iter()
        .zip(&r)
        .map(|(&b, &r)| [b as f64 * 0.01, r])
        .collect();
    let mut split = OccluderSplit {
        margin: 0.1,
        min_step: 0.15,
        max_gap: 3,
        wrap: false,
    };
    let out = split_occluders(&pts, &beams, 27, &r, &labels, split).unwrap();
    let want: Vec<i64> = beams
        .iter()
        .map(|&b| match b {
            10..=13 => 2,
            20 | 21 => 3,
            _ => i64::from(b >= 20),
        })
        .collect();
    assert_eq!(out, want);
    // No stretch is cut across more missing beams than max_gap, nor at the scan's edges.
    split.max_gap = 0;
    let out = split_occluders(&pts, &beams, 27, &r, &labels, split).unwrap();
    assert_eq!(out, want);
    let one = vec![0i64; beams.len()];
    split.max_gap = 3;
    assert_eq!(
        split_occluders(&pts, &beams, 27, &r, &one, split).unwrap()[..9],
        [0; 9]
    );
    // Around a full turn, the walk starts after a break and the wrap joins the last and
    // first returns.
    split.wrap = true;
    let out = split_occluders(&pts, &beams, 27, &r, &labels, split).unwrap();
    let wrapped: Vec<i64> = beams
        .iter()
        .zip(&want)
        .map(|(&b, &w)| if b >= 25 { 4 } else { w })
        .collect();
    assert_eq!(out, wrapped);
    // A jump of less than min_step in the plane is the object's own grazing limb.
    split.min_step = 0.6;
    assert_eq!(
        split_occluders(&pts, &beams, 27, &r, &labels, split).unwrap(),
        labels
    );
    split.margin = 0.0;
    assert!(split_occluders(&pts, &beams, 27, &r, &labels, split).is_err());
    assert!(split_occluders(&pts, &beams, 27, &r[1..], &labels, split).is_err());
}
