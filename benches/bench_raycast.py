"""Ray casting and simulation speed on the paper scene, side by side with a shapely peer.

Run: python benches/bench_raycast.py  (after `maturin develop --release` or `pip install .`)

Prints medians over repeats and ratios measured in the same run:
* lidar2d scan path (`World.scan_batch`: one Rust call for all frames, shared origin per scan),
* lidar2d per-ray path (`World.raycast`: an origin per ray, BVH),
* the shapely raycaster of IR-SIM's kind: a LineString per beam intersected with the
  obstacles' boundaries (shapely 2, vectorised over the beams), nearest intersection kept,
* the whole paper simulation (1485 frames x 720 beams).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import shapely
from shapely.geometry import LineString, MultiLineString, Point, Polygon

from lidar2d import Scenario, Simulation
from lidar2d.sim.lidar import Lidar

_BEST: dict[int, float] = {}


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time (s); the best time is kept in ``_BEST`` (a loaded machine inflates
    medians, the minimum is the least disturbed run)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    _BEST[id(fn)] = min(times)
    return statistics.median(times)


def _shapely_boundaries(world) -> MultiLineString:  # type: ignore[no-untyped-def]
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


def main() -> None:
    sc = Scenario.paper()
    log = Simulation(sc, seed=0).run(progress=False)
    world = log.world
    lidar = Lidar(sc.lidar.beams, sc.lidar.fov, sc.lidar.max_range)
    poses = log.true_poses
    ped = [j for j, k in enumerate(log.object_kinds) if k == "pedestrian"]
    dyn = np.concatenate([log.object_poses[:, ped, :2], log.object_sizes[ped, 0][None, :, None].repeat(len(poses), 0)], axis=2)
    dyn_ids = log.object_ids[ped]
    f, b = poses.shape[0], lidar.angles.shape[0]
    rays = f * b

    scan_fn = lambda: world.scan_batch(poses, lidar.angles, 18.0, dyn_ids, dyn)  # noqa: E731
    t_scan = _median_time(scan_fn, 9)
    best_scan = _BEST[id(scan_fn)]
    origins = np.repeat(poses[:, :2], b, axis=0)
    angles = (poses[:, 2:3] + lidar.angles[None, :]).reshape(-1)
    world.set_dynamic(dyn_ids, dyn[0, :, :2], dyn[0, :, 2])
    t_ray = _median_time(lambda: world.raycast(origins, angles, 18.0), 5)

    bounds = _shapely_boundaries(world)
    sample = range(0, f, f // 10)
    shp_frames = list(sample)
    t_shp = _median_time(
        lambda: [shapely_scan(bounds, dyn[k], poses[k, :2], poses[k, 2] + lidar.angles, 18.0) for k in shp_frames], 3
    )
    shp_rays = len(shp_frames) * b
    # Same answer: compare one frame (circles are 256-gons in shapely, so allow 2 mm).
    k = shp_frames[3]
    r_ref = shapely_scan(bounds, dyn[k], poses[k, :2], poses[k, 2] + lidar.angles, 18.0)
    r_ours, _ = world.scan_batch(poses[k : k + 1], lidar.angles, 18.0, dyn_ids, dyn[k : k + 1])
    agree = np.nanmax(np.abs(np.where(np.isfinite(r_ref), r_ref - r_ours[0], 0.0)))

    sim_fn = lambda: Simulation(sc, seed=0).run(progress=False)  # noqa: E731
    t_sim = _median_time(sim_fn, 7)
    best_sim = _BEST[id(sim_fn)]

    scan_rate, ray_rate, shp_rate = rays / t_scan, rays / t_ray, shp_rays / t_shp
    print(f"paper scene: {len(world)} static shapes + {len(ped)} pedestrians, {f} frames x {b} beams")
    print(f"lidar2d scan_batch   {t_scan * 1e3:8.2f} ms  {scan_rate / 1e6:7.2f} M rays/s  {1e9 / scan_rate:7.1f} ns/ray"
          f"  (best {rays / best_scan / 1e6:.2f} M rays/s)")
    print(f"lidar2d raycast      {t_ray * 1e3:8.2f} ms  {ray_rate / 1e6:7.2f} M rays/s  {1e9 / ray_rate:7.1f} ns/ray")
    print(f"shapely (IR-SIM way) {t_shp * 1e3:8.2f} ms  {shp_rate / 1e6:7.3f} M rays/s  {1e9 / shp_rate:7.0f} ns/ray"
          f"  ({len(shp_frames)} frames)")
    print(f"ratio scan_batch / shapely: {scan_rate / shp_rate:8.0f}x   raycast / shapely: {ray_rate / shp_rate:6.0f}x")
    print(f"max |range difference| vs shapely on one frame: {agree * 1e3:.3f} mm")
    print(f"Simulation(paper).run(): {t_sim * 1e3:.1f} ms for {f} frames ({t_sim / f * 1e6:.1f} us/frame),"
          f" best {best_sim * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
