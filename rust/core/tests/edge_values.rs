//! Coordinates at the edge of the i64 cell range (near -1e19, where `as i64` saturates)
//! and beyond: every grid-based routine answers with a result or an `InvalidInput` error,
//! never a panic. Run in the dev profile, whose overflow checks turn a wrapped cell
//! computation into a panic (`cargo test -p lidar2d-core`).

use lidar2d_core::cluster::{euclidean_clusters, knn_clusters, SizeLimits};
use lidar2d_core::grid::{OccupancyGrid, Params};
use lidar2d_core::icp::{align, Config, Target};
use lidar2d_core::knn::knn;
use lidar2d_core::matcher::{match_scan, Submap, Window};
use lidar2d_core::Error;

/// Points on and around -1e19 (the i64 range ends at -9.22e18), then at the extremes.
fn far_clouds() -> Vec<Vec<[f64; 2]>> {
    let near = |c: f64| vec![[c, 0.0], [c + 4096.0, 0.0], [c, 3.0], [1.0, 2.0]];
    vec![
        near(-1e19),
        near(-9.3e18),
        near(9.3e18),
        vec![[-1e19, -1e19], [1e19, 1e19]],
        vec![[-1e300, 0.0], [1e300, 5.0], [0.0, 0.0]],
    ]
}

fn ok_or_invalid<T>(what: &str, r: lidar2d_core::Result<T>) {
    if let Err(e) = r {
        assert!(matches!(e, Error::InvalidInput(_)), "{what}: {e}");
    }
}

#[test]
fn clustering_far_from_the_origin_neither_panics_nor_joins_distant_points() {
    for pts in far_clouds() {
        match euclidean_clusters(&pts, 0.15, SizeLimits::default()) {
            // A result must keep points thousands of metres apart in separate clusters.
            Ok(labels) => {
                let distinct = labels
                    .iter()
                    .collect::<std::collections::BTreeSet<_>>()
                    .len();
                assert_eq!(distinct, pts.len(), "{pts:?} -> {labels:?}");
            }
            Err(e) => assert!(matches!(e, Error::InvalidInput(_)), "{e}"),
        }
        ok_or_invalid(
            "knn_clusters",
            knn_clusters(&pts, 2, 0.15, SizeLimits::default()),
        );
        ok_or_invalid("knn", knn(&pts, &pts, 2));
    }
}

#[test]
fn tiny_tolerances_are_refused() {
    let pts = [[0.0, 0.0], [4.0, 0.0]];
    for tol in [1e-300, 1e-160] {
        let e = euclidean_clusters(&pts, tol, SizeLimits::default());
        assert!(matches!(e, Err(Error::InvalidInput(_))), "{tol}: {e:?}");
    }
}

#[test]
fn icp_grid_and_matcher_far_from_the_origin_do_not_panic() {
    for pts in far_clouds() {
        match Target::new(&pts, 5) {
            Ok(target) => {
                ok_or_invalid("align", align(&pts, &target, [0.0; 3], &Config::default()))
            }
            Err(e) => assert!(matches!(e, Error::InvalidInput(_)), "{e}"),
        }
        let mut grid = OccupancyGrid::new(20.0, Params::default()).unwrap();
        ok_or_invalid(
            "grid",
            grid.insert_scan(pts[0], &pts, &vec![true; pts.len()]),
        );
        match Submap::new(&pts, 10.0, 0.1, 7) {
            Ok(submap) => {
                let window = Window {
                    linear: 1.0,
                    angular: 0.1,
                    angular_step: 0.0,
                    min_score: 0.0,
                };
                ok_or_invalid(
                    "match_scan",
                    match_scan(&submap, &pts, [pts[0][0], pts[0][1], 0.0], &window),
                );
            }
            Err(e) => assert!(matches!(e, Error::InvalidInput(_)), "{e}"),
        }
    }
}
