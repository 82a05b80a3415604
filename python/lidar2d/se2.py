"""SE(2) geometry: poses ``(x, y, theta)`` (m, m, rad) and the points they move.

The one copy for the package; the Rust core's is ``rust/core/src/se2.rs`` (its ``wrap`` and
``transform`` are the same operations in the same order as here, so they give the same bits).
Every function takes one pose as a ``(3,)`` array, tuple or list, or many as an ``(N, 3)``
array (broadcast against each other).

- ``wrap(theta)``: angles into ``[-pi, pi)``.
- ``compose(a, b)``: ``a ⊕ b``, pose ``b`` (given in the frame of ``a``) in ``a``'s parent;
  its angle is ``atan2(sin, cos)`` of the sum, in ``(-pi, pi]``.
- ``inverse(a)``: ``a^-1``, the parent frame's pose in the frame of ``a``; its angle is
  ``-theta`` exactly (the inverse of the inverse has the same angle).
- ``between(a, b)``: ``a^-1 ⊕ b`` computed directly (``R_a^T (t_b - t_a)``,
  ``wrap(theta_b - theta_a)``): pose ``b`` in the frame of ``a``, a relative pose, an odometry
  increment, a pose-graph edge measurement.
- ``transform_points(pose, points)``: ``(N, 2)`` points of a frame in its parent.

``compose(inverse(a), b)`` is the pose ``between(a, b)`` but for the last bits (and ``pi``
against ``-pi``). :class:`~lidar2d.Slam` composes it that way, as it always has: its
trajectories are fingerprinted bit for bit (``tools/fingerprint.py``) and a last-bit change
moves which loop closures pass their gates on a long log.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._validate import FloatArray

_TAU = 2.0 * math.pi


def wrap(theta: Any) -> Any:
    """Angles (rad) wrapped into ``[-pi, pi)``: a float for a float, else an array.

    ``pi`` (and a remainder that rounds up to a full turn) maps to ``-pi``; NaN and infinities
    give NaN.
    """
    if type(theta) is float:
        w = (theta + math.pi) % _TAU - math.pi if math.isfinite(theta) else math.nan
        return -math.pi if w >= math.pi else w
    arr = (np.asarray(theta, dtype=np.float64) + np.pi) % _TAU - np.pi
    return np.where(arr >= np.pi, -np.pi, arr)


def _one(v: Any) -> tuple[float, float, float] | None:
    """The three floats of a single real pose (a ``(3,)`` array, tuple or list), else None:
    one pose with another (SLAM's bookkeeping) takes scalar math, several times faster than
    numpy's on three numbers and the same values."""
    if type(v) is np.ndarray:
        if v.shape == (3,) and v.dtype.kind in "fiu":
            x, y, t = v.tolist()
            return float(x), float(y), float(t)
        return None
    if type(v) in (tuple, list) and len(v) == 3 and all(type(x) in (int, float) for x in v):
        return float(v[0]), float(v[1]), float(v[2])
    return None


def compose(a: Any, b: Any) -> FloatArray:
    """``a ⊕ b``: pose ``b``, given in the frame of pose ``a``, in ``a``'s parent frame."""
    one, other = _one(a), _one(b)
    if one is not None and other is not None and math.isfinite(one[2] + other[2]):
        # (math.sin raises on inf where numpy gives NaN: those take the array path.)
        ax, ay, at = one
        bx, by, bt = other
        t = at + bt
        c, s = math.cos(at), math.sin(at)
        return np.array([ax + c * bx - s * by, ay + s * bx + c * by, np.arctan2(math.sin(t), math.cos(t))])
    p = np.asarray(a, dtype=np.float64)
    o = np.asarray(b, dtype=np.float64)
    cos, sin = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = p[..., 0] + cos * o[..., 0] - sin * o[..., 1]
    y = p[..., 1] + sin * o[..., 0] + cos * o[..., 1]
    th = p[..., 2] + o[..., 2]
    return np.stack(np.broadcast_arrays(x, y, np.arctan2(np.sin(th), np.cos(th))), axis=-1)


def inverse(a: Any) -> FloatArray:
    """``a^-1``: the parent frame's pose in the frame of pose ``a``."""
    one = _one(a)
    if one is not None and math.isfinite(one[2]):
        x, y, t = one
        c, s = math.cos(t), math.sin(t)
        return np.array([-(c * x + s * y), s * x - c * y, -t])
    p = np.asarray(a, dtype=np.float64)
    cos, sin = np.cos(p[..., 2]), np.sin(p[..., 2])
    return np.stack([-(cos * p[..., 0] + sin * p[..., 1]), sin * p[..., 0] - cos * p[..., 1], -p[..., 2]], axis=-1)


def between(a: Any, b: Any) -> FloatArray:
    """``a^-1 ⊕ b``: pose ``b`` expressed in the frame of pose ``a``."""
    one, other = _one(a), _one(b)
    if one is not None and other is not None and math.isfinite(one[2]):
        ax, ay, at = one
        bx, by, bt = other
        c, s = math.cos(at), math.sin(at)
        dx, dy = bx - ax, by - ay
        return np.array([c * dx + s * dy, -s * dx + c * dy, wrap(bt - at)])
    p = np.asarray(a, dtype=np.float64)
    o = np.asarray(b, dtype=np.float64)
    cos, sin = np.cos(p[..., 2]), np.sin(p[..., 2])
    ddx, ddy = o[..., 0] - p[..., 0], o[..., 1] - p[..., 1]
    return np.stack(
        np.broadcast_arrays(cos * ddx + sin * ddy, -sin * ddx + cos * ddy, wrap(o[..., 2] - p[..., 2])), axis=-1
    )


def transform_points(pose: Any, points: FloatArray) -> FloatArray:
    """``(N, 2)`` points (m) of a frame mapped into its parent, the frame's pose being ``pose``."""
    x, y, th = (float(v) for v in pose)
    c, s = np.cos(th), np.sin(th)
    out = np.empty_like(points)
    out[:, 0] = x + c * points[:, 0] - s * points[:, 1]
    out[:, 1] = y + s * points[:, 0] + c * points[:, 1]
    return out
