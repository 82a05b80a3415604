"""The simulated world: walls, boxes and circles (static), pedestrians (dynamic circles).

All coordinates are in the world frame (m, rad). Ray casting runs in the Rust core
(parry2d): static shapes live in a bounding-volume hierarchy that is built once, and the
dynamic circles are passed with every query, so moving them costs nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_float_array, as_points
from ..errors import InvalidInputError

IntArray = NDArray[np.int64]

_KIND_CODES = {"wall": 0, "box": 1, "circle": 2}


def _is_empty(value: Any) -> bool:
    return isinstance(value, (list, tuple, np.ndarray)) and len(value) == 0


def _rows(value: Any, name: str, width: int) -> FloatArray:
    """``value`` as a fresh ``(N, width)`` float64 array; an empty sequence gives ``(0, width)``."""
    if _is_empty(value):
        return np.zeros((0, width))
    arr = as_float_array(value, name, 2)
    if arr.shape[1] != width:
        raise InvalidInputError(f"{name} must have shape (N, {width}), got {arr.shape}")
    return arr


def _roles(roles: Sequence[str] | None, n: int, name: str, default: str) -> list[str]:
    if roles is None:
        return [default] * n
    out = [str(r) for r in roles]
    if len(out) != n:
        raise InvalidInputError(f"{name} must have {n} entries, got {len(out)}")
    return out


class World:
    """Static shapes of a 2D world, ray cast in Rust.

    Args:
        walls: ``(W, 2, 2)`` wall segments ``[[x0, y0], [x1, y1]]`` (m, world frame).
        polylines: sequence of ``(P_i, 2)`` vertex arrays; each becomes ``P_i - 1`` walls.
        boxes: ``(B, 5)`` rectangles ``[cx, cy, width, height, angle]`` (m, m, m, m, rad):
            centre, full side lengths along the box's own axes, rotation (ccw).
        circles: ``(C, 3)`` static discs ``[cx, cy, radius]`` (m).
        box_roles, circle_roles: a role per box / circle (default ``"obstacle"``), e.g.
            ``"target"``.

    Every shape gets an integer id: walls first (polyline segments after the walls), then
    boxes, then circles. Ids of dynamic circles (pedestrians) start at :attr:`next_id`.
    """

    def __init__(
        self,
        walls: Any = (),
        boxes: Any = (),
        circles: Any = (),
        polylines: Sequence[Any] = (),
        box_roles: Sequence[str] | None = None,
        circle_roles: Sequence[str] | None = None,
    ) -> None:
        if _is_empty(walls):
            segs = np.zeros((0, 4))
        else:
            segs = as_float_array(walls, "walls", 3)
            if segs.shape[1:] != (2, 2):
                raise InvalidInputError(f"walls must have shape (W, 2, 2), got {segs.shape}")
            segs = segs.reshape(-1, 4)
        for i, line in enumerate(polylines):
            pts = as_points(line, f"polylines[{i}]")
            if pts.shape[0] < 2:
                raise InvalidInputError(f"polylines[{i}] needs at least 2 vertices")
            segs = np.vstack([segs, np.hstack([pts[:-1], pts[1:]])])
        lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
        if (lengths == 0).any():
            raise InvalidInputError(f"walls[{int(np.flatnonzero(lengths == 0)[0])}] has zero length")
        bx = _rows(boxes, "boxes", 5)
        if (bx[:, 2:4] <= 0).any():
            i = int(np.flatnonzero((bx[:, 2:4] <= 0).any(axis=1))[0])
            raise InvalidInputError(f"boxes[{i}] size must be > 0, got {bx[i, 2:4].tolist()}")
        cs = _rows(circles, "circles", 3)
        if (cs[:, 2] <= 0).any():
            i = int(np.flatnonzero(cs[:, 2] <= 0)[0])
            raise InvalidInputError(f"circles[{i}] radius must be > 0, got {cs[i, 2]}")
        self.walls: FloatArray = segs.reshape(-1, 2, 2)
        self.boxes: FloatArray = bx
        self.circles: FloatArray = cs
        nw, nb, nc = len(segs), len(bx), len(cs)
        self.ids: IntArray = np.arange(nw + nb + nc, dtype=np.int64)
        self.kinds: list[str] = ["wall"] * nw + ["box"] * nb + ["circle"] * nc
        self.roles: list[str] = (
            ["wall"] * nw
            + _roles(box_roles, nb, "box_roles", "obstacle")
            + _roles(circle_roles, nc, "circle_roles", "obstacle")
        )
        # Ground truth in the log's layout: sizes (K, 2) and poses (K, 3).
        mid = (segs[:, :2] + segs[:, 2:]) / 2
        direction = np.arctan2(segs[:, 3] - segs[:, 1], segs[:, 2] - segs[:, 0])
        self.sizes: FloatArray = np.vstack(
            [np.column_stack([lengths, np.zeros(nw)]), bx[:, 2:4], np.column_stack([cs[:, 2], np.zeros(nc)])]
        ).reshape(-1, 2)
        self.poses: FloatArray = np.vstack(
            [np.column_stack([mid, direction]), bx[:, [0, 1, 4]], np.column_stack([cs[:, :2], np.zeros(nc)])]
        ).reshape(-1, 3)
        params = np.zeros((nw + nb + nc, 5))
        params[:nw, :4] = segs
        params[nw : nw + nb] = bx
        params[nw + nb :, :3] = cs
        codes = np.array([_KIND_CODES[k] for k in self.kinds], dtype=np.int64)
        self._inner = _core.World(self.ids, codes, params)
        self._dyn_ids: IntArray = np.zeros(0, dtype=np.int64)
        self._dyn: FloatArray = np.zeros((0, 3))

    def __len__(self) -> int:
        """Number of static shapes."""
        return int(self.ids.shape[0])

    def __repr__(self) -> str:
        return (
            f"World(walls={len(self.walls)}, boxes={len(self.boxes)}, circles={len(self.circles)}, "
            f"dynamic={len(self._dyn_ids)})"
        )

    @property
    def next_id(self) -> int:
        """The first id free for dynamic objects."""
        return len(self)

    @property
    def bounds(self) -> FloatArray:
        """``[min_x, min_y, max_x, max_y]`` (m) of every static shape."""
        pts = [self.walls.reshape(-1, 2)]
        for cx, cy, w, h, _a in self.boxes:
            r = np.hypot(w, h) / 2
            pts.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
        for cx, cy, r in self.circles:
            pts.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
        allp = np.vstack(pts) if pts else np.zeros((0, 2))
        if allp.size == 0:
            return np.array([-1.0, -1.0, 1.0, 1.0])
        return np.concatenate([allp.min(axis=0), allp.max(axis=0)])

    def _dynamic_ids(self, value: Any, name: str) -> IntArray:
        ids = _ids(value, name)
        if ids.size and ids.min() < self.next_id:
            raise InvalidInputError(f"{name} must be >= next_id = {self.next_id} (lower ids are the static shapes')")
        return ids

    def set_dynamic(self, ids: Any, centers: Any, radii: Any) -> None:
        """Place the dynamic circles (pedestrians) for the next queries.

        Args:
            ids: ``(D,)`` integer ids reported by the beams that hit them.
            centers: ``(D, 2)`` centres (m, world frame).
            radii: ``(D,)`` radii (m), > 0.
        """
        i = self._dynamic_ids(ids, "ids")
        c = as_points(centers, "centers")
        r = as_float_array(radii, "radii", 1)
        if not (len(i) == len(c) == len(r)):
            raise InvalidInputError(
                f"ids, centers and radii must have the same length, got {len(i)}, {len(c)}, {len(r)}"
            )
        if (r <= 0).any():
            raise InvalidInputError("radii must be > 0")
        self._dyn_ids = i
        self._dyn = np.column_stack([c, r]).reshape(-1, 3)

    def raycast(self, origins: Any, angles: Any, max_range: float) -> tuple[FloatArray, IntArray]:
        """Cast one ray per origin against the static shapes and the dynamic circles.

        Args:
            origins: ``(N, 2)`` ray origins (m, world frame).
            angles: ``(N,)`` ray directions (rad, world frame, ccw from the x axis).
            max_range: farthest hit reported (m), > 0.

        Returns:
            ``(ranges (N,) float64, hit_ids (N,) int64)``: distance to the first hit, or
            ``+inf`` and ``-1`` when nothing is hit within ``max_range``.
        """
        o = as_points(origins, "origins")
        a = as_float_array(angles, "angles", 1)
        if o.shape[0] != a.shape[0]:
            raise InvalidInputError(
                f"origins and angles must have the same length, got {o.shape[0]} and {a.shape[0]}"
            )
        mr = _max_range(max_range)
        return self._inner.raycast(o, a, mr, self._dyn_ids, self._dyn)

    def surface_distances(self, points: Any, circles: Any = None) -> tuple[FloatArray, FloatArray]:
        """Signed distances from points to every static shape, then to extra circles.

        Args:
            points: ``(P, 2)`` query points (m, world frame).
            circles: optional ``(D, 3)`` extra discs ``[x, y, radius]`` (m).

        Returns:
            ``(distances (P, K + D), normals (P, K + D, 2))``: distance to each surface (m,
            negative inside boxes and discs) and the unit normal pointing from the surface
            towards the point (world frame). Columns follow :attr:`ids`, then ``circles``.
        """
        p = as_points(points, "points")
        c = np.zeros((0, 3)) if circles is None else _rows(circles, "circles", 3)
        return self._inner.surface_distances(p, c)

    def scan_batch(
        self, poses: Any, angles: Any, max_range: float, dyn_ids: Any, dyn: Any
    ) -> tuple[FloatArray, IntArray]:
        """Raw batch scan (no noise) used by :class:`~lidar2d.sim.lidar.Lidar`.

        ``poses (F, 3)`` are sensor poses (world frame), ``angles (B,)`` beam angles (sensor
        frame), ``dyn (F, D, 3)`` the dynamic circles ``[x, y, r]`` per frame with ids
        ``dyn_ids (D,)``. Returns ``(ranges (F, B), hit_ids (F, B))``.
        """
        p = as_float_array(poses, "poses", 2)
        if p.shape[1] != 3:
            raise InvalidInputError(f"poses must have shape (F, 3), got {p.shape}")
        a = as_float_array(angles, "angles", 1)
        ids = self._dynamic_ids(dyn_ids, "dyn_ids")
        d = np.zeros((p.shape[0], 0, 3)) if _is_empty(dyn) and ids.size == 0 else as_float_array(dyn, "dyn", 3)
        if d.shape != (p.shape[0], ids.shape[0], 3):
            raise InvalidInputError(f"dyn must have shape {(p.shape[0], ids.shape[0], 3)}, got {d.shape}")
        if (d[..., 2] <= 0).any():
            raise InvalidInputError("dyn radii (dyn[..., 2]) must be > 0")
        return self._inner.scan_batch(p, a, _max_range(max_range), ids, d)

    def scan_sweep(
        self,
        poses: FloatArray,
        fractions: FloatArray,
        angles: FloatArray,
        max_range: float,
        dyn_ids: IntArray,
        dyn: FloatArray,
    ) -> tuple[FloatArray, IntArray]:
        """Raw sweeping scans (no noise) used by :class:`~lidar2d.sim.lidar.Lidar`.

        ``poses (F + 1, 3)`` are the sensor poses at the frame instants (world frame); beam
        ``j`` of scan ``k`` is cast at ``fractions[j]`` (in [0, 1]) of the way from instant
        ``k`` to ``k + 1`` with angle ``angles[j]`` (sensor frame), pose and dynamic circles
        ``dyn (F + 1, D, 3)`` interpolated. Returns ``(ranges (F, B), hit_ids (F, B))``.
        """
        return self._inner.scan_sweep(
            np.ascontiguousarray(poses, dtype=np.float64),
            np.ascontiguousarray(fractions, dtype=np.float64),
            np.ascontiguousarray(angles, dtype=np.float64),
            float(max_range),
            np.ascontiguousarray(dyn_ids, dtype=np.int64),
            np.ascontiguousarray(dyn, dtype=np.float64),
        )


def _ids(value: Any, name: str = "ids") -> IntArray:
    """A fresh ``(D,)`` int64 array of distinct ids >= 0; floats are accepted only when integral."""
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or arr.dtype.kind not in "iuf":
        raise InvalidInputError(f"{name} must be a 1-d integer array, got {arr.dtype} of shape {arr.shape}")
    if arr.dtype.kind == "f" and not (np.isfinite(arr).all() and (arr == np.round(arr)).all()):
        raise InvalidInputError(f"{name} must be integers, got {arr.tolist()}")
    # -1 means "no hit" in the hit ids, and an id must survive the cast to int64 unchanged.
    too_big = arr.max() >= 2.0**63 if arr.dtype.kind == "f" else int(arr.max()) > np.iinfo(np.int64).max
    if arr.min() < 0 or too_big:
        raise InvalidInputError(f"{name} must be in [0, 2**63 - 1], got values from {arr.min()} to {arr.max()}")
    ids = arr.astype(np.int64)
    if np.unique(ids).size != ids.size:
        raise InvalidInputError(f"{name} must be distinct, got {ids.tolist()}")
    return ids


def _max_range(max_range: Any) -> float:
    mr = float(max_range) if not isinstance(max_range, bool) else float("nan")
    if not (mr > 0):
        raise InvalidInputError(f"max_range must be > 0, got {max_range!r}")
    return mr


__all__ = ["World"]
