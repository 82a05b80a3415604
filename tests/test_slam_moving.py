"""SLAM among moving objects: points in free space that other scans saw are kept out of
registration, the local map, the occupancy grid and loop closure (lidar2d.slam.moving)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from _scene import Scene

from lidar2d import Scan, Slam, _core
from lidar2d.eval import ate
from lidar2d.se2 import compose, inverse, transform_points
from lidar2d.slam import LoopClosureConfig
from lidar2d.slam.loop_closure import LoopCloser
from lidar2d.slam.pose_graph import PoseGraph

STEP = 0.05  # m per scan, along the corridor (0.5 m/s at 10 Hz)


def _corridor(t: float) -> Scene:
    """A 3 m wide corridor with recesses on both sides every 4 m; at time ``t`` (s) three
    walkers come towards the robot and three cross its path 3-6 m ahead of it."""
    s = Scene()
    s.wall((-2.0, -1.5), (24.0, -1.5), 1)
    s.wall((-2.0, 1.5), (24.0, 1.5), 1)
    s.wall((-2.0, -1.5), (-2.0, 1.5), 1)
    for x in range(2, 24, 4):
        s.box((x, 1.35), 0.3, 0.3, 0.0, 2)
        s.box((x + 2, -1.35), 0.3, 0.3, 0.0, 2)
    robot_x = t * STEP / 0.1
    for k, (x0, y) in enumerate([(14.0, 0.8), (16.0, -0.8), (18.0, 1.0)]):
        s.circle((x0 - 0.8 * t, y), 0.25, 10 + k)
    for k, ahead in enumerate([3.0, 4.5, 6.0]):
        s.circle((robot_x + ahead, -1.3 + (0.8 * t + 0.7 * k) % 2.6), 0.25, 20 + k)
    return s


def _corridor_run(drop_moving_points: bool) -> tuple[Slam, np.ndarray, np.ndarray]:
    n = 200
    truth = np.c_[np.arange(n) * STEP, np.zeros(n), np.zeros(n)]
    rng = np.random.default_rng(1)
    odometry = [truth[0]]
    for _ in range(1, n):  # wheels 5 % long, a slight turn bias, noise
        step = np.array([STEP * 1.05, 0.0, 0.002]) + rng.normal(0.0, [0.002, 0.002, 0.001])
        odometry.append(compose(odometry[-1], step))
    slam = Slam(drop_moving_points=drop_moving_points)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):
            ranges, angles, _ = _corridor(0.1 * i).cast(tuple(truth[i, :2]), noise=0.005, seed=i)
            slam.add_scan(Scan(ranges, angles, time=0.1 * i), odometry[i])
    return slam, truth, np.array(odometry)


def test_walkers_crossing_a_corridor_do_not_pull_slam() -> None:
    slam, truth, odometry = _corridor_run(drop_moving_points=True)
    odometry_ate = ate(odometry, truth).rmse
    assert ate(slam.trajectory(), truth).rmse <= min(odometry_ate, 0.02)
    # No walker enters the map: the cells their paths cross are not occupied.
    grid = slam.occupancy_grid()
    prob, (x0, y0) = grid.probabilities, grid.origin
    for x in np.arange(2.0, 9.0, 0.5):
        for y in (-0.8, 0.0, 0.8):
            row, col = int((y - y0) * grid.resolution), int((x - x0) * grid.resolution)
            assert prob[row, col] <= 0.5, (x, y)


def test_without_moving_point_rejection_the_walkers_pull_slam_off() -> None:
    # The control of the test above: the same run with the walkers' points kept.
    slam, truth, odometry = _corridor_run(drop_moving_points=False)
    assert ate(slam.trajectory(), truth).rmse > ate(odometry, truth).rmse


def _room() -> Scene:
    s = Scene()
    for a, b in (((-6, -4), (6, -4)), ((6, -4), (6, 4)), ((6, 4), (-6, 4)), ((-6, 4), (-6, -4))):
        s.wall(a, b, 1)
    s.box((3.0, 2.0), 1.0, 0.6, 0.3, 2)
    s.box((-3.5, -2.0), 0.8, 0.8, 0.0, 3)
    s.circle((-2.0, 2.5), 0.3, 4)
    return s


def _points(scene: Scene, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot-frame points of the scan at ``pose`` (heading 0), its ranges and angles."""
    ranges, angles, _ = scene.cast(tuple(pose[:2]))
    ok = np.isfinite(ranges)
    return np.c_[ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])], ranges, angles


@pytest.mark.parametrize("crowd", [False, True])
def test_a_loop_closure_on_a_crowd_is_refused(crowd: bool) -> None:
    # The robot left the start (keyframe 0), went out and came back. Back at the start with
    # a crowd of 14 people around it that walked in after it left, the place is seen mostly
    # through the crowd: no closure. Without the crowd the same place closes the loop.
    room = _room()
    config = LoopClosureConfig(min_travel=8.0, interval=1, confirm_gap=1)
    keyframes = _core.LocalMapCore(0.05)
    graph = PoseGraph()
    loops = LoopCloser(config, graph, keyframes, 0.05, 100.0)
    # Out 4.5 m and back: the last three keyframes have travelled 8 m since the start.
    xs = [0.0, 1.0, 2.0, 3.0, 4.0, 4.5, 3.5, 2.5, 1.5, 0.8, 0.3, 0.05]
    drift = np.array([0.12, -0.08, 0.02])  # the estimate of the way back is off by this
    people = [(0.05 + 1.2 * math.cos(a), 1.2 * math.sin(a), 0.25) for a in np.arange(14) * 0.45]
    walkers = Scene(
        segments=list(room.segments),
        segment_ids=list(room.segment_ids),
        circles=list(room.circles) + people,
        circle_ids=list(room.circle_ids) + list(range(100, 114)),
    )
    poses: list[np.ndarray] = []
    for k, x in enumerate(xs):
        truth = np.array([x, 0.0, 0.0])
        estimate = truth if k < 6 else compose(truth, drift)
        among_people = crowd and k >= len(xs) - 3
        points, ranges, angles = _points(walkers if among_people else room, truth)
        returns = points.shape[0]
        if among_people:
            # The crowd walked in where the keyframes before saw free space (as Slam finds
            # it, against its local map's keyframes).
            moving = keyframes.seen_through(max(0, k - 10), k, transform_points(estimate, points), 0.15)
            points = points[~moving]
            assert points.shape[0] < 0.5 * returns  # the crowd hides most of the room
        graph.add_node(estimate)
        if k:
            graph.add_edge(k - 1, k, compose(inverse(poses[-1]), estimate), np.eye(3) * 100.0)
        keyframes.push(points, (float(estimate[0]), float(estimate[1]), float(estimate[2])))
        keyframes.set_view(k, angles, ranges, 2, (0.0, 0.0, 0.0))
        poses.append(estimate)
        loops.close(poses, points, returns)
    if crowd:
        assert loops.closures == []
    else:
        assert loops.closures, "the control: the same place without the crowd closes the loop"
        fix = compose(inverse(poses[-1]), compose(poses[0], loops.closures[-1].measurement))
        assert np.hypot(*fix[:2]) == pytest.approx(np.hypot(*drift[:2]), abs=0.03)
