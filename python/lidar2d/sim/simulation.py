"""Run a scenario: integrate the robot and the pedestrians frame by frame (Python, cheap
scalar maths), then cast every frame's scan in one Rust call, since scans do not affect
the motion. The result is a :class:`SimulationLog`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write
from .._validate import FloatArray, integer
from ..errors import CollisionError, InvalidInputError
from ..scan import IntArray, Scan, per_beam
from ..se2 import compose, inverse
from .lidar import Lidar
from .pedestrians import Behavior, Crowd, Pedestrian, Pursuer, Wander, Waypoints
from .placement import random_free_pose
from .robot import DiffDriveRobot, PathFollower, WheelOdometry
from .scenario import PedestrianSpec, Scenario
from .world import World

_FORMAT_VERSION = 1
_KEYS = {
    "name", "dt", "times", "true_poses", "odometry_poses", "robot_velocities", "ranges", "hit_ids",
    "angles", "max_range", "min_range", "mount", "object_ids", "object_kinds", "object_roles",
    "object_sizes", "object_poses", "object_velocities", "world_walls", "world_boxes",
    "world_circles", "world_roles",
}
#: Keys a log may lack (written by later versions of the same format).
_OPTIONAL_KEYS = {"kidnap_frame"}


@dataclass(frozen=True)
class ObjectState:
    """Ground truth of one world object at one frame.

    Attributes:
        id: object id (the hit id of the beams that see it).
        kind: ``"wall" | "box" | "circle" | "pedestrian"``.
        role: e.g. ``"obstacle"``, ``"target"``, ``"pursuer"``.
        pose: wall midpoint + direction, box centre + angle, circle centre + heading (m, rad,
            world frame).
        velocity: ``(vx, vy)`` (m/s, world frame), zero for static objects.
        size: wall ``(length, 0)``, box ``(width, height)``, circle ``(radius, 0)`` (m).
    """

    id: int
    kind: str
    role: str
    pose: FloatArray
    velocity: FloatArray
    size: FloatArray


@dataclass(frozen=True)
class Frame:
    """One frame of a :class:`SimulationLog` (poses ``(x, y, theta)``, m and rad)."""

    index: int
    time: float
    true_pose: FloatArray
    odometry_pose: FloatArray
    scan: Scan
    objects: list[ObjectState]


class SimulationLog:
    """Everything a simulation produced, frame by frame (see docs/ARCHITECTURE.md).

    Attributes:
        name: the scenario's name.
        dt: frame period (s); times ``(F,)`` (s).
        true_poses: ``(F, 3)`` robot pose (point C) in the world frame.
        odometry_poses: ``(F, 3)`` wheel odometry in the odom frame (starts at the true
            initial pose), drifting.
        robot_velocities: ``(F, 2)`` true ``(v, omega)`` (m/s, rad/s).
        ranges, hit_ids: ``(F, B)`` the scans' ranges (m, ``+inf`` = no return) and ids.
        angles: ``(B,)`` beam angles (rad, sensor frame); max_range, min_range (m); mount
            ``(3,)`` the sensor pose in the robot frame.
        beam_times: ``(B,)`` time of each beam after its frame's time (s) for a sweeping
            sensor (``lidar.time_increment > 0``), else ``None`` (simultaneous beams); every
            scan carries it as :attr:`~lidar2d.Scan.beam_times`.
        scans: list of the ``F`` :class:`~lidar2d.scan.Scan` (views of ``ranges``).
        kidnap_frame: the frame at which the robot was teleported (``true_poses`` jumps
            there, the odometry does not), or ``None``.
        object_ids ``(K,)``, object_kinds, object_roles (lists of K str), object_sizes
            ``(K, 2)``, object_poses ``(F, K, 3)``, object_velocities ``(F, K, 2)``.
        world: the static :class:`~lidar2d.sim.world.World`.
    """

    def __init__(
        self,
        *,
        name: str,
        dt: float,
        times: FloatArray,
        true_poses: FloatArray,
        odometry_poses: FloatArray,
        robot_velocities: FloatArray,
        ranges: FloatArray,
        hit_ids: IntArray,
        angles: FloatArray,
        max_range: float,
        min_range: float,
        mount: FloatArray,
        object_ids: IntArray,
        object_kinds: list[str],
        object_roles: list[str],
        object_sizes: FloatArray,
        object_poses: FloatArray,
        object_velocities: FloatArray,
        world: World,
        beam_times: FloatArray | None = None,
        kidnap_frame: int | None = None,
    ) -> None:
        f = len(times)
        for key, arr, shape in (
            ("true_poses", true_poses, (f, 3)),
            ("odometry_poses", odometry_poses, (f, 3)),
            ("robot_velocities", robot_velocities, (f, 2)),
            ("ranges", ranges, (f, len(angles))),
            ("hit_ids", hit_ids, (f, len(angles))),
            ("object_poses", object_poses, (f, len(object_ids), 3)),
            ("object_velocities", object_velocities, (f, len(object_ids), 2)),
        ):
            if arr.shape != shape:
                raise InvalidInputError(f"{key} must have shape {shape}, got {arr.shape}")
        for key, arr in (
            ("times", times), ("true_poses", true_poses), ("odometry_poses", odometry_poses),
            ("robot_velocities", robot_velocities), ("angles", angles), ("mount", mount),
            ("object_sizes", object_sizes), ("object_poses", object_poses), ("object_velocities", object_velocities),
        ):
            if not np.isfinite(arr).all():
                raise InvalidInputError(f"{key} must be finite")
        self.name = name
        self.dt = float(dt)
        self.times = times
        self.true_poses = true_poses
        self.odometry_poses = odometry_poses
        self.robot_velocities = robot_velocities
        self.ranges = ranges
        self.hit_ids = hit_ids
        self.angles = angles
        self.max_range = float(max_range)
        self.min_range = float(min_range)
        self.mount = mount
        self.object_ids = object_ids
        self.object_kinds = list(object_kinds)
        self.object_roles = list(object_roles)
        self.object_sizes = object_sizes
        self.object_poses = object_poses
        self.object_velocities = object_velocities
        self.world = world
        self.beam_times = per_beam(beam_times, "beam_times", len(angles))
        self.kidnap_frame = None if kidnap_frame is None else integer(kidnap_frame, "kidnap_frame", minimum=1)
        for arr in (times, true_poses, odometry_poses, robot_velocities, ranges, hit_ids, angles, mount,
                    object_ids, object_sizes, object_poses, object_velocities):
            arr.setflags(write=False)
        self.scans: list[Scan] = [
            Scan._trusted(
                ranges[k], angles, times[k], self.max_range, self.min_range, hit_ids[k], mount, true_poses[k],
                self.beam_times,
            )
            for k in range(f)
        ]

    def __len__(self) -> int:
        return len(self.times)

    def __repr__(self) -> str:
        return f"SimulationLog(name={self.name!r}, frames={len(self)}, dt={self.dt}, objects={len(self.object_ids)})"

    def __getitem__(self, i: int) -> Frame:
        n = len(self)
        k = integer(i, "index")
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(f"frame {i} out of range for {n} frames")
        objects = [
            ObjectState(
                int(self.object_ids[j]),
                self.object_kinds[j],
                self.object_roles[j],
                self.object_poses[k, j],
                self.object_velocities[k, j],
                self.object_sizes[j],
            )
            for j in range(len(self.object_ids))
        ]
        return Frame(k, float(self.times[k]), self.true_poses[k], self.odometry_poses[k], self.scans[k], objects)

    def __iter__(self) -> Iterator[Frame]:
        return (self[k] for k in range(len(self)))

    def save(self, path: str | Path, compress: bool = True) -> None:
        """Write the log as ``.npz`` (plain arrays, no pickle), atomically (temp + rename)."""
        w = self.world
        arrays: dict[str, Any] = {
            "format_version": np.array(_FORMAT_VERSION),
            "name": np.array(self.name),
            "dt": np.array(self.dt),
            "times": self.times,
            "true_poses": self.true_poses,
            "odometry_poses": self.odometry_poses,
            "robot_velocities": self.robot_velocities,
            "ranges": self.ranges,
            "hit_ids": self.hit_ids,
            "angles": self.angles,
            "max_range": np.array(self.max_range),
            "min_range": np.array(self.min_range),
            "mount": self.mount,
            "object_ids": self.object_ids,
            "object_kinds": np.array(self.object_kinds, dtype=str),
            "object_roles": np.array(self.object_roles, dtype=str),
            "object_sizes": self.object_sizes,
            "object_poses": self.object_poses,
            "object_velocities": self.object_velocities,
            "world_walls": w.walls,
            "world_boxes": w.boxes,
            "world_circles": w.circles,
            "world_roles": np.array(w.roles, dtype=str),
            "kidnap_frame": np.array(-1 if self.kidnap_frame is None else self.kidnap_frame),
        }
        if self.beam_times is not None:
            arrays["beam_times"] = self.beam_times
        save = np.savez_compressed if compress else np.savez

        def write(tmp: Path) -> None:
            with tmp.open("wb") as fh:  # a file object: savez would append ".npz" to a name
                save(fh, **arrays)

        atomic_write(path, write)

    def write_rosbag(self, path: str | Path, *, force: bool = False) -> Path:
        """Write the log as a ROS 2 bag in MCAP storage (folder ``path``), atomically.

        Topics (times are the frames' times, frames REP 105): ``/scan``
        (``sensor_msgs/LaserScan``, frame ``laser``), ``/odom`` (``nav_msgs/Odometry``),
        ``/tf`` (``map -> odom -> base_link``; without SLAM, ``map`` is the world frame and
        ``map -> odom`` places the robot at its true pose), ``/tf_static``
        (``base_link -> laser``), ``/path/true`` and ``/path/odometry`` (``nav_msgs/Path`` at
        the last frame) and ``/truth`` (``visualization_msgs/MarkerArray`` per frame: walls,
        boxes, circles and pedestrians with their velocities). ``force`` replaces an existing
        ``path``. Needs the ``ros`` extra (``pip install 'lidar2d[ros]'``).
        """
        from ..io.rosbag_writer import RosbagWriter, staged_bag
        from .rosbag import write_simulation

        with staged_bag(path, force) as stage, RosbagWriter(stage) as bag:
            write_simulation(bag, self)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save` (``allow_pickle=False``)."""
        if not isinstance(path, (str, os.PathLike)):
            raise InvalidInputError(f"path must be a file path, got {path!r}")
        try:
            # An open file: np.load leaves the file it opened itself open on a bad archive.
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise InvalidInputError(f"{path}: no such file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            # A truncated or corrupt archive, or an object array (refused: never unpickled).
            raise InvalidInputError(f"{path}: not a simulation log: {exc}") from None
        try:
            return cls._from_arrays(d)
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: {exc}") from None
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInputError(f"{path}: malformed simulation log: {exc}") from None

    @classmethod
    def _from_arrays(cls, d: dict[str, Any]) -> SimulationLog:
        """The log from the arrays of its ``.npz``, validated by the constructors."""
        if int(d.get("format_version", -1)) != _FORMAT_VERSION:
            raise InvalidInputError("unsupported log format version")
        missing = sorted(_KEYS - d.keys())
        if missing:
            raise InvalidInputError(f"missing arrays {', '.join(missing)}")
        nb, nc = len(d["world_boxes"]), len(d["world_circles"])
        roles = [str(r) for r in d["world_roles"]]
        nw = len(d["world_walls"])
        world = World(
            walls=d["world_walls"],
            boxes=d["world_boxes"],
            circles=d["world_circles"],
            box_roles=roles[nw : nw + nb],
            circle_roles=roles[nw + nb : nw + nb + nc],
        )
        return cls(
            name=str(d["name"]),
            dt=float(d["dt"]),
            times=d["times"],
            true_poses=d["true_poses"],
            odometry_poses=d["odometry_poses"],
            robot_velocities=d["robot_velocities"],
            ranges=d["ranges"],
            hit_ids=d["hit_ids"],
            angles=d["angles"],
            max_range=float(d["max_range"]),
            min_range=float(d["min_range"]),
            mount=d["mount"],
            object_ids=d["object_ids"],
            object_kinds=[str(k) for k in d["object_kinds"]],
            object_roles=[str(r) for r in d["object_roles"]],
            object_sizes=d["object_sizes"],
            object_poses=d["object_poses"],
            object_velocities=d["object_velocities"],
            world=world,
            beam_times=d.get("beam_times"),
            kidnap_frame=None if int(d.get("kidnap_frame", -1)) < 0 else int(d["kidnap_frame"]),
        )


def _behavior(spec: PedestrianSpec, seed: int) -> Behavior:
    kw: dict[str, Any] = {
        "speed_variation": spec.speed_variation,
        "heading_variation": spec.heading_variation,
        "seed": seed,
    }
    if spec.behavior == "pursuer":
        return Pursuer(standoff=spec.standoff, **kw)
    if spec.behavior == "waypoints":
        return Waypoints(spec.waypoints, loop=spec.loop, **kw)
    return Wander(turn_rate=spec.turn_rate, **kw)


def _route(sc: Scenario) -> list[tuple[float, float]]:
    """The path of point C: from the initial pose through every waypoint in order."""
    start = (sc.robot.pose[0], sc.robot.pose[1])
    points = list(sc.robot.waypoints)
    if math.dist(start, points[0]) > 1e-9:
        points.insert(0, start)
    return points if len(points) > 1 else [start, start]


def _shape_key(sc: Scenario, shape_id: int) -> str:
    """The scenario key of a static shape id (walls, polyline segments, boxes, circles)."""
    ws = sc.world
    if shape_id < len(ws.walls):
        return f"world.walls[{shape_id}]"
    k = shape_id - len(ws.walls)
    for i, line in enumerate(ws.polylines):
        if k < len(line) - 1:
            return f"world.polylines[{i}] (segment {k})"
        k -= len(line) - 1
    if k < len(ws.boxes):
        return f"world.boxes[{k}]"
    return f"world.circles[{k - len(ws.boxes)}]"


def _check_collisions(sc: Scenario, world: World, poses: FloatArray, teleport: int | None = None) -> None:
    """Raise :class:`CollisionError` at the first frame where the robot's body (a disc of
    ``robot.radius`` around C) overlaps a static shape, or where C's step from the previous
    frame crossed one (except the step to frame ``teleport``, a kidnapping). ``poses`` are
    C's ``(F, 3)`` poses (world frame)."""
    if len(world) == 0:
        return
    radius = sc.robot.radius
    dist, _ = world.surface_distances(poses[:, :2])
    nearest = dist.argmin(axis=1)
    overlap = dist[np.arange(len(poses)), nearest] < radius
    step = np.diff(poses[:, :2], axis=0)
    length = np.hypot(step[:, 0], step[:, 1])
    moving = np.flatnonzero(length > 0)
    crossed = np.zeros(len(poses), dtype=bool)
    hit_of = np.full(len(poses), -1)
    if len(moving):
        r, hit = world.raycast(poses[moving, :2], np.arctan2(step[moving, 1], step[moving, 0]), float(length.max()))
        through = r <= length[moving]
        crossed[moving[through] + 1] = True
        hit_of[moving[through] + 1] = hit[through]
        if teleport is not None and teleport < len(poses):
            crossed[teleport] = False
    bad = np.flatnonzero(overlap | crossed)
    if len(bad) == 0:
        return
    k = int(bad[0])
    shape = int(nearest[k]) if overlap[k] else int(hit_of[k])
    x, y, th = poses[k]
    how = f"its body (radius {radius} m) overlaps" if overlap[k] else "point C drives through"
    raise CollisionError(
        f"the robot collides at frame {k} (t = {k * sc.dt:.2f} s, C at ({x:.3f}, {y:.3f}), heading "
        f"{th:.3f} rad): {how} {_shape_key(sc, world.ids[shape])}; plan the route with clearance "
        "for the robot's body (robot.radius)"
    )


class Simulation:
    """Simulates a :class:`~lidar2d.sim.scenario.Scenario`.

    Args:
        scenario: what to simulate.
        seed: seed of every random process (LIDAR noise, odometry noise, behaviours, random
            placements); default the scenario's ``seed``. The same seed gives the same log.
        random_start: start the robot at a random free pose of the world (uniform position
            and heading; see :mod:`lidar2d.sim.placement`) instead of the scenario's; it
            drives to the nearest waypoint of its route and follows the route from there.
            :attr:`scenario` then holds that start and route.
        kidnap_frame: at this frame the robot is teleported to another random free pose, at
            least 2 m away, and follows its route from there; the odometry does not see the
            jump (a kidnapped robot). ``None``: no kidnapping.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        *,
        random_start: bool = False,
        kidnap_frame: int | None = None,
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidInputError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.seed = scenario.seed if seed is None else integer(seed, "seed", minimum=0)
        self.kidnap_frame = None if kidnap_frame is None else integer(kidnap_frame, "kidnap_frame", minimum=1)
        ws = scenario.world
        self.world = World(
            walls=[list(w) for w in ws.walls],
            polylines=[list(p) for p in ws.polylines],
            boxes=[[*b.center, *b.size, b.angle] for b in ws.boxes],
            circles=[[*c.center, c.radius] for c in ws.circles],
            box_roles=[b.role for b in ws.boxes],
            circle_roles=[c.role for c in ws.circles],
        )
        # Placements draw from their own stream, so the rest of the run keeps its seeds.
        self._placements = np.random.default_rng(np.random.SeedSequence([self.seed, 12]))
        if random_start:
            pose, route = random_free_pose(
                self.world, np.array(scenario.robot.waypoints), self._placements, radius=scenario.robot.radius
            )
            robot = dataclasses.replace(scenario.robot, pose=tuple(pose.tolist()), waypoints=tuple(route))
            scenario = dataclasses.replace(scenario, robot=robot)
        self.scenario = scenario

    def run(self, frames: int | None = None, progress: bool = True) -> SimulationLog:
        """Simulate ``frames`` frames (default the scenario's) and return the log.

        Frame ``k`` is the state at time ``k * dt``: frame 0 is the initial state.

        Raises:
            CollisionError: the robot's body (a disc of ``robot.radius`` around point C)
                overlaps a wall, box or circle at some frame, or C drove through one between
                two frames; the message names the first such frame and the shape. A route
                that is not drivable gives no log (rather than scans seen from inside a wall).
        """
        sc = self.scenario
        n = sc.frames if frames is None else integer(frames, "frames", minimum=1)
        seeds = np.random.SeedSequence(self.seed).generate_state(3 + len(sc.pedestrians))
        robot, follower, peds, crowd = self._actors(seeds)
        ls = sc.lidar
        lidar = Lidar(
            ls.beams, ls.fov, ls.max_range, ls.min_range, ls.range_noise, ls.dropout, ls.mount, int(seeds[0]),
            ls.time_increment,
        )
        odometry = WheelOdometry(**vars(sc.robot.odometry_noise), seed=int(seeds[1]))
        poses, vels, ped_state, continued = self._drive(n, robot, follower, peds, crowd, progress)
        _check_collisions(sc, self.world, poses[:n], teleport=self.kidnap_frame)
        ped_ids = np.arange(self.world.next_id, self.world.next_id + len(peds), dtype=np.int64)
        ranges, hit = self._measure(lidar, poses, ped_ids, ped_state[:, :, [0, 1, 5]], continued)
        poses, ped_state = poses[:n], ped_state[:n]
        w = self.world
        k_static, np_ = len(w), len(peds)
        obj_poses = np.empty((n, k_static + np_, 3))
        obj_poses[:, :k_static] = w.poses[None]
        obj_poses[:, k_static:] = ped_state[:, :, :3]
        obj_vel = np.zeros((n, k_static + np_, 2))
        obj_vel[:, k_static:, 0] = ped_state[:, :, 3] * np.cos(ped_state[:, :, 2])
        obj_vel[:, k_static:, 1] = ped_state[:, :, 3] * np.sin(ped_state[:, :, 2])
        sizes = np.vstack([w.sizes, np.column_stack([ped_state[0, :, 5], np.zeros(np_)])])
        return SimulationLog(
            name=sc.name,
            dt=sc.dt,
            times=sc.dt * np.arange(n, dtype=np.float64),
            true_poses=poses,
            odometry_poses=odometry.integrate(_felt(poses, self.kidnap_frame)),
            robot_velocities=vels,
            ranges=ranges,
            hit_ids=hit,
            angles=lidar.angles.copy(),
            max_range=lidar.max_range,
            min_range=lidar.min_range,
            mount=lidar.mount.copy(),
            object_ids=np.concatenate([w.ids, ped_ids]),
            object_kinds=w.kinds + ["pedestrian"] * np_,
            object_roles=w.roles + [p.role for p in peds],
            object_sizes=sizes,
            object_poses=obj_poses,
            object_velocities=obj_vel,
            world=w,
            beam_times=lidar.beam_times,
            kidnap_frame=self.kidnap_frame if self.kidnap_frame is not None and self.kidnap_frame < n else None,
        )

    def _actors(self, seeds: Any) -> tuple[DiffDriveRobot, PathFollower, list[Pedestrian], Crowd]:
        """The robot on its route, and the walkers (their behaviours seeded from ``seeds[3:]``)."""
        sc = self.scenario
        rs = sc.robot
        robot = DiffDriveRobot(
            rs.pose,
            rs.model,  # type: ignore[arg-type]  # validated by Scenario
            rs.mass,
            rs.offset,
            rs.inertia,
            rs.wheel_radius,
            rs.half_width,
            rs.gain,
            rs.disturbance,
        )
        follower = PathFollower(_route(sc), rs.speed, rs.offset, rs.lookahead)
        peds = [
            Pedestrian(p.pose, p.speed, p.radius, _behavior(p, int(seeds[3 + i])), role=p.role or p.behavior)
            for i, p in enumerate(sc.pedestrians)
        ]
        return robot, follower, peds, Crowd(peds, self.world, robot_radius=rs.radius)

    def _drive(
        self, n: int, robot: DiffDriveRobot, follower: PathFollower, peds: list[Pedestrian], crowd: Crowd, progress: bool
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
        """Steps the robot and the walkers ``n`` frames: ``(poses (n + 1, 3), velocities (n,
        2), walker states (n + 1, walkers, 6): x, y, psi, v, a, radius, and where a kidnapped
        robot would have been at the kidnap frame, or None)``. One instant more than frames:
        a sweeping scan's last beams see the robot on its way."""
        rs, dt = self.scenario.robot, self.scenario.dt
        poses = np.empty((n + 1, 3))
        vels = np.empty((n, 2))
        ped_state = np.empty((n + 1, len(peds), 6))
        steps: Any = range(n)
        if progress:
            from tqdm import tqdm

            steps = tqdm(steps, desc=f"simulate {self.scenario.name}", unit="frame")
        continued = None
        for k in steps:
            if k == self.kidnap_frame:
                continued = robot.pose.copy()
                pose, route = random_free_pose(
                    self.world, np.array(rs.waypoints), self._placements, radius=rs.radius,
                    away_from=robot.pose, min_distance=_KIDNAP_DISTANCE,
                )
                robot.pose, robot.velocity = pose, np.zeros(2)
                follower = PathFollower(route, rs.speed, rs.offset, rs.lookahead)
            poses[k] = robot.pose
            vels[k] = robot.velocity
            for i, p in enumerate(peds):
                ped_state[k, i] = (p.x, p.y, p.psi, p.v, p.a, p.radius)
            robot.step(follower.command(robot.pose), dt)
            crowd.step(dt, robot.pose)
        poses[n] = robot.pose
        for i, p in enumerate(peds):
            ped_state[n, i] = (p.x, p.y, p.psi, p.v, p.a, p.radius)
        return poses, vels, ped_state, continued

    def _measure(
        self, lidar: Lidar, poses: FloatArray, ped_ids: Any, circles: FloatArray, continued: FloatArray | None
    ) -> tuple[Any, Any]:
        """The scans of the ``n + 1`` instants ``poses`` (walkers as ``circles``): ranges and
        hit ids of the first ``n`` frames."""
        n, dt = len(poses) - 1, self.scenario.dt
        if lidar.beam_times is None:
            return lidar.measure(self.world, poses[:n], ped_ids, circles[:n])
        if continued is None or self.kidnap_frame is None:
            return lidar.measure_sweep(self.world, poses, dt, ped_ids, circles)
        # The sweep before the teleport ends where the robot would have been.
        k = self.kidnap_frame
        before = lidar.measure_sweep(self.world, np.vstack([poses[:k], continued]), dt, ped_ids, circles[: k + 1])
        after = lidar.measure_sweep(self.world, poses[k:], dt, ped_ids, circles[k:])
        return np.vstack([before[0], after[0]]), np.vstack([before[1], after[1]])

_KIDNAP_DISTANCE = 2.0
"""m: a kidnapped robot lands at least this far from where it was."""


def _felt(poses: FloatArray, kidnap_frame: int | None) -> FloatArray:
    """The poses the wheels feel: the teleport at ``kidnap_frame`` taken out (no motion over
    that step), the motion after it kept."""
    k = kidnap_frame
    if k is None or k >= len(poses):
        return poses
    felt = poses.copy()
    felt[k:] = compose(poses[k - 1], compose(inverse(poses[k]), poses[k:]))
    return felt


__all__ = ["Frame", "ObjectState", "Simulation", "SimulationLog"]
