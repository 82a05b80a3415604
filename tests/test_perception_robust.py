"""Perception beyond the paper's room, on constructed cases: a wall with dropout gaps, a far
wall at grazing incidence, a long box seen from one side and then two and in pieces, the
paper scene's frame 230, a walker beside a box."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import lidar2d
from lidar2d.perception.config import ClassifierConfig
from lidar2d.perception.pipeline import deskewed_points, perceive_scans
from lidar2d.perception.static_map import StaticMap, label_with_map

#: Links off: the fixed clustering distance alone, as before this work.
NO_LINKS = ClassifierConfig(dropout_beams=0, spacing_ratio=0.0)


def _kinds(dets: lidar2d.perception.detections.Detections) -> list[str]:
    return [d.kind for d in dets]


def _wall_scan(dropped: list[int] | None = None, circles: tuple[tuple[float, float, float], ...] = ()) -> lidar2d.Scan:
    # A 30 m wall 1.5 m ahead, seen by a 1440-beam fan of 173 degrees: its returns lie
    # 3 mm apart in front of the sensor and 0.3 m apart where the beams graze it.
    world = lidar2d.World(walls=[[[-15.0, 1.5], [15.0, 1.5]]], circles=list(circles))
    lidar = lidar2d.Lidar(beams=1440, fov=np.pi * 0.96, max_range=18.0)
    scan = lidar.scan(world, (0.0, 0.0, np.pi / 2))
    ranges = scan.ranges.copy()
    ranges[dropped or []] = np.inf
    return lidar2d.Scan(ranges, scan.angles, max_range=18.0, hit_ids=scan.hit_ids)


def _beams_spaced(scan: lidar2d.Scan, spacing: float) -> int:
    """The first beam whose return lies about ``spacing`` (m) from the next one."""
    pts = scan.points()
    k = int(np.argmin(np.abs(np.linalg.norm(np.diff(pts, axis=0), axis=1) - spacing)))
    return int(np.flatnonzero(scan.valid)[k])


def test_a_wall_with_dropout_gaps_is_one_wall() -> None:
    # Gaps of one, two and three beams where returns are 4-8 cm apart: at the fixed
    # clustering distance (0.15 m) each splits the wall.
    whole = _wall_scan()
    b1, b2, b3 = _beams_spaced(whole, 0.08), _beams_spaced(whole, 0.06), _beams_spaced(whole, 0.04)
    dropped = [b1 + 1, b2 + 1, b2 + 2, b3 + 1, b3 + 2, b3 + 3]
    scan = _wall_scan(dropped)
    [(labels, dets)] = perceive_scans([scan])
    assert _kinds(dets) == ["wall"]
    assert np.count_nonzero(labels >= 0) == np.count_nonzero(scan.valid)
    # The fixed distance alone cuts it into pieces, and leaves the sparse ends out.
    [(labels0, before)] = perceive_scans([scan], classifier=NO_LINKS)
    assert len(before) >= 4
    assert np.count_nonzero(labels0 >= 0) < np.count_nonzero(scan.valid)


def test_four_missing_beams_end_the_wall() -> None:
    # More than dropout_beams missing in a row: where one object ends, not a dropout.
    whole = _wall_scan()
    b = _beams_spaced(whole, 0.04)
    [(_, dets)] = perceive_scans([_wall_scan([b + 1, b + 2, b + 3, b + 4])])
    assert _kinds(dets) == ["wall", "wall"]


def test_a_walker_in_front_of_a_sparse_wall_stays_apart() -> None:
    # Where the wall's returns are 0.2 m apart, a pole 0.3 m in front of it.
    scan = _wall_scan(circles=((-12.0, 1.1, 0.2),))
    [(labels, dets)] = perceive_scans([scan])
    hit = np.asarray(scan.hit_ids)
    circle = labels[hit == 1]
    assert len(set(circle.tolist())) == 1 and dets[int(circle[0])].kind == "circle"
    assert not np.isin(labels[hit == 0], circle).any()


def test_a_walker_standing_just_in_front_of_a_wall_is_its_own_circle() -> None:
    # A walker (radius 0.2 m) 0.1 m from a wall seen at grazing incidence, 2 m ahead of a
    # robot 0.8 m from the wall: the walker's last returns lie within the clustering
    # distance (0.15 m) of the wall's beside them, so one Euclidean link joins walker and
    # wall; in scan order it is a stretch in front of the wall. The simulator's hit ids
    # are the oracle.
    world = lidar2d.World(walls=[[[-2.0, 0.8], [10.0, 0.8]]], circles=[(2.0, 0.5, 0.2)])
    scan = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.0).scan(world, (0.0, 0.0, 0.0))
    hit = np.asarray(scan.hit_ids)
    walker, wall = hit == 1, hit == 0
    assert walker.sum() >= 10
    pts = scan.points("robot")
    labels0 = lidar2d.euclidean_clusters(pts, 0.15)
    assert len(set(labels0[walker[scan.valid]].tolist()) & set(labels0[wall[scan.valid]].tolist())) == 1
    [(joined, _)] = perceive_scans([scan], classifier=ClassifierConfig(split_occluders=False))
    assert set(joined[walker].tolist()) & set(joined[wall].tolist())
    [(labels, dets)] = perceive_scans([scan])
    [c] = set(labels[walker].tolist())
    assert c >= 0 and dets[c].kind == "circle" and abs(dets[c].size[0] - 0.2) < 0.02
    assert not np.isin(labels[wall], c).any()
    # The wall: its stretches before and beyond the walker's shadow, each whole and a wall.
    pieces = sorted(set(labels[wall].tolist()))
    assert len(pieces) == 2 and all(dets[p].kind == "wall" for p in pieces)
    assert len(dets) == 3
    with pytest.raises(lidar2d.InvalidInputError, match="split_occluders"):
        ClassifierConfig(split_occluders="yes")


def test_a_far_wall_at_grazing_incidence_seen_as_single_returns_is_one_wall() -> None:
    # A wall from 6 to 16 m ahead, 1 m to the side (a corridor wall beyond a doorway): the
    # 0.5-degree beams meet it 0.3-2 m apart, every return its own cluster at 0.15 m, so
    # without the rule each is below min_size and the wall is missed.
    world = lidar2d.World(walls=[[[6.0, 1.0], [16.0, 1.0]]])
    scan = lidar2d.Lidar(beams=720, fov=2 * np.pi, max_range=18.0).scan(world, (0.0, 0.0, 0.0))
    on = np.asarray(scan.hit_ids)[scan.valid] == 0
    assert on.sum() >= 8 and on.all()
    pts = scan.points("robot")
    assert np.all(np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0.15)
    singles = np.full(len(scan), -1, dtype=np.int64)
    singles[scan.valid] = lidar2d.euclidean_clusters(pts, 0.15)
    link = lidar2d.perception.clustering.link_along_scan
    assert (link(scan, singles, min_size=3) < 0).all()
    longest_box = 1.15 * ClassifierConfig().max_box_side
    joined = link(scan, singles, min_size=3, sparse_length=longest_box)
    assert (joined[scan.valid] == 0).all()
    [(labels, dets)] = perceive_scans([scan])
    assert _kinds(dets) == ["wall"]
    assert (labels[scan.valid] == 0).all()
    assert dets[0].size[0] > 8.0
    # A chain of single returns no longer than a box stays out (a box's sparse side).
    short = lidar2d.World(walls=[[[7.0, 1.0], [8.5, 1.0]]])
    lidar = lidar2d.Lidar(beams=720, fov=2 * np.pi, max_range=18.0)
    [(labels, dets)] = perceive_scans([lidar.scan(short, (0.0, 0.0, 0.0))])
    assert len(dets) == 0 and (labels < 0).all()


def _long_box_log() -> tuple[list[lidar2d.Scan], np.ndarray, lidar2d.OccupancyGrid]:
    # A 6 m x 1 m shelf (its faces inside cells of the 5 cm grid, as nearly all faces are);
    # the robot first sees only its long face (from below its middle), then from below its
    # ends a long face and an end face.
    world = lidar2d.World(boxes=[[0.0125, 0.0125, 6.0, 1.0, 0.0]])
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=1)
    one_face = [(x, -2.5, 0.0) for x in np.linspace(-1.0, 1.0, 8)]
    two_faces = [(x, -1.6, 0.0) for x in (*np.linspace(4.0, 5.0, 8), *np.linspace(-5.0, -4.0, 8))]
    poses = np.array(one_face + two_faces)
    scans = [lidar.scan(world, p, 0.1 * i) for i, p in enumerate(poses)]
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for scan, pose in zip(scans, poses, strict=True):
        grid.insert_scan(scan, pose)
    return scans, poses, grid


def test_a_long_box_seen_from_one_side_then_two_is_one_box_of_its_size() -> None:
    scans, poses, grid = _long_box_log()
    perceived = perceive_scans(scans, classifier=ClassifierConfig(range_noise=0.005))
    # Alone, the one-face view is a wall: 6 m is longer than any box the classifier expects.
    assert _kinds(perceived[0][1]) == ["wall"]
    static = StaticMap.from_grid(grid)
    frames = [(dets, scan.points("robot"), labels[scan.valid]) for scan, (labels, dets) in zip(scans, perceived)]
    relabelled = label_with_map(frames, poses, static, ClassifierConfig(range_noise=0.005))
    for dets, pose in zip(relabelled, poses, strict=True):
        assert _kinds(dets) == ["square"]
        (box,) = dets
        assert box.size[0] == pytest.approx(6.0, abs=0.03) and box.size[1] == pytest.approx(1.0, abs=0.03)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        world_centre = pose[:2] + np.array([[c, -s], [s, c]]) @ box.center
        assert np.hypot(*(world_centre - 0.0125)) < 0.03
    tracker = lidar2d.Tracker()
    for i, (dets, pose) in enumerate(zip(relabelled, poses, strict=True)):
        tracks = tracker.update(dets, pose, 0.1 * i)
    (track,) = tracks
    assert track.kind == "square" and track.size[0] == pytest.approx(6.0, abs=0.03)


def test_pieces_of_one_mapped_shelf_are_one_detection() -> None:
    # The shelf's long face seen past a pillar standing in front of its middle: two pieces,
    # each longer than a box, so walls to the classifier, and both on the mapped shelf.
    *_, grid = _long_box_log()
    static = StaticMap.from_grid(grid)
    config = ClassifierConfig(range_noise=0.005)
    world = lidar2d.World(boxes=[[0.0125, 0.0125, 6.0, 1.0, 0.0]], circles=[[0.0, -1.5, 0.3]])
    pose = np.array([0.0, -2.5, 0.0])
    scan = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=4).scan(world, pose)
    [(labels, dets)] = perceive_scans([scan], classifier=config)
    hit = np.asarray(scan.hit_ids)
    shelf = np.unique(labels[hit == 0])
    assert len(shelf) == 2 and _kinds(dets) == ["wall", "circle", "wall"]
    # Map labelling gives each piece the shelf's rectangle: two boxes for one shelf.
    [boxes] = label_with_map([(dets, scan.points("robot"), labels[scan.valid])], pose[None], static, config)
    assert _kinds(boxes) == ["square", "circle", "square"]
    assert np.array_equal(boxes.centers[0], boxes.centers[2])
    # The pipeline merges them: one box holding every beam on the shelf, and the pillar.
    log = SimpleNamespace(scans=[scan], times=np.zeros(1), true_poses=pose[None])
    [frame] = lidar2d.run_perception(log, static_map=static, range_noise=0.005)
    assert _kinds(frame.detections) == ["square", "circle"]
    (box, pillar) = frame.detections
    assert set(frame.labels[hit == 0].tolist()) == {0} and set(frame.labels[hit == 1].tolist()) == {1}
    assert box.n_points == np.count_nonzero(hit == 0) and box.size[0] == pytest.approx(6.0, abs=0.03)
    assert pillar.n_points == dets[1].n_points


def _piece_on_mapped_wall(wall_length: float) -> tuple[list, lidar2d.OccupancyGrid]:
    """A 0.9 m piece, seen between two pillars, of a mapped wall ``wall_length`` long."""
    half = wall_length / 2
    world = lidar2d.World(walls=[[[-half, 2.0], [half, 2.0]]])
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=2)
    poses = np.array([(x, 0.0, 0.0) for x in np.linspace(-min(4.0, half), min(4.0, half), 9)])
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for _ in range(3):
        for p in poses:
            grid.insert_scan(lidar.scan(world, p), p)
    scan = lidar.scan(world, (0.0, 0.0, 0.0))
    keep = np.abs(scan.ranges * np.cos(scan.angles)) < 0.45
    piece = lidar2d.Scan(np.where(keep, scan.ranges, np.inf), scan.angles, max_range=18.0)
    [(labels, dets)] = perceive_scans([piece])
    assert _kinds(dets) == ["square"]
    return [(dets, piece.points("robot"), labels[piece.valid])], grid


def test_a_wall_piece_on_the_map_is_a_wall() -> None:
    # The piece looks like a box face; the map has the whole 12 m wall.
    frames, grid = _piece_on_mapped_wall(12.0)
    [out] = label_with_map(frames, np.zeros((1, 3)), StaticMap.from_grid(grid), ClassifierConfig())
    assert _kinds(out) == ["wall"]
    assert out[0].size[0] == pytest.approx(0.9, abs=0.05)


def test_a_face_on_a_short_mapped_line_stays_a_box() -> None:
    # 1.5 m of mapped line (no longer than a box side) does not make the piece a wall.
    frames, grid = _piece_on_mapped_wall(1.5)
    [out] = label_with_map(frames, np.zeros((1, 3)), StaticMap.from_grid(grid), ClassifierConfig())
    assert _kinds(out) == ["square"]


def _corridor_piece(walls: list[list[list[float]]]) -> tuple[list, lidar2d.OccupancyGrid, StaticMap]:
    """A 0.9 m stretch (|x| < 0.45) of the wall along y = 2 m, seen between two pillars,
    and the map of ``walls`` built by scans along the line."""
    world = lidar2d.World(walls=walls)
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=2)
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for _ in range(3):
        for x in np.linspace(-4.0, 4.0, 9):
            grid.insert_scan(lidar.scan(world, (x, 0.0, 0.0)), (x, 0.0, 0.0))
    scan = lidar.scan(world, (0.0, 0.0, 0.0))
    keep = np.abs(scan.ranges * np.cos(scan.angles)) < 0.45
    piece = lidar2d.Scan(np.where(keep, scan.ranges, np.inf), scan.angles, max_range=18.0)
    [(labels, dets)] = perceive_scans([piece])
    assert _kinds(dets) == ["square"]
    return [(dets, piece.points("robot"), labels[piece.valid])], grid, StaticMap.from_grid(grid)


def test_a_corridor_wall_piece_between_two_doorways_is_a_wall() -> None:
    # As office-rplidar-a2-000's corridor wall piece: 1.2 m between two 1.5 m doorways, its
    # own structure in the map (no longer than a box, 1.725 m, so the piece could be a
    # box's face), one line of cells; beyond each doorway the wall goes on for 4 m.
    frames, _, static = _corridor_piece([[[-6.1, 2.0], [-2.1, 2.0]], [[-0.6, 2.0], [0.6, 2.0]], [[2.1, 2.0], [6.1, 2.0]]])
    [s] = set(static.structure_of(np.array([[-0.4, 2.0], [0.4, 2.0]])).tolist())
    assert s >= 0 and static.rectangles[s, 2] < 1.3 and static.rectangles[s, 3] <= 0.1
    [out] = label_with_map(frames, np.zeros((1, 3)), static, ClassifierConfig())
    assert _kinds(out) == ["wall"]
    # A box's face in line with another box's face beyond a 1 m gap stays a box: the line
    # does not go on for more than a box's length there.
    frames, _, static = _corridor_piece([[[-0.6, 2.0], [0.6, 2.0]], [[1.6, 2.0], [2.8, 2.0]]])
    [out] = label_with_map(frames, np.zeros((1, 3)), static, ClassifierConfig())
    assert _kinds(out) == ["square"]


def test_label_with_map_refuses_poses_that_do_not_match_the_frames() -> None:
    frames, grid = _piece_on_mapped_wall(12.0)
    with pytest.raises(lidar2d.InvalidInputError, match="offsets"):
        label_with_map(frames, np.zeros((2, 3)), StaticMap.from_grid(grid), ClassifierConfig())


def test_the_paper_scene_frame_230_has_no_square_outside_the_room() -> None:
    scenario = lidar2d.Scenario.paper()
    log = lidar2d.Simulation(scenario, seed=scenario.seed).run(progress=False)
    frame = 230
    [(_, dets)] = perceive_scans([log.scans[frame]], classifier=ClassifierConfig(range_noise=scenario.lidar.range_noise))
    pose = log.true_poses[frame]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    for d in dets:
        x, y = pose[:2] + np.array([[c, -s], [s, c]]) @ d.center
        if d.kind in ("square", "circle"):
            assert abs(x) < 5.0 and abs(y) < 4.0, d  # the room is 10 m x 8 m about the origin


def test_static_map_refuses_what_is_not_a_grid() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="OccupancyGrid"):
        StaticMap.from_grid(np.zeros((3, 3)))
    with pytest.raises(lidar2d.InvalidInputError, match="map_share"):
        ClassifierConfig(map_share=1.5)
    with pytest.raises(lidar2d.InvalidInputError, match="dropout_beams"):
        ClassifierConfig(dropout_beams=-1)


def test_a_track_keeps_its_class_over_a_flipped_frame() -> None:
    from lidar2d.perception.detections import Detections
    from lidar2d.perception.tracking import with_track_classes

    def pole(kind: str) -> Detections:
        size = (0.15,) if kind == "circle" else (0.3, 0.3, 0.0)
        return Detections.from_list([lidar2d.Detection(kind, np.array([2.0, 0.0]), size, 9, 0.0, "robot", 0)])

    tracker = lidar2d.Tracker()
    for i in range(12):
        tracks = tracker.update(pole("circle"), (0.0, 0.0, 0.0), 0.1 * i)
        assert _kinds(with_track_classes(pole("circle"), tracks, 10)) == ["circle"]
    flipped = pole("square")
    tracks = tracker.update(flipped, (0.0, 0.0, 0.0), 1.2)
    (kept,) = with_track_classes(flipped, tracks, 10)
    # The track's size (a circle track: the mean radius of its unoccluded circle matches).
    assert kept.kind == "circle" and kept.size == (float(tracks.sizes[0, 0]),)
    assert _kinds(with_track_classes(flipped, tracks, 0)) == ["square"]  # off
    assert _kinds(with_track_classes(flipped, tracks, 50)) == ["square"]  # too young


def test_the_map_tells_a_walker_from_a_box() -> None:
    from lidar2d.perception.pipeline import map_shares

    # The robot drives past a box while a walker crosses behind it at 1 m/s, a wall behind
    # both; the grid is built from the same scans (the walker's trace, hit in a few frames,
    # is cleared by the rays to the wall once it has passed).
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=3)
    box = [0.0, 2.0, 0.8, 0.8, 0.3]
    poses = np.array([(-3.0 + 0.1 * k, 0.0, 0.0) for k in range(60)])
    walker = [(-3.0 + 0.1 * k, 4.0) for k in range(60)]
    scans = [
        lidar.scan(lidar2d.World(walls=[[[-8.0, 7.0], [8.0, 7.0]]], boxes=[box], circles=[[*w, 0.25]]), p, 0.1 * k)
        for k, (p, w) in enumerate(zip(poses, walker, strict=True))
    ]
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for scan, pose in zip(scans, poses, strict=True):
        grid.insert_scan(scan, pose)
    static = StaticMap.from_grid(grid)
    config = ClassifierConfig(range_noise=0.005)
    perceived = perceive_scans(scans, classifier=config)
    frames = [(dets, scan.points("robot"), labels[scan.valid]) for scan, (labels, dets) in zip(scans, perceived)]
    dets = label_with_map(frames, poses, static, config)
    shares = map_shares(frames, poses, static)
    labelled = {"map": lidar2d.Tracker(), "speed": lidar2d.Tracker()}
    moving: dict[str, dict[str, list[bool]]] = {k: {"box": [], "walker": []} for k in labelled}
    for k, (d, share, pose) in enumerate(zip(dets, shares, poses, strict=True)):
        for how, tracker in labelled.items():
            tracks = tracker.update(d, pose, 0.1 * k, mapped=share if how == "map" else None)
            for t in tracks:
                if t.confirmed:
                    which = "box" if np.hypot(*(t.position - box[:2])) < 0.5 else "walker"
                    moving[how][which].append(t.moving)
    with_map, by_speed = moving["map"], moving["speed"]
    assert len(with_map["box"]) > 40 and len(with_map["walker"]) > 40
    assert not any(with_map["box"])  # on the map: static
    assert all(with_map["walker"])  # off it: a mover from its first confirmed frame
    assert not all(by_speed["walker"])  # the speed alone needs a few frames to know


def test_tracker_refuses_bad_map_shares() -> None:
    det = [lidar2d.Detection("circle", np.array([1.0, 0.0]), (0.2,), 9, 0.0, "robot")]
    with pytest.raises(lidar2d.InvalidInputError, match=r"mapped must have shape \(1,\)"):
        lidar2d.Tracker().update(det, (0, 0, 0), 0.0, mapped=[0.5, 0.5])
    with pytest.raises(lidar2d.InvalidInputError, match="in \\[0, 1\\]"):
        lidar2d.Tracker().update(det, (0, 0, 0), 0.0, mapped=[1.5])
    with pytest.raises(lidar2d.InvalidInputError, match="static_share"):
        lidar2d.Tracker(static_share=0.0)


def test_a_small_box_of_the_clutter_scenes_is_a_box() -> None:
    # The clutter scenes' boxes start at 0.3 m; seen by two faces at 3 m, a 0.34 x 0.3 m
    # box is a box with the default smallest side; with 0.4 m it is not (a bit of wall here).
    world = lidar2d.World(boxes=[[3.0, 0.0, 0.34, 0.3, 0.6]])
    scan = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.005, seed=5).scan(world, (0.0, 0.0, 0.0))
    [(_, dets)] = perceive_scans([scan], classifier=ClassifierConfig(range_noise=0.005))
    assert _kinds(dets) == ["square"]
    assert np.hypot(*(dets[0].center - (3.0, 0.0))) < 0.05
    [(_, dets)] = perceive_scans([scan], classifier=ClassifierConfig(range_noise=0.005, min_box_side=0.4))
    assert _kinds(dets) == ["wall"]


def test_a_desk_5_cm_from_a_wall_is_a_box_and_the_wall_stays_one_wall() -> None:
    # The office scenes' desks stand 5 cm from the wall. Seen from the room, the desk's
    # front and side face and the wall beyond the side: the side's last return lies within
    # the clustering distance of the wall's first, so desk and wall are one Euclidean
    # cluster, a wall to the classifier. The simulator's hit ids are the oracle.
    world = lidar2d.World(walls=[[[-3.0, 3.0], [3.0, 3.0]]], boxes=[[1.0, 2.6, 1.0, 0.7, 0.0]])
    lidar = lidar2d.Lidar(beams=720, max_range=18.0)
    scan = lidar.scan(world, (-0.5, 1.5, 0.0))
    hit = np.asarray(scan.hit_ids)
    desk, wall = hit == 1, hit == 0
    assert desk.sum() >= 40
    [(joined, joined_dets)] = perceive_scans([scan], classifier=ClassifierConfig(split_corners=False))
    [c0] = set(joined[desk].tolist())
    assert np.isin(joined[wall], c0).any() and joined_dets[c0].kind == "wall"
    [(labels, dets)] = perceive_scans([scan])
    [c] = set(labels[desk].tolist())
    assert not np.isin(labels[wall], c).any()
    assert dets[c].kind == "square" and dets[c].extra["faces"] == 2
    assert np.allclose(sorted(dets[c].size[:2]), [0.7, 1.0], atol=0.03)
    assert np.allclose(dets[c].center, [1.5, 1.1], atol=0.03)  # robot frame
    # The wall (the desk's shadow reaches its end) is one wall, holding no desk return.
    [w] = set(labels[wall].tolist())
    assert dets[w].kind == "wall" and dets[w].size[0] > 3.5
    assert len(dets) == 2
    with pytest.raises(lidar2d.InvalidInputError, match="split_corners"):
        ClassifierConfig(split_corners=1)


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_a_rooms_corner_and_a_wall_piece_beside_a_doorway_are_not_cut(noise: float) -> None:
    # The end of an office corridor: its end wall and a 0.7 m piece of its side wall
    # between the corner and a doorway, seen from 1 m, with and without the range noise
    # of an RPLIDAR A2 (2 cm). The corner turns away from the sensor, but no corner
    # beyond it turns towards it (a box's corner): cut there, the wall piece with its free
    # end at the doorway would be a box's face.
    world = lidar2d.World(walls=[[[-1.0, -1.2], [-1.0, 1.2]], [[-1.0, 1.2], [-0.3, 1.2]], [[-1.0, -1.2], [3.0, -1.2]]])
    lidar = lidar2d.Lidar(beams=800, max_range=12.0, range_noise=noise, seed=3)
    cfg = ClassifierConfig(range_noise=max(noise, 0.01))
    [(labels, dets)] = perceive_scans([lidar.scan(world, (0.0, 0.0, 0.0))], classifier=cfg)
    assert _kinds(dets) == ["wall"]
    assert (labels[np.asarray(lidar.scan(world, (0.0, 0.0, 0.0)).hit_ids) >= 0] == 0).all()


def test_a_turning_robots_returns_are_put_where_they_were_measured() -> None:
    # A 10 Hz spinning scanner on a robot turning at 0.5 rad/s in front of a wall x = 5 m:
    # beam i is measured tau_i after the scan's time, the robot then turned by 0.5 tau_i.
    # Map labelling puts the returns in the world at the frame's pose estimate, so they
    # must be in the robot frame of the scan's time (the oracle: the wall's line).
    w, n = 0.5, 800
    angles = np.linspace(-np.pi, np.pi, n, endpoint=False)
    tau = np.linspace(0.0, 0.1, n, endpoint=False)
    times = np.array([0.0, 0.1, 0.2])
    poses = np.array([[0.0, 0.0, w * t] for t in times])
    scans = []
    for t, pose in zip(times, poses):
        direction = pose[2] + w * tau + angles
        ranges = np.where(np.cos(direction) > 0.3, 5.0 / np.cos(direction), np.inf)
        scans.append(lidar2d.Scan(ranges, angles, t, max_range=18.0, beam_times=tau))
    raw = [s.points("robot") for s in scans]
    fixed = deskewed_points(scans, raw, poses, times)
    for f in range(3):
        c, s = np.cos(poses[f, 2]), np.sin(poses[f, 2])
        x_raw = c * raw[f][:, 0] - s * raw[f][:, 1]
        x = c * fixed[f][:, 0] - s * fixed[f][:, 1]
        assert np.abs(x - 5.0).max() < 1e-6
        assert np.abs(x_raw - 5.0).max() > 0.3  # 0.05 rad at the sweep's end, 10 m out
    # Without beam times, or across a jump of the estimate, the points stay as given.
    still = deskewed_points([lidar2d.Scan(s.ranges, angles, s.time, max_range=18.0) for s in scans], raw, poses, times)
    assert all(a is b for a, b in zip(still, raw))
    jump = poses.copy()
    jump[1:, 2] += 1.0  # 10 rad/s between frames 0 and 1
    assert deskewed_points(scans, raw, jump, times)[1] is raw[1]


def test_a_turning_robots_scan_is_deskewed_before_it_is_clustered() -> None:
    # The turning scanner above, one sweep over a 4 m stretch of the wall x = 5 m: raw, the
    # returns bend over the sweep (a wall piece that is not straight); with the sweep's
    # velocity they are on one line again.
    w, n = 0.5, 800
    angles = np.linspace(-np.pi, np.pi, n, endpoint=False)
    tau = np.linspace(0.0, 0.1, n, endpoint=False)
    direction = w * tau + angles
    hit = (np.cos(direction) > 0.3) & (np.abs(5.0 * np.tan(direction)) < 2.0)
    ranges = np.where(hit, 5.0 / np.cos(direction), np.inf)
    scan = lidar2d.Scan(ranges, angles, 0.0, max_range=18.0, beam_times=tau)
    [(_, raw)] = perceive_scans([scan])
    [(labels, fixed)] = perceive_scans([scan], velocities=[[0.0, 0.0, w]])
    assert _kinds(fixed) == ["wall"] and (labels[hit] == 0).all()
    assert fixed[0].residual < 1e-3 < raw[0].residual
    assert fixed[0].center[0] == pytest.approx(5.0, abs=1e-3)
    # Unknown velocities (NaN) leave the scan as it is; a wrong shape is refused.
    [(_, same)] = perceive_scans([scan], velocities=[[np.nan] * 3])
    assert same[0].residual == raw[0].residual
    with pytest.raises(lidar2d.InvalidInputError, match="velocities"):
        perceive_scans([scan], velocities=[[0.0, w]])
