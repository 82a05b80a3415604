"""``lidar2d localize LOG --map map.yaml --out DIR``: localize a recorded log in a saved map."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import check_output_dir, staged_directory
from ..errors import InvalidInputError
from ..io import read_log, write_tum
from ..scan import Scan
from ..slam.grid import OccupancyGrid
from .localizer import Localizer
from .run import LocalizationRun, run_localizer


def register(sub: Any) -> None:
    """Add the ``localize`` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "localize",
        help="localize a recorded log in a saved map",
        description="Localize every scan of a log (CARMEN, BreezySLAM, DP-SLAM, or a simulation "
        "log.npz) in a ROS map_server map (map.yaml + its image). Without --initial the robot is "
        "found by global localization. Writes trajectory.tum (a pose per trusted scan), "
        "localization.csv (every scan: pose, status, agreement, contradiction, the number of places "
        "still followed while searching, latency), "
        "localize.png (the map, the trajectory and the moments of (re)localization) and "
        "summary.json (statuses, (re)localizations, losses, per-scan latency) into --out.",
    )
    p.add_argument("log", help="the log file (CARMEN .clf/.log[.gz], BreezySLAM .dat, DP-SLAM .log, simulation .npz)")
    p.add_argument("--map", required=True, help="the map: a map_server YAML file")
    p.add_argument("--initial", nargs=3, type=float, metavar=("X", "Y", "THETA"), help="the first scan's pose (m, m, rad) in the map's frame, if known roughly")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out directory")
    p.add_argument("--no-odometry", action="store_true", help="ignore the log's odometry (constant velocity instead)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _read(path: Path) -> tuple[str, list[Scan], np.ndarray | None, np.ndarray, bool]:
    """``(name, scans, odometry, times, has_clock)`` of a laser log or a simulation log."""
    if path.suffix == ".npz":
        from ..sim.simulation import SimulationLog

        sim = SimulationLog.load(path)
        # The simulator's scans carry the true pose; the localizer never reads it, and it is
        # dropped here all the same so that nothing downstream could.
        scans = [Scan(s.ranges, s.angles, s.time, s.max_range, s.min_range, mount=s.mount) for s in sim.scans]
        return sim.name, scans, np.asarray(sim.odometry_poses), np.asarray(sim.times), True
    log = read_log(path)
    scans = [log[i] for i in range(len(log))]
    return log.name, scans, None if log.odometry is None else np.asarray(log.odometry), np.asarray(log.times), log.has_clock


def _run(args: argparse.Namespace) -> int:
    path, out = Path(args.log), Path(args.out)
    check_output_dir(out, args.force)  # fail before the work, not after it
    grid = OccupancyGrid.load_map_server(args.map)
    name, scans, odometry, times, has_clock = _read(path)
    if not scans:
        raise InvalidInputError(f"{path}: the log holds no scan")
    localizer = Localizer(grid, initial_pose=args.initial)
    run = run_localizer(localizer, scans, None if args.no_odometry else odometry, progress=not args.quiet, desc=f"localize {name}")
    summary = summarize(run, times, has_clock)
    with staged_directory(out, force=args.force) as stage:
        tracked = run.tracking()
        write_tum(stage / "trajectory.tum", times[tracked], run.poses()[tracked])
        _write_csv(stage / "localization.csv", run, times)
        (stage / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        from .figure import plot_localization

        plot_localization(grid, run, stage / "localize.png", title=f"{name} in {Path(args.map).name}")
    lat = summary["latency_ms"]
    rate = f", {summary['real_time_factor']:.0f}x real time" if summary["real_time_factor"] else ""
    print(
        f"{name}: {len(scans)} scans, {summary['statuses']['tracking']} tracking, "
        f"{len(summary['localized_at_s'])} (re)localizations, {len(summary['lost_at_s'])} losses; "
        f"latency median {lat['median']:.2f} ms, p99 {lat['p99']:.2f} ms{rate}; wrote {out}"
    )
    return 0


def summarize(run: LocalizationRun, times: np.ndarray, has_clock: bool) -> dict[str, Any]:
    """The content of ``summary.json``: counts of statuses, the times (s from the first scan)
    of the (re)localizations and losses, and per-scan latency statistics (ms)."""
    st = run.statuses
    t0 = float(times[0])
    lat = 1e3 * run.latencies
    tracking = run.tracking()
    steady = tracking & np.concatenate([[False], tracking[:-1]])  # tracking after tracking
    duration = float(times[-1] - times[0])

    def stats(x: np.ndarray) -> dict[str, float]:
        if x.size == 0:
            return {"median": math.nan, "p99": math.nan, "max": math.nan}
        return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}

    return {
        "scans": len(st),
        "statuses": {s: st.count(s) for s in ("searching", "tracking", "lost")},
        "first_tracking_s": None if not tracking.any() else float(times[int(np.argmax(tracking))] - t0),
        "localized_at_s": [float(times[i] - t0) for i in run.localized_at()],
        "lost_at_s": [float(times[i] - t0) for i in run.lost_at()],
        "latency_ms": stats(lat),
        "latency_tracking_ms": stats(lat[steady]),
        "cpu_s": float(run.cpu_times.sum()),
        "wall_s": float(run.latencies.sum()),
        "real_time_factor": duration / float(run.latencies.sum()) if has_clock and duration > 0 else None,
    }


def _write_csv(path: Path, run: LocalizationRun, times: np.ndarray) -> None:
    lines = ["time,x,y,theta,status,agreement,contradiction,hypotheses,latency_ms"]
    for t, r, lat in zip(times, run.results, run.latencies):
        x, y, th = ("", "", "") if r.pose is None else (f"{r.pose[0]:.6f}", f"{r.pose[1]:.6f}", f"{r.pose[2]:.6f}")
        lines.append(f"{t:.6f},{x},{y},{th},{r.status},{r.agreement:.4f},{r.contradiction:.4f},{len(r.hypotheses)},{1e3 * lat:.3f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
