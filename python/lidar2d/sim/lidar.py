"""A simulated 2D LIDAR: beams fanned out around the sensor, range noise and dropout.

Beam angles are in the sensor frame (rad, ccw from its x axis). The sensor sits on the robot
at ``mount = (x, y, theta)`` (robot frame). Ranges follow ROS REP 117: ``+inf`` for no return.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_pose, as_poses, finite, integer
from ..errors import InvalidInputError
from ..scan import IntArray, Scan
from ..se2 import compose
from .world import World


def _check_world(world: Any) -> None:
    if not isinstance(world, World):
        raise InvalidInputError(f"world must be a World, got {type(world).__name__}")


class Lidar:
    """A 2D scanning range finder.

    Args:
        beams: number of beams, >= 1.
        fov: field of view (rad), in (0, 2*pi]. A full turn gives beams at
            ``-pi + k * 2*pi / beams``; a smaller fan spans ``[-fov/2, fov/2]`` inclusive.
        max_range: farthest return (m), > 0; farther beams read ``+inf``.
        min_range: nearest valid return (m), >= 0 (closer returns are kept but invalid).
        range_noise: standard deviation of the Gaussian range noise (m), >= 0.
        dropout: probability in [0, 1) that a beam returns nothing (``+inf``, id -1).
        mount: sensor pose in the robot frame ``(x, y, theta)`` (m, m, rad).
        seed: seed of the noise generator (numpy ``default_rng``).
        time_increment: time between two consecutive beams (s), >= 0 (ROS
            ``LaserScan.time_increment``). 0: every beam at the scan's time. Otherwise the
            beams sweep in index order (counter-clockwise), beam ``j`` at ``j *
            time_increment`` after the scan's time (:attr:`beam_times`), see
            :meth:`measure_sweep`.
    """

    def __init__(
        self,
        beams: int = 720,
        fov: float = 2 * math.pi,
        max_range: float = 18.0,
        min_range: float = 0.0,
        range_noise: float = 0.0,
        dropout: float = 0.0,
        mount: Any = (0.0, 0.0, 0.0),
        seed: int | None = None,
        time_increment: float = 0.0,
    ) -> None:
        self.beams = integer(beams, "beams", minimum=1)
        self.fov = finite(fov, "fov", positive=True)
        if self.fov > 2 * math.pi + 1e-12:
            raise InvalidInputError(f"fov must be <= 2*pi, got {fov}")
        self.max_range = finite(max_range, "max_range", positive=True)
        self.min_range = finite(min_range, "min_range", nonnegative=True)
        if self.min_range >= self.max_range:
            raise InvalidInputError("min_range must be smaller than max_range")
        self.range_noise = finite(range_noise, "range_noise", nonnegative=True)
        self.dropout = finite(dropout, "dropout", nonnegative=True)
        if self.dropout >= 1:
            raise InvalidInputError(f"dropout must be < 1, got {dropout}")
        self.mount: FloatArray = as_pose(mount, "mount")
        self.mount.setflags(write=False)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        if self.fov >= 2 * math.pi - 1e-12:
            angles = -math.pi + 2 * math.pi * np.arange(self.beams) / self.beams
        elif self.beams == 1:
            angles = np.zeros(1)
        else:
            angles = np.linspace(-self.fov / 2, self.fov / 2, self.beams)
        self.angles: FloatArray = angles
        self.angles.setflags(write=False)
        self.time_increment = finite(time_increment, "time_increment", nonnegative=True)
        self.beam_times: FloatArray | None = None
        if self.time_increment > 0:
            self.beam_times = self.time_increment * np.arange(self.beams, dtype=np.float64)
            self.beam_times.setflags(write=False)

    def __repr__(self) -> str:
        return (
            f"Lidar(beams={self.beams}, fov={self.fov:.4f}, max_range={self.max_range}, "
            f"range_noise={self.range_noise}, dropout={self.dropout}, time_increment={self.time_increment})"
        )

    def sensor_poses(self, poses: Any) -> FloatArray:
        """World-frame sensor poses ``(F, 3)`` of robot poses ``(F, 3)`` (world frame)."""
        return compose(poses, self.mount)

    def measure(
        self,
        world: World,
        poses: Any,
        dynamic_ids: Any = None,
        dynamic_circles: Any = None,
    ) -> tuple[FloatArray, IntArray]:
        """Scan from many robot poses in one Rust call, with noise and dropout applied.

        Args:
            world: the static world.
            poses: ``(F, 3)`` robot poses (world frame).
            dynamic_ids: ``(D,)`` ids of the moving circles; default none.
            dynamic_circles: ``(F, D, 3)`` their ``[x, y, radius]`` per frame (m, world frame).

        Returns:
            ``(ranges (F, B), hit_ids (F, B))`` in the sensor frame's beam order.
        """
        _check_world(world)
        p = as_poses(poses, "poses")
        ids, dyn = self._dynamic(world, p.shape[0], dynamic_ids, dynamic_circles)
        ranges, hit = world.scan_batch(self.sensor_poses(p), self.angles, self.max_range, ids, dyn)
        self._corrupt(ranges, hit)
        return ranges, hit

    def measure_sweep(
        self,
        world: World,
        poses: Any,
        dt: float,
        dynamic_ids: Any = None,
        dynamic_circles: Any = None,
    ) -> tuple[FloatArray, IntArray]:
        """Scans of the sweeping sensor while the robot moves, in one Rust call, with noise
        and dropout applied.

        Scan ``k`` starts at instant ``k``; its beam ``j`` is cast ``beam_times[j]`` later, from
        the sensor pose interpolated between the robot poses of instants ``k`` and ``k + 1``
        (``dt`` apart), and sees the moving circles interpolated the same way.

        Args:
            world: the static world.
            poses: ``(F + 1, 3)`` robot poses at the instants ``0, dt, ..., F dt`` (world frame).
            dt: time between instants (s), >= the sweep ``beam_times[-1]``.
            dynamic_ids: ``(D,)`` ids of the moving circles; default none.
            dynamic_circles: ``(F + 1, D, 3)`` their ``[x, y, radius]`` at the instants.

        Returns:
            ``(ranges (F, B), hit_ids (F, B))``.
        """
        _check_world(world)
        p = as_poses(poses, "poses")
        if p.shape[0] < 1:
            raise InvalidInputError(f"poses must have shape (F + 1, 3), got {p.shape}")
        step = finite(dt, "dt", positive=True)
        times = np.zeros(self.beams) if self.beam_times is None else self.beam_times
        if times[-1] > step:
            raise InvalidInputError(f"the sweep ({times[-1]:g} s) must not be longer than dt = {step:g} s")
        ids, dyn = self._dynamic(world, p.shape[0], dynamic_ids, dynamic_circles)
        ranges, hit = world.scan_sweep(self.sensor_poses(p), times / step, self.angles, self.max_range, ids, dyn)
        self._corrupt(ranges, hit)
        return ranges, hit

    @staticmethod
    def _dynamic(world: World, frames: int, dynamic_ids: Any, dynamic_circles: Any) -> tuple[IntArray, FloatArray]:
        """Validated moving circles: ids ``(D,)`` and ``[x, y, radius]`` rows ``(frames, D, 3)``."""
        if dynamic_ids is None:
            return np.zeros(0, dtype=np.int64), np.zeros((frames, 0, 3))
        ids = world._dynamic_ids(dynamic_ids, "dynamic_ids")
        dyn = as_float_array(dynamic_circles, "dynamic_circles", 3)
        if dyn.shape != (frames, ids.shape[0], 3):
            raise InvalidInputError(f"dynamic_circles must have shape {(frames, ids.shape[0], 3)}, got {dyn.shape}")
        return ids, dyn

    def _corrupt(self, ranges: FloatArray, hit: IntArray) -> None:
        """Add range noise and dropout in place; returns pushed past ``max_range`` are lost."""
        if self.range_noise > 0:
            # float32 draws are twice as fast and ample for centimetre noise.
            ranges += self.range_noise * self._rng.standard_normal(ranges.shape, dtype=np.float32)
            np.maximum(ranges, 0.0, out=ranges)
        lost = ranges > self.max_range
        if self.dropout > 0:
            lost |= self._rng.random(ranges.shape) < self.dropout
        ranges[lost] = np.inf
        hit[lost] = -1

    def scan(self, world: World, pose: Any, time: float = 0.0) -> Scan:
        """One scan from robot pose ``pose`` (world frame) at ``time`` (s).

        The world's current dynamic circles (:meth:`World.set_dynamic`) are seen; the robot
        stands still during the sweep.
        """
        _check_world(world)
        p = as_pose(pose)
        t = finite(time, "time")
        dyn = world._dyn[None, :, :]
        ranges, hit = self.measure(world, p[None, :], world._dyn_ids, dyn)
        return Scan._trusted(
            ranges[0], self.angles, t, self.max_range, self.min_range, hit[0], self.mount, p, self.beam_times
        )


__all__ = ["Lidar"]
