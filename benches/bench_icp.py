"""ICP of two 720-beam scans: lidar2d vs small_gicp and open3d, same run.

    pip install -e ".[bench]"    # open3d needs Debian's libusb-1.0-0 (apt-get install libusb-1.0-0)
    python benches/bench_icp.py

Scans are cast in a closed room with clutter (exact ray-segment ranges + 1 cm noise) from two
poses 0.15 m / 3 deg apart; every method starts from the identity and is scored by its error
against the true transform. Prints the median time of 200 runs per method and the ratios,
then the median errors over 60 noise draws of the same pair (one pair's error is partly
luck: ICP has several fixed points a fraction of a millimetre apart).

Everything runs on one core: the process is pinned to one CPU before any import (open3d
keeps a second worker thread busy even with OMP_NUM_THREADS=1, which halves its wall time on
an idle second core), small_gicp gets ``num_threads=1``. open3d's point-to-plane gets lidar2d's 2D normals (its own
``estimate_normals`` gives the z axis on a flat cloud), computed outside its timing; its
call includes the KD-tree of the target, as lidar2d's "incl. target build" rows do.
"""

from __future__ import annotations

import math
import os
import statistics
import time

# One core for every method (threads inherit the affinity) and one OpenMP/BLAS thread;
# must precede the imports.
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import lidar2d  # noqa: E402
from lidar2d.slam import IcpTarget  # noqa: E402

ANGLES = np.linspace(-math.pi, math.pi, 720, endpoint=False)



_SAID: set[str] = set()


def _say_once(message: str) -> None:
    """Print a message the first time only (the methods are listed once per noise draw)."""
    if message not in _SAID:
        _SAID.add(message)
        print(message)

def _segments() -> np.ndarray:
    def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
        return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]

    segs = rect(-6, -4, 6, 4) + rect(-2, -1, 2, 1) + rect(3.5, 2.0, 4.0, 2.5) + rect(-4.5, -3, -4.0, -2.5)
    segs += [(-6, 0.5, -4.5, 0.5), (4.0, -4, 4.0, -2.5), (-1, 2.5, 1.5, 3.2)]
    return np.array(segs, dtype=float)


def cast(pose: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Robot-frame end points of a 720-beam scan taken at ``pose``."""
    segs = _segments()
    th = pose[2] + ANGLES
    d = np.c_[np.cos(th), np.sin(th)]
    a, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    w = a - pose[:2]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    r = t.min(axis=1) + rng.normal(0, 0.01, ANGLES.shape)
    return np.c_[r * np.cos(ANGLES), r * np.sin(ANGLES)]


def median_time(fn, n: int = 200) -> float:
    fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def pair(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, source, truth)``: the two scans and the source pose in the target frame."""
    rng = np.random.default_rng(seed)
    p0 = np.array([0.5, 0.3, 0.2])
    p1 = np.array([0.62, 0.38, 0.2 + math.radians(3.0)])
    target, source = cast(p0, rng), cast(p1, rng)
    c, s = math.cos(p0[2]), math.sin(p0[2])
    d = p1[:2] - p0[:2]
    return target, source, np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], p1[2] - p0[2]])


