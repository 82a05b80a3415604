"""Reader of BreezySLAM's ``.dat`` logs (the Colorado School of Mines rover, ``exp1.dat``).

Each line: token 0 the time in µs, tokens 2 and 3 the left and right wheel encoder counts,
tokens 24..705 the 682 ranges in mm of a Hokuyo URG-04LX spanning 240 deg (token 706 and the
other tokens are not used). The robot geometry is the one of BreezySLAM's ``examples/mines.py``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..se2 import wrap
from ._text import line_error, numbered_lines
from .laserlog import LaserLog, check_on_error

#: Wheel radius (m), half axle length (m) and laser offset ahead of the axle (m) of mines.py.
WHEEL_RADIUS = 0.077
HALF_AXLE = 0.165
LASER_OFFSET = 0.145
#: mines.py turns encoder counts into wheel degrees as ``ticks * 180 / 2000``.
DEGREES_PER_TICK = 180.0 / 2000.0
#: URG-04LX: 682 beams over 240 deg, 5.6 m specified range; counts below 20 mm are error codes.
BEAMS = 682
FIELD_OF_VIEW_DEG = 240.0
MAX_RANGE = 5.6
MIN_VALID_MM = 20.0
#: s per step of the URG-04LX mirror: 1024 steps in one 100 ms revolution.
STEP_TIME = 0.1 / 1024
_FIRST_RANGE = 24


def wheel_odometry(left_ticks: np.ndarray, right_ticks: np.ndarray) -> np.ndarray:
    """Integrate wheel encoder counts into ``(N, 3)`` odom-frame poses (m, m, rad).

    This follows BreezySLAM's ``WheeledRobot.computePoseChange`` with the mines.py geometry:
    between two readings the wheels turn ``dl, dr`` (rad, from ``ticks * 180 / 2000`` deg),
    the robot moves forward ``R * (dl + dr)`` and turns ``(R / L) * (dr - dl)`` with
    ``R = 77 mm`` and ``L = 165 mm`` the half axle (BreezySLAM's formulas, without the usual
    factor 1/2, which together with the 180/2000 scale amounts to 2000 ticks per wheel turn).
    The motion is integrated at the mid-point heading; the first pose is ``(0, 0, 0)``.
    """
    dl = np.deg2rad(np.diff(np.asarray(left_ticks, dtype=np.float64)) * DEGREES_PER_TICK)
    dr = np.deg2rad(np.diff(np.asarray(right_ticks, dtype=np.float64)) * DEGREES_PER_TICK)
    ds = WHEEL_RADIUS * (dl + dr)
    dth = (WHEEL_RADIUS / HALF_AXLE) * (dr - dl)
    theta = np.concatenate([[0.0], np.cumsum(dth)])
    mid = theta[:-1] + 0.5 * dth
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    return np.column_stack([x, y, wrap(theta)])


def read_breezyslam(path: str | os.PathLike[str], *, on_error: str = "raise") -> LaserLog:
    """Read a BreezySLAM ``.dat`` log into a :class:`LaserLog`.

    ``times`` are the µs stamps in s; ``odometry`` comes from the wheel encoders
    (:func:`wheel_odometry`); ``mount`` is the laser 145 mm ahead of the wheel axle.
    Beam ``i`` points at ``-120 deg + i * 240 deg / 681`` (counter-clockwise, the Hokuyo scan
    order). Ranges are converted from mm to m; counts below 20 mm (0 = no return, 1..19 the
    URG error codes) become ``+inf``. ``beam_times`` follow the sweep: one mirror step
    (97.7 µs) per beam, 66.5 ms from the first beam to the last, centred on the scan's time
    (a robot at 0.3 m/s moves 2 cm during it). A line with fewer than 706 tokens or a non-numeric
    or non-finite (``nan``, ``inf``) token among them is malformed: ``on_error="raise"`` names it, ``"skip"`` lists it in
    ``log.skipped_lines``.
    """
    check_on_error(on_error)
    need = _FIRST_RANGE + BEAMS
    times, left, right, rows, skipped = [], [], [], [], []
    for lineno, tok in numbered_lines(path):
        try:
            if len(tok) < need:
                raise ValueError(f"needs at least {need} fields, got {len(tok)}")
            vals = np.array(tok[:need], dtype=np.float64)
            if not np.isfinite(vals).all():
                raise ValueError(f"field {int(np.flatnonzero(~np.isfinite(vals))[0])} is not a finite number")
        except ValueError as exc:
            if on_error == "raise":
                raise line_error(path, lineno, str(exc)) from None
            skipped.append(lineno)
            continue
        times.append(vals[0] * 1e-6)
        left.append(vals[2])
        right.append(vals[3])
        rows.append(vals[_FIRST_RANGE:need])
    if not rows:
        raise line_error(path, 0, "no scans")
    ranges = np.stack(rows) * 1e-3
    ranges[ranges < MIN_VALID_MM * 1e-3] = np.inf
    half = math.radians(FIELD_OF_VIEW_DEG) / 2
    return LaserLog(
        Path(path).stem,
        times=np.array(times),
        ranges=ranges,
        angles=np.linspace(-half, half, BEAMS),
        max_range=MAX_RANGE,
        odometry=wheel_odometry(np.array(left), np.array(right)),
        mount=(LASER_OFFSET, 0.0, 0.0),
        beam_times=(np.arange(BEAMS) - (BEAMS - 1) / 2) * STEP_TIME,
        skipped_lines=skipped,
        extra={"encoders": np.column_stack([left, right])},
    )
