"""``LaserLog``: the one container every reader of a real log returns.

Arrays follow the project contract (docs/ARCHITECTURE.md): ``times (N,)`` s, ``ranges (N, B)``
float64 m with ``+inf`` where a beam had no return, ``angles (B,)`` rad in the sensor frame,
``odometry (N, 3)`` odom-frame robot poses ``(x, y, theta)`` or ``None``; optionally
``intensities (N, B)`` and ``beam_status (N, B)`` (:class:`~lidar2d.scan.BeamStatus`).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_pose
from ..errors import InvalidInputError
from ..scan import Int8Array, Scan, as_beam_status, per_beam, range_limits


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


class LaserLog:
    """A recorded sequence of laser scans with, when the log has it, odometry.

    Attributes:
        name: a short name of the log (the file stem).
        times: ``(N,)`` float64 time of each scan in s. For CARMEN this is the
            ``ipc_timestamp``, the clock the benchmark relations files use.
        ranges: ``(N, B)`` float64 ranges in m; ``+inf`` marks no return. Each reader
            documents which raw codes it turns into ``+inf``.
        angles: ``(B,)`` float64 beam angles in rad, counter-clockwise, sensor frame.
        max_range, min_range: the sensor's valid interval in m.
        odometry: ``(N, 3)`` float64 odom-frame robot poses ``(x, y, theta)`` at each scan,
            or ``None`` when the log has no odometry.
        mount: pose of the sensor in the robot frame ``(x, y, theta)``.
        beam_times: ``(B,)`` float64 time (s) of each beam relative to the scan's time, when
            the reader knows the sensor's timing, else ``None`` (see :attr:`Scan.beam_times`).
        has_clock: False when the format records no time and ``times`` only count scans
            (DP-SLAM): durations and real-time factors mean nothing then.
        intensities: ``(N, B)`` float64 return intensities, or ``None``.
        beam_status: ``(N, B)`` int8 :class:`~lidar2d.scan.BeamStatus` per beam, telling plain
            no returns from too-close (``-inf``) and invalid (NaN) readings, or ``None`` when
            every ``+inf`` is a plain no return.
        skipped_lines: line numbers (1-based) of malformed lines skipped by the reader
            (always empty with ``on_error="raise"``).
        odometry_dropped: odometry messages the reader dropped as implausible (see
            :func:`~lidar2d.io.odometry.check_odometry`); ``odometry`` comes from the others.
        extra: reader-specific arrays (documented by each reader), e.g. CARMEN's
            ``logger_times`` or its ODOM messages.

    Arrays are read-only. ``log[i]`` is the :class:`~lidar2d.Scan` ``i`` (with ``time``,
    ``max_range``, ``min_range`` and ``mount`` set); iterating yields every scan.
    """

    def __init__(
        self,
        name: str,
        times: Any,
        ranges: Any,
        angles: Any,
        max_range: float,
        odometry: Any = None,
        *,
        min_range: float = 0.0,
        mount: Any = (0.0, 0.0, 0.0),
        skipped_lines: list[int] | None = None,
        extra: dict[str, np.ndarray] | None = None,
        beam_times: Any = None,
        has_clock: bool = True,
        intensities: Any = None,
        beam_status: Any = None,
        odometry_dropped: int = 0,
    ) -> None:
        t = as_float_array(times, "times", 1)
        r = as_float_array(ranges, "ranges", 2, allow_nonfinite=True)
        a = as_float_array(angles, "angles", 1)
        if r.shape != (t.shape[0], a.shape[0]):
            raise InvalidInputError(
                f"ranges must have shape (len(times), len(angles)) = "
                f"{(t.shape[0], a.shape[0])}, got {r.shape}"
            )
        if np.isnan(r).any() or (r < 0).any():
            raise InvalidInputError("ranges must be >= 0 or +inf (no NaN)")
        self.name = str(name)
        self.times: FloatArray = _readonly(t)
        self.ranges: FloatArray = _readonly(r)
        self.angles: FloatArray = _readonly(a)
        self.min_range, self.max_range = range_limits(min_range, max_range)
        if odometry is None:
            self.odometry: FloatArray | None = None
        else:
            o = as_float_array(odometry, "odometry", 2)
            if o.shape != (t.shape[0], 3):
                raise InvalidInputError(f"odometry must have shape ({t.shape[0]}, 3), got {o.shape}")
            self.odometry = _readonly(o)
        self.mount: FloatArray = _readonly(as_pose(mount, "mount"))
        self.beam_times: FloatArray | None = per_beam(beam_times, "beam_times", a.shape[0])
        self.intensities: FloatArray | None = _per_scan_beam(intensities, "intensities", r.shape)
        self.beam_status: Int8Array | None = as_beam_status(beam_status, r)
        self.has_clock = bool(has_clock)
        self.odometry_dropped = int(odometry_dropped)
        self.skipped_lines: list[int] = list(skipped_lines or [])
        self.extra: dict[str, np.ndarray] = {k: _readonly(np.asarray(v)) for k, v in (extra or {}).items()}

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def __getitem__(self, i: int) -> Scan:
        n = len(self)
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"LaserLog indices must be integers, got {type(i).__name__}")
        if not -n <= i < n:
            raise IndexError(f"scan index {i} out of range for a log of {n} scans")
        # The log's arrays were validated once and are read-only: a scan shares its rows
        # instead of copying and checking them again (SLAM over a log reads every scan).
        return Scan._trusted(
            self.ranges[i],
            self.angles,
            time=float(self.times[i]),
            max_range=self.max_range,
            min_range=self.min_range,
            hit_ids=None,
            mount=self.mount,
            pose=None,
            beam_times=self.beam_times,
            intensities=None if self.intensities is None else self.intensities[i],
            beam_status=None if self.beam_status is None else self.beam_status[i],
        )

    def __iter__(self) -> Iterator[Scan]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        odo = "with odometry" if self.odometry is not None else "no odometry"
        dur = float(self.times[-1] - self.times[0]) if len(self) else 0.0
        return (
            f"LaserLog({self.name!r}, scans={len(self)}, beams={self.angles.shape[0]}, "
            f"duration={dur:.1f} s, {odo})"
        )

    @property
    def duration(self) -> float:
        """Time from the first to the last scan in s (0 for fewer than two scans)."""
        return float(self.times[-1] - self.times[0]) if len(self) > 1 else 0.0


def _per_scan_beam(value: Any, name: str, shape: tuple[int, ...]) -> FloatArray | None:
    if value is None:
        return None
    arr = as_float_array(value, name, 2)
    if arr.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {arr.shape}")
    return _readonly(arr)


def check_on_error(on_error: str) -> str:
    """Validate a reader's ``on_error`` argument (``"raise"`` or ``"skip"``)."""
    if on_error not in ("raise", "skip"):
        raise InvalidInputError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
    return on_error
