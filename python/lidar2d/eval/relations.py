"""The relations metric of Kümmerle et al. 2009 ("On measuring the accuracy of SLAM algorithms").

A relations file lists ground-truth relative poses ``t1 t2 x y z roll pitch yaw`` (s, m, rad),
each the pose of the robot at ``t2`` in the frame of the robot at ``t1``. For each relation the
estimated trajectory gives ``T(t1)^-1 T(t2)`` from the poses nearest in time; the error is the
component-wise difference ``delta = (dx, dy, dyaw)`` of that estimate and the relation (the
angle wrapped to [-pi, pi)), as in the benchmark's evaluator. The translational error is
``hypot(dx, dy)`` (m), the rotational error ``|dyaw|`` (deg).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_poses, finite
from ..errors import InvalidInputError
from ..io._text import line_error, numbered_lines
from ..se2 import between, compose, wrap


@dataclass(frozen=True)
class ErrorStats:
    """Summary of one error sequence: mean, sample standard deviation (ddof=1), min, max."""

    mean: float
    std: float
    min: float
    max: float

    @classmethod
    def of(cls, values: np.ndarray) -> ErrorStats:
        """Summarize ``values`` (std is NaN for fewer than two values)."""
        std = float(np.std(values, ddof=1)) if values.size > 1 else float("nan")
        return cls(float(values.mean()), std, float(values.min()), float(values.max()))


@dataclass(frozen=True)
class RelationsError:
    """The relations metric of a trajectory.

    Attributes:
        n: number of relations scored.
        translation: translational error (m).
        rotation: rotational error (deg).
        translation_sq: squared translational error (m²).
        rotation_sq: squared rotational error (deg²).
        translational_errors, rotational_errors: ``(n,)`` per-relation errors (m, deg),
            in the order of the relations file.
        max_time_offset: the largest gap (s) between a relation stamp and the trajectory
            time nearest to it (before any odometry correction), over the relations scored.
        skipped: relations left out because a stamp had no pose (or, with odometry, no
            odometry reading) within ``max_time_difference``.
    """

    n: int
    translation: ErrorStats
    rotation: ErrorStats
    translation_sq: ErrorStats
    rotation_sq: ErrorStats
    translational_errors: FloatArray
    rotational_errors: FloatArray
    max_time_offset: float
    skipped: int = 0

    def summary(self) -> str:
        """One line per error: ``mean +- std [min, max]`` with units."""
        rows = [
            ("translational (m)", self.translation),
            ("rotational (deg)", self.rotation),
            ("translational^2 (m^2)", self.translation_sq),
            ("rotational^2 (deg^2)", self.rotation_sq),
        ]
        left_out = f" ({self.skipped} left out: no pose within the time tolerance)" if self.skipped else ""
        lines = [f"relations: {self.n}{left_out}, max time offset {self.max_time_offset:.6f} s"]
        for name, s in rows:
            lines.append(f"{name:<22} {s.mean:.6f} +- {s.std:.6f}  [min {s.min:.6f}, max {s.max:.6f}]")
        return "\n".join(lines)


def read_relations(path: str | os.PathLike[str]) -> FloatArray:
    """Read a relations file: ``(M, 5)`` rows ``t1 t2 x y yaw`` (s, s, m, m, rad).

    Lines starting with ``#`` are skipped; a line without 8 finite numeric fields raises naming it.
    """
    rows = []
    for lineno, tok in numbered_lines(path):
        try:
            if len(tok) != 8:
                raise ValueError(f"needs 8 fields (t1 t2 x y z roll pitch yaw), got {len(tok)}")
            v = np.array(tok, dtype=np.float64)
            if not np.isfinite(v).all():
                raise ValueError(f"field {int(np.flatnonzero(~np.isfinite(v))[0])} is not a finite number")
        except ValueError as exc:
            raise line_error(path, lineno, str(exc)) from None
        rows.append(v[[0, 1, 2, 3, 7]])
    if not rows:
        raise InvalidInputError(f"{Path(path).name}: no relations")
    return np.stack(rows)


def relative_poses(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``(N, 3)`` relative poses ``first^-1 · second`` of ``(N, 3)`` poses (in the first's frame)."""
    return between(first, second)


def _nearest(times: np.ndarray, stamps: np.ndarray) -> np.ndarray:
    k = np.searchsorted(times, stamps).clip(1, len(times) - 1)
    left_closer = np.abs(stamps - times[k - 1]) <= np.abs(times[k] - stamps)
    return np.where(left_closer, k - 1, k)


