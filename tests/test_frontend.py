"""SLAM's per-scan front end in the core (``_core.FrontEnd``): the scan's robot-frame points
against numpy's closed form (the registration itself: Rust tests and tests/test_slam*.py)."""

import numpy as np
import pytest

from lidar2d import _core
from lidar2d.errors import InvalidInputError


def _numpy_points(ranges, angles, lo, hi, mount, velocity=None, times=None):
    keep = np.isfinite(ranges) & (ranges >= lo) & (ranges <= hi)
    r, a = ranges[keep], angles[keep]
    x, y = r * np.cos(a), r * np.sin(a)
    c, s = np.cos(mount[2]), np.sin(mount[2])
    px, py = mount[0] + c * x - s * y, mount[1] + s * x + c * y
    if velocity is not None:
        vx, vy, w = velocity
        tau = times[keep]
        cw, sw = np.cos(w * tau), np.sin(w * tau)
        px, py = cw * px - sw * py + vx * tau, sw * px + cw * py + vy * tau
    return np.column_stack([px, py]), np.flatnonzero(keep)


@pytest.mark.parametrize("deskew", [False, True])
def test_robot_points_match_numpy(deskew: bool) -> None:
    rng = np.random.default_rng(3)
    angles = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    ranges = rng.uniform(0.0, 25.0, 720)
    ranges[rng.choice(720, 40, replace=False)] = np.inf
    times = np.linspace(0.0, 0.1, 720)
    mount = [0.1, -0.05, 0.3]
    velocity = (1.2, 0.1, 0.8) if deskew else None
    want, beams = _numpy_points(ranges, angles, 0.2, 18.0, mount, velocity, times)
    got, got_beams = _core.FrontEnd.robot_points(
        ranges, np.cos(angles), np.sin(angles), 0.2, 18.0, mount, velocity, times if deskew else None
    )
    np.testing.assert_array_equal(got_beams, beams)
    np.testing.assert_array_equal(got, want)


def test_robot_points_refuse_mismatched_beams() -> None:
    a = np.zeros(4)
    with pytest.raises(InvalidInputError, match="one value per beam"):
        _core.FrontEnd.robot_points(np.ones(5), a, a, 0.0, 10.0, [0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="one value per beam"):
        _core.FrontEnd.robot_points(np.ones(4), a, a, 0.0, 10.0, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), np.zeros(3))
