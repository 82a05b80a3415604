from __future__ import annotations

import itertools

import numpy as np
import pytest
from _scene import Scene, points_of
from scipy.optimize import least_squares

import lidar2d
from lidar2d.perception.classify import paper_features


def loop_features(points: np.ndarray, labels: np.ndarray) -> tuple[list[float], list[int]]:
    """Eq. 18-22 written out per cluster, one point at a time."""
    totals, counts = [], []
    for c in range(labels.max() + 1):
        xy = points[labels == c]
        grads = [xy[i + 1] - xy[i] for i in range(len(xy) - 1)]
        normed = [g / np.linalg.norm(g) for g in grads if np.linalg.norm(g) > 0]
        total = 0.0
        for a, b in itertools.pairwise(normed):
            total += float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
        totals.append(total)
        counts.append(len(xy))
    return totals, counts


def test_paper_features_follow_eq_18_to_22(rng: np.random.Generator) -> None:
    pts = rng.uniform(-3, 3, (200, 2))
    labels = rng.integers(-1, 12, 200)
    labels[:12] = np.arange(12)  # every label present
    pts[50] = pts[49]  # a repeated point: a zero-length gradient
    labels[50] = labels[49]
    total, count = paper_features(pts, labels)
    want_total, want_count = loop_features(pts, labels)
    np.testing.assert_allclose(total, want_total, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(count, want_count)


def test_paper_rule() -> None:
    corner = [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]  # total angle pi/2: a wall
    straight = [[5.0, 0.0], [5.5, 0.2], [6.0, 0.4]]  # total angle 0: a square
    long_line = [[0.0, 5.0 + 0.1 * i] for i in range(12)]  # 12 points: a wall
    single = [[9.0, 9.0]]  # one point: a circle
    pts = np.array(corner + straight + long_line + single)
    labels = np.repeat([0, 1, 2, 3], [3, 3, 12, 1])
    det = lidar2d.classify(pts, labels, method="paper")
    assert [d.kind for d in det] == ["wall", "square", "wall", "circle"]
    assert det[0].size == pytest.approx((np.sqrt(2.0),))  # bounding-box diagonal
    assert det[1].size == pytest.approx((1.0, 0.4, 0.0))  # bounding-box extents
    assert det[2].size == pytest.approx((1.1,))
    assert det[3].size == (0.0,)  # mean distance of one point to its centroid
    np.testing.assert_allclose(det[1].center, [5.5, 0.2])
    assert det[0].extra["total_angle"] == pytest.approx(np.pi / 2)


def geometric_circle(points: np.ndarray) -> np.ndarray:
    c0 = points.mean(axis=0)
    r0 = np.mean(np.linalg.norm(points - c0, axis=1))
    res = least_squares(lambda p: np.linalg.norm(points - p[:2], axis=1) - p[2], [*c0 + 0.1, r0])
    return res.x


def test_circle_fit_is_the_geometric_least_squares_fit(rng: np.random.Generator) -> None:
    # An arc seen from the origin: the near side of a circle, with noise.
    c, r = np.array([3.0, 1.0]), 0.2
    phi = np.linspace(np.pi - 1.2, np.pi + 1.2, 25) + np.arctan2(c[1], c[0])
    arc = c + r * np.column_stack([np.cos(phi), np.sin(phi)]) + rng.normal(0, 0.005, (25, 2))
    det = lidar2d.classify(arc, np.zeros(25, dtype=int), range_noise=0.005)[0]
    assert det.kind == "circle"
    want = geometric_circle(arc)
    np.testing.assert_allclose(det.center, want[:2], atol=1e-7)
    assert det.size[0] == pytest.approx(want[2], abs=1e-7)


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.0, -0.7])
def test_rectangle_of_a_noise_free_l_shape(angle: float) -> None:
    center, w, h = (3.0, 2.0), 1.0, 0.6
    scene = Scene()
    scene.box(center, w, h, angle, 1)
    beams = 2880
    step = 2 * np.pi / beams
    ranges, angles, _ = scene.cast((0.0, 0.0), beams=beams)
    pts = points_of(ranges, angles, (0.0, 0.0))
    det = lidar2d.classify(pts, np.zeros(len(pts), dtype=int), range_noise=0.0, square=False, beam_step=step)[0]
    assert det.kind == "square" and det.extra["faces"] == 2
    # Faces are exact lines: the axes are exact. A face's true end lies within one beam gap
    # beyond its last return; the end correction (half a beam) halves that uncertainty.
    spacing = 0.5 * np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1))
    a = det.size[2]
    width_first = abs(np.sin(a - angle)) < 1e-6
    assert width_first or abs(np.cos(a - angle)) < 1e-6
    got = det.size[:2] if width_first else det.size[1::-1]
    np.testing.assert_allclose(got, (w, h), atol=spacing)
    np.testing.assert_allclose(det.center, center, atol=spacing)
    assert det.residual < 1e-9


def paper_like_scene() -> Scene:
    scene = Scene()
    walls = [((-5, -4), (5, -4)), ((5, -4), (5, 4)), ((5, 4), (-5, 4)), ((-5, 4), (-5, -4))]
    for i, (a, b) in enumerate(walls):
        scene.wall(a, b, i)
    scene.box((2.5, 1.5), 1.1, 1.1, 0.4, 10)
    scene.box((-2.5, 2.0), 0.8, 0.8, -0.2, 11)
    scene.circle((1.5, -2.0), 0.18, 20)
    scene.circle((-2.0, -1.5), 0.15, 21)
    scene.circle((0.0, 2.6), 0.25, 22)
    return scene


