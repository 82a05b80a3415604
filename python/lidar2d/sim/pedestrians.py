"""The paper's pedestrians (eq. 8-10): unicycles with a behaviour and simple avoidance.

A pedestrian's state is ``S = [x, y, psi, v, a, r]`` (eq. 8): position (m, world frame),
heading (rad), speed (m/s), acceleration (m/s^2) and body radius (m). It moves as the
unicycle of eq. 10, ``(x', y', psi') = (v cos psi, v sin psi, omega)``, with ``v' = a``.
A behaviour chooses a desired heading and speed; obstacles within reach bend the heading
away (a repulsive field on the distance to each surface), and a final projection keeps the
body out of walls, boxes, circles, the robot and the other pedestrians.

Static obstacles as a pedestrian sees them have the state ``[x, y, r]`` (eq. 9), see
:func:`static_obstacle_states`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._validate import FloatArray, as_points, as_pose, finite
from ..errors import InvalidInputError
from .world import World

HEADING_GAIN = 3.0
"""Heading loop of every pedestrian: ``omega = HEADING_GAIN * (desired - psi)`` (1/s), bounded."""
SPEED_GAIN = 2.0
"""Speed loop: ``a = SPEED_GAIN * (desired - v)`` (1/s), bounded."""


class _Noise:
    """An Ornstein-Uhlenbeck process with unit stationary std and correlation time ``tau`` (s)."""

    def __init__(self, rng: np.random.Generator, tau: float) -> None:
        self.rng, self.tau, self.z = rng, tau, float(rng.normal())

    def step(self, dt: float) -> float:
        phi = math.exp(-dt / self.tau)
        self.z = phi * self.z + math.sqrt(1 - phi * phi) * float(self.rng.normal())
        return self.z


class Behavior:
    """Base of the behaviours: :meth:`desired` gives ``(heading (rad), speed (m/s))``.

    Args:
        speed_variation: relative std of the speed around the nominal speed (slowly varying).
        heading_variation: std of a slowly varying heading offset (rad): nonlinear paths.
        correlation_time: correlation time of both variations (s).
        seed: seed of their noise.
    """

    name = "behavior"

    def __init__(
        self,
        speed_variation: float = 0.2,
        heading_variation: float = 0.3,
        correlation_time: float = 4.0,
        seed: int | None = None,
    ) -> None:
        self.speed_variation = finite(speed_variation, "speed_variation", nonnegative=True)
        self.heading_variation = finite(heading_variation, "heading_variation", nonnegative=True)
        self.correlation_time = finite(correlation_time, "correlation_time", positive=True)
        self.seed = seed
        rng = np.random.default_rng(seed)
        self._speed_noise = _Noise(rng, self.correlation_time)
        self._heading_noise = _Noise(rng, self.correlation_time)

    def _vary(self, heading: float, speed: float, dt: float) -> tuple[float, float]:
        zs = max(-2.0, min(2.0, self._speed_noise.step(dt)))
        zh = self._heading_noise.step(dt)
        return heading + self.heading_variation * zh, max(0.0, speed * (1 + self.speed_variation * zs))

    def desired(self, ped: Pedestrian, robot_pose: FloatArray, dt: float) -> tuple[float, float]:
        """Desired heading and speed of ``ped`` given the robot's pose (world frame)."""
        raise NotImplementedError


