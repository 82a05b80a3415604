"""``lidar2d simulate``: run a scenario and write its log and a picture."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from .._atomic import check_output_dir
from ..errors import InvalidInputError
from .scenario import Scenario
from .simulation import Simulation


def register(subparsers: Any) -> None:
    """Add the ``simulate`` subcommand."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a scenario, write log.npz and simulation.png",
        description="Simulate a scenario (the built-in 'paper' or a TOML file) and write "
        "DIR/log.npz (the SimulationLog) and DIR/simulation.png.",
    )
    p.add_argument("--scenario", default="paper", help="'paper' or a scenario TOML file (default: paper)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--frames", type=int, default=None, help="number of frames (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--rosbag", action="store_true",
        help="also write DIR/rosbag, a ROS 2 bag (MCAP) for Foxglove and RViz (pip install 'lidar2d[ros]')",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``lidar2d simulate``; returns the exit code."""
    out = check_output_dir(args.out, args.force)
    if args.frames is not None and args.frames < 1:
        raise InvalidInputError(f"--frames must be >= 1, got {args.frames}")
    if args.rosbag:
        from ..io._rosbags import rosbags_module

        rosbags_module("rosbag2")  # the extra is installed: fail before the work
    scenario = Scenario.load(args.scenario)
    t0 = time.perf_counter()
    log = Simulation(scenario, seed=args.seed).run(frames=args.frames, progress=not args.quiet)
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    log.save(out / "log.npz")
    from .plotting import plot_log

    plot_log(log, out / "simulation.png")
    written = f"{out / 'log.npz'}, {out / 'simulation.png'}"
    if args.rosbag:
        log.write_rosbag(out / "rosbag", force=args.force)
        written += f", {out / 'rosbag'}"
    print(f"simulated {len(log)} frames of '{scenario.name}' in {elapsed:.3f} s -> {written}")
    return 0
