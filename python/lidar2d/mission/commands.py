"""``lidar2d mission``: the paper's experiment end to end, with its figures and report."""

from __future__ import annotations

import argparse
import json
from typing import Any

from .._cli_flags import add_output_flags, add_scenario_flag


def register(subparsers: Any) -> None:
    """Add the ``mission`` subcommand."""
    p = subparsers.add_parser(
        "mission",
        help="simulate a scenario, run SLAM, detection and tracking, write figures, Table 2 and a report",
        description=(
            "Run the paper's experiment (or a scenario file) end to end and write Figures 4-8, an "
            "animation, Table 2 (Euclidean vs K-NN timing), the map, trajectories, detections, "
            "tracks, metrics.json and report.md into DIR."
        ),
    )
    add_scenario_flag(p)
    p.add_argument("--clustering", choices=("euclidean", "knn"), default="euclidean")
    p.add_argument("--k", type=int, default=100, help="neighbours of the K-NN clustering (default 100)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    add_output_flags(p, default="out/mission")
    p.add_argument("--no-table2", action="store_true", help="skip the K-NN timing runs of Table 2")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF")
    p.add_argument(
        "--workers", type=int, default=None,
        help="cores to use: perception threads and Table 2's processes (default: all this process may use)",
    )
    p.add_argument(
        "--rosbag", action="store_true",
        help="also write DIR/rosbag, a ROS 2 bag (MCAP) for Foxglove and RViz (pip install 'lidar2d[ros]')",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from .run import run_mission

    result = run_mission(
        args.scenario,
        clustering=args.clustering,
        k=args.k,
        seed=args.seed,
        table2=not args.no_table2,
        progress=not args.quiet,
        out=args.out,
        force=args.force,
        animation=not args.no_animation,
        rosbag=args.rosbag,
        workers=args.workers,
    )
    m = result.metrics
    summary = {
        "out": str(result.out),
        "timings_s": m["timings_s"],
        "command_s": {k: round(v, 3) for k, v in result.stage_seconds.items()},
        "slam_ate_rmse_m": m["slam"]["ate_rmse_m"],
        "odometry_ate_rmse_m": m["slam"]["odometry_ate_rmse_m"],
        "class_accuracy": m["perception"]["fit"].get("class_accuracy"),
        "mota": m["perception"]["fit"].get("mota"),
    }
    if "table2" in m:
        summary["table2_s"] = m["table2"]["seconds"]
    print(json.dumps(summary, indent=2))
    return 0
