"""Generated scenarios: a random scene of a kind, a route through it, walkers and a sensor.

:func:`generate_scenario` returns an ordinary :class:`~lidar2d.sim.scenario.Scenario`
(save it with :meth:`~lidar2d.sim.scenario.Scenario.to_toml`, edit it, run it again). It is a
pure function of its arguments: the layout and route come from ``(kind, seed)`` alone, the
walkers from their own stream of the same seed, so the same scene can be seen by every
sensor, with and without walkers.
"""

from __future__ import annotations

import itertools
import math
import zlib
from typing import Any

import numpy as np

from .._validate import integer
from ..errors import DegenerateError, InvalidInputError
from .layouts import KINDS, Layout
from .planning import FreeSpace, Point, path_length
from .robot import DiffDriveRobot, PathFollower
from .scenario import LidarSpec, OdometryNoise, PedestrianSpec, RobotSpec, Scenario, WorldSpec
from .sensors import SENSORS
from .world import World

#: Frames of a generated scenario unless asked otherwise (150 s at 10 Hz).
DEFAULT_FRAMES = 1500
#: Frame period (s): a 10 Hz scan rate.
DT = 0.1
#: The robot drives its tour in this share of the default duration, then starts a second lap.
TOUR_SHARE = 0.8
#: Speed range of the robot's point C (m/s); the speed is set by the tour's length.
SPEEDS = (0.2, 0.6)
#: Body radius of the generated robot (m).
ROBOT_RADIUS = 0.3
#: Clearance the planner keeps beyond the body: the follower rounds corners by up to about
#: half its lookahead, and the velocity loop lags a little.
ROUTE_MARGIN = 0.3
#: The planner's preferred clearance (m): routes keep to the middle of passages up to this.
PREFERRED_CLEARANCE = 1.2
#: Walkers: at most this many, speeds (m/s) and body radii (m).
MAX_PEDESTRIANS = 12
PEDESTRIAN_SPEEDS = (0.3, 1.5)
PEDESTRIAN_RADII = (0.15, 0.25)
#: Behaviour mix of generated walkers.
BEHAVIORS = {"pursuer": 0.2, "waypoints": 0.5, "wander": 0.3}

#: Wheel odometry presets, from perfect to an uncalibrated robot on a slippery floor.
ODOMETRY: dict[str, OdometryNoise] = {
    "none": OdometryNoise(),
    "good": OdometryNoise(translation=0.01, rotation=0.01, heading=0.002, scale_bias=0.005, heading_bias=0.005),
    # The paper scene's values (docs/scenario.md).
    "default": OdometryNoise(translation=0.02, rotation=0.02, heading=0.005, scale_bias=0.02, heading_bias=0.02),
    # As the corrected-log SLAM bench: 3 % distance error, 5 % of each turn.
    "poor": OdometryNoise(translation=0.02, rotation=0.05, heading=0.01, scale_bias=0.03, heading_bias=0.05),
}


