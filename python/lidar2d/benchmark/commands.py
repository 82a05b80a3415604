"""``lidar2d benchmark``: a suite of generated scenes and sensors, run on Dask."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..sim.generate import ODOMETRY
from ..sim.layouts import KINDS
from ..sim.sensors import SENSORS
from .suite import STANDARD_SEEDS, STANDARD_SENSORS


def register(subparsers: Any) -> None:
    """Add the ``benchmark`` subcommand."""
    p = subparsers.add_parser(
        "benchmark",
        help="run the mission pipeline over generated scenes and sensors on Dask; runs.csv, summary, plots",
        description=(
            "Run simulation, SLAM, clustering, classification, tracking and scoring on every "
            "(kind, sensor, seed) as tasks on a Dask cluster (a local one with one worker per "
            "core, or --scheduler), and write DIR/runs.csv, summary.md, summary.json and box "
            "plots. Rerunning with the same --out resumes: finished runs are kept. The default "
            f"is the standard suite: every kind x {' and '.join(STANDARD_SENSORS)} x "
            f"{STANDARD_SEEDS} seeds, plus the paper scene."
        ),
    )
    p.add_argument("--kinds", nargs="+", metavar="KIND", default=None,
                   help=f"scene kinds (default all: {', '.join(KINDS)})")
    p.add_argument("--sensors", nargs="+", metavar="SENSOR", default=None,
                   help=f"sensor presets (default {' '.join(STANDARD_SENSORS)}; all: {', '.join(SENSORS)})")
    p.add_argument("--seeds", type=int, default=STANDARD_SEEDS, help=f"seeds per kind and sensor (default {STANDARD_SEEDS})")
    p.add_argument("--first-seed", type=int, default=0, metavar="S",
                   help="first seed (default 0): seeds S..S+N-1; --first-seed 4 gives scenes the standard suite never showed")
    p.add_argument("--frames", type=int, default=None, help="frames per run (default 1500: the route's full length)")
    p.add_argument("--pedestrians", type=int, default=None, help="walkers per scene, 0-12 (default drawn per scene)")
    p.add_argument("--odometry", choices=tuple(ODOMETRY), default="default", help="odometry noise preset")
    p.add_argument("--no-paper", action="store_true", help="leave out the paper scene")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://host:8786, instead of a local cluster")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory (an existing suite is resumed)")
    p.add_argument("--force", action="store_true", help="start afresh, replacing DIR once the new suite is complete")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``lidar2d benchmark``; returns the exit code (1 when a run failed)."""
    from .suite import run_suite

    t0 = time.perf_counter()
    rows = run_suite(
        args.kinds,
        args.sensors,
        args.seeds,
        args.frames,
        pedestrians=args.pedestrians,
        odometry=args.odometry,
        paper=not args.no_paper,
        first_seed=args.first_seed,
        workers=args.workers,
        scheduler=args.scheduler,
        out=args.out,
        force=args.force,
        progress=not args.quiet,
    )
    failed = [r for r in rows if r["status"] != "ok"]
    print(
        f"{len(rows)} runs ({len(failed)} failed) in {time.perf_counter() - t0:.1f} s -> "
        f"{args.out / 'runs.csv'}, {args.out / 'summary.md'}"
    )
    for r in failed:
        print(f"  failed: {r['run_id']}: {r['error']}")
    return 1 if failed else 0
