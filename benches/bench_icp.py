"""ICP of two 720-beam scans: lidar2d against small_gicp and open3d, one group per run.

    pip install -e ".[bench]"    # open3d needs Debian's libusb-1.0-0 (apt-get install libusb-1.0-0)
    pytest benches/bench_icp.py --benchmark-only
    pytest benches/bench_icp.py -m accuracy       # median errors over 60 noise draws

Scans are cast in a closed room with clutter (lidar2d.World ranges + 1 cm noise) from two
poses 0.15 m / 3 deg apart; every method starts from the identity. The accuracy table scores
each method by its error against the true transform over 60 noise draws of the same pair (one
pair's error is partly luck: ICP has several fixed points a fraction of a millimetre apart).

Every method runs on one core: the process is pinned to one CPU when this module is imported
(open3d keeps a second worker thread busy even with OMP_NUM_THREADS=1, which halves its wall
time on an idle second core), small_gicp gets ``num_threads=1``. open3d's point-to-plane gets
lidar2d's 2D normals (its own ``estimate_normals`` gives the z axis on a flat cloud), computed
outside its timing; its call includes the KD-tree of the target, as lidar2d's "incl. target
build" rows do.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

# One core for every method (threads inherit the affinity) and one OpenMP/BLAS thread.
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _common import peer  # noqa: E402

import lidar2d  # noqa: E402
from lidar2d.se2 import between  # noqa: E402
from lidar2d.slam import IcpTarget  # noqa: E402

ANGLES = np.linspace(-math.pi, math.pi, 720, endpoint=False)


def _world() -> lidar2d.World:
    """A 12 x 8 m room with an inner block, two pillars and three short walls."""

    def rect(x0: float, y0: float, x1: float, y1: float) -> list[list[list[float]]]:
        return [[[x0, y0], [x1, y0]], [[x1, y0], [x1, y1]], [[x1, y1], [x0, y1]], [[x0, y1], [x0, y0]]]

    walls = rect(-6, -4, 6, 4) + rect(-2, -1, 2, 1) + rect(3.5, 2.0, 4.0, 2.5) + rect(-4.5, -3, -4.0, -2.5)
    walls += [[[-6, 0.5], [-4.5, 0.5]], [[4.0, -4], [4.0, -2.5]], [[-1, 2.5], [1.5, 3.2]]]
    return lidar2d.World(walls=walls)


WORLD = _world()


def cast(pose: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Robot-frame end points of a 720-beam scan taken at ``pose``, 1 cm range noise."""
    r, _ = WORLD.raycast(np.repeat(pose[None, :2], len(ANGLES), axis=0), pose[2] + ANGLES, 18.0)
    r = r + rng.normal(0, 0.01, ANGLES.shape)
    return np.c_[r * np.cos(ANGLES), r * np.sin(ANGLES)]