def generate_scenario(
    kind: str,
    seed: int,
    *,
    sensor: str | LidarSpec = "paper",
    pedestrians: int | None = None,
    odometry: str | OdometryNoise = "default",
    frames: int | None = None,
) -> Scenario:
    """A random scenario of ``kind``, deterministic in ``seed``.

    Args:
        kind: ``"room"`` (the paper's kind: a rectangle with boxes and round obstacles),
            ``"office"`` (a corridor with rooms behind doorways), ``"hall"`` (L- and
            U-shaped halls with pillars), ``"warehouse"`` (aisles between long shelves,
            pallets, posts) or ``"clutter"`` (a room with many small boxes and posts).
        seed: >= 0; the scene, the route, the walkers and the simulation's noise follow
            from ``(kind, seed)``.
        sensor: a name of :data:`~lidar2d.sim.SENSORS` or a
            :class:`~lidar2d.sim.scenario.LidarSpec`.
        pedestrians: number of walkers, 0 to 12; ``None`` draws 1 to 12 from the seed,
            fewer in small scenes (one per 5 m^2 of free floor at most).
        odometry: a name of :data:`ODOMETRY` (``"none"``, ``"good"``, ``"default"``,
            ``"poor"``) or an :class:`~lidar2d.sim.scenario.OdometryNoise`.
        frames: number of frames (0.1 s each); default 1500. The route is planned for the
            default length: the robot covers the scene, returns to its start (a loop SLAM
            can close) and starts a second lap. Fewer frames cut the drive short; more
            add laps.

    Returns:
        The :class:`~lidar2d.sim.scenario.Scenario`, named ``"<kind>-<seed>"``. Its route
        keeps ``robot.radius + ROUTE_MARGIN`` from every obstacle and is checked by driving
        it (the simulation would raise :class:`~lidar2d.CollisionError` otherwise).

    Raises:
        InvalidInputError: an unknown kind, sensor or odometry preset, a negative seed or
            frame count, a walker count outside 0-12.
        DegenerateError: no drivable route was found in ten layouts (not expected).
    """
    if kind not in KINDS:
        raise InvalidInputError(f"kind must be one of {', '.join(map(repr, KINDS))}, got {kind!r}")
    seed = integer(seed, "seed", minimum=0)
    lidar = _sensor(sensor)
    noise = _odometry(odometry)
    n_frames = DEFAULT_FRAMES if frames is None else integer(frames, "frames", minimum=1)
    if pedestrians is not None:
        pedestrians = integer(pedestrians, "pedestrians", minimum=0)
        if pedestrians > MAX_PEDESTRIANS:
            raise InvalidInputError(f"pedestrians must be in 0..{MAX_PEDESTRIANS}, got {pedestrians}")
    # Independent streams: the layout does not change with the walkers or the sensor.
    layout_seq, walker_seq = np.random.SeedSequence([zlib.crc32(kind.encode()), seed]).spawn(2)
    layout_rng, walker_rng = np.random.default_rng(layout_seq), np.random.default_rng(walker_seq)
    for _ in range(10):
        lay = KINDS[kind](layout_rng)
        world = World(
            walls=[list(w) for w in lay.walls],
            boxes=[[*b.center, *b.size, b.angle] for b in lay.boxes],
            circles=[[*c.center, c.radius] for c in lay.circles],
        )
        free = FreeSpace(world, lay.boundary)
        planned = _plan_route(lay, free, world, n_frames)
        if planned is not None:
            break
    else:
        raise DegenerateError(f"no drivable route found for kind {kind!r}, seed {seed}")
    route, speed = planned
    heading = math.atan2(route[1][1] - route[0][1], route[1][0] - route[0][0])
    robot = RobotSpec(
        pose=(route[0][0], route[0][1], round(heading, 6)),
        waypoints=tuple(route),
        speed=round(speed, 4),
        radius=ROBOT_RADIUS,
        odometry_noise=noise,
    )
    walkers = _pedestrians(walker_rng, free, route, pedestrians)
    return Scenario(
        name=f"{kind}-{seed}",
        dt=DT,
        frames=n_frames,
        seed=seed,
        world=WorldSpec(walls=tuple(lay.walls), boxes=tuple(lay.boxes), circles=tuple(lay.circles)),
        robot=robot,
        lidar=lidar,
        pedestrians=tuple(walkers),
    )


def _sensor(sensor: Any) -> LidarSpec:
    if isinstance(sensor, LidarSpec):
        return sensor
    if not isinstance(sensor, str) or sensor not in SENSORS:
        raise InvalidInputError(f"sensor must be one of {', '.join(map(repr, SENSORS))} or a LidarSpec, got {sensor!r}")
    return SENSORS[sensor]


def _odometry(odometry: Any) -> OdometryNoise:
    if isinstance(odometry, OdometryNoise):
        return odometry
    if not isinstance(odometry, str) or odometry not in ODOMETRY:
        raise InvalidInputError(
            f"odometry must be one of {', '.join(map(repr, ODOMETRY))} or an OdometryNoise, got {odometry!r}"
        )
    return ODOMETRY[odometry]


