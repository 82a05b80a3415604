"""Random robot placements in a known world, for localization experiments: a random free
start pose (global localization) and a teleport mid-run (a kidnapped robot).

A pose is *free* when the robot's body (a disc of ``radius`` m) clears every shape by
``margin`` m and the place is enclosed (rays in every direction hit a shape: not outside the
building), and when the straight drive from it to the nearest waypoint of the route is clear
too, so the robot can join its route from there.
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import FloatArray
from ..errors import InvalidInputError
from .world import World

#: Rays cast to tell an enclosed place from the outside of the world.
_ENCLOSURE_RAYS = 16
#: Samples drawn before giving up on a world without room for the robot.
_ATTEMPTS = 2000


def random_free_pose(
    world: World,
    waypoints: FloatArray,
    rng: np.random.Generator,
    *,
    radius: float,
    margin: float = 0.2,
    away_from: FloatArray | None = None,
    min_distance: float = 0.0,
) -> tuple[FloatArray, list[tuple[float, float]]]:
    """A uniformly drawn free pose ``(x, y, theta)`` and the route from it: the pose's
    position, then ``waypoints`` (``(P, 2)``) from the one nearest to it on (all the way
    round for a closed route, whose last waypoint is its first). With ``away_from`` the pose
    lies at least ``min_distance`` m from that position.

    Raises:
        InvalidInputError: no free pose found in the world's bounds.
    """
    lo_x, lo_y, hi_x, hi_y = world.bounds
    clear = radius + margin
    angles = np.linspace(0.0, 2.0 * np.pi, _ENCLOSURE_RAYS, endpoint=False)
    reach = 2.0 * math.hypot(hi_x - lo_x, hi_y - lo_y)
    for _ in range(_ATTEMPTS):
        x, y = rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)
        theta = rng.uniform(-math.pi, math.pi)
        if away_from is not None and math.hypot(x - away_from[0], y - away_from[1]) < min_distance:
            continue
        dist, _ = world.surface_distances([[x, y]])
        if dist.size and dist.min() < clear:
            continue
        ranges, _ = world.raycast(np.tile([x, y], (_ENCLOSURE_RAYS, 1)), angles, reach)
        if not np.all(np.isfinite(ranges)):
            continue
        route = _route_from((x, y), waypoints)
        if _clear(world, (x, y), route[1], clear):
            return np.array([x, y, theta]), route
    raise InvalidInputError(f"found no free pose for a robot of radius {radius} m in {_ATTEMPTS} draws")


def _route_from(start: tuple[float, float], waypoints: FloatArray) -> list[tuple[float, float]]:
    """``start``, then the route from its nearest waypoint on."""
    pts = [(float(p[0]), float(p[1])) for p in waypoints]
    k = int(np.argmin([math.dist(start, p) for p in pts]))
    closed = len(pts) > 2 and math.dist(pts[0], pts[-1]) < 1e-9
    rest = pts[k:] + pts[1 : k + 1] if closed else pts[k:]
    if len(rest) == 1:  # the end of an open route: drive back along it
        rest = pts[::-1]
    return [start, *rest]


def _clear(world: World, a: tuple[float, float], b: tuple[float, float], clearance: float) -> bool:
    """The segment ``a``-``b`` keeps ``clearance`` m from every shape (sampled every 5 cm)."""
    n = max(2, math.ceil(math.dist(a, b) / 0.05) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = (1.0 - t) * np.array(a) + t * np.array(b)
    dist, _ = world.surface_distances(pts)
    return bool(dist.size == 0 or dist.min() >= clearance)
