"""Recorded odometry checked for values no robot produces, and resampled at scan times.

Real odometry streams carry corrupt messages: the OKO robot's bag holds positions of 1e22 to
1e32 m, and single fields zeroed or turned into denormals (a 0.55 m excursion and back in
0.4 s, a heading that snaps to 0 and back). Fed to SLAM as motion predictions they would
move the trajectory, so they are flagged here and the scans take their odometry from the
plausible messages around them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, as_float_array, finite
from ..errors import InvalidInputError
from ..se2 import compose, inverse, wrap

#: |x| or |y| beyond this (m) is a corrupt value, not a place (1000 km).
MAX_POSITION = 1e6

# Steps smaller than these (m, rad) are never called a jump: odometry quantisation and noise.
_STEP_FLOOR = (0.01, 0.01)
# A message is a spike when one of the next few, within this time (s), comes back.
_SPIKE_LOOKAHEAD = (3, 1.0)
# Consecutive messages that agree with each other but not with the past: an odometry reset.
_RESET_RUN = 3


@dataclass(frozen=True)
class OdometryCheck:
    """Which odometry messages are implausible, and why.

    Attributes:
        implausible: ``(M,)`` bool, True for a message to drop.
        bad_value: ``(M,)`` bool, a non-finite value or a position beyond :data:`MAX_POSITION`.
        jump: ``(M,)`` bool, faster than ``max_speed`` / ``max_turn_rate`` from the last
            plausible message.
        spike: ``(M,)`` bool, a step of more than ``spike`` that one of the next three
            messages (within 1 s) undoes by at least half: an excursion no robot makes.
        resets: indices of messages where the odometry restarted (three consecutive messages
            agreeing with each other and all too far from the last plausible one); motion
            across a reset is taken as zero.
    """

    implausible: NDArray[np.bool_]
    bad_value: NDArray[np.bool_]
    jump: NDArray[np.bool_]
    spike: NDArray[np.bool_]
    resets: list[int]

    @property
    def count(self) -> int:
        """Number of implausible messages."""
        return int(self.implausible.sum())

    def summary(self) -> str:
        """E.g. ``"54 of 1190 (8 non-finite or beyond 1e6 m, 3 jumps, 43 spikes)"``."""
        return (
            f"{self.count} of {self.implausible.shape[0]} ({int(self.bad_value.sum())} non-finite or beyond "
            f"{MAX_POSITION:.0e} m, {int(self.jump.sum())} jumps, {int(self.spike.sum())} spikes)"
        )


def check_odometry(
    times: Any,
    poses: Any,
    *,
    max_speed: float = 3.0,
    max_turn_rate: float = 2 * math.pi,
    spike: tuple[float, float] = (0.05, 0.1),
) -> OdometryCheck:
    """Flag implausible odometry messages.

    Args:
        times: ``(M,)`` s, non-decreasing (a message at the stamp of the previous plausible one
            is a jump unless it repeats its pose).
        poses: ``(M, 3)`` odom-frame poses ``(x, y, theta)`` (m, rad); may hold NaN or inf.
        max_speed: m/s, and ``max_turn_rate``: rad/s: no robot moves faster between two
            stamps (plus 1 cm / 0.01 rad of noise).
        spike: ``(m, rad)``: the smallest excursion called a spike when it comes back.

    Returns:
        An :class:`OdometryCheck`.
    """
    t = as_float_array(times, "times", 1)
    p = as_float_array(poses, "poses", 2, allow_nonfinite=True)
    if p.shape != (t.shape[0], 3):
        raise InvalidInputError(f"poses must have shape ({t.shape[0]}, 3), got {p.shape}")
    if np.any(np.diff(t) < 0):
        k = int(np.flatnonzero(np.diff(t) < 0)[0]) + 1
        raise InvalidInputError(f"odometry times must be non-decreasing; message {k} is {t[k]:.9f} s after {t[k - 1]:.9f} s")
    vmax = finite(max_speed, "max_speed", positive=True)
    wmax = finite(max_turn_rate, "max_turn_rate", positive=True)
    spike_m, spike_rad = (finite(v, "spike", positive=True) for v in spike)
    m = t.shape[0]
    bad_value = ~np.isfinite(p).all(axis=1) | (np.abs(p[:, :2]) > MAX_POSITION).any(axis=1)
    jump = np.zeros(m, dtype=bool)
    spiked = np.zeros(m, dtype=bool)
    candidates = [int(i) for i in np.flatnonzero(~bad_value)]

    def too_fast(a: int, b: int) -> bool:
        dt = abs(t[b] - t[a])
        d = math.hypot(p[b, 0] - p[a, 0], p[b, 1] - p[a, 1])
        turn = abs(float(wrap(p[b, 2] - p[a, 2])))
        return d > vmax * dt + _STEP_FLOOR[0] or turn > wmax * dt + _STEP_FLOOR[1]

    def comes_back(a: int, i: int, later: list[int]) -> bool:
        d = math.hypot(p[i, 0] - p[a, 0], p[i, 1] - p[a, 1])
        turn = abs(float(wrap(p[i, 2] - p[a, 2])))
        for j in later:
            if t[j] - t[i] > _SPIKE_LOOKAHEAD[1]:
                break
            back = math.hypot(p[j, 0] - p[a, 0], p[j, 1] - p[a, 1])
            back_turn = abs(float(wrap(p[j, 2] - p[a, 2])))
            if (d > spike_m and back < 0.5 * d) or (turn > spike_rad and back_turn < 0.5 * turn):
                return True
        return False

    resets: list[int] = []
    last: int | None = None
    for k, i in enumerate(candidates):
        if last is None:
            last = i
            continue
        later = candidates[k + 1 : k + 1 + _SPIKE_LOOKAHEAD[0]]
        if too_fast(last, i):
            run = candidates[k : k + _RESET_RUN]
            smooth = not any(too_fast(a, b) for a, b in itertools.pairwise(run))
            if len(run) == _RESET_RUN and smooth and all(too_fast(last, b) for b in run):
                resets.append(i)
                last = i
            else:
                jump[i] = True
        elif comes_back(last, i, later):
            spiked[i] = True
        else:
            last = i
    return OdometryCheck(np.asarray(bad_value | jump | spiked), np.asarray(bad_value), jump, spiked, resets)


def odometry_at(times: FloatArray, poses: FloatArray, check: OdometryCheck, stamps: FloatArray) -> FloatArray:
    """Odometry poses ``(N, 3)`` at ``stamps`` (s) from the plausible messages of ``check``.

    Linear in x, y and the unwrapped heading between the two plausible messages around each
    stamp; a stamp before the first or after the last takes that message's pose. Motion across
    a reset is zero: the poses after it are moved to continue from the pose before it.
    """
    keep = np.flatnonzero(~check.implausible)
    if keep.size == 0:
        raise InvalidInputError("no plausible odometry message")
    t = times[keep]
    p = poses[keep].copy()
    for r in check.resets:
        j = int(np.searchsorted(keep, r))
        if j == 0:
            continue
        # correction ⊕ p[j] = p[j - 1]: every later pose is moved by the same correction.
        p[j:] = compose(compose(p[j - 1], inverse(p[j])), p[j:])
    heading = np.unwrap(p[:, 2])
    out = np.column_stack([np.interp(stamps, t, p[:, 0]), np.interp(stamps, t, p[:, 1]), np.interp(stamps, t, heading)])
    out[:, 2] = wrap(out[:, 2])
    return out
