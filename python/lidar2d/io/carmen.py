"""Reader of CARMEN logs (``.clf``, ``.log``, optionally gzip-compressed).

One message per line, fields separated by spaces, ``#`` comment lines; every message ends
with ``ipc_timestamp ipc_hostname logger_timestamp``. Frames follow CARMEN: x forward, y left,
angles counter-clockwise; units m, rad, s. The messages read are

- ``FLASER n r_0..r_{n-1} x y theta odom_x odom_y odom_theta ipc host logger`` (old format),
- ``ROBOTLASER1 type start_angle fov res max_range accuracy remission_mode n r.. m rem..
  laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fsd ssd turn_axis ipc host logger``,
- ``ODOM x y theta tv rv accel ipc host logger``,
- ``PARAM robot_frontlaser_offset value ...`` (the laser's forward offset on the robot, m).

Other message types (``NEFF``, ``SYNC``, ``PARAM`` of other names, ...) are ignored.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError
from ..se2 import between
from ._text import LineError, line_error, numbered_lines
from .laserlog import LaserLog, check_on_error

#: FLASER ranges at or above this value are SICK "no return" codes: 81.91 m (MIT CSAIL,
#: 23,711 beams) and 81.83 m (Intel, 4,172 beams, next largest 25.4 m). They become +inf.
SICK_NO_RETURN = 81.8

_FLASER_RES_DEG = {180: 1.0, 181: 1.0, 360: 0.5, 361: 0.5}


def carmen_flaser_angles(n: int, resolution_deg: float | None = None) -> np.ndarray:
    """Beam angles (rad) of an ``n``-beam FLASER message: ``-90 deg + i * res``.

    FLASER does not store angles. By the CARMEN convention ``res`` is 1 deg for 180 or 181
    beams and 0.5 deg for 360 or 361 beams (181 and 361 beams span -90..+90 deg inclusive;
    180 and 360 stop one step short of +90 deg). Other counts need ``resolution_deg``.
    """
    if resolution_deg is None:
        if n not in _FLASER_RES_DEG:
            raise InvalidInputError(
                f"FLASER with {n} beams has no conventional resolution; pass angular_resolution (deg)"
            )
        resolution_deg = _FLASER_RES_DEG[n]
    return np.deg2rad(-90.0 + resolution_deg * np.arange(n))


SICK_MIRROR_PERIOD = 1.0 / 75.0
"""s: one revolution of a SICK LMS 2xx mirror (75 Hz)."""


def sick_interlaced_beam_times(n: int) -> np.ndarray:
    """Beam times (s, relative to the scan's time) of a SICK LMS 2xx scan at 0.5 deg.

    The scanner makes 0.5 deg scans by interlacing two 1 deg sweeps on consecutive mirror
    revolutions: the beams at whole degrees (even indices from -90 deg) first, the half
    degrees (odd indices) one revolution, 13.3 ms, later. A robot turning at 1 rad/s shifts
    the two halves by 0.76 deg against each other (6.7 cm at 5 m). The sweep within one
    revolution (6.7 ms for 180 deg) is left out: its direction is not recorded.
    """
    return ((np.arange(n) % 2) - 0.5) * SICK_MIRROR_PERIOD


def _floats(tokens: list[str], what: str, finite: bool = True) -> np.ndarray:
    try:
        v = np.array(tokens, dtype=np.float64)
    except ValueError:
        raise LineError(f"non-numeric {what}") from None
    if finite and not np.isfinite(v).all():
        raise LineError(f"non-finite {what}")
    return v


def _count(token: str, what: str) -> int:
    try:
        n = int(token)
    except ValueError:
        raise LineError(f"{what} must be an integer, got {token!r}") from None
    if n < 0:
        raise LineError(f"{what} must be >= 0, got {n}")
    return n


class _Records:
    """The messages of a CARMEN log as they are read, one line at a time."""

    def __init__(self) -> None:
        # Per message kind: (ranges, robot pose, ipc time, logger time, laser pose) rows.
        self.scans: dict[str, list[tuple[np.ndarray, np.ndarray, float, float, np.ndarray]]] = {
            "FLASER": [],
            "ROBOTLASER1": [],
        }
        self.geometry: dict[str, tuple] = {}  # the beam layout of the first message per kind
        self.odom_t: list[float] = []
        self.odom_p: list[np.ndarray] = []
        self.front_offset = 0.0
        self.rl_mount: np.ndarray | None = None

    def add(self, tok: list[str]) -> None:
        """Adds one line's fields; raises :class:`LineError` when it is malformed."""
        kind = tok[0]
        if kind == "FLASER":
            self._flaser(tok)
        elif kind == "ROBOTLASER1":
            self._robotlaser(tok)
        elif kind == "ODOM":
            if len(tok) != 10:
                raise LineError(f"ODOM needs 10 fields, got {len(tok)}")
            v = _floats(tok[1:4] + [tok[7]], "ODOM fields")
            self.odom_p.append(v[0:3])
            self.odom_t.append(float(v[3]))
        elif kind == "PARAM" and len(tok) >= 3 and tok[1] == "robot_frontlaser_offset":
            self.front_offset = float(_floats([tok[2]], "PARAM value")[0])

    def _flaser(self, tok: list[str]) -> None:
        if len(tok) < 2:
            raise LineError("FLASER without a beam count")
        n = _count(tok[1], "FLASER beam count")
        if len(tok) != n + 11:
            raise LineError(f"FLASER with {n} beams needs {n + 11} fields, got {len(tok)}")
        r = _floats(tok[2 : 2 + n], "FLASER ranges", finite=False)
        v = _floats(tok[2 + n : 8 + n] + [tok[8 + n], tok[10 + n]], "FLASER pose/time")
        if self.geometry.setdefault("FLASER", (n,)) != (n,):
            raise LineError(f"FLASER has {n} beams, earlier ones {self.geometry['FLASER'][0]}")
        self.scans["FLASER"].append((r, v[3:6], v[6], v[7], v[0:3]))

    def _robotlaser(self, tok: list[str]) -> None:
        if len(tok) < 10:
            raise LineError("ROBOTLASER1 too short")
        head = _floats(tok[2:7], "ROBOTLASER1 header")
        n = _count(tok[8], "ROBOTLASER1 beam count")
        if len(tok) < 10 + n:
            raise LineError("ROBOTLASER1 too short for its beam count")
        m = _count(tok[9 + n], "ROBOTLASER1 remission count")
        if len(tok) != n + m + 24:
            raise LineError(
                f"ROBOTLASER1 with {n} beams and {m} remissions needs {n + m + 24} "
                f"fields, got {len(tok)}"
            )
        r = _floats(tok[9 : 9 + n], "ROBOTLASER1 ranges", finite=False)
        k = 10 + n + m
        v = _floats(tok[k : k + 6] + [tok[k + 11], tok[k + 13]], "ROBOTLASER1 pose/time")
        geo = (n, head[0], head[2], head[3])
        if self.geometry.setdefault("ROBOTLASER1", geo) != geo:
            raise LineError("ROBOTLASER1 beam geometry differs from earlier messages")
        laser, robot = v[0:3], v[3:6]
        if self.rl_mount is None:
            self.rl_mount = between(robot, laser)
        self.scans["ROBOTLASER1"].append((r, robot, v[6], v[7], laser))


def read_carmen(
    path: str | os.PathLike[str],
    *,
    message: str = "auto",
    on_error: str = "raise",
    max_range: float | None = None,
    angular_resolution: float | None = None,
) -> LaserLog:
    """Read a CARMEN log into a :class:`LaserLog`.

    Args:
        path: the log, plain text or gzip (detected by content).
        message: which laser messages make the scans: ``"FLASER"``, ``"ROBOTLASER1"`` or
            ``"auto"`` (FLASER when the log has any, else ROBOTLASER1).
        on_error: ``"raise"``: a malformed line raises :class:`InvalidInputError` naming its
            line number; ``"skip"``: it is skipped and its number is listed in
            ``log.skipped_lines``.
        max_range: the valid range limit in m. Defaults to the message's ``max_range`` for
            ROBOTLASER1 and to 81.8 m for FLASER (the SICK codes 81.83 and 81.91 are no return).
        angular_resolution: FLASER beam spacing in deg for beam counts without a convention
            (see :func:`carmen_flaser_angles`).

    Returns:
        The log, with ``times`` the ``ipc_timestamp`` of each scan (the clock of the
        benchmark relations files) and ``odometry`` the odom-frame robot pose of each scan:
        FLASER's second pose triple, ROBOTLASER1's robot pose. Range conversions: FLASER
        values >= 81.8 m (SICK's 81.83 and 81.91 no-return codes), values <= 0 and NaN become ``+inf``;
        ROBOTLASER1 values >= its ``max_range``, values <= 0 and NaN become ``+inf``. A
        non-finite pose or time makes the line malformed.
        ``log.extra`` holds ``logger_times (N,)`` s, ``poses (N, 3)`` (FLASER's first
        triple / ROBOTLASER1's laser pose, world frame of the logger) and the ODOM messages as
        ``odom_times (M,)`` s (ipc) and ``odom_poses (M, 3)``. ``log.mount`` is the laser pose on
        the robot: ``(robot_frontlaser_offset, 0, 0)`` for FLASER, the laser pose relative to
        the robot pose for ROBOTLASER1. ``log.beam_times`` is the interlaced SICK timing of
        :func:`sick_interlaced_beam_times` for 0.5 deg FLASER scans, else ``None``.
    """
    check_on_error(on_error)
    if message not in ("auto", "FLASER", "ROBOTLASER1"):
        raise InvalidInputError(f"message must be 'auto', 'FLASER' or 'ROBOTLASER1', got {message!r}")
    records = _Records()
    skipped: list[int] = []
    for lineno, tok in numbered_lines(path):
        try:
            records.add(tok)
        except LineError as exc:
            if on_error == "raise":
                raise line_error(path, lineno, str(exc)) from None
            skipped.append(lineno)
    scans, geometry = records.scans, records.geometry
    odom_t, odom_p, front_offset, rl_mount = records.odom_t, records.odom_p, records.front_offset, records.rl_mount

    if message == "auto":
        message = "FLASER" if scans["FLASER"] else "ROBOTLASER1"
    rows = scans[message]
    if not rows:
        raise InvalidInputError(f"{Path(path).name}: no {message} messages")
    ranges = np.stack([row[0] for row in rows])
    if message == "FLASER":
        n = geometry["FLASER"][0]
        angles = carmen_flaser_angles(n, angular_resolution)
        limit = SICK_NO_RETURN if max_range is None else float(max_range)
        ranges[~(ranges < SICK_NO_RETURN) | (ranges <= 0)] = np.inf
        mount = np.array([front_offset, 0.0, 0.0])
        interlaced = n in (360, 361) and angular_resolution in (None, 0.5)
        beam_times = sick_interlaced_beam_times(n) if interlaced else None
    else:
        n, start, res, rmax = geometry["ROBOTLASER1"]
        angles = start + res * np.arange(n)
        limit = rmax if max_range is None else float(max_range)
        ranges[~(ranges < rmax) | (ranges <= 0)] = np.inf
        mount = rl_mount if rl_mount is not None else np.zeros(3)
        beam_times = None
    return LaserLog(
        Path(path).name.split(".")[0],
        times=np.array([row[2] for row in rows]),
        ranges=ranges,
        angles=angles,
        max_range=limit,
        odometry=np.stack([row[1] for row in rows]),
        mount=mount,
        beam_times=beam_times,
        skipped_lines=skipped,
        extra={
            "logger_times": np.array([row[3] for row in rows]),
            "poses": np.stack([row[4] for row in rows]),
            "odom_times": np.array(odom_t),
            "odom_poses": np.array(odom_p).reshape(-1, 3),
        },
    )
