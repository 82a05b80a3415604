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


def test_from_laserscan_rep117_timing_and_intensities() -> None:
    from lidar2d.scan import BeamStatus

    ranges = [1.0, np.inf, -np.inf, np.nan]
    scan = Scan.from_laserscan(ranges, 0.0, 0.1, time=5.0, time_increment=0.01, intensities=[7, 8, 9, 10])
    np.testing.assert_array_equal(scan.ranges, [1.0, np.inf, np.inf, np.inf])  # all: no return
    assert list(scan.beam_status) == [0, BeamStatus.NO_RETURN, BeamStatus.TOO_CLOSE, BeamStatus.INVALID]
    np.testing.assert_allclose(scan.beam_times, [0.0, 0.01, 0.02, 0.03])
    np.testing.assert_array_equal(scan.intensities, [7, 8, 9, 10])
    np.testing.assert_array_equal(scan.valid, [True, False, False, False])
    plain = Scan.from_laserscan([1.0, np.inf], 0.0, 0.1, intensities=[])
    assert plain.beam_status is None and plain.intensities is None and plain.beam_times is None
    with pytest.warns(lidar2d.errors.InputWarning, match="angle_max 3.000000 rad disagrees"):
        Scan.from_laserscan([1.0, 2.0], 0.0, 0.1, angle_max=3.0)
    with pytest.raises(lidar2d.InvalidInputError, match="intensities must have shape"):
        Scan.from_laserscan([1.0, 2.0], 0.0, 0.1, intensities=[1.0])
    with pytest.raises(lidar2d.InvalidInputError, match="MEASURED"):
        Scan([1.0, np.inf], [0.0, 0.1], beam_status=[1, 1])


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
