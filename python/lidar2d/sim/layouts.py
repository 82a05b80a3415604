"""Random scene layouts by kind: the static shapes, the outline of the free space and the
places a robot should visit, in visiting order (the route planner joins them).

Every builder takes a numpy ``Generator`` and draws sizes and positions from it, so a layout
is a pure function of the generator's state. Lengths are m, angles rad, world frame; the
scene is centred near the origin.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .scenario import BoxSpec, CircleSpec

Point = tuple[float, float]
Segment = tuple[Point, Point]


@dataclass
class Layout:
    """A scene before routing.

    Attributes:
        walls: wall segments.
        boxes, circles: static obstacles.
        boundary: the polygon enclosing the free space (counter-clockwise vertices).
        places: points to visit in order; the first is the start and the tour returns to it.
    """

    walls: list[Segment] = field(default_factory=list)
    boxes: list[BoxSpec] = field(default_factory=list)
    circles: list[CircleSpec] = field(default_factory=list)
    boundary: list[Point] = field(default_factory=list)
    places: list[Point] = field(default_factory=list)

    def outline(self, polygon: list[Point]) -> None:
        """Close ``polygon`` with walls and make it the boundary."""
        self.boundary = polygon
        self.walls += [(polygon[i], polygon[(i + 1) % len(polygon)]) for i in range(len(polygon))]


def _contains(poly: Sequence[Point], point: Point) -> bool:
    # matplotlib costs most of `import lidar2d`'s time: it is imported where it is used.
    from matplotlib.path import Path as Polygon

    return bool(Polygon(poly).contains_point(point))

def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _round(p: Point) -> Point:
    # Millimetres: TOML files of generated scenes stay readable.
    return (round(p[0], 3), round(p[1], 3))


def inset(polygon: list[Point], margin: float) -> list[Point]:
    """The vertices of an axis-aligned counter-clockwise polygon moved ``margin`` inwards
    (valid while ``margin`` is below half its narrowest part)."""
    n = len(polygon)
    out = []
    for i in range(n):
        (px, py), (x, y), (qx, qy) = polygon[i - 1], polygon[i], polygon[(i + 1) % n]

        def inward(ax: float, ay: float, bx: float, by: float) -> tuple[float, float]:
            dx, dy = bx - ax, by - ay
            length = math.hypot(dx, dy)
            return -dy / length, dx / length  # left of the direction: inside for ccw

        n1, n2 = inward(px, py, x, y), inward(x, y, qx, qy)
        out.append(_round((x + margin * (n1[0] + n2[0]), y + margin * (n1[1] + n2[1]))))
    return out


class _Scatter:
    """Rejection sampling of obstacles that keep a gap from each other and stay out of
    keep-out discs (around the places to visit)."""

    def __init__(self, rng: np.random.Generator, keep_out: list[tuple[Point, float]]) -> None:
        self.rng = rng
        self.keep_out = list(keep_out)
        self.taken: list[tuple[Point, float]] = []

    def place(self, region: tuple[float, float, float, float], radius: float, gap: float, tries: int = 60) -> Point | None:
        """A centre in ``region = (x0, y0, x1, y1)`` whose disc of ``radius`` keeps ``gap``
        from the obstacles placed so far and clear of the keep-out discs; ``None`` after
        ``tries`` misses."""
        x0, y0, x1, y1 = region
        if x1 - x0 < 2 * radius or y1 - y0 < 2 * radius:
            return None
        for _ in range(tries):
            c = (_u(self.rng, x0 + radius, x1 - radius), _u(self.rng, y0 + radius, y1 - radius))
            if all(math.dist(c, q) >= radius + r for q, r in self.keep_out) and all(
                math.dist(c, q) >= radius + r + gap for q, r in self.taken
            ):
                self.taken.append((c, radius))
                return _round(c)
        return None


def _box(center: Point, w: float, h: float, angle: float = 0.0, role: str = "obstacle") -> BoxSpec:
    return BoxSpec(center, (round(w, 3), round(h, 3)), round(angle, 4), role)


def _circle(center: Point, r: float, role: str = "obstacle") -> CircleSpec:
    return CircleSpec(center, round(r, 3), role)


def room(rng: np.random.Generator) -> Layout:
    """The paper's kind: a rectangle with a few boxes and round obstacles (one the target);
    the robot drives a loop around the room and then through its middle."""
    w, h = _u(rng, 8.0, 13.0), _u(rng, 6.0, 10.0)
    lay = Layout()
    lay.outline([_round(p) for p in [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]])
    ring = inset(lay.boundary, _u(rng, 1.4, 1.9))
    lay.places = [*ring, (0.0, 0.0), ring[2], ring[3], ring[0]]
    scatter = _Scatter(rng, [(p, 0.9) for p in lay.places])
    inner = (-w / 2 + 0.2, -h / 2 + 0.2, w / 2 - 0.2, h / 2 - 0.2)
    for _ in range(int(rng.integers(2, 5))):
        s = _u(rng, 0.5, 1.3)
        c = scatter.place(inner, s * 0.71, 1.0)
        if c is not None:
            lay.boxes.append(_box(c, s, s * _u(rng, 0.7, 1.0), _u(rng, 0.0, math.pi / 2)))
    for i in range(int(rng.integers(1, 4))):
        r = _u(rng, 0.15, 0.35)
        c = scatter.place(inner, r, 1.0)
        if c is not None:
            lay.circles.append(_circle(c, r, "target" if i == 0 else "obstacle"))
    return lay


def clutter(rng: np.random.Generator) -> Layout:
    """A room with many small boxes and thin posts; the robot weaves a lattice of places."""
    w, h = _u(rng, 8.0, 12.0), _u(rng, 6.0, 9.0)
    lay = Layout()
    lay.outline([_round(p) for p in [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]])
    xs, ys = (-w / 3, 0.0, w / 3), (-h / 4, h / 4)
    lay.places = [_round(p) for p in [(xs[0], ys[0]), (xs[1], ys[0]), (xs[2], ys[0]), (xs[2], ys[1]),
                                      (xs[1], ys[1]), (xs[0], ys[1])]]
    scatter = _Scatter(rng, [(p, 0.8) for p in lay.places])
    inner = (-w / 2 + 0.1, -h / 2 + 0.1, w / 2 - 0.1, h / 2 - 0.1)
    for _ in range(int(rng.integers(14, 25))):
        if rng.random() < 0.6:
            s = _u(rng, 0.3, 0.7)
            c = scatter.place(inner, s * 0.71, 1.2)
            if c is not None:
                lay.boxes.append(_box(c, s, s * _u(rng, 0.6, 1.0), _u(rng, 0.0, math.pi / 2)))
        else:
            r = _u(rng, 0.05, 0.15)
            c = scatter.place(inner, r, 1.2)
            if c is not None:
                lay.circles.append(_circle(c, r))
    return lay


def office(rng: np.random.Generator) -> Layout:
    """A corridor with rooms behind doorways on both sides. The robot goes out along the
    corridor visiting rooms on one side and comes back visiting the other side."""
    length, wc = _u(rng, 14.0, 20.0), _u(rng, 2.0, 2.8)
    depth = {1: _u(rng, 3.0, 4.5), -1: _u(rng, 3.0, 4.5)}
    x0, x1 = -length / 2, length / 2
    lay = Layout()
    lay.boundary = [_round(p) for p in [(x0, -wc / 2 - depth[-1]), (x1, -wc / 2 - depth[-1]),
                                        (x1, wc / 2 + depth[1]), (x0, wc / 2 + depth[1])]]
    lay.walls += [(lay.boundary[i], lay.boundary[(i + 1) % 4]) for i in range(4)]
    rooms: dict[int, list[Point]] = {1: [], -1: []}
    for side in (1, -1):
        y_wall, y_far = side * wc / 2, side * (wc / 2 + depth[side])
        edges = [x0]
        while x1 - edges[-1] > 7.0:
            edges.append(edges[-1] + _u(rng, 3.5, 5.0))
        edges.append(x1)
        gaps = []
        for a, b in itertools.pairwise(edges):
            dw = _u(rng, 1.4, 1.8)
            dc = _u(rng, a + 0.3 + dw / 2, b - 0.3 - dw / 2)
            gaps.append((dc - dw / 2, dc + dw / 2))
            rooms[side].append(_round(((a + b) / 2, (y_wall + y_far) / 2)))
        # The corridor wall with its doorways, and the partitions between rooms.
        xs = [x0] + [g for gap in gaps for g in gap] + [x1]
        lay.walls += [(_round((xs[i], y_wall)), _round((xs[i + 1], y_wall))) for i in range(0, len(xs), 2)]
        lay.walls += [(_round((e, y_wall)), _round((e, y_far))) for e in edges[1:-1]]
        for k, (a, b) in enumerate(itertools.pairwise(edges)):
            # A desk against the far wall, sometimes a round bin or column.
            if rng.random() < 0.8:
                dw, dd = _u(rng, 1.0, 1.6), _u(rng, 0.5, 0.8)
                cx = _u(rng, a + 0.2 + dw / 2, b - 0.2 - dw / 2)
                lay.boxes.append(_box(_round((cx, y_far - side * (dd / 2 + 0.05))), dw, dd))
            if rng.random() < 0.4:  # in the corridor-side corner away from the doorway
                r = _u(rng, 0.15, 0.3)
                door = (gaps[k][0] + gaps[k][1]) / 2
                corner_x = b - 0.2 - r if door - a < b - door else a + 0.2 + r
                lay.circles.append(_circle(_round((corner_x, y_wall + side * (0.2 + r))), r,
                                           "target" if k == 0 and side == 1 else "obstacle"))
    start, end = _round((x0 + 1.0, 0.0)), _round((x1 - 1.0, 0.0))
    visit_out = [p for p in rooms[1] if rng.random() < 0.6]
    visit_back = [p for p in rooms[-1] if rng.random() < 0.6][::-1]
    lay.places = [start, *visit_out, end, *visit_back]
    return lay


def hall(rng: np.random.Generator) -> Layout:
    """An L- or U-shaped hall with pillars and crates; the robot drives a loop inset from
    the walls, out along one side of each arm and back along the other."""
    w1, w2 = _u(rng, 3.4, 5.0), _u(rng, 3.4, 5.0)
    a, b = _u(rng, 10.0, 15.0), _u(rng, 8.0, 13.0)
    if rng.random() < 0.5:  # L
        poly = [(0.0, 0.0), (a, 0.0), (a, w1), (w2, w1), (w2, b), (0.0, b)]
    else:  # U: a second arm up the right side
        w3 = _u(rng, 3.4, 5.0)
        poly = [(0.0, 0.0), (a, 0.0), (a, b), (a - w3, b), (a - w3, w1), (w2, w1), (w2, b), (0.0, b)]
    cx, cy = a / 2, b / 2
    poly = [_round((x - cx, y - cy)) for x, y in poly]
    lay = Layout()
    lay.outline(poly)
    margin = min(w1, w2) * _u(rng, 0.28, 0.36)
    ring = inset(poly, margin)
    lay.places = ring
    scatter = _Scatter(rng, [(p, 0.9) for p in ring] + [(((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), 0.9)
                                                          for p, q in zip(ring, ring[1:] + ring[:1])])
    xs, ys = [p[0] for p in poly], [p[1] for p in poly]
    region = (min(xs) + 0.15, min(ys) + 0.15, max(xs) - 0.15, max(ys) - 0.15)
    for _ in range(int(rng.integers(4, 9))):
        pillar = rng.random() < 0.5
        s = _u(rng, 0.2, 0.35) if pillar else _u(rng, 0.6, 1.2)
        reach = s if pillar else 0.71 * s
        c = scatter.place(region, reach, 1.0)
        # Inside the hall (not in the notch of the L or U), off the walls or touching none.
        if c is None or not _contains(poly, c) or _edge_distance(poly, c) < reach + 0.15:
            continue
        if pillar:
            lay.circles.append(_circle(c, s))
        else:
            lay.boxes.append(_box(c, s, s * _u(rng, 0.6, 1.0), _u(rng, 0.0, math.pi / 2)))
    return lay


def _edge_distance(polygon: list[Point], p: Point) -> float:
    """Distance (m) from ``p`` to the nearest edge of ``polygon``."""
    best = math.inf
    for (ax, ay), (bx, by) in zip(polygon, polygon[1:] + polygon[:1]):
        dx, dy = bx - ax, by - ay
        t = min(max(((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        best = min(best, math.hypot(ax + t * dx - p[0], ay + t * dy - p[1]))
    return best


def warehouse(rng: np.random.Generator) -> Layout:
    """Aisles between long shelves, cross aisles at both ends with pallets and posts; the
    robot drives the aisles as a serpentine and returns along a cross aisle."""
    w, h = _u(rng, 14.0, 18.0), _u(rng, 10.0, 13.0)
    cross, aisle, depth = _u(rng, 2.6, 3.4), _u(rng, 2.2, 2.8), _u(rng, 0.8, 1.2)
    lay = Layout()
    lay.outline([_round(p) for p in [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]])
    xl, xr = -w / 2 + cross, w / 2 - cross
    n = int((h - aisle) // (depth + aisle))
    top = -h / 2 + aisle + n * (depth + aisle)
    y = -h / 2 + aisle + (h / 2 - top) / 2  # centre the rows
    aisles = [y - aisle / 2]
    for _ in range(n):
        lay.boxes.append(_box(_round(((xl + xr) / 2, y + depth / 2)), xr - xl, depth, 0.0, "shelf"))
        y += depth + aisle
        aisles.append(y - aisle / 2)
    places = []
    for k, ya in enumerate(aisles):
        ends = [(xl - cross / 2, ya), (xr + cross / 2, ya)]
        places += ends if k % 2 == 0 else ends[::-1]
    lay.places = [_round(p) for p in places]
    scatter = _Scatter(rng, [(p, 1.0) for p in lay.places])
    for side in (-1, 1):
        region = (w / 2 - 1.3, -h / 2 + 0.1, w / 2 - 0.05, h / 2 - 0.1) if side > 0 else (
            -w / 2 + 0.05, -h / 2 + 0.1, -w / 2 + 1.3, h / 2 - 0.1)
        for _ in range(int(rng.integers(1, 4))):
            s = _u(rng, 0.8, 1.2)
            c = scatter.place(region, 0.5 * s, 1.4)
            if c is not None:
                lay.boxes.append(_box(c, s, s, 0.0, "pallet"))
        # Posts at the shelf ends facing the cross aisle.
        for box in lay.boxes[:n]:
            if rng.random() < 0.3:
                x = xl - 0.25 if side < 0 else xr + 0.25
                lay.circles.append(_circle(_round((x, box.center[1])), 0.12))
    return lay


#: The kinds of :func:`~lidar2d.sim.generate_scenario`, by name.
KINDS: dict[str, Callable[[np.random.Generator], Layout]] = {
    "room": room,
    "office": office,
    "hall": hall,
    "warehouse": warehouse,
    "clutter": clutter,
}

__all__ = ["KINDS", "Layout", "inset"]
