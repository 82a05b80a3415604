"""Perception scores on the paper scenario (Scenario.paper(), seed 0, all 1485 frames) for
the fitted classifier and the paper's Algorithm 1, each with Euclidean clustering.

    python benches/eval_perception.py
"""

from __future__ import annotations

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


if __name__ == "__main__":
    main()
