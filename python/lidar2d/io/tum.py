"""TUM trajectory files: one pose per line, ``t x y z qx qy qz qw`` (s, m, unit quaternion).

Planar poses ``(x, y, theta)`` are written with ``z = 0`` and a rotation about z; reading
takes the yaw of the quaternion (``#`` lines are comments). A log without a clock (DP-SLAM)
gives a file whose ``t`` counts scans: its header says so (:data:`NO_CLOCK`), and
:func:`tum_has_clock` reads it back.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array
from ..errors import InvalidInputError
from ._text import line_error, numbered_lines

NO_CLOCK = "# no clock in the log: t is the scan index, not a time"


def write_tum(path: str | os.PathLike[str], times: Any, poses: Any, *, clock: bool = True) -> None:
    """Write ``times (N,)`` s and ``poses (N, 3)`` (world frame, m, rad) as a TUM file.

    ``clock=False`` says in the header that ``times`` only count scans.
    """
    t = as_float_array(times, "times", 1)
    p = as_float_array(poses, "poses", 2)
    if p.shape != (t.shape[0], 3):
        raise InvalidInputError(f"poses must have shape ({t.shape[0]}, 3), got {p.shape}")
    half = 0.5 * p[:, 2]
    zeros = np.zeros_like(half)
    table = np.column_stack([t, p[:, 0], p[:, 1], zeros, zeros, zeros, np.sin(half), np.cos(half)])
    with Path(path).open("w", encoding="ascii") as fh:
        fh.write("# t x y z qx qy qz qw\n")
        if not clock:
            fh.write(NO_CLOCK + "\n")
        for row in table:
            fh.write(f"{row[0]:.6f} " + " ".join(f"{v:.9g}" for v in row[1:]) + "\n")


def tum_has_clock(path: str | os.PathLike[str]) -> bool:
    """False when the file's header says its ``t`` counts scans (see :func:`write_tum`)."""
    with Path(path).open(encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            if line.rstrip("\n") == NO_CLOCK:
                return False
    return True


def read_tum(path: str | os.PathLike[str]) -> tuple[FloatArray, FloatArray]:
    """Read a TUM file: ``(times (N,) s, poses (N, 3) (x, y, yaw))``; a bad line raises."""
    rows = []
    for lineno, tok in numbered_lines(path):
        try:
            if len(tok) != 8:
                raise ValueError(f"needs 8 fields (t x y z qx qy qz qw), got {len(tok)}")
            row = np.array(tok, dtype=np.float64)
            if not np.isfinite(row).all():
                raise ValueError(f"field {int(np.flatnonzero(~np.isfinite(row))[0])} is not a finite number")
            rows.append(row)
        except ValueError as exc:
            raise line_error(path, lineno, str(exc)) from None
    if not rows:
        raise InvalidInputError(f"{Path(path).name}: no poses")
    a = np.stack(rows)
    qx, qy, qz, qw = a[:, 4], a[:, 5], a[:, 6], a[:, 7]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return a[:, 0].copy(), np.column_stack([a[:, 1], a[:, 2], yaw])
