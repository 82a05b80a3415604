from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.affinity import rotate
from shapely.geometry import LineString, Point, Polygon

import lidar2d
from lidar2d import World


def _room() -> World:
    walls = [[[-5, -4], [5, -4]], [[5, -4], [5, 4]], [[5, 4], [-5, 4]], [[-5, 4], [-5, -4]]]
    return World(
        walls=walls,
        polylines=[[[1.0, 3.0], [2.0, 3.5], [3.0, 3.0]]],
        boxes=[[2.0, 1.0, 0.8, 0.8, 0.3], [-2.0, -1.5, 1.1, 0.6, 0.0]],
        circles=[[0.0, 2.5, 0.2]],
        circle_roles=["target"],
    )


def _shapely_geoms(world: World) -> list:
    geoms = [LineString(w) for w in world.walls]
    for cx, cy, w, h, a in world.boxes:
        box = Polygon([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
        geoms.append(shapely.affinity.translate(rotate(box, a, origin=(0, 0), use_radians=True), cx, cy))
    for cx, cy, r in world.circles:
        geoms.append(Point(cx, cy).buffer(r, quad_segs=512))
    return geoms


def _shapely_cast(geoms: list, o: np.ndarray, a: float, max_range: float) -> tuple[float, int]:
    """IR-SIM's method: intersect a beam LineString with each geometry, keep the nearest."""
    end = o + max_range * np.array([np.cos(a), np.sin(a)])
    beam = LineString([o, end])
    best, best_id = np.inf, -1
    for i, g in enumerate(geoms):
        inter = beam.intersection(g.boundary if g.geom_type == "Polygon" else g)
        if inter.is_empty:
            continue
        pts = np.array([c for part in getattr(inter, "geoms", [inter]) for c in part.coords])
        d = np.hypot(*(pts - o).T).min()
        if d < best:
            best, best_id = d, i
    return best, best_id


def test_ids_kinds_roles_and_ground_truth() -> None:
    w = _room()
    assert len(w) == 4 + 2 + 2 + 1
    assert w.kinds == ["wall"] * 6 + ["box"] * 2 + ["circle"]
    assert w.roles[-1] == "target" and w.roles[6] == "obstacle"
    np.testing.assert_array_equal(w.ids, np.arange(9))
    np.testing.assert_allclose(w.sizes[0], [10.0, 0.0])
    np.testing.assert_allclose(w.poses[6], [2.0, 1.0, 0.3])
    assert w.next_id == 9


def test_raycast_matches_shapely(rng: np.random.Generator) -> None:
    w = _room()
    geoms = _shapely_geoms(w)
    origins = rng.uniform([-4.5, -3.5], [4.5, 3.5], (300, 2))
    angles = rng.uniform(-np.pi, np.pi, 300)
    ranges, ids = w.raycast(origins, angles, 18.0)
    assert ranges.dtype == np.float64 and ids.dtype == np.int64
    for k in range(300):
        inside = any(g.geom_type == "Polygon" and g.contains(Point(origins[k])) for g in geoms)
        if inside:
            continue
        want, want_id = _shapely_cast(geoms, origins[k], angles[k], 18.0)
        # The shapely circle is a 2048-gon: its chords lie within r (1 - cos(pi/2048)) of the circle.
        assert ranges[k] == pytest.approx(want, abs=1e-6), k
        assert ids[k] == want_id


def test_miss_is_inf_and_minus_one() -> None:
    w = _room()
    r, i = w.raycast([[0.0, 0.0]], [0.0], 2.0)
    assert r[0] == np.inf and i[0] == -1
    r, i = World().raycast([[0.0, 0.0]], [1.0], 10.0)
    assert r[0] == np.inf and i[0] == -1


def test_dynamic_circles_move_without_rebuilding() -> None:
    w = _room()
    inner = w._inner
    w.set_dynamic([20], [[1.0, -3.0]], [0.25])
    r1, i1 = w.raycast([[0.0, -3.0]], [0.0], 18.0)
    w.set_dynamic([20], [[3.0, -3.0]], [0.25])
    r2, i2 = w.raycast([[0.0, -3.0]], [0.0], 18.0)
    assert w._inner is inner
    assert (r1[0], i1[0]) == (pytest.approx(0.75), 20)
    assert (r2[0], i2[0]) == (pytest.approx(2.75), 20)


def test_surface_distances_match_shapely(rng: np.random.Generator) -> None:
    w = _room()
    geoms = _shapely_geoms(w)
    pts = rng.uniform([-4.5, -3.5], [4.5, 3.5], (100, 2))
    d, n = w.surface_distances(pts)
    for k, p in enumerate(pts):
        for j, g in enumerate(geoms):
            want = g.exterior.distance(Point(p)) if g.geom_type == "Polygon" else g.distance(Point(p))
            if g.geom_type == "Polygon" and g.contains(Point(p)):
                want = -want
            assert d[k, j] == pytest.approx(want, abs=2e-6)
    np.testing.assert_allclose(np.hypot(n[..., 0], n[..., 1]), 1.0, atol=1e-12)


def test_inputs_are_not_modified() -> None:
    w = _room()
    o = np.zeros((3, 2))
    a = np.array([0.0, 1.0, 2.0])
    o0, a0 = o.copy(), a.copy()
    w.raycast(o, a, 5.0)
    np.testing.assert_array_equal(o, o0)
    np.testing.assert_array_equal(a, a0)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"walls": [[[0, 0], [0, 0]]]}, "walls\\[0\\] has zero length"),
        ({"walls": [[[0, np.nan], [1, 0]]]}, "walls must be finite"),
        ({"walls": [[0, 0, 1, 1]]}, "walls must be 3-dimensional"),
        ({"boxes": [[0, 0, -1, 1, 0]]}, "boxes\\[0\\] size must be > 0"),
        ({"boxes": [[0, 0, 1, 1]]}, "boxes must have shape \\(N, 5\\)"),
        ({"circles": [[0, 0, 0.0]]}, "circles\\[0\\] radius must be > 0"),
        ({"circles": [[0, np.inf, 1.0]]}, "circles must be finite"),
        ({"circles": [[0, 0, 1.0]], "circle_roles": ["a", "b"]}, "circle_roles must have 1 entries"),
    ],
)
def test_bad_worlds(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        World(**kwargs)


@pytest.mark.parametrize(
    "origins,angles,max_range,match",
    [
        ([[0.0, 0.0]], [0.0, 1.0], 1.0, "same length"),
        ([[0.0, 0.0]], [0.0], 0.0, "max_range must be > 0"),
        ([[0.0, 0.0]], [0.0], np.nan, "max_range must be > 0"),
        ([[np.nan, 0.0]], [0.0], 1.0, "origins must be finite"),
        ([[0.0, 0.0]], [np.inf], 1.0, "angles must be finite"),
        (np.array([["a", "b"]]), [0.0], 1.0, "numeric"),
    ],
)
def test_bad_raycasts(origins: object, angles: object, max_range: float, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        _room().raycast(origins, angles, max_range)


def test_bad_dynamic_circles() -> None:
    w = _room()
    with pytest.raises(lidar2d.InvalidInputError, match="same length"):
        w.set_dynamic([20, 21], [[0.0, 0.0]], [0.1])
    with pytest.raises(lidar2d.InvalidInputError, match="radii must be > 0"):
        w.set_dynamic([20], [[0.0, 0.0]], [-0.1])
    with pytest.raises(lidar2d.InvalidInputError, match="ids must be integers"):
        w.set_dynamic([20.5], [[0.0, 0.0]], [0.1])
    with pytest.raises(lidar2d.InvalidInputError, match="ids must be a 1-d integer array"):
        w.set_dynamic(["a"], [[0.0, 0.0]], [0.1])
    # Static shapes own ids 0..next_id-1: a dynamic id among them would make hits ambiguous.
    with pytest.raises(lidar2d.InvalidInputError, match="next_id"):
        w.set_dynamic([1], [[0.0, 0.0]], [0.1])
    with pytest.raises(lidar2d.InvalidInputError, match="dynamic circles must be"):
        w._inner.raycast(np.zeros((1, 2)), np.zeros(1), 1.0, np.array([1, 2]), np.zeros((1, 3)))


def _outline_distance(box: tuple, x: float, y: float) -> float:
    """Distance from (x, y) to the outline of a box (cx, cy, w, h, angle)."""
    cx, cy, bw, bh, a = box
    c, s = np.cos(a), np.sin(a)
    u, v = c * (x - cx) + s * (y - cy), -s * (x - cx) + c * (y - cy)
    du, dv = abs(u) - bw / 2, abs(v) - bh / 2
    outside = np.hypot(max(du, 0.0), max(dv, 0.0))
    return float(outside if outside > 0 else -max(du, dv))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-4, 4), st.floats(-3, 3), st.floats(0.1, 1.0), st.floats(0.1, 1.0), st.floats(-3, 3)),
             min_size=1, max_size=6),
    st.floats(-np.pi, np.pi),
)
def test_scan_path_matches_per_ray_path_for_random_boxes(boxes: list, heading: float) -> None:
    walls = [[[-5, -4], [5, -4]], [[5, -4], [5, 4]], [[5, 4], [-5, 4]], [[-5, 4], [-5, -4]]]
    # A sensor lying on a box's outline sees grazing beams along that face, whose hit is
    # ambiguous (0 or the far side) in any ray caster: keep the sensor off every outline.
    assume(all(_outline_distance(b, 0.0, 0.0) > 1e-6 for b in boxes))
    w = World(walls=walls, boxes=boxes)
    lidar_angles = -np.pi + np.arange(360) * 2 * np.pi / 360
    pose = np.array([[0.0, 0.0, heading]])
    ranges, ids = w.scan_batch(pose, lidar_angles, 18.0, np.zeros(0, dtype=np.int64), np.zeros((1, 0, 3)))
    r2, i2 = w.raycast(np.zeros((360, 2)), heading + lidar_angles, 18.0)
    np.testing.assert_allclose(ranges[0], r2, atol=1e-9)
    # Ids agree, except where two boxes are hit at the same distance (coincident faces), where
    # rounding in the beam direction may pick either; then both ids must be hit at that range.
    for j in np.flatnonzero(ids[0] != i2):
        for shape_id in (ids[0][j], i2[j]):
            alone = World(walls=[walls[shape_id]]) if shape_id < 4 else World(boxes=[boxes[shape_id - 4]])
            r_alone, _ = alone.raycast([[0.0, 0.0]], [heading + lidar_angles[j]], 18.0)
            assert r_alone[0] == pytest.approx(r2[j], abs=1e-9)
