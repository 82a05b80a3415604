from __future__ import annotations

import numpy as np
import pytest

import lidar2d
from lidar2d import Crowd, Pedestrian, Pursuer, Wander, Waypoints, World
from lidar2d.sim.pedestrians import static_obstacle_states


def _room() -> World:
    walls = [[[-3, -3], [3, -3]], [[3, -3], [3, 3]], [[3, 3], [-3, 3]], [[-3, 3], [-3, -3]]]
    return World(walls=walls, boxes=[[1.0, 0.0, 0.8, 0.8, 0.4]], circles=[[-1.0, 1.0, 0.3]])


def test_state_vector_is_eq_8() -> None:
    p = Pedestrian((1.0, 2.0, 0.5), speed=0.3, radius=0.17)
    np.testing.assert_array_equal(p.state, [1.0, 2.0, 0.5, 0.0, 0.0, 0.17])


def test_unicycle_walks_straight_at_its_speed_when_nothing_varies() -> None:
    w = World()
    p = Pedestrian((0.0, 0.0, 0.3), speed=0.3, behavior=Wander(turn_rate=0.0, speed_variation=0.0, seed=0), max_accel=1.0)
    crowd = Crowd([p], w, robot_radius=0.0)
    for _ in range(50):
        crowd.step(0.1, np.array([100.0, 100.0, 0.0]))
    # Eq. 10 with constant heading: a straight line. The speed loop v' = 2 (speed - v) (below the
    # 1 m/s^2 bound) gives v_k = 0.3 (1 - 0.8^k) with the step's mean speed per step.
    v = 0.3 * (1 - 0.8 ** np.arange(51))
    dist = 0.1 * (0.5 * (v[:-1] + v[1:])).sum()
    assert p.psi == pytest.approx(0.3, abs=1e-12)
    assert p.v == pytest.approx(v[-1], rel=1e-12)
    np.testing.assert_allclose([p.x, p.y], dist * np.array([np.cos(0.3), np.sin(0.3)]), atol=1e-12)
    np.testing.assert_allclose(p.velocity, v[-1] * np.array([np.cos(0.3), np.sin(0.3)]))


def test_pursuer_approaches_then_keeps_its_standoff() -> None:
    w = World()
    p = Pedestrian((-4.0, 0.0, 0.0), behavior=Pursuer(standoff=1.0, speed_variation=0.0, heading_variation=0.0, seed=1))
    crowd = Crowd([p], w)
    robot = np.array([0.0, 0.0, 0.0])
    d = []
    for _ in range(400):
        crowd.step(0.1, robot)
        d.append(np.hypot(p.x, p.y))
    d = np.array(d)
    assert d[:50].min() < 4.0 - 0.3 * 3  # it walked towards the robot
    assert np.abs(d[200:] - 1.0).max() < 0.15  # then circles it at the standoff
    assert d.min() > 0.9


def test_waypoints_are_visited_in_order() -> None:
    pts = [[2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    p = Pedestrian((0.0, 0.0, 0.0), behavior=Waypoints(pts, loop=False, heading_variation=0.0, seed=0))
    crowd = Crowd([p], World())
    closest = [np.inf] * 3
    for _ in range(400):
        crowd.step(0.1, np.array([50.0, 50.0, 0.0]))
        for i, q in enumerate(pts):
            closest[i] = min(closest[i], np.hypot(p.x - q[0], p.y - q[1]))
    assert max(closest) < 0.35
    assert np.hypot(p.x, p.y - 2.0) < 0.35


def test_nobody_walks_through_walls_boxes_circles_or_each_other() -> None:
    w = _room()
    peds = [
        Pedestrian((-2.0, -2.0, 0.3), radius=0.2, behavior=Wander(seed=1, turn_rate=1.0)),
        Pedestrian((2.0, 2.0, 3.0), radius=0.18, behavior=Wander(seed=2, turn_rate=1.0)),
        Pedestrian((0.0, -2.0, 1.5), radius=0.16, behavior=Pursuer(seed=3, standoff=0.5)),
    ]
    crowd = Crowd(peds, w, robot_radius=0.3)
    robot = np.array([-1.5, -0.5, 0.0])
    worst = np.inf
    for _ in range(1500):
        crowd.step(0.1, robot)
        pos = crowd.positions()
        d, _ = w.surface_distances(pos)
        worst = min(worst, (d - crowd.radii[:, None]).min())
        for i in range(3):
            for j in range(i + 1, 3):
                assert np.hypot(*(pos[i] - pos[j])) >= crowd.radii[i] + crowd.radii[j] - 1e-9
            assert np.hypot(*(pos[i] - robot[:2])) >= crowd.radii[i] + 0.3 - 1e-9
    assert worst >= 0.0


def test_seeded_behaviours_are_reproducible() -> None:
    def run(seed: int) -> np.ndarray:
        p = Pedestrian((0.0, 0.0, 0.0), behavior=Wander(seed=seed))
        crowd = Crowd([p], _room())
        for _ in range(100):
            crowd.step(0.1, np.array([5.0, 5.0, 0.0]))
        return p.state

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_static_obstacle_states_eq_9() -> None:
    s = static_obstacle_states(_room())
    np.testing.assert_allclose(s, [[-1.0, 1.0, 0.3], [1.0, 0.0, np.hypot(0.8, 0.8) / 2]])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"pose": (0.0, 0.0, np.inf)}, "pose must be finite"),
        ({"pose": (0.0, 0.0, 0.0), "speed": 0.0}, "speed must be > 0"),
        ({"pose": (0.0, 0.0, 0.0), "radius": -0.2}, "radius must be > 0"),
        ({"pose": (0.0, 0.0, 0.0), "behavior": "pursuer"}, "behavior must be a Behavior"),
    ],
)
def test_bad_pedestrians(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        Pedestrian(**kwargs)
