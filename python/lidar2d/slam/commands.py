"""``lidar2d slam LOG --out DIR``: run SLAM on a recorded log and write map, trajectory, graph."""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import check_output_dir, staged_directory
from .._cli_flags import add_output_flags
from ..errors import InvalidInputError
from ..io import (
    LaserLog,
    read_breezyslam,
    read_carmen,
    read_dpslam,
    read_log,
    read_rosbag,
    write_tum,
)
from ..io.rosbag import is_rosbag
from .config import SlamConfig
from .slam import Slam, SlamWarning

_READERS: dict[str, Callable[..., LaserLog]] = {"carmen": read_carmen, "breezyslam": read_breezyslam, "dpslam": read_dpslam, "rosbag": read_rosbag}


def register(sub: Any) -> None:
    """Add the ``slam`` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "slam",
        help="run SLAM on a recorded laser log",
        description="Run graph SLAM on a ROS bag or a CARMEN, BreezySLAM or DP-SLAM log. Writes "
        "map.png, map.pgm + map.yaml (ROS map_server), trajectory.tum (a pose per scan), graph.g2o "
        "and slam.png (map, trajectory and loop closures) into --out.",
    )
    p.add_argument(
        "log",
        help="the log: a ROS 1 .bag, a ROS 2 bag folder or .mcap/.db3 file, CARMEN .clf/.log[.gz], "
        "BreezySLAM .dat, DP-SLAM .log",
    )
    add_output_flags(p)
    p.add_argument("--format", choices=sorted(_READERS), help="log format (default: recognised from the first line)")
    p.add_argument("--no-odometry", action="store_true", help="ignore the log's odometry")
    ros = p.add_argument_group("ROS bags")
    ros.add_argument("--scan-topic", help="sensor_msgs/LaserScan topic (default: the bag's only one)")
    ros.add_argument(
        "--odom-topic",
        help="nav_msgs/Odometry topic, or /tf (default: the bag's only Odometry topic, else /tf, else none)",
    )
    ros.add_argument("--base-frame", default="base_link", help="the robot frame (default: base_link)")
    ros.add_argument(
        "--mount", nargs=3, type=float, metavar=("X", "Y", "THETA"),
        help="the laser's pose on the robot (m, m, rad), for bags whose transforms lack it",
    )
    p.add_argument("--no-progress", dest="quiet", action="store_true", help=argparse.SUPPRESS)  # old name of --quiet
    # The paper's parameters under MATLAB lidarSLAM's names, and the switches users ask for.
    paper = SlamConfig.paper()
    p.add_argument(
        "--max-lidar-range",
        type=float,
        help=f"m (default: {paper.max_lidar_range:g}, or the sensor's range if shorter)",
    )
    p.add_argument("--map-resolution", type=float, help=f"cells per metre, as MATLAB lidarSLAM's MapResolution (default: {paper.map_resolution:g}); map.yaml holds its inverse, metres per cell, as ROS map_server")
    p.add_argument(
        "--loop-closure-threshold", type=float, help=f"0-720 score (default: {paper.loop_closure.threshold:g})"
    )
    p.add_argument(
        "--loop-closure-search-radius", type=float, help=f"m (default: {paper.loop_closure.search_radius:g})"
    )
    p.add_argument("--no-loop-closure", action="store_true", help="scan matching and odometry only")
    p.add_argument("--no-deskew", action="store_true", help="ignore the sensor's beam timing")
    p.add_argument(
        "--rosbag", action="store_true",
        help="also write OUT/rosbag, a ROS 2 bag (MCAP) of the scans, odometry, transforms, maps and "
        "paths for Foxglove and RViz (pip install 'lidar2d[ros]')",
    )
    p.set_defaults(func=_run)


def run_log(log: LaserLog, slam: Slam, *, odometry: bool = True, progress: bool = True) -> int:
    """Feed every scan of ``log`` to ``slam``; returns the number of fallback warnings."""
    odo = log.odometry if odometry else None
    scans: Iterable[int] = range(len(log))
    if progress:
        from tqdm import tqdm

        scans = tqdm(scans, desc=f"slam {log.name}", unit="scan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlamWarning)
        for i in scans:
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
    # Walls are one cell thick: pool the image by its darkest pixel so that they survive
    # the figure's resolution.
    img = grid.image()
    f = max(1, int(np.ceil(max(img.shape) / 1000)))
    rows, cols = (img.shape[0] // f) * f, (img.shape[1] // f) * f
    pooled = img[:rows, :cols].reshape(rows // f, f, cols // f, f).min(axis=(1, 3))
    x0, _, _, y1 = grid.extent
    extent = (x0, x0 + cols / grid.resolution, y1 - rows / grid.resolution, y1)
    ax.imshow(pooled, cmap="gray", vmin=0, vmax=255, extent=extent, interpolation="nearest")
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
    out = check_output_dir(args.out, args.force, [path])  # fail before the work, not after it
    if args.rosbag:
        from ..io._rosbags import rosbags_module

        rosbags_module("rosbag2")
    log = _read(path, args)
    paper = SlamConfig.paper()
    given = {
        "map_resolution": args.map_resolution,
        "loop_closure_threshold": args.loop_closure_threshold,
        "loop_closure_search_radius": args.loop_closure_search_radius,
    }
    slam = Slam(
        paper,
        max_lidar_range=min(paper.max_lidar_range, log.max_range) if args.max_lidar_range is None else args.max_lidar_range,
        **{k: v for k, v in given.items() if v is not None},
        deskew=not args.no_deskew,
        **({"loop_closure_max_attempts": 0} if args.no_loop_closure else {}),
    )
    t0 = time.perf_counter()
    fallbacks = run_log(log, slam, odometry=not args.no_odometry, progress=not args.quiet)
    elapsed = time.perf_counter() - t0
    # Everything is written into a staging directory renamed into place at the end, so an
    # interrupted run leaves no half-written file.
    with staged_directory(out, args.force, [path]) as stage:
        grid = slam.occupancy_grid()
        grid.save_png(stage / "map.png")
        grid.save_map_server(stage / "map")
        write_tum(stage / "trajectory.tum", log.times, slam.trajectory(), clock=log.has_clock)
        slam.pose_graph().write_g2o(stage / "graph.g2o")
        title = f"{log.name}: {len(slam.poses())} keyframes, {len(slam.loop_closures())} loop closures"
        save_figure(slam, stage / "slam.png", title)
        if args.rosbag:
            from .rosbag import write_log_rosbag

            write_log_rosbag(stage / "rosbag", log, slam, odometry=not args.no_odometry)
    rate = f"{log.duration / max(elapsed, 1e-9):.0f}x real time" if log.has_clock else "no clock in the log: trajectory.tum counts scans"
    dropped = f", {log.odometry_dropped} implausible odometry messages dropped" if log.odometry_dropped else ""
    print(
        f"{log.name}: {len(log)} scans in {elapsed:.2f} s ({rate}), "
        f"{len(slam.poses())} keyframes, {len(slam.loop_closures())} loop closures, "
        f"{fallbacks} scans on the motion prediction alone{dropped}; wrote {out}"
        + (" (the bag's times count scans)" if args.rosbag and not log.has_clock else "")
    )
    return 0


def _read(path: Path, args: argparse.Namespace) -> LaserLog:
    """The log, read by ``--format`` or recognised; the ROS options go to bags only."""
    ros = {
        k: v
        for k, v in (("scan_topic", args.scan_topic), ("odom_topic", args.odom_topic), ("mount", args.mount))
        if v is not None
    }
    if args.base_frame != "base_link":
        ros["base_frame"] = args.base_frame
    if args.no_odometry:
        ros["odometry"] = False
    if args.format == "rosbag" or (args.format is None and is_rosbag(path)):
        return read_rosbag(path, **ros)
    if ros.keys() - {"odometry"}:
        names = ", ".join("--" + k.replace("_", "-") for k in sorted(ros.keys() - {"odometry"}))
        raise InvalidInputError(f"{path} is not a ROS bag; {names}: for ROS bags only")
    return _READERS[args.format](path) if args.format else read_log(path)