def pose_of(T: np.ndarray) -> np.ndarray:
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def methods(target: np.ndarray, source: np.ndarray) -> list[tuple[str, object]]:
    """``(name, fn)`` per method; ``fn()`` aligns and returns the pose ``(x, y, theta)``."""
    tgt = IcpTarget(target)
    out: list[tuple[str, object]] = [
        ("lidar2d point-to-line (incl. target build)", lambda: lidar2d.icp(source, target).pose),
        ("lidar2d point-to-line (prepared target)", lambda: tgt.align(source).pose),
        # The full-resolution path from the start (no coarse start), as before it existed.
        ("lidar2d point-to-line (prepared, coarse_stride=1)", lambda: tgt.align(source, coarse_stride=1).pose),
        # small_gicp stops at 1 mm / 0.1 deg steps; the same rule for lidar2d (1e-3 m and rad).
        ("lidar2d point-to-line (prepared, tol 1e-3)", lambda: tgt.align(source, tolerance=1e-3).pose),
        ("lidar2d point-to-line (incl. build, tol 1e-3)", lambda: lidar2d.icp(source, target, tolerance=1e-3).pose),
        (
            "lidar2d point-to-point",
            lambda: lidar2d.icp(source, target, method="point_to_point", kernel=None, max_iterations=50).pose,
        ),
    ]
    src3, tgt3 = np.c_[source, np.zeros(len(source))], np.c_[target, np.zeros(len(target))]
    try:
        import small_gicp

        for kind in ("ICP", "PLANE_ICP", "GICP"):

            def run(kind: str = kind) -> np.ndarray:
                r = small_gicp.align(
                    tgt3, src3, registration_type=kind, downsampling_resolution=0.01,
                    max_correspondence_distance=0.5, num_threads=1, max_iterations=50,
                )
                return pose_of(r.T_target_source)

            out.append((f"small_gicp {kind} (1 thread)", run))
    except ImportError as exc:
        _say_once(f"small_gicp unavailable: {exc}")
    try:
        import open3d as o3d

        reg = o3d.pipelines.registration
        ps, pt = o3d.geometry.PointCloud(), o3d.geometry.PointCloud()
        ps.points, pt.points = o3d.utility.Vector3dVector(src3), o3d.utility.Vector3dVector(tgt3)
        pt.normals = o3d.utility.Vector3dVector(np.c_[tgt.normals, np.zeros(len(target))])
        crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=50)
        for name, est in (
            ("point-to-point", reg.TransformationEstimationPointToPoint()),
            ("point-to-plane", reg.TransformationEstimationPointToPlane()),
        ):

            def run_o3d(est: object = est) -> np.ndarray:
                return pose_of(np.asarray(reg.registration_icp(ps, pt, 0.5, np.eye(4), est, crit).transformation))

            out.append((f"open3d {name} (1 thread)", run_o3d))
    except Exception as exc:  # open3d's import can fail on missing system libraries
        _say_once(f"open3d unavailable: {type(exc).__name__}: {exc}")
    return out


def main() -> None:
    target, source, truth = pair(0)

    def err(pose: np.ndarray) -> tuple[float, float]:
        return float(np.hypot(*(pose[:2] - truth[:2]))), math.degrees(abs(pose[2] - truth[2]))

    rows = [(name, median_time(fn), *err(fn())) for name, fn in methods(target, source)]
    base = rows[0][1]
    print(f"{'method':50s} {'median':>10s} {'vs lidar2d':>10s} {'err (m)':>10s} {'err (deg)':>10s}")
    for name, t, et, er in rows:
        print(f"{name:50s} {t * 1e6:8.1f}us {t / base:9.2f}x {et:10.5f} {er:10.4f}")
    # Accuracy over noise draws: the same poses, new noise on both scans.
    errors: dict[str, list[tuple[float, float]]] = {}
    for seed in range(1, 61):
        target, source, truth = pair(seed)
        for name, fn in methods(target, source):
            pose = fn()
            errors.setdefault(name, []).append(
                (float(np.hypot(*(pose[:2] - truth[:2]))), math.degrees(abs(pose[2] - truth[2])))
            )
    print(f"\n{'60 noise draws':50s} {'median err (m)':>15s} {'mean err (m)':>13s} {'median (deg)':>13s} {'mean (deg)':>11s}")
    for name, e in errors.items():
        a = np.array(e)
        print(f"{name:50s} {np.median(a[:, 0]):15.5f} {a[:, 0].mean():13.5f} {np.median(a[:, 1]):13.4f} {a[:, 1].mean():11.4f}")


if __name__ == "__main__":
    main()
