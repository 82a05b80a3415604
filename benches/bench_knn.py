"""k-NN: lidar2d.knn against scipy's cKDTree (workers=1), both building the tree and
querying every point, in one run.

    python benches/bench_knn.py
"""

from __future__ import annotations

import numpy as np
from _timing import fmt, timings
from scipy.spatial import cKDTree

import lidar2d


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'N':>7} {'k':>4} {'lidar2d':>12} {'cKDTree':>12} {'ratio':>7} {'best/best':>9}")
    for n in (1_000, 10_000, 100_000):
        pts = rng.uniform(0, 100, (n, 2))
        # Queries: every point for 1k/10k; 10k random points for 100k (same for both).
        qs = pts if n <= 10_000 else pts[rng.choice(n, 10_000, replace=False)]
        for k in (1, 10, 100, 200):
            ours, ours_b = timings(lambda pts=pts, qs=qs, k=k: lidar2d.knn(pts, qs, k), repeat=5)
            ref, ref_b = timings(lambda pts=pts, qs=qs, k=k: cKDTree(pts).query(qs, k=k, workers=1), repeat=5)
            print(f"{n:>7} {k:>4} {fmt(ours):>12} {fmt(ref):>12} {ref / ours:6.2f}x {ref_b / ours_b:8.2f}x")


if __name__ == "__main__":
    main()
