"""Run a scenario: integrate the robot and the pedestrians frame by frame (Python, cheap
scalar maths), then cast every frame's scan in one Rust call, since scans do not affect
the motion. The result is a :class:`SimulationLog`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write
from .._validate import FloatArray, integer
from ..errors import InvalidInputError
from ..scan import IntArray, Scan
from .lidar import Lidar
from .pedestrians import Behavior, Crowd, Pedestrian, Pursuer, Wander, Waypoints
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
        scans: list of the ``F`` :class:`~lidar2d.scan.Scan` (views of ``ranges``).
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
        for arr in (times, true_poses, odometry_poses, robot_velocities, ranges, hit_ids, angles, mount,
                    object_ids, object_sizes, object_poses, object_velocities):
            arr.setflags(write=False)
        self.scans: list[Scan] = [
            Scan._trusted(ranges[k], angles, times[k], self.max_range, self.min_range, hit_ids[k], mount, true_poses[k])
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
        }
        save = np.savez_compressed if compress else np.savez

        def write(tmp: Path) -> None:
            with tmp.open("wb") as fh:  # a file object: savez would append ".npz" to a name
                save(fh, **arrays)

        atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save` (``allow_pickle=False``)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"{path}: not a simulation log: {exc}") from None
        if int(d.get("format_version", -1)) != _FORMAT_VERSION:
            raise InvalidInputError(f"{path}: unsupported log format version")
        missing = sorted(_KEYS - d.keys())
        if missing:
            raise InvalidInputError(f"{path}: missing arrays {', '.join(missing)}")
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


class Simulation:
    """Simulates a :class:`~lidar2d.sim.scenario.Scenario`.

    Args:
        scenario: what to simulate.
        seed: seed of every random process (LIDAR noise, odometry noise, behaviours); default
            the scenario's ``seed``. The same seed gives the same log.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidInputError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else integer(seed, "seed", minimum=0)
        ws = scenario.world
        self.world = World(
            walls=[list(w) for w in ws.walls],
            polylines=[list(p) for p in ws.polylines],
            boxes=[[*b.center, *b.size, b.angle] for b in ws.boxes],
            circles=[[*c.center, c.radius] for c in ws.circles],
            box_roles=[b.role for b in ws.boxes],
            circle_roles=[c.role for c in ws.circles],
        )

    def run(self, frames: int | None = None, progress: bool = True) -> SimulationLog:
        """Simulate ``frames`` frames (default the scenario's) and return the log.

        Frame ``k`` is the state at time ``k * dt``: frame 0 is the initial state.
        """
        sc = self.scenario
        n = sc.frames if frames is None else integer(frames, "frames", minimum=1)
        dt = sc.dt
        seeds = np.random.SeedSequence(self.seed).generate_state(3 + len(sc.pedestrians))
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
        follower = PathFollower(rs.waypoints if len(rs.waypoints) > 1 else [rs.pose[:2], *rs.waypoints],
                                rs.speed, rs.offset, rs.lookahead)
        peds = [
            Pedestrian(p.pose, p.speed, p.radius, _behavior(p, int(seeds[3 + i])), role=p.role or p.behavior)
            for i, p in enumerate(sc.pedestrians)
        ]
        crowd = Crowd(peds, self.world, robot_radius=rs.radius)
        ls = sc.lidar
        lidar = Lidar(ls.beams, ls.fov, ls.max_range, ls.min_range, ls.range_noise, ls.dropout, ls.mount, int(seeds[0]))
        odometry = WheelOdometry(**vars(rs.odometry_noise), seed=int(seeds[1]))

        np_ = len(peds)
        poses = np.empty((n, 3))
        vels = np.empty((n, 2))
        ped_state = np.empty((n, np_, 6))
        steps: Any = range(n)
        if progress:
            from tqdm import tqdm

            steps = tqdm(steps, desc=f"simulate {sc.name}", unit="frame")
        for k in steps:
            poses[k] = robot.pose
            vels[k] = robot.velocity
            for i, p in enumerate(peds):
                ped_state[k, i] = (p.x, p.y, p.psi, p.v, p.a, p.radius)
            robot.step(follower.command(robot.pose), dt)
            crowd.step(dt, robot.pose)

        ped_ids = np.arange(self.world.next_id, self.world.next_id + np_, dtype=np.int64)
        ranges, hit = lidar.measure(self.world, poses, ped_ids, ped_state[:, :, [0, 1, 5]])
        w = self.world
        k_static = len(w)
        obj_poses = np.empty((n, k_static + np_, 3))
        obj_poses[:, :k_static] = w.poses[None]
        obj_poses[:, k_static:] = ped_state[:, :, :3]
        obj_vel = np.zeros((n, k_static + np_, 2))
        obj_vel[:, k_static:, 0] = ped_state[:, :, 3] * np.cos(ped_state[:, :, 2])
        obj_vel[:, k_static:, 1] = ped_state[:, :, 3] * np.sin(ped_state[:, :, 2])
        sizes = np.vstack([w.sizes, np.column_stack([ped_state[0, :, 5], np.zeros(np_)])])
        return SimulationLog(
            name=sc.name,
            dt=dt,
            times=dt * np.arange(n, dtype=np.float64),
            true_poses=poses,
            odometry_poses=odometry.integrate(poses),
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
        )


__all__ = ["Frame", "ObjectState", "Simulation", "SimulationLog"]
