"""Clustering: lidar2d.euclidean_clusters on a paper scan and on 100k uniform points against
scipy (cKDTree.query_pairs + connected_components) and sklearn DBSCAN(min_samples=1); then
the Table 2 stand-in: per-frame cost over the paper mission, Euclidean vs K-NN (k = 100, 200)
and jump segmentation, and the per-frame cost of the perception stages. All in one run.

    python benches/bench_clustering.py
"""

from __future__ import annotations

import time

import numpy as np
from _timing import fmt, median_time, timings
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

import lidar2d

TOL = 0.15


def scipy_clusters(pts: np.ndarray, tol: float) -> np.ndarray:
    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def main() -> None:
    log = lidar2d.Simulation(lidar2d.Scenario.paper(), seed=0).run(progress=False)
    scans = [s.points("robot") for s in log.scans]

    print("== one 720-beam paper scan (frame 230), tolerance 0.15 m ==")
    p = scans[230]
    ours, ours_b = timings(lambda: lidar2d.euclidean_clusters(p, TOL))
    core, core_b = timings(lambda: lidar2d._core.euclidean_clusters(p, TOL, 1, None))
    sp = median_time(lambda: scipy_clusters(p, TOL))
    sk = median_time(lambda: DBSCAN(eps=TOL, min_samples=1).fit(p), repeat=5)
    print(f"lidar2d median {fmt(ours)} best {fmt(ours_b)} (extension call alone median {fmt(core)} "
          f"best {fmt(core_b)}); scipy {fmt(sp)} ({sp / ours:.1f}x); sklearn {fmt(sk)} ({sk / ours:.1f}x)")

    print("== 100k uniform points in 100 m x 100 m, tolerance 0.3 m ==")
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 100, (100_000, 2))
    ours, ours_b = timings(lambda: lidar2d.euclidean_clusters(u, 0.3), repeat=7)
    sp, sp_b = timings(lambda: scipy_clusters(u, 0.3), repeat=7)
    sk, sk_b = timings(lambda: DBSCAN(eps=0.3, min_samples=1).fit(u), repeat=3, min_time=0)
    print(f"lidar2d median {fmt(ours)} best {fmt(ours_b)}; scipy median {fmt(sp)} best {fmt(sp_b)} "
          f"({sp / ours:.1f}x median, {sp_b / ours_b:.1f}x best); sklearn median {fmt(sk)} "
          f"({sk / ours:.1f}x median, {sk_b / ours_b:.1f}x best)")

    print(f"== Table 2 stand-in: all {len(scans)} frames of the paper mission, tolerance {TOL} m ==")
    methods = {
        "euclidean": lambda q: lidar2d.euclidean_clusters(q, TOL),
        "knn k=100": lambda q: lidar2d.knn_clusters(q, 100, TOL),
        "knn k=200": lambda q: lidar2d.knn_clusters(q, 200, TOL),
        "jump": None,
    }
    totals = {}
    for name, fn in methods.items():
        t0 = time.perf_counter()
        if fn is None:
            for s in log.scans:
                lidar2d.jump_segments(s)
        else:
            for q in scans:
                fn(q)
        totals[name] = time.perf_counter() - t0
    base = totals["euclidean"]
    for name, tot in totals.items():
        print(f"{name:<10} total {fmt(tot)}  per frame {fmt(tot / len(scans))}  ratio {tot / base:6.1f}x")

    print("== per-frame cost of the perception pipeline (run_perception, fit classifier) ==")
    runs = []
    for _ in range(5):
        stages: dict[str, float] = {}
        t0 = time.perf_counter()
        lidar2d.run_perception(log, timings=stages)
        runs.append((time.perf_counter() - t0, stages))
    runs.sort(key=lambda r: r[0])
    tot, stages = runs[len(runs) // 2]
    print(f"run_perception over {len(scans)} frames, median of 5: {fmt(tot)} ({fmt(tot / len(scans))} per frame; "
          f"best {fmt(runs[0][0])}); stages " + ", ".join(f"{k} {fmt(v)}" for k, v in stages.items()))
    labels = lidar2d.euclidean_clusters(p, TOL)
    cl = median_time(lambda: lidar2d.classify(p, labels, range_noise=0.01))
    print(f"classify (fit) on frame 230: {fmt(cl)}")


if __name__ == "__main__":
    main()
