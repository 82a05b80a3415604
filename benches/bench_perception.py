"""Perception scores on the paper scenario (Scenario.paper(), seed 0, all 1485 frames): the
fitted classifier and the paper's Algorithm 1 with each clustering; then the sizes at the
paper's frames 230 and 700 (its Fig. 6 and 7) against the truth. Accuracy tables only.

    pytest benches/bench_perception.py -m accuracy
"""

from __future__ import annotations

import numpy as np
import pytest

import lidar2d

KEYS = ("class_accuracy", "class_accuracy_objects", "circle_radius_error", "box_side_error",
        "moving_accuracy", "mota", "motp", "id_switches", "precision", "recall", "purity",
        "over_segmentation", "under_segmentation", "wall_length_error")


@pytest.mark.accuracy
def test_scores(paper_log, table) -> None:
    log = paper_log
    runs = {
        "fit, euclidean 0.15 m, true poses": dict(method="fit"),
        "fit, jump segments, true poses": dict(method="fit", clustering="jump"),
        "fit, euclidean, odometry poses": dict(method="fit", poses=log.odometry_poses),
        "paper Alg. 1, euclidean 0.15 m": dict(method="paper"),
        "paper Alg. 1, K-NN k=100": dict(method="paper", clustering="knn", k=100),
    }
    for name, kw in runs.items():
        m = lidar2d.evaluate_perception(log, **kw)
        table.row(f"== {name}")
        table.row("   " + ", ".join(f"{k}={m[k]:.4g}" if isinstance(m[k], float) else f"{k}={m[k]}" for k in KEYS))
        table.row(f"   confusion (rows true wall/square/circle; cols wall/square/circle/empty/missed): {m['confusion']}")


@pytest.mark.accuracy
def test_paper_frames(paper_log, table) -> None:
    log = paper_log
    results = {m: lidar2d.run_perception(log, method=m) for m in ("fit", "paper")}
    for fi in (230, 700):
        table.row(f"== frame {fi}: object, true size, fitted classifier, paper's Algorithm 1")
        hit = log.scans[fi].hit_ids
        for j, kind in enumerate(log.object_kinds):
            if kind == "wall":
                continue
            row = [f"   {log.object_roles[j]:<10} {kind:<10} true {tuple(float(v) for v in log.object_sizes[j])}"]
            for m, frames in results.items():
                pf = frames[fi]
                mask = (hit == log.object_ids[j]) & (pf.labels >= 0)
                if not mask.any():
                    row.append(f"{m}: not seen")
                    continue
                c = int(np.bincount(pf.labels[mask]).argmax())
                d = pf.detections[c]
                row.append(f"{m}: {d.kind} {tuple(round(v, 3) for v in d.size)} ({d.n_points} pts)")
            table.row(" | ".join(row))
