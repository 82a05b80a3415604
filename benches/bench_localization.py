"""Localization in a saved map: global localization, accuracy, kidnapping, speed.

    python benches/bench_localization.py paper [--seeds 20] [--frames 300]
    python benches/bench_localization.py suite [--kinds room office ...] [--sensors paper ...] [--seeds 5]
    LIDAR2D_DATA=../shared/data python benches/bench_localization.py csail

``paper``: the map comes from a SLAM run of the paper's scenario (seed 0, SLAM started at the
true pose so that the map's frame is the world's); then, for seeds 1..N, the robot starts at
a random free pose (unknown to the localizer) and, in a second run of each seed, is also
kidnapped halfway. Reported: the share of runs localized (a trusted pose within 0.3 m / 10
deg of the truth) within 3 s of data, the ATE (RMSE vs the truth) once localized, the share
of kidnappings detected and recovered within 5 s, wrong confirmations, and per-scan latency.

``suite``: the same on the benchmark suite's generated scenes (``generate_scenario(kind, 0,
sensor=...)``), one scene per kind and sensor.

``csail``: the map comes from SLAM on the whole MIT CSAIL log; the same log is localized
without an initial pose; reported: scans until the first trusted pose, the median / p95
distance to the SLAM trajectory, the real-time factor of the updates and their latency, and
the time of one global search over the whole map.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np
import tqdm  # noqa: F401  (imported by run_localizer; kept out of the timings)

from lidar2d import Localizer, OccupancyGrid, Scenario, Simulation, Slam
from lidar2d.io import read_carmen
from lidar2d.localization.run import LocalizationRun, run_localizer
from lidar2d.mission.run import MISSION_SLAM
from lidar2d.slam.commands import run_log

CORRECT = (0.3, math.radians(10.0))


def _errors(run: LocalizationRun, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = run.poses()
    d = np.hypot(p[:, 0] - truth[:, 0], p[:, 1] - truth[:, 1])
    a = np.abs((p[:, 2] - truth[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    return d, a


def _correct(d: float, a: float) -> bool:
    return bool(d <= CORRECT[0] and a <= CORRECT[1])


def _map(sc: Scenario, source: str) -> OccupancyGrid:
    """The map of simulation seed 0: SLAM's (its own error included), or the scans inserted
    at the true poses (``truth``: the localizer alone, without SLAM's error)."""
    log = Simulation(sc, seed=0).run(progress=False)
    if source == "truth":
        grid = OccupancyGrid(MISSION_SLAM.map_resolution, MISSION_SLAM.max_lidar_range)
        for k in range(0, len(log), 5):
            grid.insert_scan(log.scans[k], log.true_poses[k])
        return grid
    slam = Slam(MISSION_SLAM, initial_pose=log.true_poses[0])
    for k in range(len(log)):
        slam.add_scan(log.scans[k], log.odometry_poses[k])
    return slam.occupancy_grid()


def scene(sc: Scenario, seeds: int, frames: int, source: str = "slam", settings: dict | None = None) -> None:
    """Map of simulation seed 0 (see :func:`_map`), then random-start and kidnapped runs of
    seeds 1..``seeds`` in the same scene."""
    grid = _map(sc, source)
    dt = sc.dt
    rows = []
    for seed in range(1, seeds + 1):
        for kidnap in (None, frames // 2):
            sim = Simulation(sc, seed=seed, random_start=True, kidnap_frame=kidnap)
            run_log_ = sim.run(frames=frames, progress=False)
            loc = Localizer(grid, **(settings or {}))
            run = run_localizer(loc, run_log_.scans, run_log_.odometry_poses)
            d, a = _errors(run, run_log_.true_poses)
            st = run.statuses
            tracking = run.tracking()
            first = next((i for i in range(len(st)) if tracking[i]), None)
            end = kidnap if kidnap is not None else len(st)
            row = {
                "seed": seed,
                "kidnap": kidnap,
                "first": first,
                "first_ok": first is not None and _correct(d[first], a[first]),
                "wrong_tracking": int(np.sum(tracking & ((d > CORRECT[0]) | (a > CORRECT[1])))),
                # Still choosing between places that look alike 3 s in (searching, two or more).
                "undecided_at_3s": bool(len(st) > round(3.0 / dt) and len(run.results[round(3.0 / dt)].hypotheses) >= 2),
                # Tracking after tracking: the scans that confirm a search ran the search.
                "lat": run.latencies[tracking & np.concatenate([[False], tracking[:-1]])],
                "cpu": run.cpu_times,
            }
            if first is not None:
                sel = np.zeros(len(st), bool)
                sel[first:end] = True
                sel &= tracking
                row["ate"] = float(np.sqrt(np.mean(d[sel] ** 2))) if sel.any() else math.nan
            if kidnap is not None:
                det = next((i for i in range(kidnap, len(st)) if st[i] != "tracking"), None)
                rec = None
                if det is not None:
                    rec = next((i for i in range(det, len(st)) if st[i] == "tracking"), None)
                row["detected"] = det
                row["recovered"] = rec
                row["recovered_ok"] = rec is not None and _correct(d[rec], a[rec])
            rows.append(row)
    glob = [r for r in rows if r["kidnap"] is None]
    kid = [r for r in rows if r["kidnap"] is not None]
    within = [r for r in rows if r["first_ok"] and r["first"] * dt <= 3.0]
    ates = np.array([r["ate"] for r in rows if r.get("ate") is not None and not math.isnan(r["ate"])])
    rec = [r for r in kid if r["recovered_ok"] and (r["recovered"] - r["kidnap"]) * dt <= 5.0]
    lat = np.concatenate([r["lat"] for r in rows])
    print(f"{sc.name} ({sc.lidar.beams} beams), map from {source} seed 0, {len(glob)} + {len(kid)} runs of {frames} frames (dt {dt} s)")
    print(f"  global localization correct within 3 s: {len(within)}/{len(rows)}")
    firsts = np.array([r["first"] * dt for r in rows if r["first"] is not None])
    print(f"  time to first trusted pose: median {np.median(firsts):.2f} s, max {firsts.max():.2f} s")
    print(f"  ATE once localized (RMSE per run): median {1e2 * np.median(ates):.2f} cm, max {1e2 * ates.max():.2f} cm")
    print(f"  kidnappings detected and recovered within 5 s: {len(rec)}/{len(kid)}")
    det = np.array([(r["detected"] - r["kidnap"]) * dt for r in kid if r["detected"] is not None])
    if det.size:
        print(f"  detection delay: median {np.median(det):.2f} s, max {det.max():.2f} s")
    recd = np.array([(r["recovered"] - r["kidnap"]) * dt for r in kid if r["recovered"] is not None])
    if recd.size:
        print(f"  recovery delay: median {np.median(recd):.2f} s, max {recd.max():.2f} s")
    print(f"  scans tracked at a wrong pose: {sum(r['wrong_tracking'] for r in rows)}")
    print(f"  runs still choosing between look-alike places at 3 s: {sum(r['undecided_at_3s'] for r in glob)}/{len(glob)}")
    print(f"  latency while tracking: median {1e3 * np.median(lat):.2f} ms, p99 {1e3 * np.percentile(lat, 99):.2f} ms")
    for r in rows:
        if not (r["first_ok"] and r["first"] * dt <= 3.0) or (r["kidnap"] is not None and r not in rec):
            print("  failed:", {k: v for k, v in r.items() if k not in ("lat", "cpu")})


def csail() -> None:
    root = Path(os.environ.get("LIDAR2D_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    log = read_carmen(root / "mit-csail" / "mit-csail.clf")
    slam = Slam()
    run_log(log, slam, progress=False)
    grid, ref = slam.occupancy_grid(), slam.trajectory()
    scans = [log[i] for i in range(len(log))]
    t0 = time.perf_counter()
    loc = Localizer(grid)
    build = time.perf_counter() - t0
    searches = []
    for k in range(0, len(log), len(log) // 10):
        t0 = time.perf_counter()
        found = loc.global_search(scans[k])
        searches.append((time.perf_counter() - t0, found is not None and math.dist(found[0][:2], ref[k, :2]) < 0.3))
    run = run_localizer(loc, scans, log.odometry)
    d, _ = _errors(run, ref)
    tr = run.tracking()
    steady = tr & np.concatenate([[False], tr[:-1]])
    first = int(np.argmax(tr))
    after = np.zeros(len(tr), bool)
    after[first:] = True
    print(f"MIT CSAIL: {len(log)} scans, {log.duration:.0f} s; map {grid.logodds.shape} cells; localizer built in {build:.2f} s")
    st = [searches[i][0] for i in range(len(searches))]
    print(f"  global search over the whole map: median {np.median(st):.3f} s, max {max(st):.3f} s, "
          f"{sum(ok for _, ok in searches)}/{len(searches)} within 0.3 m of SLAM")
    print(f"  first trusted pose at scan {first} ({log.times[first] - log.times[0]:.2f} s of data)")
    print(f"  statuses after it: {int((tr & after).sum())} tracking, {int((~tr & after).sum())} other")
    dd = d[after & tr]
    print(f"  distance to the SLAM trajectory: median {1e2 * np.median(dd):.2f} cm, p95 {1e2 * np.percentile(dd, 95):.2f} cm, max {1e2 * dd.max():.2f} cm")
    lat = run.latencies[steady]
    print(f"  updates: {run.latencies.sum():.2f} s wall ({log.duration / run.latencies.sum():.0f}x real time), "
          f"{run.cpu_times.sum():.2f} s CPU ({log.duration / run.cpu_times.sum():.0f}x)")
    cpu = run.cpu_times[steady]
    print(f"  tracking only: {log.duration * steady.mean() / lat.sum():.0f}x real time (wall), "
          f"{log.duration * steady.mean() / cpu.sum():.0f}x (CPU), "
          f"latency median {1e3 * np.median(lat):.2f} ms, p99 {1e3 * np.percentile(lat, 99):.2f} ms, max {1e3 * lat.max():.2f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", choices=["paper", "suite", "csail"])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--kinds", nargs="+", default=["room", "office", "hall", "warehouse", "clutter"])
    ap.add_argument("--sensors", nargs="+", default=["paper"])
    ap.add_argument("--map", choices=["slam", "truth"], default="slam", help="map of seed 0: SLAM's, or scans at the true poses")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="Localizer settings (LocalizerConfig fields)")
    args = ap.parse_args()
    settings = {k: float(v) if "." in v or "e" in v else int(v) for k, v in (s.split("=", 1) for s in args.set)}
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; settings {settings or 'default'}")
    if args.scene == "paper":
        scene(Scenario.paper(), args.seeds, args.frames, args.map, settings)
    elif args.scene == "suite":
        from lidar2d.sim import generate_scenario

        for kind in args.kinds:
            for sensor in args.sensors:
                scene(generate_scenario(kind, 0, sensor=sensor), args.seeds, args.frames, args.map, settings)
    else:
        csail()


if __name__ == "__main__":
    main()
