"""Paths through the free space of a world, with clearance for a body.

:class:`FreeSpace` samples the signed distance to the nearest obstacle on a grid (one Rust
call of :meth:`World.surface_distances` per block of cells), negative outside the scene's
boundary. The distance is 1-Lipschitz, so a point within ``h / sqrt(2)`` of a grid node has
at least the node's clearance minus that: every test below subtracts it, and a path passing
them keeps the asked clearance everywhere, not only at the nodes.

Planning is A* on the 8-connected grid (the few thousand cells of a room are expanded in
milliseconds), with a cost that prefers the middle of passages, then the path is
shortened by line of sight.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence

import numpy as np

from .._validate import FloatArray
from .world import World

Point = tuple[float, float]

#: Cost factor of passing near obstacles: a step costs its length times
#: ``1 + NEAR_COST * max(0, 1 - clearance / prefer)``, so routes keep to mid-passage.
NEAR_COST = 2.0


class FreeSpace:
    """Clearance of a world's free space on a grid.

    Args:
        world: the static shapes.
        boundary: ``(V, 2)`` vertices of the polygon enclosing the scene (world frame, m);
            points outside it are not free.
        resolution: grid spacing (m).
    """

    def __init__(self, world: World, boundary: Sequence[Point], resolution: float = 0.1) -> None:
        poly = np.asarray(boundary, dtype=np.float64)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        self.h = float(resolution)
        self.origin = lo
        self.shape = (math.ceil((hi[0] - lo[0]) / self.h) + 1, math.ceil((hi[1] - lo[1]) / self.h) + 1)
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        nodes = np.column_stack([lo[0] + self.h * ix.ravel(), lo[1] + self.h * iy.ravel()])
        clearance = np.empty(len(nodes))
        for start in range(0, len(nodes), 8192):  # bounded (P, K) blocks
            d, _ = world.surface_distances(nodes[start : start + 8192])
            clearance[start : start + 8192] = d.min(axis=1) if d.shape[1] else np.inf
        from matplotlib.path import (
            Path as Polygon,  # imported here: it is most of `import lidar2d`'s time
        )

        inside = Polygon(poly).contains_points(nodes)
        clearance[~inside] = -np.abs(clearance[~inside])
        self.clearance: FloatArray = clearance.reshape(self.shape)
        self.slack = self.h / math.sqrt(2)

    def node(self, p: Point) -> tuple[int, int]:
        """The grid node nearest to ``p``."""
        i = round((p[0] - self.origin[0]) / self.h)
        j = round((p[1] - self.origin[1]) / self.h)
        return min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1)

    def point(self, node: tuple[int, int]) -> Point:
        """The position (m, world frame) of a grid node."""
        return (float(self.origin[0] + self.h * node[0]), float(self.origin[1] + self.h * node[1]))

    def clearance_at(self, points: FloatArray) -> FloatArray:
        """A lower bound of the clearance (m) at ``(N, 2)`` points: the nearest node's value
        minus ``h / sqrt(2)``."""
        ij = np.rint((points - self.origin) / self.h).astype(np.int64)
        ij[:, 0] = ij[:, 0].clip(0, self.shape[0] - 1)
        ij[:, 1] = ij[:, 1].clip(0, self.shape[1] - 1)
        return self.clearance[ij[:, 0], ij[:, 1]] - self.slack

    def segment_clear(self, a: Point, b: Point, clearance: float) -> bool:
        """True when every point of the segment ``a``-``b`` has at least ``clearance`` (m)."""
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * self.h)) + 2)
        t = np.linspace(0.0, 1.0, n)[:, None]
        pts = (1 - t) * np.asarray(a) + t * np.asarray(b)
        return bool((self.clearance_at(pts) >= clearance).all())

    def free_points(self, clearance: float) -> FloatArray:
        """``(N, 2)`` grid nodes with at least ``clearance`` (m) around them."""
        ii, jj = np.nonzero(self.clearance - self.slack >= clearance)
        return np.column_stack([self.origin[0] + self.h * ii, self.origin[1] + self.h * jj])

    def plan(self, a: Point, b: Point, clearance: float, prefer: float = 1.0) -> list[Point] | None:
        """The shortest path from ``a`` to ``b`` keeping ``clearance`` (m) from every
        obstacle, preferring ``prefer`` (m) where the passage allows, shortened by line of
        sight; ``None`` when there is none. Both ends must be clear themselves."""
        if not (self.segment_clear(a, a, clearance) and self.segment_clear(b, b, clearance)):
            return None
        ok = self.clearance - self.slack >= clearance
        start, goal = self.node(a), self.node(b)
        if not (ok[start] and ok[goal]):
            return None
        nodes = _astar(ok, self.clearance, start, goal, prefer)
        if nodes is None:
            return None
        path = [a, *(self.point(n) for n in nodes[1:-1]), b]
        return self._shorten(path, clearance)

    def _shorten(self, path: list[Point], clearance: float) -> list[Point]:
        """Greedy line of sight: from each kept point jump to the farthest visible one."""
        out = [path[0]]
        i = 0
        while i < len(path) - 1:
            j = len(path) - 1
            while j > i + 1 and not self.segment_clear(path[i], path[j], clearance):
                j = (i + 1 + j) // 2 if j - i > 8 else j - 1
            out.append(path[j])
            i = j
        return out


_STEPS = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]


def _astar(
    ok: np.ndarray, clearance: np.ndarray, start: tuple[int, int], goal: tuple[int, int], prefer: float
) -> list[tuple[int, int]] | None:
    """A* over the nodes where ``ok``; step cost = length x the mid-passage factor."""
    nx, ny = ok.shape
    okl = ok.tolist()
    factor = (1.0 + NEAR_COST * np.clip(1.0 - clearance / prefer, 0.0, 1.0)).tolist()
    gx, gy = goal
    best = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(math.hypot(start[0] - gx, start[1] - gy), 0.0, start)]
    while heap:
        _, g, cur = heapq.heappop(heap)
        if cur == goal:
            out = [cur]
            while cur in parent:
                cur = parent[cur]
                out.append(cur)
            return out[::-1]
        if g > best[cur]:
            continue
        cx, cy = cur
        fc = factor[cx][cy]
        for dx, dy in _STEPS:
            x, y = cx + dx, cy + dy
            if not (0 <= x < nx and 0 <= y < ny) or not okl[x][y]:
                continue
            step = (1.4142135623730951 if dx and dy else 1.0) * 0.5 * (fc + factor[x][y])
            ng = g + step
            nxt = (x, y)
            if ng < best.get(nxt, math.inf):
                best[nxt] = ng
                parent[nxt] = cur
                heapq.heappush(heap, (ng + math.hypot(x - gx, y - gy), ng, nxt))
    return None


def path_length(points: Sequence[Point]) -> float:
    """Length (m) of a polyline."""
    return float(sum(math.dist(p, q) for p, q in itertools.pairwise(points)))


__all__ = ["FreeSpace", "path_length"]
