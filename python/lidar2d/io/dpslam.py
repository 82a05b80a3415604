"""Reader of DP-SLAM logs (``loop5.log``): ``Odometry x y theta`` / ``Laser n r..`` line pairs.

Odometry is in m and rad (odom frame); ranges are in m on beams from -90 to +90 deg at 1 deg
(181 beams) or, for other counts, spread evenly over those 180 deg. The log has no timestamps.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ._text import line_error, numbered_lines
from .laserlog import LaserLog, check_on_error

#: Ranges from 8.18 m up are "no return": loop5 holds 8.183 (6468 times), 8.187 (186) and
#: 8.191 (72, the SICK 8 m mode's 8191 mm) in beams that keep exactly that value while the
#: robot drives towards them (the far end of a corridor); no other value above 8.178 occurs.
#: Kept as returns they form an arc that travels with the robot and holds ICP back.
NO_RETURN = 8.18
MAX_RANGE = 8.18


def read_dpslam(path: str | os.PathLike[str], *, on_error: str = "raise") -> LaserLog:
    """Read a DP-SLAM log into a :class:`LaserLog`.

    Each ``Laser`` line becomes a scan whose odometry is the latest ``Odometry`` line before
    it. ``times`` are the scan indices (the format has no clock: 1 "s" per scan). Ranges at or
    above 8.18 m (the saturation codes 8.183, 8.187 and 8.191), values <= 0 and NaN become
    ``+inf``. Malformed lines (a
    bad field count, a non-numeric field, a non-finite odometry, a beam count that changes, a
    ``Laser`` before any ``Odometry``) raise naming the line, or with ``on_error="skip"`` are
    skipped and listed in ``log.skipped_lines``.
    """
    check_on_error(on_error)
    odom: np.ndarray | None = None
    poses, rows, skipped = [], [], []
    beams: int | None = None
    for lineno, tok in numbered_lines(path):
        try:
            if tok[0] == "Odometry":
                if len(tok) != 4:
                    raise ValueError(f"Odometry needs 4 fields, got {len(tok)}")
                pose = np.array(tok[1:4], dtype=np.float64)
                if not np.isfinite(pose).all():
                    raise ValueError("non-finite Odometry")
                odom = pose
            elif tok[0] == "Laser":
                n = int(tok[1]) if len(tok) > 1 else -1
                if n < 1 or len(tok) != n + 2:
                    raise ValueError(f"Laser needs a beam count and that many ranges, got {len(tok)} fields")
                if beams is not None and n != beams:
                    raise ValueError(f"Laser has {n} beams, earlier ones {beams}")
                if odom is None:
                    raise ValueError("Laser before any Odometry line")
                rows.append(np.array(tok[2:], dtype=np.float64))
                poses.append(odom)
                beams = n
            else:
                raise ValueError(f"unknown line type {tok[0]!r}")
        except ValueError as exc:
            if on_error == "raise":
                raise line_error(path, lineno, str(exc)) from None
            skipped.append(lineno)
    if not rows or beams is None:
        raise line_error(path, 0, "no Laser lines")
    ranges = np.stack(rows)
    ranges[~(ranges < NO_RETURN) | (ranges <= 0)] = np.inf
    return LaserLog(
        Path(path).stem,
        times=np.arange(len(rows), dtype=np.float64),
        ranges=ranges,
        angles=np.deg2rad(np.linspace(-90.0, 90.0, beams)),
        max_range=MAX_RANGE,
        odometry=np.stack(poses),
        skipped_lines=skipped,
        has_clock=False,
    )
