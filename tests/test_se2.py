"""lidar2d.se2 against homogeneous 3x3 matrices (the closed form of SE(2))."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lidar2d.se2 import between, compose, inverse, transform_points, wrap


def _matrix(p: np.ndarray) -> np.ndarray:
    c, s = math.cos(p[2]), math.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0.0, 0.0, 1.0]])


def _pose(m: np.ndarray) -> np.ndarray:
    return np.array([m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0])])


def _same(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(a[..., :2], b[..., :2], atol=1e-12)
    np.testing.assert_allclose(wrap(a[..., 2] - b[..., 2]), 0.0, atol=1e-12)


POSES = np.random.default_rng(3).uniform([-20, -20, -4], [20, 20, 4], (40, 3))


def test_compose_inverse_between_match_matrices() -> None:
    for a, b in itertools.pairwise(POSES):
        _same(compose(a, b), _pose(_matrix(a) @ _matrix(b)))
        _same(inverse(a), _pose(np.linalg.inv(_matrix(a))))
        _same(between(a, b), _pose(np.linalg.inv(_matrix(a)) @ _matrix(b)))
        _same(compose(inverse(a), b), between(a, b))


def test_one_pose_and_many_give_the_same_bits() -> None:
    a, b = POSES[:-1], POSES[1:]
    for f in (compose, between):
        many = f(a, b)
        one = np.array([f(x, y) for x, y in zip(a, b)])
        np.testing.assert_array_equal(many, one)
        # Tuples, lists and a pose broadcast against many take the same values.
        np.testing.assert_array_equal(f(tuple(a[0]), list(b[0])), one[0])
        np.testing.assert_array_equal(f(a[0], b), np.array([f(a[0], y) for y in b]))
    np.testing.assert_array_equal(inverse(a), np.array([inverse(x) for x in a]))
    np.testing.assert_array_equal(inverse(inverse(a))[:, 2], a[:, 2])
    np.testing.assert_allclose(inverse(inverse(a)), a, atol=1e-12)


def test_transform_points_is_compose_on_positions() -> None:
    pts = POSES[:, :2]
    pose = POSES[0]
    moved = transform_points(pose, pts)
    want = compose(pose, np.column_stack([pts, np.zeros(len(pts))]))[:, :2]
    np.testing.assert_array_equal(moved, want)


@pytest.mark.parametrize(
    "theta",
    [math.pi, -math.pi, 2 * math.pi, -2 * math.pi, 3 * math.pi, -math.pi - 4.5e-16, math.pi - 1e-15, 0.0, 1e6, -1e6],
)
def test_wrap_is_half_open(theta: float) -> None:
    w = wrap(theta)
    assert type(w) is float
    assert -math.pi <= w < math.pi
    assert abs(math.remainder(theta - w, 2 * math.pi)) < 1e-9
    # The array path gives the same value.
    assert wrap(np.array([theta]))[0] == w


def test_wrap_edges() -> None:
    assert wrap(math.pi) == -math.pi
    assert math.isnan(wrap(math.inf)) and math.isnan(wrap(math.nan))
    with np.errstate(invalid="ignore"):  # numpy's remainder warns on inf, as for any array
        assert np.isnan(wrap(np.array([np.inf, -np.inf, np.nan]))).all()
    np.testing.assert_array_equal(compose(np.array([1, 2, 0]), (1.0, 0.0, 0.5)), [2.0, 2.0, 0.5])
    with np.errstate(invalid="ignore"):
        assert np.isnan(compose((0.0, 0.0, 0.0), (1.0, 0.0, math.inf))[2])
    # compose wraps with atan2: its angle stays in (-pi, pi].
    assert compose((0.0, 0.0, math.pi / 2), (0.0, 0.0, math.pi / 2))[2] == pytest.approx(math.pi)
