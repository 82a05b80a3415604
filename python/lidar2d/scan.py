"""One 2D LIDAR scan: ranges along known beam angles, in the sensor frame.

Conventions (ROS REP 117): a beam with no return has range ``+inf``; where a sensor says more
(``-inf`` too close, NaN an invalid reading), :attr:`Scan.beam_status` keeps it. Angles are in
radians, counter-clockwise from the sensor's x axis. Poses are ``(x, y, theta)`` in m, m, rad.
"""

from __future__ import annotations

import math
import warnings
from enum import IntEnum
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ._validate import FloatArray, as_float_array, as_pose, finite
from .errors import InputWarning, InvalidInputError
from .se2 import transform_points

IntArray = NDArray[np.int64]
Int8Array = NDArray[np.int8]


class BeamStatus(IntEnum):
    """What a range reading said, after ROS REP 117 (the values of :attr:`Scan.beam_status`).

    ``MEASURED``: a finite range (valid when inside ``[min_range, max_range]``);
    ``NO_RETURN``: ``+inf``, nothing within range; ``TOO_CLOSE``: ``-inf``, an object nearer
    than the sensor can measure; ``INVALID``: NaN, an erroneous reading. SLAM and the map treat
    the last three alike: no return.
    """

    MEASURED = 0
    NO_RETURN = 1
    TOO_CLOSE = 2
    INVALID = 3


def beam_status_of(ranges: np.ndarray) -> Int8Array:
    """The :class:`BeamStatus` of each raw range (any shape): REP 117's ``+inf``, ``-inf``, NaN."""
    status = np.zeros(ranges.shape, dtype=np.int8)
    status[np.isposinf(ranges)] = BeamStatus.NO_RETURN
    status[np.isneginf(ranges)] = BeamStatus.TOO_CLOSE
    status[np.isnan(ranges)] = BeamStatus.INVALID
    return status


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def per_beam(value: Any, name: str, beams: int) -> FloatArray | None:
    """``None``, or a read-only ``(beams,)`` float64 copy of a finite per-beam array."""
    if value is None:
        return None
    arr = as_float_array(value, name, 1)
    if arr.shape != (beams,):
        raise InvalidInputError(f"{name} must have shape ({beams},), got {arr.shape}")
    return _readonly(arr)


def as_beam_status(value: Any, ranges: FloatArray) -> Int8Array | None:
    """``None``, or a read-only int8 copy of :class:`BeamStatus` codes shaped like ``ranges``."""
    if value is None:
        return None
    status = np.array(value, dtype=np.int8, copy=True)
    if status.shape != ranges.shape:
        raise InvalidInputError(f"beam_status must have shape {ranges.shape}, got {status.shape}")
    if status.min(initial=0) < 0 or status.max(initial=0) > max(BeamStatus):
        raise InvalidInputError("beam_status values must be BeamStatus codes (0-3)")
    if np.any((status == BeamStatus.MEASURED) != np.isfinite(ranges)):
        raise InvalidInputError("beam_status must be MEASURED (0) exactly where the range is finite")
    return _readonly(status)


def check_angle_max(angle_min: float, increment: float, angle_max: float, beams: int, what: str) -> bool:
    """Warn (:class:`~lidar2d.errors.InputWarning`) when ``angle_max`` disagrees with
    ``angle_min + (beams - 1) * increment`` by more than half an increment; True if it agrees."""
    last = angle_min + (beams - 1) * increment
    if abs(last - angle_max) <= 0.5 * abs(increment):
        return True
    warnings.warn(
        f"{what}: angle_max {angle_max:.6f} rad disagrees with angle_min + ({beams} - 1) * "
        f"angle_increment = {last:.6f} rad; the beam angles follow angle_min and angle_increment",
        InputWarning,
        stacklevel=3,
    )
    return False


