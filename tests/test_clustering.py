from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

import lidar2d


def canonical(labels: np.ndarray) -> np.ndarray:
    """Relabel a partition in order of first appearance (-1 stays -1)."""
    out = np.full(labels.shape, -1, dtype=np.int64)
    seen: dict[int, int] = {}
    for i, v in enumerate(labels):
        if v >= 0:
            out[i] = seen.setdefault(int(v), len(seen))
    return out


def scipy_single_linkage(points: np.ndarray, tol: float) -> np.ndarray:
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return canonical(connected_components(graph, directed=False)[1])


# Coordinates on a 1/8 m grid and tolerances in 1/8 m steps: every squared distance and
# tolerance is exact in binary, so pairs at exactly the tolerance really occur (e.g. 3-4-5).
grid_points = st.lists(
    st.tuples(st.integers(-24, 24), st.integers(-24, 24)), min_size=1, max_size=120
).map(lambda v: np.array(v, dtype=np.float64) / 8.0)


@settings(max_examples=150, deadline=None)
@given(points=grid_points, tol_eighths=st.integers(1, 12))
def test_euclidean_equals_dbscan_with_exact_ties(points: np.ndarray, tol_eighths: int) -> None:
    tol = tol_eighths / 8.0
    got = lidar2d.euclidean_clusters(points, tol)
    want = DBSCAN(eps=tol, min_samples=1).fit(points).labels_
    np.testing.assert_array_equal(got, canonical(want))


def test_pythagorean_tie_is_linked() -> None:
    pts = np.array([[0.0, 0.0], [0.375, 0.5]])
    np.testing.assert_array_equal(lidar2d.euclidean_clusters(pts, 0.625), [0, 0])
    np.testing.assert_array_equal(lidar2d.euclidean_clusters(pts, np.nextafter(0.625, 0)), [0, 1])
    assert DBSCAN(eps=0.625, min_samples=1).fit(pts).labels_.tolist() == [0, 0]


# The three grid paths: sorted cell keys (2000, 0.05 and 20000, 0.03), a dense grid of small
# cells (5000, 0.2) and a dense grid of tolerance cells for sparse data (20000, 0.08).
@pytest.mark.parametrize("n,tol", [(2000, 0.05), (5000, 0.2), (20000, 0.03), (20000, 0.08)])
def test_euclidean_equals_scipy_on_random_points(rng: np.random.Generator, n: int, tol: float) -> None:
    pts = rng.uniform(-5, 5, (n, 2))
    np.testing.assert_array_equal(lidar2d.euclidean_clusters(pts, tol), scipy_single_linkage(pts, tol))


def test_labels_run_in_order_of_first_point(rng: np.random.Generator) -> None:
    pts = rng.uniform(-5, 5, (3000, 2))
    labels = lidar2d.euclidean_clusters(pts, 0.1)
    firsts = [int(np.flatnonzero(labels == c)[0]) for c in range(labels.max() + 1)]
    assert firsts == sorted(firsts)
    assert set(labels.tolist()) == set(range(labels.max() + 1))


def test_size_limits_and_nonfinite_points(rng: np.random.Generator) -> None:
    pts = rng.uniform(-5, 5, (3000, 2))
    pts[::97] = np.nan
    pts[5, 1] = np.inf
    bad = ~np.all(np.isfinite(pts), axis=1)
    full = lidar2d.euclidean_clusters(pts, 0.15)
    assert np.all(full[bad] == -1)
    ref = np.full(len(pts), -1)
    ref[~bad] = scipy_single_linkage(pts[~bad], 0.15)
    np.testing.assert_array_equal(full, ref)
    kept = lidar2d.euclidean_clusters(pts, 0.15, min_size=3, max_size=8)
    sizes = np.bincount(full[full >= 0])
    in_range = (sizes >= 3) & (sizes <= 8)
    np.testing.assert_array_equal(kept >= 0, (full >= 0) & in_range[np.maximum(full, 0)])
    np.testing.assert_array_equal(kept, canonical(np.where(kept >= 0, full, -1)))


