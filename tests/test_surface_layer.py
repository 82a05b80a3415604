"""The occupancy grid's surface layer and what perception's static map makes of it, on
constructed cases: a wall and a shelf seen at grazing incidence, a walker, a desk against a
wall beside a wall piece between doorways."""

from __future__ import annotations

import numpy as np
import pytest

import lidar2d
from lidar2d.perception.config import ClassifierConfig
from lidar2d.perception.pipeline import map_shares, perceive_scans
from lidar2d.perception.static_map import StaticMap, label_and_share, label_with_map


def _grid(world: lidar2d.World, poses: list[tuple[float, float, float]], seed: int) -> lidar2d.OccupancyGrid:
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.01, seed=seed)
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    for p in poses:
        grid.insert_scan(lidar.scan(world, p), p)
    return grid


def _structures_along(static: StaticMap, y: float, xs: np.ndarray, mapped: float = 0.0) -> set[int]:
    """The structures on the line ``y`` at ``xs``, which must lie on one for ``mapped`` of them."""
    on = static.structure_of(np.column_stack([xs, np.full(len(xs), y)]))
    assert (on >= 0).mean() >= mapped
    return set(on[on >= 0].tolist())


def test_a_wall_seen_at_grazing_incidence_stays_one_structure() -> None:
    # A 20 m corridor, its walls inside grid cells (the beams that graze them cross the
    # wall's cells before they reach the surface), keyframes every 0.5 m.
    world = lidar2d.World(walls=[[[-10.0, 1.04], [10.0, 1.04]], [[-10.0, -1.54], [10.0, -1.54]]])
    grid = _grid(world, [(x, 0.0, 0.0) for x in np.arange(-8.0, 8.01, 0.5)], seed=4)
    xs = np.arange(-9.5, 9.5, 0.05)
    # The log-odds layer (localization's) is erased in places: the wall falls apart.
    assert len(_structures_along(StaticMap.from_grid(grid, layer="logodds"), 1.04, xs)) > 1
    static = StaticMap.from_grid(grid)
    for y in (1.04, -1.54):
        (wall,) = _structures_along(static, y, xs, mapped=0.99)
        assert static.rectangles[wall, 2] > 19.0 and static.rectangles[wall, 3] < 0.1


def _aisle() -> tuple[list[lidar2d.Scan], np.ndarray, np.ndarray, lidar2d.OccupancyGrid]:
    """An 8 m x 1 m shelf beside the robot's aisle, a walker crossing the aisle's other side:
    the scans, poses, walker positions and the grid they build."""
    lidar = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.01, seed=5)
    poses = np.array([(x, 0.5, 0.0) for x in np.arange(-7.0, 7.01, 1.0)])
    walker = np.array([(4.0 - 0.6 * k, -1.2) for k in range(len(poses))])
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    scans = []
    for p, w in zip(poses, walker, strict=True):
        world = lidar2d.World(
            walls=[[[-10.0, -3.04], [10.0, -3.04]]], boxes=[[0.02, 1.54, 8.0, 1.0, 0.0]], circles=[[*w, 0.25]]
        )
        scans.append(lidar.scan(world, p))
        grid.insert_scan(scans[-1], p)
    return scans, poses, walker, grid


def test_a_shelf_seen_along_its_aisle_stays_one_object_and_a_walker_stays_out() -> None:
    _, _, walker, grid = _aisle()
    xs = np.arange(-3.9, 3.9, 0.05)
    assert len(_structures_along(StaticMap.from_grid(grid, layer="logodds"), 1.04, xs)) > 4
    static = StaticMap.from_grid(grid)
    (shelf,) = _structures_along(static, 1.04, xs, mapped=0.99)
    assert static.objects(ClassifierConfig())[shelf]
    assert static.rectangles[shelf, 2] == pytest.approx(8.0, abs=0.1)
    assert static.rectangles[shelf, 3] == pytest.approx(1.0, abs=0.1)
    assert (static.structure_of(walker) < 0).all()