def range_limits(
    min_range: Any, max_range: Any, names: tuple[str, str] = ("min_range", "max_range")
) -> tuple[float, float]:
    """A sensor's valid interval ``(min, max)`` (m): ``0 <= min < max``, ``max`` may be ``inf``;
    errors use the caller's ``names`` of the two values."""
    lo = finite(min_range, names[0], nonnegative=True)
    hi = math.inf if isinstance(max_range, (int, float)) and max_range == math.inf else finite(max_range, names[1], positive=True)
    if lo >= hi:
        raise InvalidInputError(f"{names[0]} must be smaller than {names[1]}, got {lo} and {hi}")
    return lo, hi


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
        intensities: ``(N,)`` float64 return intensities in the sensor's units, or ``None``.
        beam_status: ``(N,)`` int8 :class:`BeamStatus` of each beam, telling a ``+inf`` range
            that was a plain no return from one the sensor reported too close (``-inf``) or
            invalid (NaN); ``None`` when every ``+inf`` is a plain no return.

    Arrays are read-only; the constructor copies what it is given.
    """

    __slots__ = (
        "angles", "beam_status", "beam_times", "hit_ids", "intensities", "max_range", "min_range",
        "mount", "pose", "ranges", "time",
    )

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
        *,
        intensities: Any = None,
        beam_status: Any = None,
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
        self.min_range, self.max_range = range_limits(min_range, max_range)
        if hit_ids is None:
            self.hit_ids: IntArray | None = None
        else:
            h = np.array(hit_ids, dtype=np.int64, copy=True)
            if h.shape != r.shape:
                raise InvalidInputError(f"hit_ids must have shape {r.shape}, got {h.shape}")
            self.hit_ids = _readonly(h)
        self.mount: FloatArray = _readonly(as_pose(mount, "mount"))
        self.pose: FloatArray | None = None if pose is None else _readonly(as_pose(pose, "pose"))
        self.beam_times: FloatArray | None = per_beam(beam_times, "beam_times", r.shape[0])
        self.intensities: FloatArray | None = per_beam(intensities, "intensities", r.shape[0])
        self.beam_status: Int8Array | None = as_beam_status(beam_status, r)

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
        *,
        angle_max: float | None = None,
        time_increment: float = 0.0,
        intensities: Any = None,
    ) -> Scan:
        """Make a scan from real data laid out as a ROS ``sensor_msgs/LaserScan``.

        Beam ``i`` points at ``angle_min + i * angle_increment`` (rad). ``angle_max``, when
        given, is checked against that: a mismatch of more than half an increment issues an
        :class:`~lidar2d.errors.InputWarning` (the angles still follow ``angle_increment``).
        Ranges follow REP 117: ``+inf`` (no return), ``-inf`` (too close) and NaN (invalid)
        all become ``+inf`` in :attr:`ranges`, told apart by :attr:`beam_status`; finite
        returns outside ``[range_min, range_max]`` (m) are kept but treated as invalid.
        ``time`` (s) is the header stamp, the time of the first beam; beam ``i`` was measured
        ``i * time_increment`` s later (:attr:`beam_times`, for deskewing; 0 means unknown).
        ``intensities`` is empty or one value per beam.
        """
        raw = as_float_array(ranges, "ranges", 1, allow_nonfinite=True)
        a0 = finite(angle_min, "angle_min")
        da = finite(angle_increment, "angle_increment")
        if da == 0:
            raise InvalidInputError("angle_increment must not be 0")
        n = raw.shape[0]
        if angle_max is not None:
            check_angle_max(a0, da, finite(angle_max, "angle_max"), n, "LaserScan")
        dt = finite(time_increment, "time_increment")
        if intensities is not None and np.asarray(intensities).size == 0:
            intensities = None  # LaserScan leaves the array empty when it has none
        status = beam_status_of(raw)
        lo, hi = range_limits(range_min, range_max, ("range_min", "range_max"))
        return cls(
            np.where(np.isfinite(raw), raw, np.inf),
            a0 + da * np.arange(n),
            time,
            max_range=hi,
            min_range=lo,
            mount=mount,
            beam_times=None if dt == 0.0 else dt * np.arange(n),
            intensities=intensities,
            beam_status=status if (status > BeamStatus.NO_RETURN).any() else None,
        )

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
        intensities: FloatArray | None = None,
        beam_status: Int8Array | None = None,
    ) -> Scan:
        """Wrap arrays the simulator or a :class:`~lidar2d.io.LaserLog` already validated,
        without copying them (read-only)."""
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
        scan.intensities = None if intensities is None else _readonly(intensities)
        scan.beam_status = None if beam_status is None else _readonly(beam_status)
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