def test_degenerate_inputs() -> None:
    assert lidar2d.euclidean_clusters(np.zeros((0, 2)), 1.0).shape == (0,)
    np.testing.assert_array_equal(lidar2d.euclidean_clusters([[1.0, 2.0]], 0.1), [0])
    np.testing.assert_array_equal(lidar2d.euclidean_clusters(np.ones((50, 2)), 0.1), np.zeros(50))
    np.testing.assert_array_equal(lidar2d.euclidean_clusters([[np.nan, 0.0]], 0.1), [-1])


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: lidar2d.euclidean_clusters(np.zeros((3, 2)), 0.0), "tolerance must be > 0"),
        (lambda: lidar2d.euclidean_clusters(np.zeros((3, 2)), np.nan), "tolerance must be finite"),
        (lambda: lidar2d.euclidean_clusters(np.zeros((3, 3)), 1.0), r"shape \(N, 2\)"),
        (lambda: lidar2d.euclidean_clusters(np.array([["a", "b"]]), 1.0), "numeric"),
        (lambda: lidar2d.euclidean_clusters(np.zeros((3, 2)), 1.0, min_size=0), "min_size"),
        (lambda: lidar2d.euclidean_clusters(np.zeros((3, 2)), 1.0, 3, 2), "max_size"),
        (lambda: lidar2d.knn_clusters(np.zeros((3, 2)), 0, 1.0), "k must be >= 1"),
        (lambda: lidar2d.knn_clusters(np.zeros((3, 2)), 2, -1.0), "tolerance"),
        (lambda: lidar2d.jump_segments([1.0, 2.0], [0.0]), "same length"),
        (lambda: lidar2d.jump_segments([1.0, 2.0], [0.0, 0.1], lam=4.0), "lam"),
        (lambda: lidar2d.jump_segments([1.0, 2.0]), "angles are required"),
    ],
)
def test_bad_input(call: object, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        call()  # type: ignore[operator]


def knn_oracle(points: np.ndarray, k: int, tol: float) -> np.ndarray:
    n = len(points)
    kk = min(k + 1, n)
    d, i = cKDTree(points).query(points, k=kk)
    d, i = np.asarray(d).reshape(n, kk), np.asarray(i).reshape(n, kk)
    rows = np.repeat(np.arange(n), kk)
    keep = (d.ravel() <= tol) & (i.ravel() != rows)
    graph = coo_matrix((np.ones(keep.sum()), (rows[keep], i.ravel()[keep])), shape=(n, n))
    return canonical(connected_components(graph, directed=False)[1])


@pytest.mark.parametrize("k", [1, 3, 10, 100])
def test_knn_clusters_match_ckdtree_graph(rng: np.random.Generator, k: int) -> None:
    pts = rng.uniform(-3, 3, (1500, 2))
    np.testing.assert_array_equal(lidar2d.knn_clusters(pts, k, 0.2), knn_oracle(pts, k, 0.2))


def test_knn_clusters_with_all_neighbours_equal_euclidean(rng: np.random.Generator) -> None:
    pts = rng.uniform(-3, 3, (400, 2))
    np.testing.assert_array_equal(
        lidar2d.knn_clusters(pts, 10_000, 0.3), lidar2d.euclidean_clusters(pts, 0.3)
    )


def ring_scan(n: int = 720) -> tuple[np.ndarray, np.ndarray]:
    angles = -np.pi + np.arange(n) * 2 * np.pi / n
    return np.full(n, 4.0), angles


def test_jump_segments_split_objects_in_front_of_a_wall() -> None:
    ranges, angles = ring_scan()
    ranges[100:130] = 2.0  # an object 2 m closer: two breakpoints
    ranges[400] = np.inf  # a dropout on the wall: no breakpoint
    labels = lidar2d.jump_segments(ranges, angles, sigma=0.01)
    assert labels[400] == -1
    np.testing.assert_array_equal(np.unique(labels[100:130]), [1])
    # The ring wraps around: everything but the object is one segment.
    rest = np.r_[0:100, 130:400, 401:720]
    np.testing.assert_array_equal(np.unique(labels[rest]), [0])
    labels = lidar2d.jump_segments(ranges, angles, wrap=False)
    assert labels[0] == 0 and labels[719] == 2


def test_jump_threshold_follows_incidence_angle() -> None:
    # A straight wall x = 1 seen from the origin: beam spacing grows as 1/cos^2 of the beam
    # angle; the adaptive threshold keeps the wall whole while the incidence angle (90 deg
    # minus the beam angle) stays above lam, and breaks it where it drops below.
    angles = np.deg2rad(np.arange(0.0, 89.0, 0.5))
    ranges = 1.0 / np.cos(angles)
    lam = np.deg2rad(10.0)
    labels = lidar2d.jump_segments(ranges, angles, lam=lam, sigma=0.0, wrap=False)
    incidence = np.pi / 2 - angles
    first_break = int(np.flatnonzero(np.diff(labels) != 0)[0]) + 1
    # Closed form: the step between beams n-1, n is d = r_{n-1} sin(dphi) / sin(incidence_n).
    assert incidence[first_break] < lam + np.deg2rad(0.5) + 1e-9
    assert np.all(labels[: first_break - 1] == 0)
    assert incidence[first_break - 1] >= lam - 1e-9


def test_jump_segments_take_a_scan() -> None:
    ranges, angles = ring_scan(360)
    ranges[10:20] = 30.0  # beyond max_range: invalid
    scan = lidar2d.Scan(ranges, angles, max_range=18.0)
    labels = lidar2d.jump_segments(scan)
    assert np.all(labels[10:20] == -1)
    assert np.all(labels[np.r_[0:10, 20:360]] == 0)


def free_ends_oracle(ranges: np.ndarray, labels: np.ndarray, margin: float) -> list[int]:
    b = len(ranges)
    out = []
    for c in range(labels.max() + 1):
        beams = np.flatnonzero(labels == c)
        # The outside of the cluster is its largest cyclic gap.
        gaps = [(beams[(i + 1) % len(beams)] - beams[i]) % b or b for i in range(len(beams))]
        k = int(np.argmax(gaps))
        hi, lo = beams[k], beams[(k + 1) % len(beams)]
        n = 0
        for end, beyond in ((lo, (lo - 1) % b), (hi, (hi + 1) % b)):
            n += bool(not np.isfinite(ranges[beyond]) or ranges[beyond] > ranges[end] + margin)
        out.append(n)
    return out


def test_free_ends_match_a_loop_over_clusters(rng: np.random.Generator) -> None:
    from lidar2d.perception.clustering import free_ends

    for seed in range(20):
        r = np.random.default_rng(seed)
        ranges, angles = ring_scan(360)
        ranges = ranges + r.normal(0, 0.01, 360)
        for _ in range(4):  # objects in front of the wall
            a = int(r.integers(0, 350))
            ranges[a : a + int(r.integers(2, 12))] = r.uniform(0.5, 3.5)
        ranges[r.integers(0, 360, 5)] = np.inf
        labels = lidar2d.jump_segments(ranges, angles)
        np.testing.assert_array_equal(free_ends(ranges, labels, 0.1), free_ends_oracle(ranges, labels, 0.1))
