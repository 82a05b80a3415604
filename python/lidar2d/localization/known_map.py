"""A map prepared for localization: its distance field (tracking and checks, Rust core) and
its correlative search table over the free space (global localization).

Everything here works in the map's *cell frame*: origin at the lower-left corner of cell
(0, 0), axes along the grid's rows and columns. Its pose in the world frame is the grid's
:attr:`~lidar2d.OccupancyGrid.origin_pose` (a translation for grids built by SLAM).

Whether a scan at a pose fits the map is told by two measures (computed in the core):

- *agreement*: the fraction of its points within ``inlier_distance`` of a wall. People and
  unmapped objects lower it, and so does a wrong pose.
- *contradiction*: the fraction of its beams that, by the map, cross a wall more than
  ``ray_tolerance`` before their measured end. People cannot cause that (they shorten beams),
  a wrong pose does: it tells a crowded scan from a kidnapped robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core
from .._validate import FloatArray
from ..errors import InvalidInputError
from ..slam.grid import OccupancyGrid
from ..slam.matcher import SCORE_BEAMS, CorrelativeMatcher, match_scan
from .config import LocalizerConfig

#: Gauss-Newton stops once a step moves less than this (m, and rad at 1 m).
_TOLERANCE = 1e-4


@dataclass(frozen=True)
class Fit:
    """A scan aligned to the map: cell-frame ``pose``, its ``covariance`` (3, 3), and how
    well it fits (``agreement``, ``contradiction``, see the module docstring)."""

    pose: FloatArray
    covariance: FloatArray
    agreement: float
    contradiction: float


class KnownMap:
    """``grid`` prepared for localization with the settings ``config``."""

    def __init__(self, grid: OccupancyGrid, config: LocalizerConfig) -> None:
        self.config = config
        self.resolution = grid.resolution
        self.frame: FloatArray = grid.origin_pose
        p = grid.probabilities
        self.shape = p.shape
        self.occupied = p > config.occupied_threshold
        self.free = p < config.free_threshold
        if not self.occupied.any():
            raise InvalidInputError("the map has no occupied cell: there is nothing to localize against")
        if not self.free.any():
            raise InvalidInputError("the map has no free cell: the robot can be nowhere")
        self._field = _core.DistanceFieldCore(
            self.occupied,
            self.resolution,
            (0.0, 0.0),
            config.field_max_distance,
            (config.kernel_width, config.max_iterations, _TOLERANCE),
            (
                config.inlier_distance,
                config.ray_tolerance,
                config.min_agreement,
                config.max_contradiction,
                config.local_window,
                config.local_angular_window,
            ),
        )
        walls, free = self.cell_centers(self.occupied), self.cell_centers(self.free)
        rows, cols = self.shape
        size = max(rows, cols) / self.resolution
        # A pyramid whose top blocks cover about half the map prunes best.
        depth = int(np.clip(math.ceil(math.log2(max(2.0, size * config.search_resolution))) - 1, 3, 10))
        self._matcher = CorrelativeMatcher(walls, resolution=config.search_resolution, depth=depth)
        self._region = self._matcher.region(free)
        self._center = (cols / (2 * self.resolution), rows / (2 * self.resolution))
        self._half = size / 2

    def cell_centers(self, mask: np.ndarray) -> FloatArray:
        """``(N, 2)`` cell-frame centres (m) of the cells where ``mask`` is true."""
        j, i = np.nonzero(mask)
        return np.column_stack([(i + 0.5) / self.resolution, (j + 0.5) / self.resolution])

    def cell_state(self, xy: FloatArray) -> str:
        """``"outside"``, ``"occupied"``, ``"free"`` or ``"unknown"`` at a cell-frame point."""
        i, j = math.floor(xy[0] * self.resolution), math.floor(xy[1] * self.resolution)
        rows, cols = self.shape
        if not (0 <= i < cols and 0 <= j < rows):
            return "outside"
        if self.occupied[j, i]:
            return "occupied"
        return "free" if self.free[j, i] else "unknown"

    def fit(self, points: FloatArray, origin: tuple[float, float], guess: FloatArray) -> Fit:
        """Align robot-frame ``points`` from the cell-frame ``guess``; beams from ``origin``."""
        pose, cov, agreement, contradiction = self._field.fit(
            points, origin, (float(guess[0]), float(guess[1]), float(guess[2]))
        )
        return Fit(np.array(pose), cov, agreement, contradiction)

    def track(self, points: FloatArray, origin: tuple[float, float], guesses: FloatArray) -> tuple[bool, Fit]:
        """Align from each of the cell-frame ``guesses`` ``(K, 3)`` in turn (in the core):
        ``(True, fit)`` for the first fit that :meth:`fits` within the local window of its
        guess, else ``(False, the last fit)``."""
        kept, pose, cov, agreement, contradiction = self._field.track(points, origin, guesses)
        return kept >= 0, Fit(np.array(pose), cov, agreement, contradiction)

    def fits(self, fit: Fit) -> bool:
        """Whether ``fit`` agrees with the map enough and contradicts it little enough."""
        c = self.config
        return fit.agreement >= c.min_agreement and fit.contradiction <= c.max_contradiction

    def search(
        self,
        points: FloatArray,
        around: FloatArray | None = None,
        *,
        min_score: float | None = None,
        exclude: tuple[tuple[float, float, float], ...] = (),
    ) -> tuple[FloatArray, float] | None:
        """Correlative search of robot-frame ``points``: over the whole free space and every
        heading, or within the local window around the cell-frame pose ``around``. Returns
        the best ``(pose, score in [0, 1])`` above ``min_score`` (default
        ``search_min_score``), outside the discs ``exclude``, or ``None``."""
        c = self.config
        bar = c.search_min_score if min_score is None else min_score
        if around is None:
            start, linear, angular = np.array([*self._center, 0.0]), self._half, math.pi
        else:
            start, linear, angular = around, c.local_window, c.local_angular_window
        found = match_scan(
            self._matcher,
            points,
            start,
            linear_window=linear,
            angular_window=angular,
            min_score=bar * SCORE_BEAMS,
            region=self._region,
            exclude=exclude,
        )
        return None if found is None else (found.pose, found.score / SCORE_BEAMS)

    def peaks(self, points: FloatArray) -> list[tuple[FloatArray, float]]:
        """The places of robot-frame ``points`` over the whole map: the search's best, then
        up to ``search_peaks - 1`` more, each the best outside ``peak_radius`` of those
        found and scoring above ``peak_ratio`` of the best (the bar prunes most of each
        further search). ``[(pose, score)]``, best first; empty when nothing scores above
        ``search_min_score``."""
        c = self.config
        best = self.search(points)
        if best is None:
            return []
        found = [best]
        while len(found) < c.search_peaks:
            away = tuple((float(p[0]), float(p[1]), c.peak_radius) for p, _ in found)
            other = self.search(points, min_score=c.peak_ratio * best[1], exclude=away)
            if other is None:
                break
            found.append(other)
        return found
