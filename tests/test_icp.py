from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lidar2d
from lidar2d.se2 import compose, inverse, transform_points
from lidar2d.slam import IcpTarget


def _room(n: int = 150) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n, endpoint=False)
    walls = [
        np.c_[-4 + 8 * t, np.full(n, -3.0)],
        np.c_[-4 + 8 * t, np.full(n, 3.0)],
        np.c_[np.full(n, -4.0), -3 + 6 * t],
        np.c_[np.full(n, 4.0), -3 + 6 * t],
        np.c_[1 + 0.8 * t, np.full(n, 1.0)],
        np.c_[np.full(n, -1.5), -2 + 1.2 * t],
    ]
    return transform_points((0.3, -0.2, 0.4), np.concatenate(walls))


@settings(max_examples=25, deadline=None)
@given(
    dx=st.floats(-0.2, 0.2),
    dy=st.floats(-0.2, 0.2),
    dth=st.floats(-0.1, 0.1),
)
def test_point_to_line_recovers_known_transform(dx: float, dy: float, dth: float) -> None:
    target = _room()
    truth = np.array([dx, dy, dth])
    source = transform_points(inverse(truth), target)
    a = lidar2d.icp(source, target, max_iterations=60)
    np.testing.assert_allclose(a.pose, truth, atol=1e-6)
    assert a.converged
    assert a.inliers == source.shape[0]
    assert a.rmse < 1e-6


def test_coarse_start_reaches_the_full_path_solution() -> None:
    # 900 source points and a far start: the coarse start runs, and lands on the same
    # (exact) solution as the full-resolution path; a close start or a sparse source skips it.
    target = _room()
    truth = np.array([0.15, -0.1, 0.06])
    source = transform_points(inverse(truth), target)
    full = lidar2d.icp(source, target, coarse_stride=1, max_iterations=60)
    for stride in (3, 6):
        a = lidar2d.icp(source, target, coarse_stride=stride, max_iterations=60)
        np.testing.assert_allclose(a.pose, truth, atol=1e-9)
        np.testing.assert_allclose(a.pose, full.pose, atol=1e-9)
    tgt = IcpTarget(target)
    near = tgt.align(source, truth + [0.004, 0.0, 0.0])
    assert near.pose.tolist() == tgt.align(source, truth + [0.004, 0.0, 0.0], coarse_stride=1).pose.tolist()
    sparse = source[::3]  # 300 points < 64 * 6
    assert tgt.align(sparse).pose.tolist() == tgt.align(sparse, coarse_stride=1).pose.tolist()


def test_point_to_point_recovers_small_transform() -> None:
    target = _room()
    truth = np.array([0.01, -0.008, 0.004])
    source = transform_points(inverse(truth), target)
    a = lidar2d.icp(source, target, method="point_to_point", kernel=None, max_iterations=100)
    np.testing.assert_allclose(a.pose, truth, atol=1e-6)


def test_noisy_alignment_matches_least_squares_oracle(rng: np.random.Generator) -> None:
    # With exact correspondences known, the least-squares rigid transform has a closed form
    # (Kabsch/Umeyama); point-to-point ICP with small motion must find the same one.
    target = _room(300)
    truth = np.array([0.004, 0.003, 0.002])
    source = transform_points(inverse(truth), target) + rng.normal(0, 0.002, target.shape)
    a = lidar2d.icp(source, target, method="point_to_point", kernel=None, max_iterations=100)
    ms, mt = source.mean(0), target.mean(0)
    h = (source - ms).T @ (target - mt)
    u, _, vt = np.linalg.svd(h)
    r = vt.T @ np.diag([1, np.linalg.det(vt.T @ u.T)]) @ u.T
    th = np.arctan2(r[1, 0], r[0, 0])
    t = mt - r @ ms
    np.testing.assert_allclose(a.pose, [t[0], t[1], th], atol=2e-4)


def test_one_wall_has_large_variance_along_it() -> None:
    wall = np.c_[np.linspace(0, 6, 300), np.ones(300)]
    source = wall + [0.1, -0.02]
    a = lidar2d.icp(source, wall)
    assert np.all(np.isfinite(a.pose)) and np.all(np.isfinite(a.covariance))
    assert a.pose[1] == pytest.approx(0.02, abs=1e-6)
    assert a.covariance[0, 0] > 1e3 * a.covariance[1, 1]


def test_no_overlap_is_a_failure_not_an_error() -> None:
    a = lidar2d.icp(_room() + 100.0, _room())
    assert a.inliers == 0 and not a.converged and np.isinf(a.rmse)
    np.testing.assert_array_equal(a.pose, [0.0, 0.0, 0.0])


def test_target_reuse_and_input_not_modified() -> None:
    target = _room()
    before = target.copy()
    tgt = IcpTarget(target)
    assert len(tgt) == target.shape[0]
    n = tgt.normals
    np.testing.assert_allclose(np.linalg.norm(n[np.any(n != 0, axis=1)], axis=1), 1.0)
    a = lidar2d.icp(transform_points(inverse(np.array([0.05, 0, 0])), target), tgt)
    np.testing.assert_allclose(a.pose, [0.05, 0, 0], atol=1e-6)
    np.testing.assert_array_equal(target, before)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(source=[[np.nan, 0.0]]), "source"),
        # A float64 array skips the Python-side copy: the core's check must name it too.
        (dict(source=np.array([[0.0, 0.0], [np.inf, 1.0]])), "source"),
        (dict(initial=(0.0, 0.0, float("nan"))), "initial"),
        (dict(coarse_stride=0), "coarse_stride"),
        (dict(initial=(0, 0, np.inf)), "initial"),
        (dict(kernel="tukey"), "kernel"),
        (dict(method="plane"), "method"),
        (dict(max_correspondence_distance=0), "max_correspondence_distance"),
    ],
)
def test_bad_input_names_argument(kwargs: dict, match: str) -> None:
    args = dict(source=_room(), target=_room())
    args.update({k: v for k, v in kwargs.items() if k in args})
    rest = {k: v for k, v in kwargs.items() if k not in args}
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        lidar2d.icp(args["source"], args["target"], **rest)


def test_real_scan_recovers_known_transform(data_root) -> None:
    from lidar2d.io import read_carmen

    log = read_carmen(data_root / "mit-csail" / "mit-csail.clf")
    pts = log[500].points("robot")
    truth = np.array([0.15, -0.1, 0.05])
    a = lidar2d.icp(transform_points(inverse(truth), pts), pts)
    np.testing.assert_allclose(a.pose, truth, atol=1e-3)
    # Consecutive real scans, from the odometry increment: most points match, small residual.
    b = lidar2d.icp(log[501].points("robot"), pts, initial=compose(inverse(log.odometry[500]), log.odometry[501]))
    assert b.rmse < 0.05 and b.inliers > 0.8 * log[501].points().shape[0]
