"""Boxes of any aspect ratio on constructed cases: a rectangle seen by two faces reports its
length and width, a view that does not measure both sides is partial (its size a lower
bound), and a track's size converges to the length and width as more faces are seen."""

from __future__ import annotations

import numpy as np
import pytest
from _scene import Scene, points_of

import lidar2d
from lidar2d.perception.config import ClassifierConfig
from lidar2d.perception.detections import Detections
from lidar2d.perception.pipeline import perceive_scans
from lidar2d.perception.static_map import StaticMap, label_and_share
from lidar2d.perception.tracking import with_track_classes

BEAMS = 1440  # 0.25 degrees
STEP = 2 * np.pi / BEAMS
NOISE = 0.005


def _view(scene: Scene, origin: tuple[float, float], seed: int = 0, **config: object) -> list[lidar2d.Detection]:
    """The scene's single box as classified from ``origin`` (world frame, range noise)."""
    ranges, angles, _ = scene.cast(origin, beams=BEAMS, noise=NOISE, seed=seed)
    pts = points_of(ranges, angles, origin)
    return lidar2d.classify(
        pts, np.zeros(len(pts), dtype=int), frame="world", sensor_origin=origin, beam_step=STEP,
        range_noise=NOISE, **config,
    )


def _box(w: float, h: float, angle: float) -> Scene:
    scene = Scene()
    scene.box((3.0, 2.0), w, h, angle, 1)
    return scene


@pytest.mark.parametrize("angle", [0.0, 0.26, 1.05, 1.31, 2.62, 2.88])
def test_a_rectangle_seen_by_two_faces_reports_its_length_and_width(angle: float) -> None:
    scene = _box(1.0, 0.6, angle)
    (det,) = _view(scene, (0.0, 0.0))
    assert det.kind == "square" and det.extra["faces"] == 2 and not det.partial
    # Within the sampling and the noise: a face's true end lies within one beam gap of its
    # last return, which the end correction halves; plus three noise deviations.
    ranges, angles, _ = scene.cast((0.0, 0.0), beams=BEAMS)
    half_gap = 0.5 * np.max(np.linalg.norm(np.diff(points_of(ranges, angles, (0.0, 0.0)), axis=0), axis=1))
    np.testing.assert_allclose(sorted(det.size[:2]), (0.6, 1.0), atol=half_gap + 3 * NOISE)
    # square=True keeps its meaning, the paper's square obstacles: both sides the longer.
    (square,) = _view(_box(1.0, 0.6, angle), (0.0, 0.0), square=True)
    assert square.size[0] == square.size[1] == pytest.approx(max(det.size[:2]), abs=1e-9)


def test_a_one_face_view_is_partial_with_a_lower_bound() -> None:
    # The 1.0 m face seen head-on from its normal through the centre: the 0.6 m side is hidden.
    scene = Scene()
    scene.box((3.0, 0.0), 0.6, 1.0, 0.0, 1)
    (det,) = _view(scene, (0.0, 0.0))
    assert det.kind == "square" and det.partial and det.extra["faces"] == 1
    # The face seen bounds the length from below (up to the end correction and noise); the
    # hidden side is the paper's square guess.
    assert det.size[0] == det.size[1] <= 1.0 + 0.02
    assert det.size[0] > 0.95


def test_a_grazing_second_face_is_partial_not_a_confident_wrong_size() -> None:
    # Seen from close to the long face's line: the short face is hit by beams 2-3 degrees
    # apart along it, so its far end may lie anywhere in a gap of several centimetres.
    scene = Scene()
    scene.box((3.0, 0.0), 0.6, 1.4, 0.0, 1)
    origin = (0.2, 1.0)
    (auto,) = _view(scene, origin)
    (rect,) = _view(scene, origin, square=False)
    assert rect.kind == auto.kind == "square" and rect.extra["faces"] == 2 and not rect.partial
    assert auto.partial and auto.extra["faces"] == 1
    # What square=False reports as measured is off by more than the noise explains; the
    # automatic model says partial instead, its sides the longer one seen.
    assert abs(min(rect.size[:2]) - 0.6) > 0.03
    assert auto.size[0] == auto.size[1] == pytest.approx(max(rect.size[:2]))