class Pursuer(Behavior):
    """Heads for the robot (the paper's "pedestrian pursuer") at a bounded speed and, near
    it, circles it at ``standoff`` metres (centre to robot point C) instead of ramming it.

    The heading is the bearing to the robot turned by ``pi/2 - atan(e / softness)``, where
    ``e`` is the distance minus the standoff: far away it walks straight at the robot, at the
    standoff it walks tangentially, closer it walks away.
    """

    name = "pursuer"

    def __init__(self, standoff: float = 1.2, softness: float = 0.5, clockwise: bool = False, **kw: Any) -> None:
        super().__init__(**kw)
        self.standoff = finite(standoff, "standoff", positive=True)
        self.softness = finite(softness, "softness", positive=True)
        self.direction = -1.0 if clockwise else 1.0

    def desired(self, ped: Pedestrian, robot_pose: FloatArray, dt: float) -> tuple[float, float]:
        dx, dy = robot_pose[0] - ped.x, robot_pose[1] - ped.y
        e = math.hypot(dx, dy) - self.standoff
        bearing = math.atan2(dy, dx)
        turn = math.pi / 2 - math.atan2(e, self.softness)
        return self._vary(bearing - self.direction * turn, ped.speed, dt)


class Waypoints(Behavior):
    """Walks a loop (or a path) of waypoints; the heading turns smoothly at the turn rate limit."""

    name = "waypoints"

    def __init__(self, waypoints: Any, loop: bool = True, tolerance: float = 0.3, **kw: Any) -> None:
        kw.setdefault("heading_variation", 0.15)
        super().__init__(**kw)
        self.waypoints: FloatArray = as_points(waypoints, "waypoints")
        if self.waypoints.shape[0] < 1:
            raise InvalidInputError("waypoints needs at least 1 point")
        self.loop = bool(loop)
        self.tolerance = finite(tolerance, "tolerance", positive=True)
        self.index = 0

    def desired(self, ped: Pedestrian, robot_pose: FloatArray, dt: float) -> tuple[float, float]:
        n = len(self.waypoints)
        tx, ty = self.waypoints[self.index]
        if math.hypot(tx - ped.x, ty - ped.y) < self.tolerance:
            if self.index + 1 < n or self.loop:
                self.index = (self.index + 1) % n
            tx, ty = self.waypoints[self.index]
        d = math.hypot(tx - ped.x, ty - ped.y)
        heading, speed = self._vary(math.atan2(ty - ped.y, tx - ped.x), ped.speed, dt)
        if not self.loop and self.index == n - 1:
            speed *= min(1.0, d / self.tolerance)
        return heading, speed


class Wander(Behavior):
    """Random walk with variable speed and curvature: the heading integrates a slowly varying
    turn rate of std ``turn_rate`` (rad/s)."""

    name = "wander"

    def __init__(self, turn_rate: float = 0.4, **kw: Any) -> None:
        kw.setdefault("speed_variation", 0.3)
        kw.setdefault("heading_variation", 0.0)
        super().__init__(**kw)
        self.turn_rate = finite(turn_rate, "turn_rate", nonnegative=True)
        turn_seed = None if self.seed is None else self.seed + 1
        self._turn_noise = _Noise(np.random.default_rng(turn_seed), self.correlation_time)

    def desired(self, ped: Pedestrian, robot_pose: FloatArray, dt: float) -> tuple[float, float]:
        # Aim off the current heading (so that avoidance turns are kept) by the amount that
        # makes the heading loop turn at the sampled rate.
        turn = self.turn_rate * self._turn_noise.step(dt)
        return self._vary(ped.psi + turn / HEADING_GAIN, ped.speed, dt)


