"""Loop closure between look-alike warehouse aisles: a closure whose submap was seen from
behind a shelf is refused (LoopClosureConfig.view_margin), so the shelf's two faces are never
matched onto each other; a true revisit still closes."""

from __future__ import annotations

import numpy as np
import pytest
from _scene import Scene

from lidar2d import _core
from lidar2d.se2 import compose, inverse
from lidar2d.slam import LoopClosureConfig
from lidar2d.slam.loop_closure import LoopCloser
from lidar2d.slam.pose_graph import PoseGraph

AISLE = 1.65  # |y| (m) of the two aisles' centre lines, either side of the shelf


def _warehouse() -> Scene:
    """A 0.8 m deep, 10 m long shelf between two 2.5 m aisles, cross aisles at both ends, a
    pallet in one cross aisle and a post in the other."""
    s = Scene()
    for a, b in (((-7.5, -2.9), (7.5, -2.9)), ((7.5, -2.9), (7.5, 2.9)), ((7.5, 2.9), (-7.5, 2.9)), ((-7.5, 2.9), (-7.5, -2.9))):
        s.wall(a, b, 1)
    s.box((0.0, 0.0), 10.0, 0.8, 0.0, 2)
    s.box((6.6, 2.0), 0.9, 0.9, 0.0, 3)
    s.circle((-6.0, -1.0), 0.15, 4)
    return s


def _route(drift: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(true pose, estimate) per keyframe: aisle A (y < 0) eastwards, the east cross aisle,
    aisle B westwards, the west cross aisle, and aisle A again with the estimate off by
    ``drift`` (the estimate is exact until then)."""
    xs = np.arange(-4.0, 4.01, 0.5)
    legs = [np.c_[xs, np.full(xs.size, -AISLE)]]
    legs.append(np.c_[np.full(7, 6.25), np.linspace(-AISLE, AISLE, 7)])
    legs.append(np.c_[xs[::-1], np.full(xs.size, AISLE)])
    legs.append(np.c_[np.full(7, -6.25), np.linspace(AISLE, -AISLE, 7)])
    back = np.c_[xs[:5], np.full(5, -AISLE)]
    route = [(np.r_[p, 0.0], np.r_[p, 0.0]) for leg in legs for p in leg]
    return route + [(np.r_[p, 0.0], compose(np.r_[p, 0.0], drift)) for p in back]


def _run(view_margin: float | None, drift: np.ndarray) -> tuple[LoopCloser, list[np.ndarray], list[np.ndarray]]:
    scene = _warehouse()
    config = LoopClosureConfig(min_travel=6.0, interval=1, confirm_gap=1, view_margin=view_margin)
    keyframes, graph = _core.LocalMapCore(0.05), PoseGraph()
    loops = LoopCloser(config, graph, keyframes, 0.05, 100.0)
    truths, poses = [], []
    for k, (truth, estimate) in enumerate(_route(drift)):
        ranges, angles, _ = scene.cast(tuple(truth[:2]), noise=0.005, seed=k)
        ok = np.isfinite(ranges)
        points = np.c_[ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])]
        graph.add_node(estimate)
        if k:
            graph.add_edge(k - 1, k, compose(inverse(poses[-1]), estimate), np.eye(3) * 100.0)
        keyframes.push(points, (float(estimate[0]), float(estimate[1]), float(estimate[2])))
        truths.append(truth)
        poses.append(estimate)
        loops.close(poses, points)
    return loops, truths, poses


def _errors(loops: LoopCloser, truths: list[np.ndarray]) -> np.ndarray:
    """Per accepted closure, how far (m) its measurement is from the true relative pose."""
    return np.array(
        [np.hypot(*compose(inverse(compose(inverse(truths[c.reference]), truths[c.current])), c.measurement)[:2]) for c in loops.closures]
    )


@pytest.mark.parametrize("view_margin", [0.5, None], ids=["view-check", "control"])
def test_no_closure_across_the_shelf(view_margin: float | None) -> None:
    loops, truths, _ = _run(view_margin, np.zeros(3))
    errors = _errors(loops, truths)
    if view_margin is None:
        # The control: the nearest old keyframes of aisle B lie behind the shelf in aisle A,
        # and the shelf's faces match each other shifted by its depth.
        assert np.any(np.abs(errors - 0.8) < 0.1), errors
    else:
        assert errors.size and np.all(errors < 0.05), errors


def test_a_true_revisit_of_the_aisle_still_closes() -> None:
    drift = np.array([0.25, 0.15, 0.02])
    loops, truths, poses = _run(0.5, drift)
    back = [c for c in loops.closures if c.current >= len(poses) - 5]
    assert back, "the revisit of aisle A closes the loop"
    assert np.all(_errors(loops, truths) < 0.05)
    fix = compose(inverse(poses[back[-1].current]), compose(poses[back[-1].reference], back[-1].measurement))
    true_fix = compose(inverse(poses[back[-1].current]), truths[back[-1].current])
    assert np.hypot(*(fix[:2] - true_fix[:2])) < 0.03
