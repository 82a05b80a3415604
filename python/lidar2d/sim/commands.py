"""``lidar2d simulate``: run a scenario and write its log and a picture."""

from __future__ import annotations

import argparse
import time
from typing import Any

from .._atomic import check_output_dir, staged_directory
from .._cli_flags import add_output_flags, add_scenario_flag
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
    add_scenario_flag(p)
    add_output_flags(p)
    p.add_argument("--frames", type=int, default=None, help="number of frames (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument(
        "--rosbag", action="store_true",
        help="also write DIR/rosbag, a ROS 2 bag (MCAP) for Foxglove and RViz (pip install 'lidar2d[ros]')",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``lidar2d simulate``; returns the exit code."""
    if args.frames is not None and args.frames < 1:
        raise InvalidInputError(f"--frames must be >= 1, got {args.frames}")
    if args.rosbag:
        from ..io._rosbags import rosbags_module

        rosbags_module("rosbag2")  # the extra is installed: fail before the work
    scenario = Scenario.load(args.scenario)
    inputs = [] if args.scenario in Scenario.builtins() else [args.scenario]
    out = check_output_dir(args.out, args.force, inputs)  # fail before the work, not after it
    t0 = time.perf_counter()
    log = Simulation(scenario, seed=args.seed).run(frames=args.frames, progress=not args.quiet)
    elapsed = time.perf_counter() - t0
    from .plotting import plot_log

    with staged_directory(out, args.force, inputs) as stage:
        log.save(stage / "log.npz")
        plot_log(log, stage / "simulation.png")
        if args.rosbag:
            log.write_rosbag(stage / "rosbag")
    written = f"{out / 'log.npz'}, {out / 'simulation.png'}" + (f", {out / 'rosbag'}" if args.rosbag else "")
    print(f"simulated {len(log)} frames of '{scenario.name}' in {elapsed:.3f} s -> {written}")
    return 0
