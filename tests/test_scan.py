from __future__ import annotations

import numpy as np
import pytest

import lidar2d
from lidar2d import Scan


def test_points_in_each_frame() -> None:
    scan = Scan([1.0, np.inf, 2.0], [0.0, 0.5, np.pi / 2], max_range=18.0, mount=(0.1, 0.0, 0.0))
    np.testing.assert_allclose(scan.points("sensor"), [[1.0, 0.0], [0.0, 2.0]], atol=1e-15)
    np.testing.assert_allclose(scan.points("robot"), [[1.1, 0.0], [0.1, 2.0]], atol=1e-15)
    world = scan.points("world", pose=(1.0, 2.0, np.pi / 2))
    np.testing.assert_allclose(world, [[1.0, 3.1], [-1.0, 2.1]], atol=1e-12)


def test_from_laserscan_keeps_out_of_range_values_but_marks_them_invalid() -> None:
    ranges = np.array([0.05, 1.0, 30.0])
    scan = Scan.from_laserscan(ranges, -np.pi / 2, np.pi / 2, range_min=0.1, range_max=20.0)
    np.testing.assert_array_equal(scan.ranges, ranges)
    np.testing.assert_allclose(scan.angles, [-np.pi / 2, 0.0, np.pi / 2])
    np.testing.assert_array_equal(scan.valid, [False, True, False])
    assert not scan.ranges.flags.writeable


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"ranges": [1.0, np.nan], "angles": [0.0, 1.0]}, "ranges\\[1\\] is NaN"),
        ({"ranges": [1.0, -1.0], "angles": [0.0, 1.0]}, "negative"),
        ({"ranges": [1.0], "angles": [0.0, 1.0]}, "same length"),
        ({"ranges": [1.0], "angles": [np.inf]}, "angles must be finite"),
        ({"ranges": [1.0], "angles": [0.0], "max_range": 0.0}, "max_range"),
    ],
)
def test_bad_scans(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        Scan(**kwargs)


def test_world_frame_needs_a_pose() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="needs a pose"):
        Scan([1.0], [0.0]).points("world")