class Pedestrian:
    """A pedestrian: state ``S = [x, y, psi, v, a, r]`` (eq. 8) and a behaviour.

    Args:
        pose: ``(x, y, psi)`` (m, m, rad), world frame.
        speed: nominal walking speed (m/s), > 0; the paper: 0.30.
        radius: body radius ``r`` (m), > 0 (the paper detects 0.13 to 0.20).
        behavior: a :class:`Pursuer`, :class:`Waypoints` or :class:`Wander`.
        max_accel: bound of ``|a|`` (m/s^2).
        max_turn_rate: bound of ``|omega|`` (rad/s).
        role: free label kept in the ground truth (default the behaviour's name).
    """

    def __init__(
        self,
        pose: Any,
        speed: float = 0.3,
        radius: float = 0.18,
        behavior: Behavior | None = None,
        max_accel: float = 0.5,
        max_turn_rate: float = 1.5,
        role: str | None = None,
    ) -> None:
        p = as_pose(pose)
        self.x, self.y, self.psi = float(p[0]), float(p[1]), float(p[2])
        self.speed = finite(speed, "speed", positive=True)
        self.radius = finite(radius, "radius", positive=True)
        self.behavior = behavior if behavior is not None else Wander()
        if not isinstance(self.behavior, Behavior):
            raise InvalidInputError(f"behavior must be a Behavior, got {type(behavior).__name__}")
        self.max_accel = finite(max_accel, "max_accel", positive=True)
        self.max_turn_rate = finite(max_turn_rate, "max_turn_rate", positive=True)
        self.v = 0.0
        self.a = 0.0
        self.omega = 0.0
        self.role = self.behavior.name if role is None else str(role)

    @property
    def state(self) -> FloatArray:
        """``S = [x, y, psi, v, a, r]`` (eq. 8)."""
        return np.array([self.x, self.y, self.psi, self.v, self.a, self.radius])

    @property
    def velocity(self) -> FloatArray:
        """World-frame velocity ``(v cos psi, v sin psi)`` (m/s)."""
        return np.array([self.v * math.cos(self.psi), self.v * math.sin(self.psi)])

    def __repr__(self) -> str:
        return f"Pedestrian(S={np.round(self.state, 3).tolist()}, behavior={self.behavior.name})"


def static_obstacle_states(world: World) -> FloatArray:
    """``(M, 3)`` states ``[x, y, r]`` (eq. 9) of the world's circles and boxes (a box by its
    circumscribed circle), world frame, m."""
    boxes = np.column_stack([world.boxes[:, :2], np.hypot(world.boxes[:, 2], world.boxes[:, 3]) / 2])
    return np.vstack([world.circles, boxes]).reshape(-1, 3)


