"""SLAM alone on generated suite scenes: ATE against truth per variant, for diagnosis.

Each run generates the scene of ``lidar2d benchmark`` (kind, sensor, seed), simulates it once
and runs :class:`~lidar2d.Slam` (the mission's settings) over the log under several variants:

- ``base``: as the mission runs it;
- ``no-walkers``: the same scene generated with ``pedestrians=0``;
- ``oracle-mask``: the walkers' returns removed from every scan by their true hit ids (what
  perfect moving-point rejection would give);
- ``no-loops``: loop closure off;
- ``no-deskew``: deskewing off;
- ``odom-none``: the scene with perfect odometry.

    python benches/eval_suite_slam.py --runs warehouse:paper:1 hall:paper:1 \
        --variants base no-walkers oracle-mask no-loops
    python benches/eval_suite_slam.py --suite --csv out/slam.csv   # the standard suite's 40 runs

Prints one row per (run, variant): SLAM ATE, online ATE, odometry ATE (cm), loop closures,
fallbacks, and the frame where the online error first exceeds 5 cm. Not a test: a tool.
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import numpy as np

from lidar2d.eval import ate
from lidar2d.mission.result import MISSION_SLAM
from lidar2d.scan import Scan
from lidar2d.sim import generate_scenario
from lidar2d.sim.simulation import Simulation, SimulationLog
from lidar2d.slam import Slam

VARIANTS = ("base", "no-walkers", "oracle-mask", "no-loops", "no-deskew", "odom-none")

#: The standard suite of ``lidar2d benchmark``: every kind x two sensors x seeds 0-3.
SUITE = tuple(
    f"{kind}:{sensor}:{seed}"
    for kind in ("room", "office", "hall", "warehouse", "clutter")
    for sensor in ("paper", "rplidar-a2")
    for seed in range(4)
)

#: The suite's worst runs before issue 10 (suite-baseline-runs.csv).
WORST = ("warehouse:paper:1", "hall:paper:1", "clutter:rplidar-a2:0", "room:rplidar-a2:2")


def _log(kind: str, sensor: str, seed: int, **gen: Any) -> SimulationLog:
    sc = generate_scenario(kind, seed, sensor=sensor, **gen)
    return Simulation(sc, seed=sc.seed).run(progress=False)


def _walker_ids(log: SimulationLog) -> np.ndarray:
    return np.array([i for i, k in zip(log.object_ids, log.object_kinds) if k == "pedestrian"], dtype=np.int64)


def _masked(log: SimulationLog, i: int, walkers: np.ndarray) -> Scan:
    s = log.scans[i]
    r = s.ranges.copy()
    r[np.isin(log.hit_ids[i], walkers)] = np.inf
    return Scan(r, s.angles, s.time, s.max_range, s.min_range, mount=s.mount, beam_times=s.beam_times)


def run_slam(log: SimulationLog, options: dict[str, Any], mask: bool = False, **slam_kw: Any) -> dict[str, Any]:
    """SLAM over ``log``; its errors (cm) and counts."""
    slam = Slam(MISSION_SLAM.replace(**options), initial_pose=log.odometry_poses[0], **slam_kw)
    walkers = _walker_ids(log)
    online = np.empty((len(log), 3))
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(len(log)):
            scan = _masked(log, i, walkers) if mask else log.scans[i]
            slam.add_scan(scan, odometry=log.odometry_poses[i])
            online[i] = slam.pose
    cpu = time.process_time() - t0
    truth = log.true_poses
    err = np.hypot(*(online[:, :2] - truth[:, :2]).T)  # map frame = truth frame at the start
    over = np.flatnonzero(err > 0.05)
    return {
        "ate_cm": 100 * ate(slam.trajectory(), truth).rmse,
        "online_cm": 100 * ate(online, truth).rmse,
        "odom_cm": 100 * ate(log.odometry_poses, truth).rmse,
        "loops": len(slam.loop_closures()),
        "fallbacks": slam.fallbacks,
        "first_5cm": int(over[0]) if over.size else -1,
        "cpu_s": cpu,
        "slam": slam,
        "online": online,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=list(WORST), help="kind:sensor:seed")
    ap.add_argument("--suite", action="store_true", help="the standard suite's 40 runs")
    ap.add_argument("--variants", nargs="+", default=["base"], choices=VARIANTS)
    ap.add_argument("--csv", help="also write the rows here")
    args = ap.parse_args()
    if args.suite:
        args.runs = list(SUITE)
    rows = []
    print(f"{'run':28s} {'variant':12s} {'ate':>7s} {'online':>7s} {'odom':>7s} {'loops':>5s} {'fb':>4s} {'1st>5cm':>7s} {'cpu':>5s}")
    for spec in args.runs:
        logs: dict[str, SimulationLog] = {}

        def log_for(key: str, logs: dict[str, SimulationLog] = logs, spec: str = spec, **gen: Any) -> SimulationLog:
            if key not in logs:
                kind, sensor, seed = spec.split(":")
                logs[key] = _log(kind, sensor, int(seed), **gen)
            return logs[key]

        for v in args.variants:
            if v == "no-walkers":
                r = run_slam(log_for(v, pedestrians=0), {})
            elif v == "odom-none":
                r = run_slam(log_for(v, odometry="none"), {})
            else:
                opts = {"loop_closure_max_attempts": 0} if v == "no-loops" else {}
                opts |= {"deskew": False} if v == "no-deskew" else {}
                r = run_slam(log_for("base"), opts, mask=v == "oracle-mask")
            rows.append({"run": spec, "variant": v, **{k: r[k] for k in ("ate_cm", "online_cm", "odom_cm", "loops", "fallbacks", "cpu_s")}})
            print(
                f"{spec:28s} {v:12s} {r['ate_cm']:7.2f} {r['online_cm']:7.2f} {r['odom_cm']:7.1f} "
                f"{r['loops']:5d} {r['fallbacks']:4d} {r['first_5cm']:7d} {r['cpu_s']:5.1f}",
                flush=True,
            )

    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