def _shift_by_odometry(
    t: np.ndarray, p: np.ndarray, idx: np.ndarray, stamps: np.ndarray,
    odometry: tuple[Any, Any], gap: float,
) -> np.ndarray:
    """Poses at ``stamps``: the nearest pose, moved by the odometry increment from its time to
    the stamp when it is more than ``gap`` s away (step 2 of the Freiburg evaluator)."""
    ot = as_float_array(odometry[0], "odometry times", 1)
    op = as_float_array(odometry[1], "odometry poses", 2)
    if op.shape != (ot.shape[0], 3) or ot.shape[0] < 2 or np.any(np.diff(ot) < 0):
        raise InvalidInputError("odometry must be (times (M,) non-decreasing, poses (M, 3)), M >= 2")
    out = p[idx].copy()
    far = np.abs(t[idx] - stamps) > gap
    if far.any():
        a, b = op[_nearest(ot, t[idx][far])], op[_nearest(ot, stamps[far])]
        out[far] = compose(out[far], relative_poses(a, b))
    return out


def relations_error(
    times: Any,
    poses: Any,
    relations: Any,
    *,
    odometry: tuple[Any, Any] | None = None,
    max_gap: float = 0.1,
    max_time_difference: float | None = None,
) -> RelationsError:
    """Score a trajectory with the Kümmerle et al. 2009 relations metric.

    Args:
        times: ``(N,)`` s, increasing: the time of each pose, on the clock of the relations
            (for CARMEN logs the ``ipc_timestamp``, i.e. :attr:`LaserLog.times`).
        poses: ``(N, 3)`` estimated robot poses ``(x, y, theta)`` (any fixed world frame).
        relations: a relations file path, or an ``(M, 5)`` array ``t1 t2 x y yaw``.
        odometry: optional ``(times (K,), poses (K, 3))`` odom-frame odometry; a relation stamp
            more than ``max_gap`` s from the nearest pose then uses that pose moved by the
            odometry increment between the two times, as the benchmark's evaluator does for
            trajectories with fewer poses than scans (e.g. keyframes only).
        max_gap: see ``odometry`` (s).
        max_time_difference: when given (s), relations with a stamp farther than this from
            the nearest pose (with ``odometry``: the nearest odometry reading) are left out
            and counted in ``skipped``, as evo leaves unmatched poses out.

    Each relation stamp takes the pose nearest in time. Returns a :class:`RelationsError`
    with mean and sample std of translational (m) and rotational (deg) errors and of their
    squares, plus N, min and max.
    """
    t = as_float_array(times, "times", 1)
    p = as_poses(poses, "poses")
    if p.shape != (t.shape[0], 3):
        raise InvalidInputError(f"poses must have shape ({t.shape[0]}, 3), got {p.shape}")
    if t.shape[0] < 2:
        raise InvalidInputError("times needs at least two poses")
    if np.any(np.diff(t) < 0):
        raise InvalidInputError("times must be non-decreasing")
    gap = finite(max_gap, "max_gap", nonnegative=True)
    if isinstance(relations, (str, os.PathLike)):
        rel = read_relations(relations)
    else:
        rel = as_float_array(relations, "relations", 2)
        if rel.shape[1] != 5 or rel.shape[0] == 0:
            raise InvalidInputError(f"relations must have shape (M, 5), got {rel.shape}")
    skipped = 0
    if max_time_difference is not None:
        tol = finite(max_time_difference, "max_time_difference", nonnegative=True)
        clock = t if odometry is None else as_float_array(odometry[0], "odometry times", 1)
        near = [np.abs(clock[_nearest(clock, rel[:, c])] - rel[:, c]) <= tol for c in (0, 1)]
        keep = near[0] & near[1]
        skipped = int((~keep).sum())
        if not keep.any():
            raise InvalidInputError(
                f"no relation has poses within {tol} s at both stamps (relations span "
                f"{rel[:, :2].min():.3f}-{rel[:, :2].max():.3f} s, poses {t[0]:.3f}-{t[-1]:.3f} s)"
            )
        rel = rel[keep]
    i1, i2 = _nearest(t, rel[:, 0]), _nearest(t, rel[:, 1])
    offset = max(np.abs(t[i1] - rel[:, 0]).max(), np.abs(t[i2] - rel[:, 1]).max())
    if odometry is None:
        p1, p2 = p[i1], p[i2]
    else:
        p1 = _shift_by_odometry(t, p, i1, rel[:, 0], odometry, gap)
        p2 = _shift_by_odometry(t, p, i2, rel[:, 1], odometry, gap)
    delta = relative_poses(p1, p2) - rel[:, 2:5]
    trans = np.hypot(delta[:, 0], delta[:, 1])
    rot = np.rad2deg(np.abs(wrap(delta[:, 2])))
    return RelationsError(
        n=int(rel.shape[0]),
        translation=ErrorStats.of(trans),
        rotation=ErrorStats.of(rot),
        translation_sq=ErrorStats.of(trans**2),
        rotation_sq=ErrorStats.of(rot**2),
        translational_errors=trans,
        rotational_errors=rot,
        max_time_offset=float(offset),
        skipped=skipped,
    )
