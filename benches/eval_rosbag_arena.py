"""How the real OKO robot's arena comes out of SLAM, by what the reader does with its bag.

    LIDAR2D_DATA=../shared/data python benches/eval_rosbag_arena.py [--figures DIR]

The bag (ros-bags/oko-real-lidar-odom.bag) holds 291 scans of 64 beams (3 m) and 1190
odometry messages, of which 8 hold positions of 1e22-1e32 m and about 57 more a field zeroed or
turned into a denormal. For each variant: map consistency (the share of valid returns, at
their final SLAM poses, that land on an occupied cell: "strict", or on one or next to one:
"near"), the number of occupied cells (a map drawn twice has more), the largest step of the
trajectory and the scans SLAM could not match.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from lidar2d import Slam
from lidar2d.errors import InputWarning
from lidar2d.io import LaserLog, check_odometry, read_rosbag
from lidar2d.io.odometry import MAX_POSITION, OdometryCheck, odometry_at
from lidar2d.slam.commands import run_log, save_figure


def consistency(slam: Slam, log: LaserLog) -> tuple[float, float, int]:
    from scipy.ndimage import binary_dilation

    grid = slam.occupancy_grid()
    occupied = grid.probabilities > 0.65
    near = binary_dilation(occupied, iterations=1)
    strict_hits = near_hits = total = 0
    for scan, pose in zip(log, slam.trajectory()):
        ij = np.floor((scan.points("world", pose) - grid.origin) * grid.resolution).astype(int)
        ok = (ij >= 0).all(axis=1) & (ij[:, 0] < occupied.shape[1]) & (ij[:, 1] < occupied.shape[0])
        strict_hits += int(occupied[ij[ok, 1], ij[ok, 0]].sum())
        near_hits += int(near[ij[ok, 1], ij[ok, 0]].sum())
        total += len(ij)
    return strict_hits / total, near_hits / total, int(occupied.sum())


def variant(base: LaserLog, odometry: str, timing: bool) -> LaserLog:
    t, p = base.extra["odom_times"], base.extra["odom_poses"]
    if odometry == "huge dropped":  # what a quick adapter does: only the absurd values go
        huge = ~(np.isfinite(p).all(axis=1) & (np.abs(p[:, :2]) < MAX_POSITION).all(axis=1))
        no = np.zeros_like(huge)
        odo = odometry_at(t, p, OdometryCheck(huge, huge, no, no, []), base.times)
    elif odometry == "checked":
        odo = odometry_at(t, p, check_odometry(t, p), base.times)
    else:
        odo = None
    # The timing the bag records: beam i at i * time_increment (0.015625 s) after the stamp.
    beam_times = 0.015625 * np.arange(base.angles.shape[0]) if timing else None
    return LaserLog(base.name, base.times, base.ranges, base.angles, base.max_range, odo,
                    min_range=base.min_range, beam_times=beam_times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--figures", type=Path, help="write a slam.png per variant into this folder")
    args = ap.parse_args()
    root = Path(os.environ.get("LIDAR2D_DATA", "../shared/data"))
    bag = root / "ros-bags" / "oko-real-lidar-odom.bag"
    if not bag.is_file():
        print(f"{bag} not found: set LIDAR2D_DATA", file=sys.stderr)
        return 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        base = read_rosbag(bag, mount=(0, 0, 0))
    print("| odometry | recorded beam timing (deskew) | consistency strict | near | occupied cells | largest step (m) | unmatched scans |")
    print("|---|---|---|---|---|---|---|")
    for odometry in ("huge dropped", "checked", "none"):
        for timing in (True, False):
            log = variant(base, odometry, timing)
            slam = Slam(max_lidar_range=log.max_range)
            run_log(log, slam, progress=False)
            strict, near, cells = consistency(slam, log)
            step = np.hypot(*np.diff(slam.trajectory()[:, :2], axis=0).T).max()
            print(f"| {odometry} | {'yes' if timing else 'no'} | {strict:.3f} | {near:.3f} | {cells} | {step:.3f} | {slam.fallbacks} |")
            if args.figures:
                args.figures.mkdir(parents=True, exist_ok=True)
                name = f"arena_{odometry.split()[0]}_{'deskew' if timing else 'plain'}.png"
                save_figure(slam, args.figures / name, f"odometry {odometry}, deskew {'on' if timing else 'off'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
