"""Perception scores on the paper scenario (Scenario.paper(), seed 0, all 1485 frames) for
the fitted classifier and the paper's Algorithm 1, each with Euclidean clustering; then the
sizes at the paper's frames 230 and 700 (its Fig. 6 and 7) against the truth.

    python benches/eval_perception.py
"""

from __future__ import annotations

import numpy as np

import lidar2d

KEYS = ("class_accuracy", "class_accuracy_objects", "circle_radius_error", "box_side_error",
        "moving_accuracy", "mota", "motp", "id_switches", "precision", "recall", "purity",
        "over_segmentation", "under_segmentation", "wall_length_error")


def main() -> None:
    log = lidar2d.Simulation(lidar2d.Scenario.paper(), seed=0).run(progress=False)
    runs = {
        "fit, euclidean 0.15 m, true poses": dict(method="fit"),
        "fit, jump segments, true poses": dict(method="fit", clustering="jump"),
        "fit, euclidean, odometry poses": dict(method="fit", poses=log.odometry_poses),
        "paper Alg. 1, euclidean 0.15 m": dict(method="paper"),
        "paper Alg. 1, K-NN k=100": dict(method="paper", clustering="knn", k=100),
    }
    for name, kw in runs.items():
        m = lidar2d.evaluate_perception(log, **kw)
        print(f"== {name}")
        print("   " + ", ".join(f"{k}={m[k]:.4g}" if isinstance(m[k], float) else f"{k}={m[k]}" for k in KEYS))
        print(f"   confusion (rows true wall/square/circle; cols wall/square/circle/empty/missed): {m['confusion']}")
    paper_frames(log)


def paper_frames(log: lidar2d.SimulationLog) -> None:
    results = {m: lidar2d.run_perception(log, method=m) for m in ("fit", "paper")}
    for fi in (230, 700):
        print(f"== frame {fi}: object, true size, fitted classifier, paper's Algorithm 1")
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
            print(" | ".join(row))


if __name__ == "__main__":
    main()