def test_a_long_box_seen_from_one_side_then_two_ends_with_its_size_on_its_track() -> None:
    # A 1.4 x 0.5 m box: first passed along its long face (one face seen, partial), then
    # seen from its corner side (two faces measured).
    scene = Scene()
    scene.box((3.0, 0.0), 0.5, 1.4, 0.0, 1)
    one_face = [(0.0, y) for y in np.linspace(-0.15, 0.15, 12)]
    two_faces = [(0.3 + 0.1 * k, 2.0 + 0.05 * k) for k in range(12)]
    tracker = lidar2d.Tracker()
    for i, origin in enumerate(one_face + two_faces):
        dets = _view(scene, origin, seed=i)
        assert [d.kind for d in dets] == ["square"]
        assert dets[0].partial == (i < len(one_face))
        tracks = tracker.update(dets, (0.0, 0.0, 0.0), 0.1 * i)
        (track,) = tracks
        if i == len(one_face) - 1:
            # One face seen: a square of the length seen, a lower bound, flagged partial.
            assert track.partial and track.size[0] == track.size[1] == pytest.approx(1.4, abs=0.03)
        assert track.kind == "square"
    assert not track.partial
    length, width, direction = track.size
    assert length == pytest.approx(1.4, abs=0.02) and width == pytest.approx(0.5, abs=0.02)
    assert abs(np.sin(direction)) > 0.999  # the length along y, world frame
    # A whole view of a confirmed track takes its length and width, longer on its longer side.
    whole = Detections.from_list(dets)
    (resized,) = with_track_classes(whole, tracks, 10)
    np.testing.assert_allclose(sorted(resized.size[:2]), (width, length))
    assert (resized.size[0] >= resized.size[1]) == (dets[0].size[0] >= dets[0].size[1])


def test_square_setting_is_checked() -> None:
    assert lidar2d.ClassifierConfig().square is None
    with pytest.raises(lidar2d.InvalidInputError, match="square"):
        lidar2d.ClassifierConfig(square="yes")  # type: ignore[arg-type]
    with pytest.raises(lidar2d.InvalidInputError, match="measured_end_gap"):
        lidar2d.ClassifierConfig(measured_end_gap=-0.1)


def test_a_box_seen_whole_and_partly_in_turn_keeps_one_tracked_point() -> None:
    # A static 1.0 x 0.6 m box (centre (3, 2), first side along x) with its corner (2.5, 1.7)
    # towards the sensor: whole views report its own centre, partial ones the square guess
    # of its longer side, centred 0.2 m further up. The track follows one point, the
    # square's centre, and does not move.
    whole = lidar2d.Detection("square", np.array([3.0, 2.0]), (1.0, 0.6, 0.0), 40, 0.0, "robot", 0,
                              extra={"faces": 2.0})
    partial = lidar2d.Detection("square", np.array([3.0, 2.2]), (1.0, 1.0, 0.0), 30, 0.0, "robot", 0,
                                extra={"faces": 1.0})
    assert not whole.partial and partial.partial
    tracker = lidar2d.Tracker()
    for i in range(30):
        (track,) = tracker.update([whole if i % 2 else partial], (0.0, 0.0, 0.0), 0.1 * i)
        np.testing.assert_allclose(track.position, (3.0, 2.2), atol=1e-9)
        assert not track.moving
    assert track.size[:2] == pytest.approx((1.0, 0.6))
    # Off, the track follows each frame's centre: it jumps between the two.
    tracker = lidar2d.Tracker(box_reference_side=0.0)
    positions = [tracker.update([whole if i % 2 else partial], (0.0, 0.0, 0.0), 0.1 * i)[0].position[1]
                 for i in range(30)]
    assert np.ptp(positions[10:]) > 0.03
    with pytest.raises(lidar2d.InvalidInputError, match="box_reference_side"):
        lidar2d.Tracker(box_reference_side=-1.0)


def test_a_track_prefers_measured_box_sizes_to_the_maps() -> None:
    # Views of a 1.0 x 0.6 m box sized by the map's rectangle (5 cm cells: 1.05 x 0.55),
    # then one seen by two faces: the track's size is the measured one from then on.
    scene = _box(1.0, 0.6, 0.3)
    measured = Detections.from_list(_view(scene, (0.5, 0.2)))
    assert not measured.partial[0]
    mapped = Detections(
        measured.kind_codes, measured.centers, np.array([[1.05, 0.55, measured.sizes[0, 2]]]), measured.size_len,
        measured.residuals, measured.angles, measured.n_points, measured.occluded, measured.frame,
        measured.extra_key, measured.extra, measured.extra_mask,
    )
    tracker = lidar2d.Tracker()
    for i in range(5):
        (track,) = tracker.update(mapped, (0.0, 0.0, 0.0), 0.1 * i, map_sized=np.array([True]))
    assert not track.partial and track.size[:2] == pytest.approx((1.05, 0.55))
    (track,) = tracker.update(measured, (0.0, 0.0, 0.0), 0.5, map_sized=np.array([False]))
    (track,) = tracker.update(mapped, (0.0, 0.0, 0.0), 0.6, map_sized=np.array([True]))
    assert sorted(track.size[:2]) == pytest.approx(sorted(measured.sizes[0, :2]), abs=1e-9)
    assert sorted(track.size[:2]) == pytest.approx((0.6, 1.0), abs=0.03)  # the view's own error
    with pytest.raises(lidar2d.InvalidInputError, match="map_sized"):
        tracker.update(mapped, (0.0, 0.0, 0.0), 0.7, map_sized=np.array([1]))


