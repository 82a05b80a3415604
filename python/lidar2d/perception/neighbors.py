"""Exact k-nearest-neighbour queries in the plane (a 2-d tree in the Rust core)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_points, integer
from ..errors import InvalidInputError


def knn(points: Any, queries: Any, k: int) -> tuple[FloatArray, NDArray[np.int64]]:
    """The ``k`` nearest ``points`` of each query, nearest first.

    Args:
        points: ``(N, 2)`` float64 points (m), any frame; must be finite.
        queries: ``(Q, 2)`` float64 query points in the same frame.
        k: number of neighbours, ``1 <= k <= N``.

    Returns:
        ``(distances, indices)``, both ``(Q, k)``: Euclidean distances (m) and int64 indices
        into ``points``. Equal distances are ordered by index, so results are deterministic.
        A query that coincides with a point finds that point at distance 0.
    """
    pts = as_points(points, "points")
    qs = as_points(queries, "queries")
    k = integer(k, "k", minimum=1)
    if k > pts.shape[0]:
        raise InvalidInputError(f"k = {k} is larger than the number of points ({pts.shape[0]})")
    if qs.shape[0] == 0:
        return np.zeros((0, k)), np.zeros((0, k), dtype=np.int64)
    return _core.knn(pts, qs, k)