TRUTH = {10: ("square", 1.1), 11: ("square", 0.8), 20: ("circle", 0.18), 21: ("circle", 0.15), 22: ("circle", 0.25)}


def test_fitted_classifier_on_noisy_scans() -> None:
    scene = paper_like_scene()
    radius_err, side_err, correct, total = [], [], 0, 0
    step = 2 * np.pi / 720
    for seed in range(12):
        rng = np.random.default_rng(seed)
        origin = (float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-1.0, 0.5)))
        ranges, angles, ids = scene.cast(origin, noise=0.01, seed=seed)
        ok = np.isfinite(ranges)
        pts, hit = points_of(ranges, angles, origin), ids[ok]
        labels = lidar2d.euclidean_clusters(pts, 0.15, min_size=3)
        full = np.full(len(ranges), -1)
        full[ok] = labels
        ends = lidar2d.perception.clustering.free_ends(ranges, full)
        det = lidar2d.classify(
            pts, labels, sensor_origin=origin, range_noise=0.01, beam_step=step, free_ends=ends
        )
        for oid in np.unique(hit):
            if np.count_nonzero(hit == oid) < 5:
                continue
            c = np.bincount(labels[(hit == oid) & (labels >= 0)]).argmax()
            kind, size = TRUTH.get(int(oid), ("wall", None))
            total += 1
            correct += det[c].kind == kind
            if det[c].kind == kind == "circle":
                radius_err.append(abs(det[c].size[0] - size))
            if det[c].kind == kind == "square":
                side_err.extend(np.abs(np.array(det[c].size[:2]) - size))
    assert correct / total >= 0.95
    assert np.mean(radius_err) <= 0.01
    assert np.mean(side_err) <= 0.03


def test_fit_is_translation_invariant(rng: np.random.Generator) -> None:
    scene = paper_like_scene()
    ranges, angles, _ = scene.cast((0.0, 0.0), noise=0.01, seed=3)
    pts = points_of(ranges, angles, (0.0, 0.0))
    labels = lidar2d.euclidean_clusters(pts, 0.15)
    shift = np.array([100.0, -50.0])
    a = lidar2d.classify(pts, labels)
    b = lidar2d.classify(pts + shift, labels, sensor_origin=shift)
    assert [d.kind for d in a] == [d.kind for d in b]
    for da, db in zip(a, b):
        np.testing.assert_allclose(db.center - shift, da.center, atol=1e-6)
        np.testing.assert_allclose(db.size, da.size, atol=1e-6)


def test_empty_and_degenerate_clusters() -> None:
    assert lidar2d.classify(np.zeros((0, 2)), np.zeros(0, dtype=int)) == []
    det = lidar2d.classify([[1.0, 1.0], [5.0, 5.0]], [1, -1])
    assert [d.kind for d in det] == ["empty", "circle"]
    same = lidar2d.classify(np.ones((6, 2)), np.zeros(6, dtype=int))
    assert len(same) == 1 and same[0].n_points == 6
    paper = lidar2d.classify(np.ones((6, 2)), np.zeros(6, dtype=int), method="paper")
    assert paper[0].kind == "square" and paper[0].extra["total_angle"] == 0.0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"points": np.zeros((3, 2)), "labels": np.zeros(2, dtype=int)}, "same length"),
        ({"points": np.zeros((3, 2)), "labels": np.zeros(3)}, "integer"),
        ({"points": [[np.nan, 0.0]], "labels": [0]}, "not finite"),
        ({"points": np.zeros((3, 2)), "labels": np.zeros(3, dtype=int), "method": "knn"}, "method"),
        ({"points": np.zeros((3, 2)), "labels": np.zeros(3, dtype=int), "sensor_origin": (0, 0, 0)}, "sensor_origin"),
        ({"points": np.zeros((3, 2)), "labels": np.zeros(3, dtype=int), "range_noise": -1.0}, "range_noise"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        lidar2d.classify(**kwargs)


def test_one_config_for_every_setting() -> None:
    ranges, angles, _ = paper_like_scene().cast((0.0, 0.0), noise=0.01)
    pts = points_of(ranges, angles, (0.0, 0.0))
    labels = lidar2d.euclidean_clusters(pts, 0.15, min_size=3)
    config = lidar2d.ClassifierConfig(range_noise=0.02, square=False)

    def run(**kw: object) -> list[tuple]:
        return [(d.kind, tuple(d.center), d.size) for d in lidar2d.classify(pts, labels, **kw)]

    assert run(config=config) == run(range_noise=0.02, square=False)
    assert run(config=config) != run(square=True)
    # A keyword replaces its setting; the config itself is frozen and validated once.
    assert run(config=config, square=True) == run(config=lidar2d.ClassifierConfig(range_noise=0.02, square=True))
    with pytest.raises(AttributeError):
        config.square = True  # type: ignore[misc]
    with pytest.raises(lidar2d.InvalidInputError, match="max_radius"):
        lidar2d.ClassifierConfig(max_radius=0.0)
    with pytest.raises(lidar2d.InvalidInputError, match="free_end_margin"):
        lidar2d.ClassifierConfig(free_end_margin=float("nan"))
    with pytest.raises(lidar2d.InvalidInputError, match="unknown"):
        config.replace(radius=1.0)