def test_a_shelf_cut_in_two_by_a_pillar_is_one_track() -> None:
    # An 8 m x 1 m shelf beside the robot's aisle and a pillar in front of its middle: in
    # the frames where the pillar's shadow cuts the face in two, the map gives both pieces
    # the shelf's rectangle. One measurement of one object: one box track, not two.
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.01, seed=5)
    world = lidar2d.World(
        walls=[[[-10.0, -3.04], [10.0, -3.04]]], boxes=[[0.02, 1.54, 8.0, 1.0, 0.0]], circles=[[0.3, 0.75, 0.12]]
    )
    poses = np.array([(x, 0.3, 0.0) for x in np.arange(-7.0, 7.01, 0.5)])
    scans = [lidar.scan(world, p) for p in poses]
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for scan, p in zip(scans, poses, strict=True):
        grid.insert_scan(scan, p)
    static, config = StaticMap.from_grid(grid), ClassifierConfig(range_noise=0.01)
    perceived = perceive_scans(scans, classifier=config)
    frames = [(dets, scan.points("robot"), labels[scan.valid]) for scan, (labels, dets) in zip(scans, perceived)]
    relabelled, shares, sized = label_and_share(frames, poses, static, config)
    assert sum(int(s.sum()) >= 2 for s in sized) >= 3  # frames with the face in two pieces

    def box_tracks(fold: bool) -> set[int]:
        tracker, ids = lidar2d.Tracker(), set()
        for i, (dets, share, s) in enumerate(zip(relabelled, shares, sized, strict=True)):
            tracks = tracker.update(dets, poses[i], 0.1 * i, mapped=share, map_sized=s if fold else None)
            ids |= set(tracks.ids[tracks.confirmed & (tracks.kind_codes == 0)].tolist())
        return ids

    assert len(box_tracks(fold=True)) == 1
    assert len(box_tracks(fold=False)) == 2  # each piece its own track at the same place


def _shelf_faces(corner_gap: int, end: bool = True) -> lidar2d.OccupancyGrid:
    """A grid (20 cells/m) of an 8 x 0.8 m shelf's faces as scans may map them: its south
    face and west end as one line, its north face apart, ``corner_gap`` cells missing at the
    north-west corner (``end=False``: no end face, two long parallel lines)."""
    p = np.full((100, 200), 0.5)
    south, north, west, east = 40, 56, 20, 180  # rows and columns of the faces
    p[south, west : east + 1] = 1.0
    p[north, west + corner_gap : east + 1] = 1.0
    if end:
        p[south : north + 1 - corner_gap, west] = 1.0
    return lidar2d.OccupancyGrid.from_probabilities(p, 20.0)


def test_a_shelf_mapped_as_faces_apart_is_one_object() -> None:
    # Faces two cells apart at an unmapped corner are one object: the shelf's rectangle.
    static = StaticMap.from_grid(_shelf_faces(corner_gap=2))
    on = static.structure_of(np.array([[5.0, 2.02], [5.0, 2.82]]))
    assert on[0] == on[1] >= 0 and static.objects(ClassifierConfig())[on[0]]
    np.testing.assert_allclose(static.rectangles[on[0], 2:4], (8.05, 0.85), atol=0.06)
    # The oracle: without the join (a gap wider than FACE_GAP) they are two structures,
    # neither an object, and the north face alone is an 8 m line.
    apart = StaticMap.from_grid(_shelf_faces(corner_gap=6))
    on = apart.structure_of(np.array([[5.0, 2.02], [5.0, 2.82]]))
    assert on[0] != on[1] and not apart.objects(ClassifierConfig())[on].any()
    assert apart.rectangles[on[1], 3] < 0.1
    # Two long parallel lines with no end (a corridor's walls, a shelf seen from its aisles
    # only) are not an outline: they stay apart.
    lines = StaticMap.from_grid(_shelf_faces(corner_gap=2, end=False))
    on = lines.structure_of(np.array([[5.0, 2.02], [5.0, 2.82]]))
    assert on[0] != on[1]
