"""One 2D LIDAR scan: ranges along known beam angles, in the sensor frame.

Conventions (ROS REP 117): a beam with no return has range ``+inf``. Angles are in radians,
counter-clockwise from the sensor's x axis. Poses are ``(x, y, theta)`` in m, m, rad.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ._validate import FloatArray, as_float_array, as_pose, finite
from .errors import InvalidInputError
from .se2 import transform_points

IntArray = NDArray[np.int64]


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def beam_times_of(value: Any, beams: int) -> FloatArray | None:
    """``None``, or a read-only ``(beams,)`` float64 copy of finite per-beam times (s)."""
    if value is None:
        return None
    bt = as_float_array(value, "beam_times", 1)
    if bt.shape != (beams,):
        raise InvalidInputError(f"beam_times must have shape ({beams},), got {bt.shape}")
    return _readonly(bt)


class Scan:
    """A 2D LIDAR scan.

    Attributes:
        ranges: ``(N,)`` float64 ranges in m; ``+inf`` where the beam had no return.
        angles: ``(N,)`` float64 beam angles in rad, in the sensor frame.
        time: acquisition time in s.
        max_range, min_range: the sensor's valid interval in m; returns outside it are invalid.
        hit_ids: ``(N,)`` int64 id of the world shape each beam hit (-1: none), or ``None`` for
            real data. Only the simulator knows it.
        mount: pose of the sensor in the robot frame ``(x, y, theta)``.
        pose: the robot pose in the world frame at which the scan was taken, when known
            (the simulator's ground truth), else ``None``.
        beam_times: ``(N,)`` float64 time (s) of each beam relative to :attr:`time`, when the
            sensor's timing is known (a spinning mirror sweeps while the robot moves), else
            ``None``: every beam at :attr:`time`. SLAM uses it to undo the motion during a scan.

    Arrays are read-only; the constructor copies what it is given.
    """

    __slots__ = ("angles", "beam_times", "hit_ids", "max_range", "min_range", "mount", "pose", "ranges", "time")

    def __init__(
        self,
        ranges: Any,
        angles: Any,
        time: float = 0.0,
        max_range: float = np.inf,
        min_range: float = 0.0,
        hit_ids: Any = None,
        mount: Any = (0.0, 0.0, 0.0),
        pose: Any = None,
        beam_times: Any = None,
    ) -> None:
        r = as_float_array(ranges, "ranges", 1, allow_nonfinite=True)
        a = as_float_array(angles, "angles", 1)
        if r.shape != a.shape:
            raise InvalidInputError(
                f"ranges and angles must have the same length, got {r.shape[0]} and {a.shape[0]}"
            )
        if np.isnan(r).any():
            i = int(np.flatnonzero(np.isnan(r))[0])
            raise InvalidInputError(
                f"ranges[{i}] is NaN; mark beams without a return as +inf "
                "(e.g. np.nan_to_num(ranges, nan=np.inf))"
            )
        if (r < 0).any():
            i = int(np.flatnonzero(r < 0)[0])
            raise InvalidInputError(f"ranges[{i}] = {r[i]} is negative")
        self.ranges: FloatArray = _readonly(r)
        self.angles: FloatArray = _readonly(a)
        self.time = finite(time, "time")
        self.max_range = float(max_range)
        if not (self.max_range > 0):
            raise InvalidInputError(f"max_range must be > 0, got {max_range}")
        self.min_range = finite(min_range, "min_range", nonnegative=True)
        if self.min_range >= self.max_range:
            raise InvalidInputError("min_range must be smaller than max_range")
        if hit_ids is None:
            self.hit_ids: IntArray | None = None
        else:
            h = np.array(hit_ids, dtype=np.int64, copy=True)
            if h.shape != r.shape:
                raise InvalidInputError(f"hit_ids must have shape {r.shape}, got {h.shape}")
            self.hit_ids = _readonly(h)
        self.mount: FloatArray = _readonly(as_pose(mount, "mount"))
        self.pose: FloatArray | None = None if pose is None else _readonly(as_pose(pose, "pose"))
        self.beam_times: FloatArray | None = beam_times_of(beam_times, r.shape[0])

    @classmethod
    def from_laserscan(
        cls,
        ranges: Any,
        angle_min: float,
        angle_increment: float,
        time: float = 0.0,
        range_min: float = 0.0,
        range_max: float = np.inf,
        mount: Any = (0.0, 0.0, 0.0),
    ) -> Scan:
        """Make a scan from real data laid out as a ROS ``sensor_msgs/LaserScan``.

        Beam ``i`` points at ``angle_min + i * angle_increment`` (rad). Returns outside
        ``[range_min, range_max]`` (m) are kept in :attr:`ranges` but treated as invalid.
        """
        r = as_float_array(ranges, "ranges", 1, allow_nonfinite=True)
        a0 = finite(angle_min, "angle_min")
        da = finite(angle_increment, "angle_increment")
        if da == 0:
            raise InvalidInputError("angle_increment must not be 0")
        return cls(r, a0 + da * np.arange(r.shape[0]), time, range_max, range_min, mount=mount)

    @classmethod
    def _trusted(
        cls,
        ranges: FloatArray,
        angles: FloatArray,
        time: float,
        max_range: float,
        min_range: float,
        hit_ids: IntArray | None,
        mount: FloatArray,
        pose: FloatArray | None,
        beam_times: FloatArray | None = None,
    ) -> Scan:
        """Wrap arrays the simulator already validated, without copying them (read-only)."""
        scan = cls.__new__(cls)
        scan.ranges = _readonly(ranges)
        scan.angles = _readonly(angles)
        scan.time = float(time)
        scan.max_range = float(max_range)
        scan.min_range = float(min_range)
        scan.hit_ids = None if hit_ids is None else _readonly(hit_ids)
        scan.mount = _readonly(mount)
        scan.pose = None if pose is None else _readonly(pose)
        scan.beam_times = None if beam_times is None else _readonly(beam_times)
        return scan

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def __repr__(self) -> str:
        return (
            f"Scan(beams={len(self)}, valid={int(self.valid.sum())}, time={self.time:.3f}, "
            f"max_range={self.max_range})"
        )

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``(N,)`` mask of beams with a return inside ``[min_range, max_range]``."""
        r = self.ranges
        return np.isfinite(r) & (r >= self.min_range) & (r <= self.max_range)

    def points(
        self, frame: Literal["sensor", "robot", "world"] = "sensor", pose: Any = None
    ) -> FloatArray:
        """The ``(M, 2)`` float64 end points (m) of the valid returns, in beam order.

        ``frame="robot"`` applies the sensor mount; ``frame="world"`` also applies the robot
        pose ``pose`` (world frame), defaulting to :attr:`pose` when the scan knows it.
        """
        v = self.valid
        r, a = self.ranges[v], self.angles[v]
        pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
        if frame == "sensor":
            return pts
        if frame not in ("robot", "world"):
            raise InvalidInputError(f"frame must be 'sensor', 'robot' or 'world', got {frame!r}")
        pts = transform_points(self.mount, pts)
        if frame == "robot":
            return pts
        if pose is None:
            if self.pose is None:
                raise InvalidInputError("frame='world' needs a pose: this scan has none")
            pose = self.pose
        return transform_points(as_pose(pose), pts)
