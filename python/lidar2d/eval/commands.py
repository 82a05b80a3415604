"""``lidar2d evaluate``: score a TUM trajectory with a relations file and/or ground truth."""

from __future__ import annotations

import argparse
from typing import Any

from ..io.tum import read_tum
from .relations import relations_error
from .trajectory import ate, rpe


def register(sub: Any) -> None:
    """Add the ``evaluate`` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "evaluate",
        help="score a trajectory (relations metric, ATE, RPE)",
        description="Score a TUM trajectory (t x y z qx qy qz qw) with the Kuemmerle et al. "
        "2009 relations metric and/or ATE and RPE against a ground-truth TUM trajectory.",
    )
    p.add_argument("--trajectory", required=True, help="estimated trajectory, TUM format")
    p.add_argument("--relations", help="relations file: t1 t2 x y z roll pitch yaw")
    p.add_argument("--ground-truth", help="ground-truth TUM trajectory, same poses in order")
    p.add_argument("--delta", type=int, default=1, help="RPE step in poses (default 1)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if not args.relations and not args.ground_truth:
        print("lidar2d evaluate: give --relations and/or --ground-truth")
        return 2
    times, poses = read_tum(args.trajectory)
    if args.relations:
        print(relations_error(times, poses, args.relations).summary())
    if args.ground_truth:
        _, gt = read_tum(args.ground_truth)
        a = ate(poses, gt)
        r = rpe(poses, gt, delta=args.delta)
        print(f"ATE (SE(2)-aligned) RMSE {a.rmse:.6f} m, mean {a.mean:.6f} m, max {a.max:.6f} m")
        print(f"RPE (delta {args.delta}) RMSE {r.rmse:.6f} m, {r.rotation_rmse:.6f} deg")
    return 0