def test_beams_without_a_return_leave_the_surface_layer_alone() -> None:
    # SLAM masks a moving object's beams as beams without a return (Slam.occupancy_grid
    # inserts the masked scans): they must not enter the surface layer either.
    masked = lidar2d.OccupancyGrid(20.0, 18.0)
    masked.insert_scan(lidar2d.Scan(np.array([np.inf, 2.0]), np.array([0.5, 0.0]), max_range=18.0), (0.0, 0.0, 0.0))
    alone = lidar2d.OccupancyGrid(20.0, 18.0)
    alone.insert_rays((0.0, 0.0), [[2.0, 0.0]], [True])
    assert masked.surface.shape == alone.surface.shape
    assert np.array_equal(masked.surface, alone.surface) and np.array_equal(masked.logodds, alone.logodds)
    assert alone.surface.max() == pytest.approx(0.847)


def test_a_desk_against_a_wall_stays_a_box_and_a_wall_piece_between_doorways_is_a_wall() -> None:
    # A desk 5 cm from a room's far wall (in the surface layer the two are one structure),
    # and across the corridor a 0.8 m piece of wall between two doorways, whose partition
    # the robot maps from the room behind. Both look like a box's face in one frame.
    walls = [
        [[-6.0, 3.04], [6.0, 3.04]],
        [[-6.0, -1.04], [-1.6, -1.04]],
        [[-0.4, -1.04], [0.4, -1.04]],
        [[1.6, -1.04], [6.0, -1.04]],
        [[-6.0, -4.04], [6.0, -4.04]],
        [[0.02, -1.04], [0.02, -4.04]],
    ]
    world = lidar2d.World(walls=walls, boxes=[[0.02, 2.69, 1.2, 0.6, 0.0]])
    poses = [(x, 0.5, 0.0) for x in np.arange(-5.0, 5.01, 0.5)]
    poses += [(x, y, 0.0) for x in (-1.0, 1.0) for y in (-2.0, -3.0)]
    grid = _grid(world, poses, seed=6)
    static = StaticMap.from_grid(grid)
    desk, far_wall = static.structure_of(np.array([[0.0, 2.39], [-3.0, 3.04]]))
    assert desk == far_wall  # joined: the structure is the building, longer than any box
    config = ClassifierConfig(range_noise=0.01)
    pose = np.array([[0.0, 0.5, 0.0]])
    scan = lidar2d.Lidar(beams=720, max_range=18.0, range_noise=0.01, seed=7).scan(world, pose[0])
    [(labels, dets)] = perceive_scans([scan], classifier=config)
    [out] = label_with_map([(dets, scan.points("robot"), labels[scan.valid])], pose, static, config)

    def kind_at(dets: lidar2d.perception.detections.Detections, x: float, y: float) -> str:
        (d,) = [d for d in dets if np.hypot(d.center[0] + pose[0, 0] - x, d.center[1] + pose[0, 1] - y) < 0.7]
        return d.kind

    assert kind_at(dets, 0.0, 2.39) == "square" and kind_at(dets, 0.0, -1.04) == "square"
    assert kind_at(out, 0.0, 2.39) == "square"  # the desk's face does not go on
    assert kind_at(out, 0.0, -1.04) == "wall"  # the corridor wall goes on beyond the doorways


def test_static_map_refuses_an_unknown_layer() -> None:
    grid = lidar2d.OccupancyGrid(20.0, 18.0)
    grid.insert_rays((0.0, 0.0), [[2.0, 0.0]], [True])
    with pytest.raises(lidar2d.InvalidInputError, match="layer"):
        StaticMap.from_grid(grid, layer="hits")  # type: ignore[arg-type]


def test_the_shares_from_map_labelling_are_map_shares() -> None:
    # One pass over the points gives the labels and the tracker's shares; among the frames,
    # the shelf's long face is a wall to the classifier and a box on the map (its points
    # are counted again, every one, not the sample a wall gets).
    scans, poses, _, grid = _aisle()
    static, config = StaticMap.from_grid(grid), ClassifierConfig(range_noise=0.01)
    perceived = perceive_scans(scans, classifier=config)
    frames = [(dets, scan.points("robot"), labels[scan.valid]) for scan, (labels, dets) in zip(scans, perceived)]
    relabelled, shares, _ = label_and_share(frames, poses, static, config)
    assert any(
        d.kind == "wall" and r.kind == "square"
        for before, after in zip(perceived, relabelled, strict=True)
        for d, r in zip(before[1], after, strict=True)
    )
    relabelled_frames = [(d, p, lab) for d, (_, p, lab) in zip(relabelled, frames, strict=True)]
    expected = map_shares(relabelled_frames, poses, static)
    for got, want in zip(shares, expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert max(s.max(initial=0.0) for s in shares) > 0.9
