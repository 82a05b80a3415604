from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

import lidar2d


@pytest.mark.parametrize("n,k", [(1, 1), (50, 7), (2000, 100), (3000, 200)])
def test_knn_matches_ckdtree(rng: np.random.Generator, n: int, k: int) -> None:
    pts = rng.uniform(-10, 10, (n, 2))
    qs = rng.uniform(-12, 12, (64, 2))
    d, i = lidar2d.knn(pts, qs, k)
    d_ref, i_ref = cKDTree(pts).query(qs, k=k)
    d_ref = np.asarray(d_ref).reshape(64, k)
    i_ref = np.asarray(i_ref).reshape(64, k)
    assert d.shape == i.shape == (64, k)
    assert i.dtype == np.int64
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)
    # Random points have no ties, so the indices must agree exactly.
    np.testing.assert_array_equal(i, i_ref)


def test_knn_ties_are_ordered_by_index() -> None:
    pts = np.zeros((10, 2))
    d, i = lidar2d.knn(pts, [[0.0, 0.0]], 4)
    np.testing.assert_array_equal(i, [[0, 1, 2, 3]])
    np.testing.assert_array_equal(d, 0.0)


def test_knn_does_not_modify_input(rng: np.random.Generator) -> None:
    pts = rng.uniform(size=(100, 2))
    before = pts.copy()
    lidar2d.knn(pts, pts, 3)
    np.testing.assert_array_equal(pts, before)


@pytest.mark.parametrize(
    "points,queries,k,match",
    [
        (np.zeros((5, 2)), np.zeros((1, 2)), 0, "k must be >= 1"),
        (np.zeros((5, 2)), np.zeros((1, 2)), 6, "larger than the number of points"),
        (np.zeros((5, 3)), np.zeros((1, 2)), 1, r"points must have shape \(N, 2\)"),
        ([[np.nan, 0.0]], np.zeros((1, 2)), 1, "points must be finite"),
        (np.zeros((5, 2)), [[np.inf, 0.0]], 1, "queries must be finite"),
        (np.array([["a", "b"]]), np.zeros((1, 2)), 1, "numeric"),
    ],
)
def test_knn_bad_input(points: object, queries: object, k: int, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        lidar2d.knn(points, queries, k)


def test_invalid_input_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        lidar2d.knn(np.zeros((2, 2)), np.zeros((1, 2)), 5)
