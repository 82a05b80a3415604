"""Ray casting and simulation speed on the paper scene, side by side with a shapely peer.

    pytest benches/bench_raycast.py --benchmark-only

One group for one frame's 720 beams (frame 450): ``World.scan_batch`` (shared origin per
scan), ``World.raycast`` (an origin per ray, BVH), and the shapely raycaster of IR-SIM's kind
(a LineString per beam intersected with the obstacles' boundaries, shapely 2 vectorised over
the beams, the nearest intersection kept; its ranges checked against ours). Then all 1485
frames in one ``scan_batch`` call, and the whole paper simulation.
"""

from __future__ import annotations

import numpy as np
import pytest
from _common import peer

from lidar2d import Scenario, Simulation
from lidar2d.sim.lidar import Lidar


def _shapely():
    peer("shapely")
    import shapely.affinity

    return shapely


def _shapely_boundaries(world):  # type: ignore[no-untyped-def]
    shapely = _shapely()
    from shapely.geometry import LineString, Point, Polygon

    lines = [LineString(w) for w in world.walls]
    for cx, cy, w, h, a in world.boxes:
        box = Polygon([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
        box = shapely.affinity.rotate(box, a, origin=(0, 0), use_radians=True)
        lines.append(shapely.affinity.translate(box, cx, cy).exterior)
    for cx, cy, r in world.circles:
        lines.append(Point(cx, cy).buffer(r, quad_segs=64).exterior)
    return lines


def shapely_scan(boundaries: list, dyn: np.ndarray, origin: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
    """Ranges of one scan, IR-SIM style: beam LineStrings intersected with every obstacle."""
    shapely = _shapely()
    from shapely.geometry import Point

    geoms = list(boundaries) + [Point(x, y).buffer(r, quad_segs=64).exterior for x, y, r in dyn]
    obstacles = shapely.unary_union(geoms)
    ends = origin + max_range * np.column_stack([np.cos(angles), np.sin(angles)])
    beams = shapely.linestrings(np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1))
    hits = shapely.intersection(beams, obstacles)
    out = np.full(len(angles), np.inf)
    for i, h in enumerate(hits):
        if not h.is_empty:
            out[i] = shapely.distance(Point(origin), h)
    return out


@pytest.fixture(scope="module")
def scene(paper_log):
    sc = Scenario.paper()
    lidar = Lidar(sc.lidar.beams, sc.lidar.fov, sc.lidar.max_range)
    poses = paper_log.true_poses
    ped = [j for j, k in enumerate(paper_log.object_kinds) if k == "pedestrian"]
    sizes = paper_log.object_sizes[ped, 0][None, :, None].repeat(len(poses), 0)
    dyn = np.concatenate([paper_log.object_poses[:, ped, :2], sizes], axis=2)
    return paper_log.world, lidar.angles, poses, paper_log.object_ids[ped], dyn


GROUP = "raycast: one frame of the paper scene, 720 beams"
FRAME = 450


@pytest.mark.benchmark(group=GROUP)
def test_scan_one_frame(benchmark, scene) -> None:
    world, angles, poses, dyn_ids, dyn = scene
    k = FRAME
    benchmark(world.scan_batch, poses[k : k + 1], angles, 18.0, dyn_ids, dyn[k : k + 1])


@pytest.mark.benchmark(group=GROUP)
def test_raycast_one_frame(benchmark, scene) -> None:
    world, angles, poses, dyn_ids, dyn = scene
    k = FRAME
    world.set_dynamic(dyn_ids, dyn[k, :, :2], dyn[k, :, 2])
    benchmark(world.raycast, np.repeat(poses[k : k + 1, :2], angles.shape[0], axis=0), poses[k, 2] + angles, 18.0)


@pytest.mark.benchmark(group=GROUP)
def test_shapely_one_frame(benchmark, scene) -> None:
    world, angles, poses, dyn_ids, dyn = scene
    bounds = _shapely_boundaries(world)
    k = FRAME
    ranges = benchmark(shapely_scan, bounds, dyn[k], poses[k, :2], poses[k, 2] + angles, 18.0)
    # The same answer (circles are 256-gons in shapely: 2 mm).
    ours, _ = world.scan_batch(poses[k : k + 1], angles, 18.0, dyn_ids, dyn[k : k + 1])
    assert np.nanmax(np.abs(np.where(np.isfinite(ranges), ranges - ours[0], 0.0))) < 2e-3


@pytest.mark.benchmark(group="raycast: all 1485 frames of the paper mission")
def test_scan_batch_mission(benchmark, scene) -> None:
    world, angles, poses, dyn_ids, dyn = scene
    benchmark(world.scan_batch, poses, angles, 18.0, dyn_ids, dyn)
    benchmark.extra_info["rays"] = poses.shape[0] * angles.shape[0]


@pytest.mark.benchmark(group="simulation: the paper mission, 1485 frames")
def test_simulation(benchmark) -> None:
    sc = Scenario.paper()
    benchmark.pedantic(lambda: Simulation(sc, seed=0).run(progress=False), rounds=5)
