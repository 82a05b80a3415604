"""Input validation shared by the public API.

Each helper converts what converts safely (lists, int or float32 arrays) into a fresh,
C-contiguous float64 array and raises :class:`~lidar2d.errors.InvalidInputError` naming the
argument otherwise. The caller's array is never modified.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InvalidInputError

FloatArray = NDArray[np.float64]


def as_float_array(value: Any, name: str, ndim: int, allow_nonfinite: bool = False) -> FloatArray:
    """Return ``value`` as a new float64 array of ``ndim`` dimensions."""
    try:
        given = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidInputError(f"{name} must be numeric: {exc}") from None
    # Strings would be parsed, complex numbers cut to their real part: both are refused.
    if given.dtype.kind not in "biuf":
        raise InvalidInputError(f"{name} must be a numeric array, got dtype {given.dtype}")
    arr = np.array(given, dtype=np.float64, copy=True, order="C")
    if arr.ndim != ndim:
        raise InvalidInputError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not allow_nonfinite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(f"{name} must be finite; {name}{list(bad)} = {arr[tuple(bad)]}")
    return arr


#: Largest magnitude (m) of a point's or a pose's coordinate. Inside it the float64 geometry
#: of the core (squared distances, grid cells, shape fits) neither overflows nor runs out of
#: cells, with sub-micrometre resolution left; no robot's map comes near it.
MAX_COORDINATE = 1e9


def _check_extent(arr: FloatArray, name: str) -> None:
    big = np.abs(arr) > MAX_COORDINATE
    big &= np.isfinite(arr)
    if big.any():
        bad = np.argwhere(big)[0]
        raise InvalidInputError(
            f"{name} must lie within +-{MAX_COORDINATE:g} m; {name}{list(bad)} = {arr[tuple(bad)]}"
        )


def as_points(value: Any, name: str = "points", allow_nonfinite: bool = False) -> FloatArray:
    """Return ``value`` as a new ``(N, 2)`` float64 array (an empty input gives ``(0, 2)``)
    of coordinates within :data:`MAX_COORDINATE`."""
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    arr = as_float_array(value, name, 2, allow_nonfinite)
    if arr.shape[1] != 2:
        raise InvalidInputError(f"{name} must have shape (N, 2), got {arr.shape}")
    _check_extent(arr, name)
    return arr


def as_pose(value: Any, name: str = "pose") -> FloatArray:
    """Return a finite pose ``(x, y, theta)`` (m, m, rad) as a float64 array of shape (3,),
    its position within :data:`MAX_COORDINATE`."""
    # The common case, a float64 (3,) array (a row of a log's odometry, a pose SLAM
    # computed), checked on its three floats: numpy's reductions cost more than that here.
    # Anything else, or a bad value, takes the general path and its error.
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (3,):
        x, y, t = value.tolist()
        if abs(x) <= MAX_COORDINATE and abs(y) <= MAX_COORDINATE and math.isfinite(t):
            return value.copy()
    arr = as_float_array(value, name, 1)
    if arr.shape != (3,):
        raise InvalidInputError(f"{name} must be (x, y, theta), got shape {arr.shape}")
    _check_extent(arr[:2], name)
    return arr


def as_poses(value: Any, name: str = "poses") -> FloatArray:
    """Return finite poses ``(N, 3)`` (m, m, rad) as a new float64 array, positions within
    :data:`MAX_COORDINATE`."""
    arr = as_float_array(value, name, 2)
    if arr.shape[1] != 3:
        raise InvalidInputError(f"{name} must have shape (N, 3), got {arr.shape}")
    _check_extent(arr[:, :2], name)
    return arr


def finite(value: Any, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, optionally > 0 or >= 0."""
    if isinstance(value, (bool, str, bytes)):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {x}")
    if positive and x <= 0:
        raise InvalidInputError(f"{name} must be > 0, got {x}")
    if nonnegative and x < 0:
        raise InvalidInputError(f"{name} must be >= 0, got {x}")
    return x


def integer(value: Any, name: str, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int (integral floats accepted), optionally >= ``minimum``."""
    if isinstance(value, bool):
        raise InvalidInputError(f"{name} must be an integer, got a bool")
    if isinstance(value, (int, np.integer)) or (isinstance(value, (float, np.floating)) and float(value).is_integer()):
        n = int(value)
    else:
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and n < minimum:
        raise InvalidInputError(f"{name} must be >= {minimum}, got {n}")
    return n
