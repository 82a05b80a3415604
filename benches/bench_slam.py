"""SLAM on the real logs and the paper mission: accuracy (CSAIL relations, mission ATE) and speed.

    LIDAR2D_DATA=../shared/data python benches/bench_slam.py [--repeat 3]
    LIDAR2D_DATA=../shared/data python benches/bench_slam.py --perturbations 5 [--no-deskew]
    LIDAR2D_DATA=../shared/data python benches/bench_slam.py --corrected

Prints, for MIT CSAIL, the Kuemmerle et al. 2009 relations error of lidar2d (with and without
loop closure) and of the raw odometry beside the published Graph Mapping and Cartographer
figures, and for every log the median wall and CPU time of ``--repeat`` runs and the
real-time factor. The runs of one log must give the same trajectory (checked). tqdm, which
``run_log`` imports on its first call, is imported first so that no run pays for an import.

``--perturbations N`` scores CSAIL instead on N copies of the log whose finite ranges got
N(0, 1e-6 m) noise (seeds 0..N-1): nothing physical changes, yet closures and scores move,
so a setting is better only if it wins across such a spread.

``--corrected`` runs the GMapping-corrected logs (Intel, Freiburg 079, ACES), whose raw
odometry is gone: their corrected poses serve as the reference, and SLAM gets odometry made
from them with a 3 % scale and 5 % turn bias plus 2 % noise per step (seed 0), and reports
its ATE against the reference beside that odometry's.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from pathlib import Path

import numpy as np
import tqdm  # noqa: F401  (imported by run_log; see the module docstring)

from lidar2d import Slam
from lidar2d.eval import relations_error
from lidar2d.eval.trajectory import ate
from lidar2d.io import LaserLog, read_breezyslam, read_carmen, read_dpslam
from lidar2d.se2 import compose
from lidar2d.slam.commands import run_log

PUBLISHED = {
    "Graph Mapping (Kuemmerle 2009)": (0.004, 0.009, 0.05, 0.08),
    "Cartographer (Hess 2016)": (0.0319, 0.0363, 0.369, 0.365),
}


def _data() -> Path:
    env = os.environ.get("LIDAR2D_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def repeated(run, repeat: int):
    """``run()`` -> a fed ``Slam``, ``repeat`` times: the last one, median wall and CPU (s)."""
    walls, cpus, first = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        slam = run()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        traj = slam.trajectory()
        if first is None:
            first = traj
        elif not np.array_equal(first, traj):
            raise RuntimeError("two runs of the same log gave different trajectories")
    return slam, float(np.median(walls)), float(np.median(cpus))


def timed(log, repeat: int, **kw):
    def run():
        slam = Slam(max_lidar_range=min(18.0, log.max_range), **kw)
        run_log(log, slam, progress=False)
        return slam

    return repeated(run, repeat)


def perturbed(log: LaserLog, seed: int) -> LaserLog:
    """``log`` with N(0, 1e-6 m) added to its finite ranges."""
    r = np.array(log.ranges)
    finite = np.isfinite(r)
    r[finite] += np.random.default_rng(seed).normal(0.0, 1e-6, int(finite.sum()))
    return LaserLog(log.name, log.times, r, log.angles, log.max_range, log.odometry,
                    min_range=log.min_range, mount=log.mount, beam_times=log.beam_times)


def spread(log: LaserLog, rel: Path, count: int, deskew: bool) -> None:
    trans, rot = [], []
    for seed in range(count):
        slam = Slam(deskew=deskew)
        run_log(perturbed(log, seed), slam, progress=False)
        r = relations_error(log.times, slam.trajectory(), rel)
        trans.append(r.translation.mean)
        rot.append(r.rotation.mean)
        print(f"seed {seed}: {r.translation.mean:.4f} +- {r.translation.std:.4f} m  "
              f"{r.rotation.mean:.3f} +- {r.rotation.std:.3f} deg  ({len(slam.loop_closures())} closures)")
    print(f"deskew={deskew}: translation {min(trans):.4f}-{max(trans):.4f} (median {np.median(trans):.4f}) m, "
          f"rotation {min(rot):.3f}-{max(rot):.3f} (median {np.median(rot):.3f}) deg")


def biased_odometry(truth: np.ndarray, seed: int = 0) -> np.ndarray:
    """Odometry from reference poses: increments scaled by 1.03 (translation) and 1.05 (turn)
    plus N(0, 2 % of the step) noise, composed from the first pose."""
    rng = np.random.default_rng(seed)
    odo = [truth[0]]
    for a, b in itertools.pairwise(truth):
        c, s = np.cos(a[2]), np.sin(a[2])
        d = b[:2] - a[:2]
        inc = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], np.angle(np.exp(1j * (b[2] - a[2])))])
        dist = float(np.hypot(inc[0], inc[1]))
        sigma = [0.02 * dist + 1e-3, 0.02 * dist + 1e-3, 0.02 * abs(inc[2]) + 0.002]
        odo.append(compose(odo[-1], inc * [1.03, 1.0, 1.05] + rng.normal(0.0, sigma)))
    return np.array(odo)


def corrected_logs(root: Path) -> None:
    print(f"{'corrected log':34s} {'scans':>6s} {'SLAM ATE (m)':>13s} {'odometry ATE (m)':>17s} {'closures':>9s} {'wall (s)':>9s}")
    for rel in ("intel/intel-corrected.log.gz", "fr079/freiburg-079-corrected.log.gz", "aces/aces-corrected.log.gz"):
        log = read_carmen(root / rel)
        truth = np.array(log.odometry)
        odo = biased_odometry(truth)
        fed = LaserLog(log.name, log.times, log.ranges, log.angles, log.max_range, odo,
                       min_range=log.min_range, mount=log.mount, beam_times=log.beam_times)
        slam = Slam(max_lidar_range=min(18.0, log.max_range), initial_pose=truth[0])
        w0 = time.perf_counter()
        run_log(fed, slam, progress=False)
        wall = time.perf_counter() - w0
        print(f"{log.name:34s} {len(log):6d} {ate(slam.trajectory(), truth).rmse:13.3f} "
              f"{ate(odo, truth).rmse:17.3f} {len(slam.loop_closures()):9d} {wall:9.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per log; times are medians")
    ap.add_argument("--perturbations", type=int, default=0, help="score CSAIL on this many perturbed copies")
    ap.add_argument("--no-deskew", action="store_true", help="with --perturbations: Slam(deskew=False)")
    ap.add_argument("--corrected", action="store_true", help="the GMapping-corrected logs with biased odometry")
    args = ap.parse_args()
    repeat = max(1, args.repeat)
    root = _data()
    if args.corrected:
        corrected_logs(root)
        return
    csail = read_carmen(root / "mit-csail" / "mit-csail.clf")
    rel = root / "mit-csail" / "mit-csail.relations"
    if args.perturbations > 0:
        spread(csail, rel, args.perturbations, not args.no_deskew)
        return
    rows = []
    print(f"{'MIT CSAIL relations':34s} {'trans (m)':>18s} {'rot (deg)':>16s}")
    for name, (tm, ts, rm, rs) in PUBLISHED.items():
        print(f"{name:34s} {tm:8.4f} +- {ts:6.4f} {rm:7.3f} +- {rs:5.3f}")
    odo = relations_error(csail.times, csail.odometry, rel)
    print(f"{'raw odometry':34s} {odo.translation.mean:8.4f} +- {odo.translation.std:6.4f} "
          f"{odo.rotation.mean:7.3f} +- {odo.rotation.std:5.3f}")
    for label, kw in (("lidar2d Slam() (defaults)", {}), ("lidar2d, no loop closure", {"loop_closure_max_attempts": 0})):
        slam, wall, cpu = timed(csail, repeat, **kw)
        r = relations_error(csail.times, slam.trajectory(), rel)
        print(f"{label:34s} {r.translation.mean:8.4f} +- {r.translation.std:6.4f} "
              f"{r.rotation.mean:7.3f} +- {r.rotation.std:5.3f}   ({len(slam.loop_closures())} closures)")
        rows.append((f"mit-csail, {label}", len(csail), csail.duration, wall, cpu))
    # DP-SLAM logs have no clock (their times count scans): no real-time factor.
    for log in (read_breezyslam(root / "breezyslam-mines" / "exp1.dat"), read_dpslam(root / "dpslam-loop5" / "loop5.log")):
        slam, wall, cpu = timed(log, repeat)
        dur = log.duration if log.has_clock else 0.0
        rows.append((f"{log.name} ({len(slam.loop_closures())} closures)", len(log), dur, wall, cpu))
    from lidar2d.eval.trajectory import ate
    from lidar2d.sim.scenario import Scenario
    from lidar2d.sim.simulation import Simulation

    sim = Simulation(Scenario.paper(), seed=0).run(progress=False)

    def mission():
        slam = Slam()
        for scan, odom in zip(sim.scans, sim.odometry_poses):
            slam.add_scan(scan, odom)
        return slam

    slam, wall, cpu = repeated(mission, repeat)
    ours, wheels = ate(slam.trajectory(), sim.true_poses), ate(sim.odometry_poses, sim.true_poses)
    print(f"\npaper mission (seed 0): ATE RMSE {ours.rmse:.4f} m (max {ours.max:.4f}, rotation "
          f"{ours.rotation_rmse:.3f} deg); wheel odometry {wheels.rmse:.4f} m ({wheels.rotation_rmse:.3f} deg)")
    rows.append(("paper mission (simulated)", len(sim), float(sim.times[-1] - sim.times[0]), wall, cpu))
    print(f"\nmedians of {repeat} runs; load average {os.getloadavg()[0]:.2f} (1 min) at the end")
    print(f"{'log':44s} {'scans':>6s} {'data (s)':>9s} {'wall (s)':>9s} {'cpu (s)':>8s} {'x real time':>12s}")
    for name, n, dur, wall, cpu in rows:
        rate = f"{dur / wall:10.0f}x" if dur > 0 else "    (no clock)"
        print(f"{name:44s} {n:6d} {dur:9.1f} {wall:9.2f} {cpu:8.2f} {rate}")
    print(f"\nper scan: {1e3 * np.mean([r[3] / r[1] for r in rows]):.2f} ms wall (mean over logs)")


if __name__ == "__main__":
    main()
