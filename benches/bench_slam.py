"""SLAM on the real logs and the paper mission: speed (pytest-benchmark) and accuracy tables.

    LIDAR2D_DATA=../shared/data pytest benches/bench_slam.py --benchmark-only
    LIDAR2D_DATA=../shared/data pytest benches/bench_slam.py -m accuracy
    LIDAR2D_PERTURBATIONS=20 LIDAR2D_DATA=../shared/data pytest benches/bench_slam.py -m accuracy -k perturb

Timings: every log once per round (a run takes seconds), the real-time factor (the log's
duration over the median wall time) in ``extra_info``; the runs of one log must give the same
trajectory (checked). Accuracy tables:

- MIT CSAIL: the Kuemmerle et al. 2009 relations error of lidar2d (with and without loop
  closure) and of the raw odometry beside the published Graph Mapping and Cartographer figures.
- Perturbations: CSAIL on ``LIDAR2D_PERTURBATIONS`` (default 5) copies of the log whose finite
  ranges got N(0, 1e-6 m) noise (seeds 0..N-1), with and without deskewing: nothing physical
  changes, yet closures and scores move, so a setting is better only if it wins across such a
  spread.
- Corrected logs (Intel, Freiburg 079, ACES), whose raw odometry is gone: their
  GMapping-corrected poses are the reference, SLAM gets odometry made from them with a 3 %
  scale and 5 % turn bias plus 2 % noise per step (seed 0); its ATE beside that odometry's.
- The paper mission (seed 0): ATE of SLAM and of the wheel odometry.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
import pytest
import tqdm  # noqa: F401  (imported by run_log on its first call: no run pays for it)

from lidar2d import Slam
from lidar2d.eval import relations_error
from lidar2d.eval.trajectory import ate
from lidar2d.io import LaserLog, read_breezyslam, read_carmen, read_dpslam
from lidar2d.se2 import between, compose
from lidar2d.slam.commands import run_log

PUBLISHED = {
    "Graph Mapping (Kuemmerle 2009)": (0.004, 0.009, 0.05, 0.08),
    "Cartographer (Hess 2016)": (0.0319, 0.0363, 0.369, 0.365),
}

#: ``name -> (reader, path under the data folder)``.
LOGS = {
    "mit-csail": (read_carmen, "mit-csail/mit-csail.clf"),
    "exp1": (read_breezyslam, "breezyslam-mines/exp1.dat"),
    "loop5": (read_dpslam, "dpslam-loop5/loop5.log"),
}

_LOADED: dict[str, LaserLog] = {}


def _log(data: Path, name: str) -> LaserLog:
    if name not in _LOADED:
        reader, rel = LOGS[name]
        _LOADED[name] = reader(data / rel)
    return _LOADED[name]


def _slam(log: LaserLog, **options: object) -> Slam:
    slam = Slam(max_lidar_range=min(18.0, log.max_range), **options)
    run_log(log, slam, progress=False)
    return slam


def _once_per_round(benchmark, run):
    """``benchmark`` a run of seconds: 3 rounds of one call; the runs must agree."""
    results = []

    def call():
        results.append(run())
        return results[-1]

    out = benchmark.pedantic(call, rounds=3, iterations=1, warmup_rounds=0)
    for r in results[1:]:
        if not np.array_equal(r.trajectory(), results[0].trajectory()):
            raise AssertionError("two runs of the same log gave different trajectories")
    return out


@pytest.mark.benchmark(group="slam: real logs, whole log per round")
@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("mit-csail", {}),
        ("mit-csail", {"loop_closure_max_attempts": 0}),
        ("mit-csail", {"drop_moving_points": False}),
        ("mit-csail", {"loop_closure_view_margin": None}),
        ("exp1", {}),
        ("loop5", {}),
    ],
    ids=["mit-csail", "mit-csail-no-loop-closure", "mit-csail-keep-moving-points", "mit-csail-no-view-check", "exp1", "loop5"],
)
def test_slam_log(benchmark, data: Path, name: str, options: dict) -> None:
    log = _log(data, name)
    slam = _once_per_round(benchmark, lambda: _slam(log, **options))
    median = benchmark.stats.stats.median
    benchmark.extra_info.update(scans=len(log), loop_closures=len(slam.loop_closures()))
    if log.has_clock:
        benchmark.extra_info["real_time_factor"] = log.duration / median


@pytest.mark.benchmark(group="slam: real logs, whole log per round")
def test_slam_paper_mission(benchmark, paper_log) -> None:
    def run() -> Slam:
        slam = Slam()
        for scan, odom in zip(paper_log.scans, paper_log.odometry_poses):
            slam.add_scan(scan, odom)
        return slam

    _once_per_round(benchmark, run)
    duration = float(paper_log.times[-1] - paper_log.times[0])
    benchmark.extra_info.update(scans=len(paper_log), real_time_factor=duration / benchmark.stats.stats.median)


@pytest.mark.accuracy
def test_csail_relations(data: Path, table) -> None:
    csail = _log(data, "mit-csail")
    rel = data / "mit-csail" / "mit-csail.relations"
    table.row(f"{'MIT CSAIL relations':34s} {'trans (m)':>18s} {'rot (deg)':>16s}")
    for name, (tm, ts, rm, rs) in PUBLISHED.items():
        table.row(f"{name:34s} {tm:8.4f} +- {ts:6.4f} {rm:7.3f} +- {rs:5.3f}")
    odo = relations_error(csail.times, csail.odometry, rel)
    table.row(f"{'raw odometry':34s} {odo.translation.mean:8.4f} +- {odo.translation.std:6.4f} "
              f"{odo.rotation.mean:7.3f} +- {odo.rotation.std:5.3f}")
    for label, options in (("lidar2d Slam() (defaults)", {}), ("lidar2d, no loop closure", {"loop_closure_max_attempts": 0})):
        slam = _slam(csail, **options)
        r = relations_error(csail.times, slam.trajectory(), rel)
        table.row(f"{label:34s} {r.translation.mean:8.4f} +- {r.translation.std:6.4f} "
                  f"{r.rotation.mean:7.3f} +- {r.rotation.std:5.3f}   ({len(slam.loop_closures())} closures)")


def perturbed(log: LaserLog, seed: int) -> LaserLog:
    """``log`` with N(0, 1e-6 m) added to its finite ranges."""
    r = np.array(log.ranges)
    finite = np.isfinite(r)
    r[finite] += np.random.default_rng(seed).normal(0.0, 1e-6, int(finite.sum()))
    return LaserLog(log.name, log.times, r, log.angles, log.max_range, log.odometry,
                    min_range=log.min_range, mount=log.mount, beam_times=log.beam_times)


@pytest.mark.accuracy
@pytest.mark.parametrize("deskew", [True, False], ids=["deskew", "no-deskew"])
def test_csail_perturbation_spread(data: Path, table, deskew: bool) -> None:
    csail = _log(data, "mit-csail")
    rel = data / "mit-csail" / "mit-csail.relations"
    trans, rot = [], []
    for seed in range(int(os.environ.get("LIDAR2D_PERTURBATIONS", "5"))):
        slam = _slam(perturbed(csail, seed), deskew=deskew)
        r = relations_error(csail.times, slam.trajectory(), rel)
        trans.append(r.translation.mean)
        rot.append(r.rotation.mean)
        table.row(f"seed {seed}: {r.translation.mean:.4f} +- {r.translation.std:.4f} m  "
                  f"{r.rotation.mean:.3f} +- {r.rotation.std:.3f} deg  ({len(slam.loop_closures())} closures)")
    table.row(f"deskew={deskew}: translation {min(trans):.4f}-{max(trans):.4f} (median {np.median(trans):.4f}) m, "
              f"rotation {min(rot):.3f}-{max(rot):.3f} (median {np.median(rot):.3f}) deg")


def biased_odometry(truth: np.ndarray, seed: int = 0) -> np.ndarray:
    """Odometry from reference poses: increments scaled by 1.03 (translation) and 1.05 (turn)
    plus N(0, 2 % of the step) noise, composed from the first pose."""
    rng = np.random.default_rng(seed)
    odo = [truth[0]]
    for a, b in itertools.pairwise(truth):
        inc = between(a, b)
        dist = float(np.hypot(inc[0], inc[1]))
        sigma = [0.02 * dist + 1e-3, 0.02 * dist + 1e-3, 0.02 * abs(inc[2]) + 0.002]
        odo.append(compose(odo[-1], inc * [1.03, 1.0, 1.05] + rng.normal(0.0, sigma)))
    return np.array(odo)


@pytest.mark.accuracy
def test_corrected_logs(data: Path, table) -> None:
    table.row(f"{'corrected log':34s} {'scans':>6s} {'SLAM ATE (m)':>13s} {'odometry ATE (m)':>17s} {'closures':>9s}")
    for rel in ("intel/intel-corrected.log.gz", "fr079/freiburg-079-corrected.log.gz", "aces/aces-corrected.log.gz"):
        log = read_carmen(data / rel)
        truth = np.array(log.odometry)
        odo = biased_odometry(truth)
        fed = LaserLog(log.name, log.times, log.ranges, log.angles, log.max_range, odo,
                       min_range=log.min_range, mount=log.mount, beam_times=log.beam_times)
        slam = Slam(max_lidar_range=min(18.0, log.max_range), initial_pose=truth[0])
        run_log(fed, slam, progress=False)
        table.row(f"{log.name:34s} {len(log):6d} {ate(slam.trajectory(), truth).rmse:13.3f} "
                  f"{ate(odo, truth).rmse:17.3f} {len(slam.loop_closures()):9d}")


@pytest.mark.accuracy
def test_paper_mission_ate(paper_log, table) -> None:
    slam = Slam()
    for scan, odom in zip(paper_log.scans, paper_log.odometry_poses):
        slam.add_scan(scan, odom)
    ours, wheels = ate(slam.trajectory(), paper_log.true_poses), ate(paper_log.odometry_poses, paper_log.true_poses)
    table.row(f"paper mission (seed 0): ATE RMSE {ours.rmse:.4f} m (max {ours.max:.4f}, rotation "
              f"{ours.rotation_rmse:.3f} deg); wheel odometry {wheels.rmse:.4f} m ({wheels.rotation_rmse:.3f} deg)")
