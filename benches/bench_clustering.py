"""Clustering: lidar2d.euclidean_clusters against scipy (cKDTree.query_pairs + connected
components) and sklearn DBSCAN(min_samples=1), one group per input; then the paper's Table 2
stand-in (the whole mission, one method per row) and the perception pipeline.

    pytest benches/bench_clustering.py --benchmark-only
"""

from __future__ import annotations

import numpy as np
import pytest
from _common import peer

import lidar2d

TOL = 0.15


def scipy_clusters(pts: np.ndarray, tol: float) -> np.ndarray:
    peer("scipy")
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def sklearn_clusters(pts: np.ndarray, tol: float) -> np.ndarray:
    peer("sklearn")
    from sklearn.cluster import DBSCAN

    return DBSCAN(eps=tol, min_samples=1).fit(pts).labels_


METHODS = {
    "lidar2d": lambda p, tol: lidar2d.euclidean_clusters(p, tol),
    "scipy cKDTree + connected_components": scipy_clusters,
    "sklearn DBSCAN(min_samples=1)": sklearn_clusters,
}


@pytest.fixture(scope="module")
def uniform() -> np.ndarray:
    return np.random.default_rng(0).uniform(0, 100, (100_000, 2))


@pytest.mark.benchmark(group="clustering: one 720-beam paper scan (frame 230), 0.15 m")
@pytest.mark.parametrize("method", list(METHODS))
def test_paper_scan(benchmark, paper_log, method: str) -> None:
    p = paper_log.scans[230].points("robot")
    benchmark(METHODS[method], p, TOL)


@pytest.mark.benchmark(group="clustering: 100k uniform points in 100 m x 100 m, 0.3 m")
@pytest.mark.parametrize("method", list(METHODS))
def test_uniform(benchmark, uniform, method: str) -> None:
    fn = METHODS[method]
    if method.startswith("sklearn"):
        benchmark.pedantic(fn, args=(uniform, 0.3), rounds=3)
    else:
        benchmark(fn, uniform, 0.3)


def scipy_knn_clusters(pts: np.ndarray, k: int, tol: float) -> np.ndarray:
    """The K-NN clustering with scipy: each point's k nearest others (cKDTree.query, one
    thread), the links within ``tol``, connected components. The peer of the K-NN rows."""
    peer("scipy")
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = pts[np.isfinite(pts).all(axis=1)]
    n = len(pts)
    dist, idx = cKDTree(pts).query(pts, min(k + 1, n))
    src = np.repeat(np.arange(n), idx.shape[1])
    keep = (dist.ravel() <= tol) & (idx.ravel() != src)
    graph = coo_matrix((np.ones(int(keep.sum())), (src[keep], idx.ravel()[keep])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


TABLE2 = {
    "euclidean": lambda s, q: lidar2d.euclidean_clusters(q, TOL),
    "knn k=100": lambda s, q: lidar2d.knn_clusters(q, 100, TOL),
    "knn k=200": lambda s, q: lidar2d.knn_clusters(q, 200, TOL),
    "scipy knn k=100 (cKDTree.query + connected_components)": lambda s, q: scipy_knn_clusters(q, 100, TOL),
    "scipy knn k=200 (cKDTree.query + connected_components)": lambda s, q: scipy_knn_clusters(q, 200, TOL),
    "jump segments": lambda s, q: lidar2d.jump_segments(s),
}


@pytest.mark.benchmark(group="clustering: every frame of the paper mission (Table 2 stand-in)")
@pytest.mark.parametrize("method", list(TABLE2))
def test_mission_frames(benchmark, paper_log, method: str) -> None:
    scans = [(s, s.points("robot")) for s in paper_log.scans]
    fn = TABLE2[method]
    benchmark.pedantic(lambda: [fn(s, q) for s, q in scans], rounds=3)


@pytest.mark.benchmark(group="perception: the paper mission, fitted classifier")
def test_run_perception(benchmark, paper_log) -> None:
    benchmark.pedantic(lambda: lidar2d.run_perception(paper_log), rounds=5)


@pytest.mark.benchmark(group="perception: classify one paper scan (frame 230)")
def test_classify(benchmark, paper_log) -> None:
    p = paper_log.scans[230].points("robot")
    labels = lidar2d.euclidean_clusters(p, TOL)
    benchmark(lidar2d.classify, p, labels, range_noise=0.01)