class Crowd:
    """Steps a group of pedestrians together (vectorised avoidance and integration).

    Args:
        pedestrians: the pedestrians (mutated in place by :meth:`step`).
        world: the static world they avoid.
        robot_radius: radius of the robot's body for avoidance (m).
        influence: distance (m) from a surface at which avoidance starts.
        clearance: gap (m) kept by the final projection.
    """

    def __init__(
        self,
        pedestrians: Sequence[Pedestrian],
        world: World,
        robot_radius: float = 0.3,
        influence: float = 0.6,
        clearance: float = 0.02,
    ) -> None:
        self.pedestrians = list(pedestrians)
        for i, ped in enumerate(self.pedestrians):
            if not isinstance(ped, Pedestrian):
                raise InvalidInputError(f"pedestrians[{i}] must be a Pedestrian, got {type(ped).__name__}")
        if not isinstance(world, World):
            raise InvalidInputError(f"world must be a World, got {type(world).__name__}")
        self.world = world
        self.robot_radius = finite(robot_radius, "robot_radius", nonnegative=True)
        self.influence = finite(influence, "influence", positive=True)
        self.clearance = finite(clearance, "clearance", nonnegative=True)
        self.radii: FloatArray = np.array([p.radius for p in self.pedestrians])

    def positions(self) -> FloatArray:
        """``(P, 2)`` current positions (m, world frame)."""
        return np.array([[p.x, p.y] for p in self.pedestrians]).reshape(-1, 2)

    def _distances(self, pos: list[tuple[float, float]], robot_pose: Any) -> tuple[FloatArray, FloatArray]:
        """Surface distances ``(P, K + 1 + P)`` and outward normals ``(P, K + 1 + P, 2)`` from
        each pedestrian to the static shapes, the robot and every pedestrian (itself at +inf)."""
        others = [[float(robot_pose[0]), float(robot_pose[1]), max(self.robot_radius, 1e-9)]]
        others += [[x, y, p.radius] for (x, y), p in zip(pos, self.pedestrians)]
        dist, normal = self.world._inner.surface_distances(np.array(pos, dtype=np.float64), np.array(others))
        k = len(self.world) + 1
        n = len(pos)
        dist[np.arange(n), k + np.arange(n)] = math.inf
        return dist, normal

    def step(self, dt: float, robot_pose: Any) -> None:
        """Advance every pedestrian by ``dt`` (s); the robot is at ``robot_pose`` (world frame).

        Scalar float arithmetic per pedestrian (faster than numpy on a handful of values),
        over the few surfaces within reach only: numpy picks them from one Rust call's
        distances. The sums run in surface order, so the result does not depend on how many
        surfaces are far away.
        """
        peds = self.pedestrians
        if not peds:
            return
        rp = np.asarray(robot_pose, dtype=np.float64)
        infl = self.influence
        dist, normal = self._distances([(p.x, p.y) for p in peds], rp)
        near = dist - self.radii[:, None] < infl
        new_pos = []
        updates = []
        for i, p in enumerate(peds):
            heading, speed = p.behavior.desired(p, rp, dt)
            sx, sy = math.cos(heading), math.sin(heading)
            cp, sp = math.cos(p.psi), math.sin(p.psi)
            close = math.inf
            idx = np.flatnonzero(near[i])
            for d, (nx, ny) in zip(dist[i, idx].tolist(), normal[i, idx].tolist()):
                gap = d - p.radius
                # Repulsion grows as the gap closes: weight 1/gap - 1/influence.
                w = 0.15 * (1.0 / max(gap, 1e-3) - 1.0 / infl)
                sx += w * nx
                sy += w * ny
                # Slow down for what is close ahead.
                if -(cp * nx + sp * ny) > 0.5 and gap < close:
                    close = gap
            target = math.atan2(sy, sx)
            speed *= min(max(close / infl, 0.0), 1.0)
            err = (target - p.psi + math.pi) % (2 * math.pi) - math.pi
            omega = min(max(HEADING_GAIN * err, -p.max_turn_rate), p.max_turn_rate)
            acc = min(max(SPEED_GAIN * (speed - p.v), -p.max_accel), p.max_accel)
            # Unicycle (eq. 10): midpoint rule for the heading, v' = a.
            v_new = max(p.v + acc * dt, 0.0)
            v_mid = 0.5 * (p.v + v_new)
            psi_mid = p.psi + 0.5 * omega * dt
            new_pos.append((p.x + dt * v_mid * math.cos(psi_mid), p.y + dt * v_mid * math.sin(psi_mid)))
            updates.append(((p.psi + omega * dt + math.pi) % (2 * math.pi) - math.pi, v_new, omega))
        new_pos = self._project(new_pos, rp)
        for p, (x, y), (psi, v_new, omega) in zip(peds, new_pos, updates):
            p.x, p.y, p.psi = x, y, psi
            p.a = (v_new - p.v) / dt
            p.v, p.omega = v_new, omega

    def _project(self, pos: list[tuple[float, float]], robot_pose: FloatArray) -> list[tuple[float, float]]:
        """Push bodies out of anything they overlap (up to three sweeps)."""
        reach = [p.radius + self.clearance for p in self.pedestrians]
        for _ in range(3):
            dist, normal = self._distances(pos, robot_pose)
            over = dist < np.array(reach)[:, None]
            if not over.any():
                break
            out = []
            for i, (x, y) in enumerate(pos):
                r = reach[i]
                idx = np.flatnonzero(over[i])
                for d, (nx, ny) in zip(dist[i, idx].tolist(), normal[i, idx].tolist()):
                    x += (r - d) * nx
                    y += (r - d) * ny
                out.append((x, y))
            pos = out
        return pos


__all__ = ["Behavior", "Crowd", "Pedestrian", "Pursuer", "Wander", "Waypoints", "static_obstacle_states"]
