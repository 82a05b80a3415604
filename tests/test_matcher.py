from __future__ import annotations

import math

import numpy as np
import pytest

import lidar2d
from lidar2d.se2 import transform_points
from lidar2d.slam import CorrelativeMatcher, match_scan
from lidar2d.slam.matcher import SCORE_BEAMS


def _room() -> np.ndarray:
    t = np.linspace(0, 1, 300, endpoint=False)
    return np.concatenate(
        [
            np.c_[-5 + 10 * t, np.full_like(t, -4.0)],
            np.c_[-5 + 10 * t, np.full_like(t, 4.0)],
            np.c_[np.full_like(t, -5.0), -4 + 8 * t],
            np.c_[np.full_like(t, 5.0), -4 + 8 * t],
            np.c_[1 + t, np.full_like(t, 1.0)],
            np.c_[np.full_like(t, -2.0), -2 + 1.5 * t],
        ]
    )


def _to_robot(pose, pts):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = pts - pose[:2]
    return np.c_[c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]]


def test_branch_and_bound_equals_brute_force() -> None:
    world = _room()
    m = CorrelativeMatcher(world, resolution=10.0, sigma=0.1, depth=5)
    truth = np.array([0.6, -0.4, 0.08])
    scan = _to_robot(truth, world)[::9]
    step = 0.02
    found = match_scan(m, scan, (0.0, 0.0, 0.0), linear_window=1.0, angular_window=0.1, angular_step=step)
    assert found is not None
    # Brute force with numpy over the same discretisation: every rotation and cell offset.
    table, origin = m.table()
    best = -1.0
    for k in range(-5, 6):
        th = k * step
        pts = transform_points((0.0, 0.0, th), scan)
        cells = np.floor(pts * 10).astype(int) - np.floor(origin * 10 + 0.5).astype(int)
        for ix in range(-10, 11):
            for iy in range(-10, 11):
                i, j = cells[:, 0] + ix, cells[:, 1] + iy
                ok = (i >= 0) & (j >= 0) & (i < table.shape[1]) & (j < table.shape[0])
                v = np.zeros(len(scan))
                v[ok] = table[j[ok], i[ok]]
                best = max(best, float(v.mean()))
    assert found.score == pytest.approx(best * SCORE_BEAMS, rel=1e-9)
    np.testing.assert_allclose(found.pose[:2], truth[:2], atol=0.1 + 1e-9)
    assert abs(found.pose[2] - truth[2]) <= step + 1e-9


def test_perfect_match_scores_near_720_and_threshold_is_strict() -> None:
    world = _room()
    m = CorrelativeMatcher(world, resolution=20.0)
    truth = np.array([0.25, 0.15, 0.0])
    scan = _to_robot(truth, world)
    found = m.match(scan, truth, linear_window=0.5, angular_window=0.05)
    assert found is not None and found.score > 0.8 * SCORE_BEAMS
    assert m.match(scan, truth, linear_window=0.5, angular_window=0.05, min_score=found.score) is None


def test_no_overlap_reports_failure() -> None:
    m = CorrelativeMatcher(_room(), resolution=10.0)
    far = np.c_[np.linspace(100, 110, 50), np.full(50, 100.0)]
    assert match_scan(m, far, (0, 0, 0), linear_window=2.0, min_score=320) is None
    assert match_scan(m, np.zeros((0, 2)), (0, 0, 0)) is None


def test_bad_input() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="points"):
        CorrelativeMatcher(np.zeros((0, 2)))
    m = CorrelativeMatcher(_room())
    with pytest.raises(lidar2d.InvalidInputError, match="angular_window"):
        match_scan(m, _room(), (0, 0, 0), angular_window=4.0)
    with pytest.raises(lidar2d.InvalidInputError, match="points"):
        match_scan(m, [[np.nan, 0.0]], (0, 0, 0))
