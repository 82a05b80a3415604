"""ICP of two 720-beam scans: lidar2d vs small_gicp (and open3d when it imports), same run.

    python benches/bench_icp.py

Scans are cast in a closed room with clutter (exact ray-segment ranges + 1 cm noise) from two
poses 0.15 m / 3 deg apart; every method starts from the identity and is scored by its error
against the true transform. Prints the median time of 200 runs per method and the ratios.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

import lidar2d
from lidar2d.slam import IcpTarget

ANGLES = np.linspace(-math.pi, math.pi, 720, endpoint=False)


def _segments() -> np.ndarray:
    rect = lambda x0, y0, x1, y1: [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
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


def main() -> None:
    rng = np.random.default_rng(0)
    p0 = np.array([0.5, 0.3, 0.2])
    p1 = np.array([0.62, 0.38, 0.2 + math.radians(3.0)])
    target, source = cast(p0, rng), cast(p1, rng)
    c, s = math.cos(p0[2]), math.sin(p0[2])
    d = p1[:2] - p0[:2]
    truth = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], p1[2] - p0[2]])
    rows = []

    def err(pose: np.ndarray) -> tuple[float, float]:
        return float(np.hypot(*(pose[:2] - truth[:2]))), math.degrees(abs(pose[2] - truth[2]))

    a = lidar2d.icp(source, target)
    rows.append(("lidar2d point-to-line (incl. target build)", median_time(lambda: lidar2d.icp(source, target)), *err(a.pose)))
    tgt = IcpTarget(target)
    rows.append(("lidar2d point-to-line (prepared target)", median_time(lambda: tgt.align(source)), *err(tgt.align(source).pose)))
    # small_gicp stops at 1 mm / 0.1 deg steps; the same rule for lidar2d (1e-3 m and rad).
    rows.append(
        (
            "lidar2d point-to-line (prepared, tol 1e-3)",
            median_time(lambda: tgt.align(source, tolerance=1e-3)),
            *err(tgt.align(source, tolerance=1e-3).pose),
        )
    )
    rows.append(
        (
            "lidar2d point-to-line (incl. build, tol 1e-3)",
            median_time(lambda: lidar2d.icp(source, target, tolerance=1e-3)),
            *err(lidar2d.icp(source, target, tolerance=1e-3).pose),
        )
    )
    b = lidar2d.icp(source, target, method="point_to_point", kernel=None, max_iterations=50)
    rows.append(
        (
            "lidar2d point-to-point",
            median_time(lambda: lidar2d.icp(source, target, method="point_to_point", kernel=None, max_iterations=50)),
            *err(b.pose),
        )
    )
    src3, tgt3 = np.c_[source, np.zeros(len(source))], np.c_[target, np.zeros(len(target))]
    try:
        import small_gicp

        for kind in ("ICP", "PLANE_ICP", "GICP"):
            def run(kind: str = kind):
                return small_gicp.align(
                    tgt3, src3, registration_type=kind, downsampling_resolution=0.01,
                    max_correspondence_distance=0.5, num_threads=1, max_iterations=50,
                )
            T = run().T_target_source
            pose = np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
            rows.append((f"small_gicp {kind} (1 thread)", median_time(run), *err(pose)))
    except ImportError as exc:
        print(f"small_gicp unavailable: {exc}")
    try:
        import open3d as o3d

        ps, pt = o3d.geometry.PointCloud(), o3d.geometry.PointCloud()
        ps.points, pt.points = o3d.utility.Vector3dVector(src3), o3d.utility.Vector3dVector(tgt3)
        pt.estimate_normals()
        est = o3d.pipelines.registration.TransformationEstimationPointToPlane()

        def run_o3d():
            return o3d.pipelines.registration.registration_icp(ps, pt, 0.5, np.eye(4), est)

        T = run_o3d().transformation
        pose = np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
        rows.append(("open3d point-to-plane", median_time(run_o3d), *err(pose)))
    except Exception as exc:  # open3d's import can fail on missing system libraries
        print(f"open3d unavailable: {type(exc).__name__}: {exc}")
    base = rows[0][1]
    print(f"{'method':45s} {'median':>10s} {'vs lidar2d':>10s} {'err (m)':>10s} {'err (deg)':>10s}")
    for name, t, et, er in rows:
        print(f"{name:45s} {t * 1e6:8.1f}us {t / base:9.2f}x {et:10.5f} {er:10.4f}")


if __name__ == "__main__":
    main()
