"""k-NN: lidar2d.knn against scipy's cKDTree (workers=1), both building the tree and querying,
one group per (N, k).

    pytest benches/bench_knn.py --benchmark-only

Queries: every point for 1k and 10k points; 10k random points of the 100k (the same for both).
"""

from __future__ import annotations

import numpy as np
import pytest
from _common import peer

import lidar2d


def _points(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 100, (n, 2))
    qs = pts if n <= 10_000 else pts[rng.choice(n, 10_000, replace=False)]
    return pts, qs


def _ckdtree(pts: np.ndarray, qs: np.ndarray, k: int):
    peer("scipy")
    from scipy.spatial import cKDTree

    return cKDTree(pts).query(qs, k=k, workers=1)


@pytest.mark.parametrize("library", ["lidar2d", "scipy cKDTree"])
@pytest.mark.parametrize("k", [1, 10, 100, 200])
@pytest.mark.parametrize("n", [1_000, 10_000, 100_000])
def test_knn(benchmark, n: int, k: int, library: str) -> None:
    benchmark.group = f"knn: N = {n}, k = {k}"
    pts, qs = _points(n)
    fn = (lambda: lidar2d.knn(pts, qs, k)) if library == "lidar2d" else (lambda: _ckdtree(pts, qs, k))
    if n * k >= 10_000_000:
        benchmark.pedantic(fn, rounds=5)
    else:
        benchmark(fn)