def pair(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, source, truth)``: the two scans and the source pose in the target frame."""
    rng = np.random.default_rng(seed)
    p0 = np.array([0.5, 0.3, 0.2])
    p1 = np.array([0.62, 0.38, 0.2 + math.radians(3.0)])
    return cast(p0, rng), cast(p1, rng), between(p0, p1)


def pose_of(T: np.ndarray) -> np.ndarray:
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def _small_gicp(kind: str) -> Callable[[np.ndarray, np.ndarray], Callable[[], np.ndarray]]:
    def make(target: np.ndarray, source: np.ndarray) -> Callable[[], np.ndarray]:
        small_gicp = peer("small_gicp")
        src3, tgt3 = np.c_[source, np.zeros(len(source))], np.c_[target, np.zeros(len(target))]

        def run() -> np.ndarray:
            r = small_gicp.align(
                tgt3, src3, registration_type=kind, downsampling_resolution=0.01,
                max_correspondence_distance=0.5, num_threads=1, max_iterations=50,
            )
            return pose_of(r.T_target_source)

        return run

    return make


def _open3d(plane: bool) -> Callable[[np.ndarray, np.ndarray], Callable[[], np.ndarray]]:
    def make(target: np.ndarray, source: np.ndarray) -> Callable[[], np.ndarray]:
        o3d = peer("open3d")
        reg = o3d.pipelines.registration
        src3, tgt3 = np.c_[source, np.zeros(len(source))], np.c_[target, np.zeros(len(target))]
        ps, pt = o3d.geometry.PointCloud(), o3d.geometry.PointCloud()
        ps.points, pt.points = o3d.utility.Vector3dVector(src3), o3d.utility.Vector3dVector(tgt3)
        pt.normals = o3d.utility.Vector3dVector(np.c_[IcpTarget(target).normals, np.zeros(len(target))])
        crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=50)
        est = reg.TransformationEstimationPointToPlane() if plane else reg.TransformationEstimationPointToPoint()

        def run() -> np.ndarray:
            return pose_of(np.asarray(reg.registration_icp(ps, pt, 0.5, np.eye(4), est, crit).transformation))

        return run

    return make


def _lidar2d(prepared: bool, **options: object) -> Callable[[np.ndarray, np.ndarray], Callable[[], np.ndarray]]:
    def make(target: np.ndarray, source: np.ndarray) -> Callable[[], np.ndarray]:
        if prepared:
            tgt = IcpTarget(target)
            return lambda: tgt.align(source, **options).pose
        return lambda: lidar2d.icp(source, target, **options).pose

    return make


#: ``name -> make(target, source)``, whose result aligns and returns the pose.
METHODS = {
    "lidar2d point-to-line (incl. target build)": _lidar2d(False),
    "lidar2d point-to-line (prepared target)": _lidar2d(True),
    # The full-resolution path from the start (no coarse start).
    "lidar2d point-to-line (prepared, coarse_stride=1)": _lidar2d(True, coarse_stride=1),
    # small_gicp stops at 1 mm / 0.1 deg steps; the same rule for lidar2d (1e-3 m and rad).
    "lidar2d point-to-line (prepared, tol 1e-3)": _lidar2d(True, tolerance=1e-3),
    "lidar2d point-to-line (incl. build, tol 1e-3)": _lidar2d(False, tolerance=1e-3),
    "lidar2d point-to-point": _lidar2d(False, method="point_to_point", kernel=None, max_iterations=50),
    "small_gicp ICP (1 thread)": _small_gicp("ICP"),
    "small_gicp PLANE_ICP (1 thread)": _small_gicp("PLANE_ICP"),
    "small_gicp GICP (1 thread)": _small_gicp("GICP"),
    "open3d point-to-point (1 thread)": _open3d(False),
    "open3d point-to-plane (1 thread)": _open3d(True),
}


def _errors(pose: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(pose[:2] - truth[:2]))), math.degrees(abs(pose[2] - truth[2]))


@pytest.mark.benchmark(group="icp: two 720-beam scans, 0.15 m / 3 deg apart")
@pytest.mark.parametrize("method", list(METHODS))
def test_icp(benchmark, method: str) -> None:
    target, source, truth = pair(0)
    run = METHODS[method](target, source)
    pose = benchmark(run)
    err_m, err_deg = _errors(pose, truth)
    benchmark.extra_info.update(error_m=err_m, error_deg=err_deg)
    # A timing of ours counts only if it aligned (a peer's error is reported, not judged:
    # small_gicp's PLANE_ICP finds no normals on a flat cloud and stays at the start).
    if method.startswith("lidar2d"):
        assert err_m < 0.01 and err_deg < 0.5, f"{method} did not converge: {err_m:.4f} m, {err_deg:.3f} deg"


@pytest.mark.accuracy
def test_icp_errors_over_noise_draws(table) -> None:
    table.row(f"{'60 noise draws':50s} {'median err (m)':>15s} {'mean err (m)':>13s} {'median (deg)':>13s} {'mean (deg)':>11s}")
    errors: dict[str, list[tuple[float, float]]] = {}
    skipped = []
    for seed in range(1, 61):
        target, source, truth = pair(seed)
        for name, make in METHODS.items():
            try:
                run = make(target, source)
            except pytest.skip.Exception as exc:
                skipped.append(f"{name}: {exc}")
                continue
            errors.setdefault(name, []).append(_errors(run(), truth))
    for name, e in errors.items():
        a = np.array(e)
        table.row(f"{name:50s} {np.median(a[:, 0]):15.5f} {a[:, 0].mean():13.5f} {np.median(a[:, 1]):13.4f} {a[:, 1].mean():11.4f}")
    for s in sorted(set(skipped)):
        table.row(f"skipped {s}")
