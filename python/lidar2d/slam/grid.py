"""Log-odds occupancy grid in the world frame (Rust core), with PNG and ROS map_server files.

The grid grows with the map. Cell ``(row j, column i)`` covers
``x in origin[0] + [i, i + 1) / resolution`` and ``y in origin[1] + [j, j + 1) / resolution``
(m, world frame): row 0 is the lowest y, so images are flipped vertically when written. A
map read from a map_server file may be turned: its axes are then those of
:attr:`OccupancyGrid.origin_pose`, whose yaw is 0 for every grid built here.

Two layers take the same beams: :attr:`OccupancyGrid.logodds`, the occupancy that
localization and saved maps use, and :attr:`OccupancyGrid.surface`, the static surfaces that
perception's :class:`~lidar2d.perception.static_map.StaticMap` reads, which beams grazing a
wall do not erase (see ``rust/core/src/grid.rs``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_float_array, as_points, as_pose, finite
from ..errors import InvalidInputError
from ..scan import Scan
from ..se2 import compose, transform_points
from . import map_server


class OccupancyGrid:
    """A growing log-odds occupancy grid.

    Args:
        resolution: cells per meter (MATLAB's ``MapResolution``; 20 gives 5 cm cells).
        max_range: beams are cut at this range (m); a beam without a return within it clears
            cells up to it (MATLAB's ``MaxLidarRange``).
        hit, miss: log-odds added to the end cell of a beam that hit something and to every
            cell a beam crosses (defaults: p = 0.7 and 0.4).
        clamp: ``(min, max)`` log-odds limits, so that the map can change its mind.
    """

    def __init__(
        self,
        resolution: float = 20.0,
        max_range: float = 18.0,
        *,
        hit: float = 0.847,
        miss: float = -0.405,
        clamp: tuple[float, float] = (-4.0, 4.0),
    ) -> None:
        self.resolution = finite(resolution, "resolution", positive=True)
        self.max_range = finite(max_range, "max_range", positive=True)
        h, m = finite(hit, "hit", positive=True), finite(miss, "miss")
        lo, hi = finite(clamp[0], "clamp[0]"), finite(clamp[1], "clamp[1]")
        if not (m < 0 and lo < 0 < hi):
            raise InvalidInputError("need miss < 0 and clamp[0] < 0 < clamp[1]")
        self._params = (h, m, lo, hi)
        self._inner = _core.OccupancyGridCore(self.resolution, h, m, lo, hi)
        # Pose of the frame the cells are laid out in, in the world frame: the identity for
        # grids built here, a map_server origin for maps read from files.
        self._frame: FloatArray | None = None

    @classmethod
    def from_probabilities(
        cls,
        probabilities: Any,
        resolution: float,
        *,
        origin: Any = (0.0, 0.0, 0.0),
        max_range: float = 18.0,
        hit: float = 0.847,
        miss: float = -0.405,
        clamp: tuple[float, float] = (-4.0, 4.0),
    ) -> OccupancyGrid:
        """A grid holding a map given as an array.

        Args:
            probabilities: ``(rows, cols)`` occupancy probabilities in [0, 1], row 0 at the
                lowest y; NaN or 0.5 is unknown. 0 and 1 become the clamp limits.
            resolution: cells per meter.
            origin: ``(x, y, yaw)``: the world pose of the lower-left corner of cell (0, 0);
                the yaw turns the grid's axes (counter-clockwise), as map_server's origin does.
            max_range, hit, miss, clamp: as for :class:`OccupancyGrid`, for scans inserted later.
        """
        grid = cls(resolution, max_range, hit=hit, miss=miss, clamp=clamp)
        p = as_float_array(probabilities, "probabilities", 2, allow_nonfinite=True)
        if p.size == 0:
            raise InvalidInputError("probabilities must hold at least one cell")
        p = np.where(np.isnan(p), 0.5, p)
        if not np.all((p >= 0.0) & (p <= 1.0)):
            raise InvalidInputError("probabilities must lie in [0, 1] (NaN for unknown)")
        lo, hi = grid._params[2], grid._params[3]
        with np.errstate(divide="ignore"):
            logodds = np.clip(np.log(p) - np.log1p(-p), lo, hi).astype(np.float32)
        grid._inner = _core.OccupancyGridCore.from_logodds(grid.resolution, grid._params, (0, 0), logodds)
        frame = as_pose(origin, "origin")
        grid._frame = None if not frame.any() else frame
        return grid

    @classmethod
    def load_map_server(cls, path: str | os.PathLike[str]) -> OccupancyGrid:
        """Read a ROS map_server map: the YAML file and the image it names (PGM, PNG, ...),
        honouring resolution, origin (with yaw), negate, the occupied/free thresholds and the
        trinary, scale and raw modes (see :mod:`lidar2d.slam.map_server`). Occupied cells get
        probability 1, free ones 0, unknown ones 0.5, scale and raw cells their percentage."""
        return map_server.read_map_server(path)

    def insert_rays(self, origin: Any, ends: Any, hits: Any) -> None:
        """Integrate beams from ``origin`` (sensor position, world frame, m) to ``ends``
        (``(N, 2)`` world frame, m); ``hits (N,)`` bool says which beams ended on an obstacle."""
        o = _position(origin)
        e = as_points(ends, "ends")
        h = np.array(hits, dtype=bool, copy=True).reshape(-1)
        if h.shape[0] != e.shape[0]:
            raise InvalidInputError(f"hits must have one entry per row of ends ({e.shape[0]}), got {h.shape[0]}")
        if self._frame is not None:
            # Into the frame the cells are laid out in: R^T (p - t).
            c, s = np.cos(self._frame[2]), np.sin(self._frame[2])
            rot = np.array([[c, -s], [s, c]])
            o, e = (o - self._frame[:2]) @ rot, (e - self._frame[:2]) @ rot
        self._inner.insert_scan((float(o[0]), float(o[1])), e, h)

    def insert_scan(self, scan: Scan, pose: Any, *, clear_no_return: bool = False) -> None:
        """Integrate ``scan`` taken at robot ``pose`` (world frame).

        Returns beyond ``max_range`` clear cells up to ``max_range``. Beams without a return
        (``+inf``) are skipped unless ``clear_no_return``: many sensors (e.g. Hokuyo URG) also
        report errors that way, and clearing along them erases walls.
        """
        if not isinstance(scan, Scan):
            raise InvalidInputError(f"scan must be a Scan, got {type(scan).__name__}")
        p = as_pose(pose, "pose")
        sensor = compose(p, scan.mount)
        r = np.asarray(scan.ranges)
        a = np.asarray(scan.angles)
        hit = (r >= scan.min_range) & np.isfinite(r) & (r <= min(self.max_range, scan.max_range))
        use = hit | (np.isfinite(r) & (r > self.max_range)) | (clear_no_return & np.isinf(r))
        length = np.where(hit, r, self.max_range)[use]
        local = np.column_stack([length * np.cos(a[use]), length * np.sin(a[use])])
        self.insert_rays(sensor[:2], transform_points(sensor, local), hit[use])

    def clear(self) -> None:
        """Reset every cell to unknown, keeping the extent."""
        self._inner.clear()

    @property
    def logodds(self) -> NDArray[np.float32]:
        """``(rows, cols)`` float32 log-odds (fresh array), row 0 at the lowest y."""
        return self._inner.logodds()

    @property
    def surface(self) -> NDArray[np.float32]:
        """``(rows, cols)`` float32 log-odds of the surface layer (fresh array), laid out as
        :attr:`logodds`: each scan updates a cell once, and does not lower the cells it saw
        occupied (its hits and the cells between consecutive returns less than 2 m apart),
        so a wall seen at grazing incidence, whose cells the beams cross before they reach
        its surface, stays occupied. For perception's static structure, not for localization:
        a pane of glass stays occupied here. A grid read from a file starts with its
        log-odds here too."""
        return self._inner.surface()

    @property
    def probabilities(self) -> FloatArray:
        """``(rows, cols)`` occupancy probabilities in [0, 1]; 0.5 is unknown."""
        return 1.0 - 1.0 / (1.0 + np.exp(self.logodds.astype(np.float64)))

    @property
    def origin(self) -> FloatArray:
        """World coordinates ``(x, y)`` (m) of the lower-left corner of cell ``(0, 0)``."""
        return self.origin_pose[:2].copy()

    @property
    def origin_pose(self) -> FloatArray:
        """``(x, y, yaw)``: the world pose of the lower-left corner of cell ``(0, 0)`` with
        the direction of the grid's rows (map_server's origin); yaw is 0 unless the map was
        read from a file that turns it."""
        x, y = self._inner.origin()
        corner = np.array([x, y, 0.0])
        return corner if self._frame is None else compose(self._frame, corner)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in m, as matplotlib's ``imshow(extent=...)`` wants
        (in the grid's own axes about :attr:`origin`, for a map turned by a yaw)."""
        rows, cols = self.logodds.shape
        x0, y0 = self.origin
        return (x0, x0 + cols / self.resolution, y0, y0 + rows / self.resolution)

    def image(self) -> NDArray[np.uint8]:
        """The map as an 8-bit image, top row = highest y: free 254, unknown 205, occupied 0
        (the map_server trinary convention with thresholds 0.65 and 0.196)."""
        p = self.probabilities[::-1]
        img = np.full(p.shape, 205, dtype=np.uint8)
        img[p > 0.65] = 0
        img[p < 0.196] = 254
        return img

    def save_png(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`image` as a grayscale PNG."""
        import matplotlib.image

        matplotlib.image.imsave(os.fspath(path), self.image(), cmap="gray", vmin=0, vmax=255)

    def save_map_server(self, path: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write ROS map_server files ``<path>.pgm`` (binary P5) and ``<path>.yaml``; returns both."""
        return map_server.write_map_server(self, path)


def _position(value: Any) -> FloatArray:
    """A finite ``(x, y)`` position within :data:`~lidar2d._validate.MAX_COORDINATE`."""
    arr = as_float_array(value, "origin", 1)
    if arr.shape != (2,):
        raise InvalidInputError(f"origin must be (x, y), got shape {arr.shape}")
    return as_points(arr[None, :], "origin")[0]
