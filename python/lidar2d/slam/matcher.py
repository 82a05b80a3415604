"""Correlative scan-to-submap matching by branch and bound (Rust core), for loop closure.

Following Olson (2009) and Hess et al. (2016), the submap's points are rasterised into a
lookup table holding ``exp(-d^2 / (2 sigma^2))`` for the distance ``d`` from each cell to the
nearest submap point, and the search over ``(x, y, theta)`` is pruned with max-pooled copies
of the table. The result equals an exhaustive search over the discretised window.

Score scale (the one ``Slam.loop_closure_threshold`` applies to): the mean table value under
the scan's points, times :data:`SCORE_BEAMS` = 720, i.e. the number of the paper's 720 beams
that would land on the submap for a scan matching that well. 720 is a perfect match, 0 no
overlap; MATLAB's semantics hold: a higher threshold is stricter. The paper's 320 asks for
a mean table value of 0.44.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_points, as_pose, finite, integer
from ..errors import InvalidInputError

SCORE_BEAMS = 720
"""Scores are mean lookup values scaled to a scan of this many beams (the paper's LIDAR)."""


@dataclass(frozen=True)
class Match:
    """The best pose found by :func:`match_scan`.

    Attributes:
        pose: ``(3,)`` pose ``(x, y, theta)`` of the scan's robot frame in the submap's frame
            (world, m, rad), on the search grid (cell size and angular step).
        score: in ``[0, 720]``, see the module docstring.
    """

    pose: FloatArray
    score: float


class CorrelativeMatcher:
    """A submap's points rasterised for correlative matching; :meth:`match` searches it.

    Args:
        points: ``(N, 2)`` float64 points (m), world frame; at least one, finite.
        resolution: cells per meter of the lookup table.
        sigma: standard deviation (m) of the Gaussian around each point; default 1.5 cells.
        depth: levels of the max-pooled pyramid beyond the base; a window of half-width ``w``
            cells is searched from blocks of ``2**depth`` cells, so ``2**depth`` near ``2 w``
            prunes best. Default 7.
    """

    __slots__ = ("_inner", "resolution", "sigma")

    def __init__(self, points: Any, resolution: float = 10.0, sigma: float | None = None, depth: int = 7) -> None:
        pts = as_points(points, "points")
        if pts.shape[0] == 0:
            raise InvalidInputError("points must hold at least one point")
        self.resolution = finite(resolution, "resolution", positive=True)
        self.sigma = 1.5 / self.resolution if sigma is None else finite(sigma, "sigma", positive=True)
        d = integer(depth, "depth", minimum=0)
        if d > 12:
            raise InvalidInputError(f"depth must be <= 12, got {d}")
        self._inner = _core.SubmapCore(pts, self.resolution, self.sigma, d)

    def region(self, positions: Any) -> SearchRegion:
        """The robot positions a search of this submap may return: the table cells holding
        any of ``positions`` (``(N, 2)`` world frame, m; e.g. a map's free cells)."""
        return SearchRegion(self, positions)

    def table(self) -> tuple[NDArray[np.float32], FloatArray]:
        """``(table (rows, cols) float32 in [0, 1], origin (x, y) m)``; row 0 is the lowest y."""
        t, o = self._inner.table()
        return t, np.array(o)

    def match(self, points: Any, initial: Any, **window: Any) -> Match | None:
        """:func:`match_scan` against this submap."""
        return match_scan(self, points, initial, **window)


class SearchRegion:
    """Robot positions a search may return (see :meth:`CorrelativeMatcher.region`): blocks
    of the search without any are pruned whole, so a region speeds the search up too."""

    __slots__ = ("_inner", "submap")

    def __init__(self, submap: CorrelativeMatcher, positions: Any) -> None:
        self.submap = submap
        self._inner = submap._inner.region(as_points(positions, "positions"))


def match_scan(
    submap: CorrelativeMatcher,
    points: Any,
    initial: Any,
    *,
    linear_window: float = 8.0,
    angular_window: float = math.radians(30.0),
    angular_step: float | None = None,
    min_score: float = 0.0,
    region: SearchRegion | None = None,
    exclude: Any = (),
) -> Match | None:
    """Best pose of a scan in ``submap`` within a window around ``initial``.

    Args:
        submap: the :class:`CorrelativeMatcher` to match against.
        points: ``(N, 2)`` float64 scan points (m) in the robot frame.
        initial: the guessed robot pose ``(x, y, theta)`` in the submap's (world) frame.
        linear_window: half-width (m) of the square translation window (the loop closure
            search radius).
        angular_window: half-width (rad) of the rotation window, at most pi.
        angular_step: rotation step (rad); default: the angle that moves the farthest point by
            one cell.
        min_score: only poses scoring above this (same 0-720 scale) are reported; a high value
            prunes most of the search.
        region: only positions in this :class:`SearchRegion` of ``submap`` (e.g. free space).
        exclude: ``(K, 3)`` discs ``(x, y, radius)`` (m, world frame) the position must lie
            outside: the best match elsewhere than places already found.

    Returns:
        The best :class:`Match`, or ``None`` when no pose scores above ``min_score`` (also for
        an empty scan).
    """
    if not isinstance(submap, CorrelativeMatcher):
        raise InvalidInputError(f"submap must be a CorrelativeMatcher, got {type(submap).__name__}")
    pts = as_points(points, "points")
    init = as_pose(initial, "initial")
    lin = finite(linear_window, "linear_window", nonnegative=True)
    ang = finite(angular_window, "angular_window", nonnegative=True)
    if ang > math.pi:
        raise InvalidInputError(f"angular_window must be <= pi, got {ang}")
    step = 0.0 if angular_step is None else finite(angular_step, "angular_step", positive=True)
    bar = finite(min_score, "min_score") / SCORE_BEAMS
    if region is not None and region.submap is not submap:
        raise InvalidInputError("region must come from this submap's region()")
    discs = np.asarray(exclude, dtype=np.float64).reshape(-1, 3) if len(exclude) else np.zeros((0, 3))
    if not np.all(np.isfinite(discs)):
        raise InvalidInputError("exclude must hold finite (x, y, radius) rows")
    if pts.shape[0] == 0:
        return None
    start = (float(init[0]), float(init[1]), float(init[2]))
    window = {"linear": lin, "angular": ang, "angular_step": step, "min_score": bar}
    if region is None and not len(discs):
        found = submap._inner.match_scan(pts, start, window)
    else:
        inner = None if region is None else region._inner
        rows = [(float(x), float(y), float(r)) for x, y, r in discs.tolist()]
        found = submap._inner.match_scan_in(pts, start, window, inner, rows)
    if found is None:
        return None
    pose, score = found
    return Match(np.array(pose), float(score) * SCORE_BEAMS)
