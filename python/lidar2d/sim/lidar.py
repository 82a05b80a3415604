"""A simulated 2D LIDAR: beams fanned out around the sensor, range noise and dropout.

Beam angles are in the sensor frame (rad, ccw from its x axis). The sensor sits on the robot
at ``mount = (x, y, theta)`` (robot frame). Ranges follow ROS REP 117: ``+inf`` for no return.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_pose, finite, integer
from ..errors import InvalidInputError
from ..scan import IntArray, Scan, compose
from .world import World, _ids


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

    def __repr__(self) -> str:
        return (
            f"Lidar(beams={self.beams}, fov={self.fov:.4f}, max_range={self.max_range}, "
            f"range_noise={self.range_noise}, dropout={self.dropout})"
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
        p = as_float_array(poses, "poses", 2)
        if p.shape[1] != 3:
            raise InvalidInputError(f"poses must have shape (F, 3), got {p.shape}")
        if dynamic_ids is None:
            ids = np.zeros(0, dtype=np.int64)
            dyn = np.zeros((p.shape[0], 0, 3))
        else:
            ids = _ids(dynamic_ids, "dynamic_ids")
            dyn = as_float_array(dynamic_circles, "dynamic_circles", 3)
            if dyn.shape != (p.shape[0], ids.shape[0], 3):
                raise InvalidInputError(
                    f"dynamic_circles must have shape {(p.shape[0], ids.shape[0], 3)}, got {dyn.shape}"
                )
        ranges, hit = world.scan_batch(self.sensor_poses(p), self.angles, self.max_range, ids, dyn)
        self._corrupt(ranges, hit)
        return ranges, hit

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

        The world's current dynamic circles (:meth:`World.set_dynamic`) are seen.
        """
        p = as_pose(pose)
        t = finite(time, "time")
        dyn = world._dyn[None, :, :]
        ranges, hit = self.measure(world, p[None, :], world._dyn_ids, dyn)
        return Scan._trusted(
            ranges[0], self.angles, t, self.max_range, self.min_range, hit[0], self.mount, p
        )


__all__ = ["Lidar"]
