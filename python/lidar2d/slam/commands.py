"""``lidar2d slam LOG --out DIR``: run SLAM on a recorded log and write map, trajectory, graph."""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError
from ..io import LaserLog, read_breezyslam, read_carmen, read_dpslam, write_tum
from .slam import Slam, SlamWarning

_READERS = {"carmen": read_carmen, "breezyslam": read_breezyslam, "dpslam": read_dpslam}


def register(sub: Any) -> None:
    """Add the ``slam`` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "slam",
        help="run SLAM on a recorded laser log",
        description="Run graph SLAM on a CARMEN, BreezySLAM or DP-SLAM log. Writes map.png, "
        "map.pgm + map.yaml (ROS map_server), trajectory.tum (a pose per scan), graph.g2o and "
        "slam.png (map, trajectory and loop closures) into --out.",
    )
    p.add_argument("log", help="the log file (CARMEN .clf/.log[.gz], BreezySLAM .dat, DP-SLAM .log)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=sorted(_READERS), help="log format (default: from the file)")
    p.add_argument("--force", action="store_true", help="overwrite files in an existing --out")
    p.add_argument("--no-odometry", action="store_true", help="ignore the log's odometry")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def guess_format(path: Path) -> str:
    """The reader for ``path``: ``.dat`` is BreezySLAM, a log starting with ``Odometry`` or
    ``Laser`` lines is DP-SLAM, anything else CARMEN."""
    if path.suffix == ".dat":
        return "breezyslam"
    if path.suffix == ".log":
        with path.open("r", errors="replace") as fh:
            head = fh.readline().split()
        if head and head[0] in ("Odometry", "Laser"):
            return "dpslam"
    return "carmen"


def run_log(log: LaserLog, slam: Slam, *, odometry: bool = True, progress: bool = True) -> int:
    """Feed every scan of ``log`` to ``slam``; returns the number of fallback warnings."""
    from tqdm import tqdm

    odo = log.odometry if odometry else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlamWarning)
        for i in tqdm(range(len(log)), desc=f"slam {log.name}", unit="scan", disable=not progress):
            slam.add_scan(log[i], None if odo is None else odo[i])
    return slam.fallbacks


def save_figure(slam: Slam, path: Path, title: str) -> None:
    """Map, trajectory and loop closures in one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = slam.occupancy_grid()
    traj = slam.trajectory()
    kf = slam.poses()
    fig, ax = plt.subplots(figsize=(9, 9))
    ax.imshow(grid.image(), cmap="gray", vmin=0, vmax=255, extent=grid.extent, interpolation="nearest")
    ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:blue", lw=0.8, label="trajectory")
    for k, c in enumerate(slam.loop_closures()):
        a, b = kf[c.reference], kf[c.current]
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:red", lw=0.8, label="loop closures" if k == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper right")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _run(args: argparse.Namespace) -> int:
    path = Path(args.log)
    out = Path(args.out)
    names = ["map.png", "map.pgm", "map.yaml", "trajectory.tum", "graph.g2o", "slam.png"]
    if out.exists() and not args.force and any((out / n).exists() for n in names):
        raise InvalidInputError(f"{out} already holds SLAM output; pass --force to overwrite")
    fmt = args.format or guess_format(path)
    log = _READERS[fmt](path)
    slam = Slam(max_lidar_range=min(18.0, log.max_range))
    t0 = time.perf_counter()
    fallbacks = run_log(log, slam, odometry=not args.no_odometry, progress=not args.no_progress)
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    grid = slam.occupancy_grid()
    grid.save_png(out / "map.png")
    grid.save_map_server(out / "map")
    write_tum(out / "trajectory.tum", log.times, slam.trajectory())
    slam.pose_graph().write_g2o(out / "graph.g2o")
    save_figure(slam, out / "slam.png", f"{log.name}: {len(slam.poses())} keyframes, {len(slam.loop_closures())} loop closures")
    rate = log.duration / elapsed if elapsed > 0 else float("inf")
    print(
        f"{log.name}: {len(log)} scans in {elapsed:.2f} s ({rate:.0f}x real time), "
        f"{len(slam.poses())} keyframes, {len(slam.loop_closures())} loop closures, "
        f"{fallbacks} scans on the motion prediction alone; wrote {out}"
    )
    return 0
