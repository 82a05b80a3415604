"""Log-odds occupancy grid in the world frame (Rust core), with PNG and ROS map_server output.

The grid grows with the map. Cell ``(row j, column i)`` covers
``x in origin[0] + [i, i + 1) / resolution`` and ``y in origin[1] + [j, j + 1) / resolution``
(m, world frame): row 0 is the lowest y, so images are flipped vertically when written.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_points, as_pose, finite
from ..errors import InvalidInputError
from ..scan import Scan
from ..se2 import compose, transform_points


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
        self._inner = _core.OccupancyGridCore(self.resolution, h, m, lo, hi)

    def insert_rays(self, origin: Any, ends: Any, hits: Any) -> None:
        """Integrate beams from ``origin`` (sensor position, world frame, m) to ``ends``
        (``(N, 2)`` world frame, m); ``hits (N,)`` bool says which beams ended on an obstacle."""
        o = _position(origin)
        e = as_points(ends, "ends")
        h = np.array(hits, dtype=bool, copy=True).reshape(-1)
        if h.shape[0] != e.shape[0]:
            raise InvalidInputError(f"hits must have {e.shape[0]} entries, got {h.shape[0]}")
        self._inner.insert_scan((float(o[0]), float(o[1])), e, h)

    def insert_scan(self, scan: Scan, pose: Any, *, clear_no_return: bool = False) -> None:
        """Integrate ``scan`` taken at robot ``pose`` (world frame).

        Returns beyond ``max_range`` clear cells up to ``max_range``. Beams without a return
        (``+inf``) are skipped unless ``clear_no_return``: many sensors (e.g. Hokuyo URG) also
        report errors that way, and clearing along them erases walls.
        """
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
    def probabilities(self) -> FloatArray:
        """``(rows, cols)`` occupancy probabilities in [0, 1]; 0.5 is unknown."""
        return 1.0 - 1.0 / (1.0 + np.exp(self.logodds.astype(np.float64)))

    @property
    def origin(self) -> FloatArray:
        """World coordinates ``(x, y)`` (m) of the lower-left corner of cell ``(0, 0)``."""
        return np.array(self._inner.origin())

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in m, as matplotlib's ``imshow(extent=...)`` wants."""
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
        base = Path(path)
        pgm, yaml = base.with_suffix(".pgm"), base.with_suffix(".yaml")
        img = self.image()
        with pgm.open("wb") as fh:
            fh.write(f"P5\n{img.shape[1]} {img.shape[0]}\n255\n".encode("ascii"))
            fh.write(img.tobytes())
        x0, y0 = self.origin
        yaml.write_text(
            f"image: {pgm.name}\nresolution: {1.0 / self.resolution:.6f}\n"
            f"origin: [{x0:.6f}, {y0:.6f}, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n",
            encoding="ascii",
        )
        return pgm, yaml


def _position(value: Any) -> FloatArray:
    """A finite ``(x, y)`` position."""
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape[0] < 2 or not np.all(np.isfinite(arr[:2])):
        raise InvalidInputError(f"origin must be a finite (x, y), got {value!r}")
    return arr[:2]
