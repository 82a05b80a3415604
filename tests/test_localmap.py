"""The Rust keyframe store behind Slam's local maps (``_core.LocalMapCore``) against numpy."""

from __future__ import annotations

import numpy as np
import pytest

import lidar2d
from lidar2d import _core
from lidar2d.se2 import transform_points


def _keyframes(rng: np.random.Generator, n: int) -> tuple[list[np.ndarray], np.ndarray]:
    clouds = [rng.normal(size=(int(rng.integers(0, 300)), 2)) * 4.0 for _ in range(n)]
    poses = np.c_[rng.uniform(-20, 20, (n, 2)), rng.uniform(-4, 4, n)]
    return clouds, poses


def test_world_points_and_local_map_match_the_numpy_path(rng: np.random.Generator) -> None:
    clouds, poses = _keyframes(rng, 12)
    m = _core.LocalMapCore(0.05)
    for c, p in zip(clouds, poses):
        m.push(c, tuple(p))
    assert len(m) == 12
    world = [transform_points(p, c) for c, p in zip(clouds, poses)]
    for k in range(12):
        np.testing.assert_array_equal(m.world(k), world[k])
    np.testing.assert_array_equal(m.points(3, 9), np.concatenate(world[3:9]))
    want = _core.voxel_mean(np.concatenate(world[2:12]), 0.05)
    np.testing.assert_array_equal(m.voxel_means(2, 12), want)
    # New poses move every keyframe.
    moved = poses + [1.0, -2.0, 0.5]
    m.set_poses(moved)
    np.testing.assert_array_equal(m.world(5), transform_points(moved[5], clouds[5]))


def test_empty_and_bad_input() -> None:
    m = _core.LocalMapCore(0.1)
    m.push(np.zeros((0, 2)), (0.0, 0.0, 0.0))
    assert m.voxel_means(0, 1).shape == (0, 2)
    assert m.points(0, 0).shape == (0, 2)
    with pytest.raises(lidar2d.InvalidInputError, match="voxel"):
        _core.LocalMapCore(0.0)
    with pytest.raises(lidar2d.InvalidInputError, match="finite"):
        m.push(np.array([[np.nan, 0.0]]), (0.0, 0.0, 0.0))
    with pytest.raises(lidar2d.InvalidInputError, match="finite"):
        m.push(np.zeros((1, 2)), (0.0, np.inf, 0.0))
    with pytest.raises(lidar2d.InvalidInputError, match="out of range"):
        m.voxel_means(0, 2)
    with pytest.raises(lidar2d.InvalidInputError, match="out of range"):
        m.world(1)
    with pytest.raises(lidar2d.InvalidInputError, match="one per keyframe"):
        m.set_poses(np.zeros((2, 3)))
    with pytest.raises(lidar2d.InvalidInputError, match=r"\(K, 3\)"):
        m.set_poses(np.zeros((1, 2)))
    with pytest.raises(lidar2d.InvalidInputError, match="points"):
        m.push(np.zeros((3, 3)), (0.0, 0.0, 0.0))