def _snap(free: FreeSpace, p: Point, clearance: float, reach: float = 1.5) -> Point | None:
    """``p``, or the nearest point within ``reach`` (m) that has ``clearance``."""
    if free.segment_clear(p, p, clearance):
        return p
    cand = free.free_points(clearance)
    if len(cand) == 0:
        return None
    d = np.hypot(cand[:, 0] - p[0], cand[:, 1] - p[1])
    k = int(d.argmin())
    return (round(float(cand[k, 0]), 3), round(float(cand[k, 1]), 3)) if d[k] <= reach else None


def _tour(free: FreeSpace, places: list[Point], clearance: float) -> list[Point] | None:
    """Plan the closed tour through ``places`` (skipping unreachable ones); its polyline
    from ``places[0]`` back to it, or ``None`` when fewer than three places are reachable."""
    path = [places[0]]
    kept = 1
    for q in places[1:]:
        leg = free.plan(path[-1], q, clearance, PREFERRED_CLEARANCE)
        if leg is not None:
            path += leg[1:]
            kept += 1
    back = free.plan(path[-1], places[0], clearance, PREFERRED_CLEARANCE)
    if back is None or kept < 3:
        return None
    return [(round(x, 3), round(y, 3)) for x, y in path + back[1:]]


def _plan_route(lay: Layout, free: FreeSpace, world: World, frames: int) -> tuple[list[Point], float] | None:
    """The robot's route (laps of the tour through the layout's places) and speed, or
    ``None`` when no tour is drivable. The tour is shortened (places dropped from the
    middle) until the robot can drive it at the top speed in the tour's share of the
    default duration."""
    budget = SPEEDS[1] * TOUR_SHARE * DEFAULT_FRAMES * DT
    for margin in (ROUTE_MARGIN, ROUTE_MARGIN + 0.1, ROUTE_MARGIN + 0.2):
        clearance = ROBOT_RADIUS + margin
        places = [p for p in (_snap(free, q, clearance) for q in lay.places) if p is not None]
        if len(places) < 3:
            return None
        tour = _tour(free, places, clearance)
        while tour is not None and path_length(tour) > budget and len(places) > 3:
            places.pop(len(places) // 2)
            tour = _tour(free, places, clearance)
        if tour is None or path_length(tour) > budget:
            return None
        length = path_length(tour)
        speed = min(max(length / (TOUR_SHARE * DEFAULT_FRAMES * DT), SPEEDS[0]), SPEEDS[1])
        laps = 1 + math.ceil(speed * frames * DT / length)
        route = tour + tour[1:] * (laps - 1)
        if _drivable(world, route, speed, frames):
            return route, speed
    return None


def _drivable(world: World, route: list[Point], speed: float, frames: int) -> bool:
    """Drive the route with the default robot and check that the body never touches an
    obstacle (with 5 cm to spare)."""
    heading = math.atan2(route[1][1] - route[0][1], route[1][0] - route[0][0])
    spec = RobotSpec(pose=(*route[0], heading), waypoints=tuple(route))
    robot = DiffDriveRobot(spec.pose, spec.model, spec.mass, spec.offset, spec.inertia, spec.wheel_radius,  # type: ignore[arg-type]
                           spec.half_width, spec.gain)
    follower = PathFollower(route, speed, spec.offset, spec.lookahead)
    poses = np.empty((frames, 2))
    for k in range(frames):
        poses[k] = robot.pose[:2]
        robot.step(follower.command(robot.pose), DT)
    d, _ = world.surface_distances(poses)
    return bool(d.min() >= ROBOT_RADIUS + 0.05)


def _pedestrians(rng: np.random.Generator, free: FreeSpace, route: list[Point], count: int | None) -> list[PedestrianSpec]:
    """Walkers that start clear of everything and of each other, away from the robot; the
    waypoint walkers pace back and forth across the robot's route."""
    floor = free.free_points(0.3)
    if count is None:
        cap = max(1, min(MAX_PEDESTRIANS, int(len(floor) * free.h**2 / 5.0)))
        count = int(rng.integers(1, cap + 1))
    start = route[0]
    dense = _densify(route[: max(2, len(route) // 2)], 0.5)
    out: list[PedestrianSpec] = []
    taken: list[tuple[Point, float]] = [(start, 1.7)]
    names = list(BEHAVIORS)
    for _ in range(count):
        radius = round(float(rng.uniform(*PEDESTRIAN_RADII)), 3)
        speed = round(float(rng.uniform(*PEDESTRIAN_SPEEDS)), 3)
        behavior = str(rng.choice(names, p=list(BEHAVIORS.values())))
        common: dict[str, Any] = {
            "radius": radius,
            "speed": speed,
            "speed_variation": 0.2,
            "heading_variation": round(float(rng.uniform(0.1, 0.3)), 3),
        }
        spec = None
        if behavior == "waypoints":
            spec = _crossing(rng, free, dense, radius, taken, common)
            behavior = "wander" if spec is None else behavior
        if spec is None:
            p = _free_start(rng, free, radius, taken)
            if p is None:
                break
            psi = round(float(rng.uniform(-math.pi, math.pi)), 4)
            extra: dict[str, Any] = {"standoff": round(float(rng.uniform(1.2, 2.0)), 3)} if behavior == "pursuer" else {}
            spec = PedestrianSpec(pose=(*p, psi), behavior=behavior, role=behavior, **common, **extra)
        taken.append(((spec.pose[0], spec.pose[1]), radius + 0.4))
        out.append(spec)
    return out


def _densify(route: list[Point], step: float) -> list[Point]:
    out = []
    for p, q in itertools.pairwise(route):
        n = max(1, int(math.dist(p, q) / step))
        out += [(p[0] + (q[0] - p[0]) * i / n, p[1] + (q[1] - p[1]) * i / n) for i in range(n)]
    return out


def _free_start(rng: np.random.Generator, free: FreeSpace, radius: float, taken: list[tuple[Point, float]]) -> Point | None:
    cand = free.free_points(radius + 0.3)
    for _ in range(50):
        if len(cand) == 0:
            return None
        x, y = cand[int(rng.integers(len(cand)))]
        p = (round(float(x), 3), round(float(y), 3))
        if all(math.dist(p, q) >= r + radius + 0.3 for q, r in taken):
            return p
    return None


def _crossing(
    rng: np.random.Generator,
    free: FreeSpace,
    dense: list[Point],
    radius: float,
    taken: list[tuple[Point, float]],
    common: dict[str, Any],
) -> PedestrianSpec | None:
    """A walker pacing between two points on either side of the robot's route."""
    clearance = radius + 0.25
    for _ in range(20):
        k = int(rng.integers(1, len(dense) - 1))
        (px, py), (qx, qy) = dense[k - 1], dense[k + 1]
        n = math.atan2(qy - py, qx - px) + math.pi / 2
        x, y = dense[k]
        d1, d2 = rng.uniform(1.5, 4.0, 2)
        a = (round(x + d1 * math.cos(n), 3), round(y + d1 * math.sin(n), 3))
        b = (round(x - d2 * math.cos(n), 3), round(y - d2 * math.sin(n), 3))
        if not all(math.dist(a, q) >= r + radius + 0.3 for q, r in taken):
            continue
        path = free.plan(a, b, clearance, prefer=0.8)
        if path is None or path_length(path) > 3 * (d1 + d2):
            continue
        pts = [(round(u, 3), round(v, 3)) for u, v in path]
        # Back along the same path: the loop's closing leg never cuts through a wall.
        loop = pts + pts[-2:0:-1]
        psi = round(math.atan2(pts[1][1] - a[1], pts[1][0] - a[0]), 4)
        return PedestrianSpec(pose=(*a, psi), behavior="waypoints", waypoints=tuple(loop), loop=True,
                              role="waypoints", **common)
    return None


__all__ = ["DEFAULT_FRAMES", "ODOMETRY", "generate_scenario"]
