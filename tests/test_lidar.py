from __future__ import annotations

import numpy as np
import pytest

import lidar2d
from lidar2d import Lidar, World
from lidar2d.se2 import compose


def _room() -> World:
    walls = [[[-5, -4], [5, -4]], [[5, -4], [5, 4]], [[5, 4], [-5, 4]], [[-5, 4], [-5, -4]]]
    return World(walls=walls, boxes=[[2.0, 1.0, 0.8, 0.8, 0.3]], circles=[[0.0, 2.5, 0.2]])


def test_beam_layout() -> None:
    full = Lidar(beams=720)
    np.testing.assert_allclose(full.angles, -np.pi + np.arange(720) * 2 * np.pi / 720)
    fan = Lidar(beams=5, fov=np.pi / 2)
    np.testing.assert_allclose(fan.angles, np.linspace(-np.pi / 4, np.pi / 4, 5))
    assert Lidar(beams=1, fov=1.0).angles.tolist() == [0.0]


def test_noiseless_scan_equals_world_raycast_from_the_mounted_sensor() -> None:
    w = _room()
    lidar = Lidar(beams=360, mount=(0.2, 0.1, 0.5))
    pose = np.array([0.5, -1.0, 0.7])
    scan = lidar.scan(w, pose, time=3.0)
    sensor = compose(pose, lidar.mount)
    n = len(lidar.angles)
    r, i = w.raycast(np.tile(sensor[:2], (n, 1)), sensor[2] + lidar.angles, lidar.max_range)
    np.testing.assert_allclose(scan.ranges, r, atol=1e-9)
    np.testing.assert_array_equal(scan.hit_ids, i)
    assert scan.time == 3.0 and scan.max_range == 18.0
    np.testing.assert_array_equal(scan.pose, pose)
    # World points of the returns lie on the walls / box / circle.
    pts = scan.points("world")
    d, _ = w.surface_distances(pts)
    assert np.abs(d).min(axis=1).max() < 1e-9


def test_range_noise_is_gaussian_with_the_given_sigma_and_seeded() -> None:
    w = _room()
    clean = Lidar(beams=720).scan(w, (0.0, 0.0, 0.0)).ranges
    noisy = Lidar(beams=720, range_noise=0.05, seed=3)
    errs = np.concatenate([noisy.scan(w, (0.0, 0.0, 0.0)).ranges - clean for _ in range(20)])
    assert abs(errs.mean()) < 4 * 0.05 / np.sqrt(errs.size)
    assert errs.std() == pytest.approx(0.05, rel=0.03)
    again = Lidar(beams=720, range_noise=0.05, seed=3).scan(w, (0.0, 0.0, 0.0)).ranges
    np.testing.assert_array_equal(again, clean + errs[:720])


def test_dropout_and_max_range() -> None:
    w = _room()
    scan = Lidar(beams=2000, dropout=0.3, seed=1).scan(w, (0.0, 0.0, 0.0))
    lost = np.isinf(scan.ranges)
    assert lost.mean() == pytest.approx(0.3, abs=0.04)
    assert (scan.hit_ids[lost] == -1).all() and (scan.hit_ids[~lost] >= 0).all()
    short = Lidar(beams=360, max_range=4.5).scan(w, (0.0, 0.0, 0.0))
    assert np.isinf(short.ranges).any() and np.nanmax(short.ranges[np.isfinite(short.ranges)]) <= 4.5


def test_measure_batches_poses_and_moving_circles() -> None:
    w = _room()
    lidar = Lidar(beams=8)
    poses = np.array([[0.0, -3.0, 0.0], [0.0, -3.0, 0.0]])
    dyn = np.array([[[1.0, -3.0, 0.25]], [[2.0, -3.0, 0.25]]])
    r, ids = lidar.measure(w, poses, [42], dyn)
    front = int(np.argmin(np.abs(lidar.angles)))
    assert r[:, front] == pytest.approx([0.75, 1.75])
    assert ids[:, front].tolist() == [42, 42]


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"beams": 0}, "beams must be >= 1"),
        ({"beams": 2.5}, "beams must be an integer"),
        ({"max_range": 0.0}, "max_range must be > 0"),
        ({"max_range": np.nan}, "max_range must be finite"),
        ({"fov": 7.0}, "fov must be <= 2\\*pi"),
        ({"range_noise": -0.1}, "range_noise must be >= 0"),
        ({"dropout": 1.0}, "dropout must be < 1"),
        ({"min_range": 20.0}, "min_range must be smaller"),
        ({"mount": (0.0, 0.0)}, "mount must be \\(x, y, theta\\)"),
    ],
)
def test_bad_lidars(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        Lidar(**kwargs)


def test_bad_scan_pose() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="pose must be finite"):
        Lidar().scan(_room(), (np.nan, 0.0, 0.0))
