"""``lidar2d evaluate``: score a TUM trajectory with a relations file and/or ground truth."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from .._atomic import write_text
from ..errors import InvalidInputError
from ..io.tum import read_tum, tum_has_clock
from .relations import ErrorStats, RelationsError, relations_error
from .trajectory import TrajectoryError, ate, rpe


def register(sub: Any) -> None:
    """Add the ``evaluate`` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "evaluate",
        help="score a trajectory (relations metric, ATE, RPE)",
        description="Score a TUM trajectory (t x y z qx qy qz qw) with the Kuemmerle et al. "
        "2009 relations metric and/or ATE and RPE against a ground-truth TUM trajectory. Poses "
        "are paired by timestamp within --max-time-difference (as evo does); files written "
        "from logs without a clock (their t counts scans) are paired by index.",
    )
    p.add_argument("--trajectory", required=True, help="estimated trajectory, TUM format")
    p.add_argument("--relations", help="relations file: t1 t2 x y z roll pitch yaw")
    p.add_argument("--ground-truth", help="ground-truth TUM trajectory")
    p.add_argument("--delta", type=int, default=1, help="RPE step in pose pairs (default 1)")
    p.add_argument(
        "--max-time-difference", type=float,
        help="s: largest time gap of a pose pair (default 0.01, evo's); with --relations, relations "
        "with a stamp farther than this from every pose are left out (default: none left out)",
    )
    p.add_argument("--save", type=Path, help="also write the results as JSON to this file")
    p.add_argument("--quiet", action="store_true", help="print nothing (with --save)")
    p.set_defaults(func=_run)


def _stats(s: ErrorStats) -> dict[str, float]:
    return {"mean": s.mean, "std": s.std, "min": s.min, "max": s.max}


def _trajectory_json(e: TrajectoryError) -> dict[str, Any]:
    return {
        "rmse_m": e.rmse, "mean_m": e.mean, "median_m": e.median, "max_m": e.max,
        "rotation_rmse_deg": e.rotation_rmse, "pairs": int(e.translational_errors.shape[0]),
        "alignment": [float(v) for v in e.alignment],
    }


def _relations_json(r: RelationsError) -> dict[str, Any]:
    return {
        "relations": r.n, "skipped": r.skipped, "max_time_offset_s": r.max_time_offset,
        "translation_m": _stats(r.translation), "rotation_deg": _stats(r.rotation),
        "translation_sq_m2": _stats(r.translation_sq), "rotation_sq_deg2": _stats(r.rotation_sq),
    }


def _finite(value: Any) -> Any:
    """JSON has no NaN: a sample std of one value becomes null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _run(args: argparse.Namespace) -> int:
    if not args.relations and not args.ground_truth:
        print("lidar2d evaluate: give --relations and/or --ground-truth", file=sys.stderr)
        return 2
    say = (lambda *_: None) if args.quiet else print
    times, poses = read_tum(args.trajectory)
    clocked = tum_has_clock(args.trajectory)
    results: dict[str, Any] = {"trajectory": str(args.trajectory), "poses": len(times)}
    if not clocked:
        say(f"{args.trajectory}: no clock in its log (t counts scans)")
    if args.relations:
        if not clocked:
            raise InvalidInputError(f"{args.trajectory} has no clock: the relations metric needs the log's times")
        rel = relations_error(times, poses, args.relations, max_time_difference=args.max_time_difference)
        say(rel.summary())
        results["relations"] = {"file": str(args.relations), **_relations_json(rel)}
    if args.ground_truth:
        gt_times, gt = read_tum(args.ground_truth)
        by_time = clocked and tum_has_clock(args.ground_truth)
        if not by_time and len(gt) != len(poses):
            raise InvalidInputError(
                f"without a clock poses pair by index, but {args.trajectory} has {len(poses)} and "
                f"{args.ground_truth} {len(gt)}"
            )
        tol = 0.01 if args.max_time_difference is None else args.max_time_difference
        kw: dict[str, Any] = {}
        if by_time:
            kw = {"estimate_times": times, "ground_truth_times": gt_times, "max_time_difference": tol}
        a = ate(poses, gt, **kw)
        r = rpe(poses, gt, delta=args.delta, **kw)
        if by_time:
            assert a.association is not None
            say(
                f"paired by timestamp: {len(a.association)} of {len(poses)} estimated and {len(gt)} "
                f"ground-truth poses within {tol} s "
                f"(largest gap {a.association.largest_difference:.6f} s)"
            )
        else:
            say(f"paired by index: {len(poses)} poses (no clock)")
        say(f"ATE (SE(2)-aligned) RMSE {a.rmse:.6f} m, mean {a.mean:.6f} m, max {a.max:.6f} m")
        say(f"RPE (delta {args.delta}) RMSE {r.rmse:.6f} m, {r.rotation_rmse:.6f} deg")
        results["ground_truth"] = {
            "file": str(args.ground_truth),
            "poses": len(gt),
            "paired_by": "timestamp" if by_time else "index",
            "max_time_difference_s": tol if by_time else None,
            "ate": _trajectory_json(a),
            "rpe": {"delta": args.delta, **_trajectory_json(r)},
        }
    if args.save:
        write_text(args.save, json.dumps(_finite(results), indent=2) + "\n")
        say(f"wrote {args.save}")
    return 0
