"""Generated scenarios: validity, TOML round trip, determinism, collision-free routes
(checked with shapely, independently of the planner), walkers and loop closures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lidar2d import InvalidInputError, Scenario, Simulation, Slam
from lidar2d.mission.result import MISSION_SLAM
from lidar2d.sim import KINDS, ODOMETRY, SENSORS, generate_scenario

shapely = pytest.importorskip("shapely")
from shapely.affinity import rotate, translate  # noqa: E402
from shapely.geometry import LineString, Point, box  # noqa: E402
from shapely.ops import unary_union  # noqa: E402


def obstacles(sc: Scenario):  # type: ignore[no-untyped-def]
    """The scene's static shapes as one shapely geometry."""
    parts = [LineString(w) for w in sc.world.walls]
    for b in sc.world.boxes:
        w, h = b.size
        parts.append(translate(rotate(box(-w / 2, -h / 2, w / 2, h / 2), b.angle, use_radians=True), *b.center))
    parts += [Point(c.center).buffer(c.radius, 64) for c in sc.world.circles]
    return unary_union(parts)


@pytest.mark.parametrize("kind", list(KINDS))
def test_generated_scenarios_validate_round_trip_and_are_deterministic(kind: str, tmp_path: Path) -> None:
    sc = generate_scenario(kind, 3, sensor="hokuyo-urg04lx", odometry="poor")
    assert sc.name == f"{kind}-3" and sc.frames == 1500 and sc.lidar == SENSORS["hokuyo-urg04lx"]
    assert sc.robot.odometry_noise == ODOMETRY["poor"]
    assert Scenario.from_dict(sc.to_dict()) == sc  # validates as any hand-written scenario
    assert Scenario.from_toml(sc.to_toml(tmp_path / "s.toml")) == sc
    assert generate_scenario(kind, 3, sensor="hokuyo-urg04lx", odometry="poor") == sc
    other = generate_scenario(kind, 4)
    assert other.world != sc.world
    # The scene and route do not depend on the sensor or the walkers.
    alone = generate_scenario(kind, 3, pedestrians=0)
    assert alone.world == sc.world and alone.robot.waypoints == sc.robot.waypoints and not alone.pedestrians


@pytest.mark.parametrize("kind", list(KINDS))
def test_routes_keep_the_robot_body_clear_of_every_obstacle(kind: str) -> None:
    for seed in range(3):
        sc = generate_scenario(kind, seed, pedestrians=0)
        geometry = obstacles(sc)
        route = LineString([sc.robot.pose[:2], *sc.robot.waypoints])
        assert route.distance(geometry) >= sc.robot.radius + 0.2, sc.name  # the planned polyline
        log = Simulation(sc).run(frames=sc.frames, progress=False)  # the driven path
        driven = LineString(log.true_poses[:, :2])
        assert driven.distance(geometry) >= sc.robot.radius, sc.name
        # It covers the scene: the robot sees most of the floor within 3 m of its path.
        floor = unary_union([LineString(w) for w in sc.world.walls]).convex_hull
        assert driven.buffer(3.0).intersection(floor).area > 0.6 * floor.area, sc.name


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_closes_a_loop_in_its_default_length(kind: str) -> None:
    sc = generate_scenario(kind, 0, pedestrians=0)
    log = Simulation(sc).run(progress=False)
    p = log.true_poses[:, :2]
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    back = np.hypot(*(p - p[0]).T) < 0.3
    assert (back & (travelled > 10.0)).any()  # returns to its start after a lap
    slam = Slam(MISSION_SLAM, initial_pose=log.odometry_poses[0])
    for scan, odom in zip(log.scans, log.odometry_poses):
        slam.add_scan(scan, odometry=odom)
    assert len(slam.loop_closures()) >= 1


def test_walkers_are_in_range_clear_and_cross_the_robots_path() -> None:
    counts, speeds, behaviors, crossings = [], [], set(), 0
    for kind in KINDS:
        for seed in range(3):
            sc = generate_scenario(kind, seed)
            geometry = obstacles(sc)
            route = LineString([sc.robot.pose[:2], *sc.robot.waypoints])
            counts.append(len(sc.pedestrians))
            for p in sc.pedestrians:
                speeds.append(p.speed)
                behaviors.add(p.behavior)
                assert Point(p.pose[:2]).distance(geometry) >= p.radius + 0.2
                assert math.dist(p.pose[:2], sc.robot.pose[:2]) >= 1.5
                if p.behavior == "waypoints":
                    walk = LineString(p.waypoints)
                    assert walk.distance(geometry) >= p.radius + 0.2
                    crossings += walk.intersects(route)
    assert min(counts) > 0 and max(counts) <= 12 and len(set(counts)) > 3
    assert min(speeds) >= 0.3 and max(speeds) <= 1.5 and max(speeds) - min(speeds) > 0.8
    assert behaviors == {"pursuer", "waypoints", "wander"} and crossings > 5
    assert len(generate_scenario("office", 1, pedestrians=12).pedestrians) == 12


def test_walkers_walk_without_entering_obstacles() -> None:
    sc = generate_scenario("clutter", 1, pedestrians=8)
    log = Simulation(sc).run(frames=400, progress=False)
    geometry = obstacles(sc)
    ped = [j for j, k in enumerate(log.object_kinds) if k == "pedestrian"]
    for j in ped:
        r = log.object_sizes[j, 0]
        track = log.object_poses[:, j, :2]
        assert min(Point(q).distance(geometry) for q in track[::5]) >= r - 0.03


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "castle"}, "kind must be one of"),
        ({"seed": -1}, "seed must be >= 0"),
        ({"sensor": "kinect"}, "sensor must be one of"),
        ({"odometry": "awful"}, "odometry must be one of"),
        ({"pedestrians": 13}, r"pedestrians must be in 0\.\.12"),
        ({"pedestrians": -1}, "pedestrians must be >= 0"),
        ({"frames": 0}, "frames must be >= 1"),
    ],
)
def test_bad_arguments_name_the_value(kwargs: dict, match: str) -> None:
    args = {"kind": "room", "seed": 0, **kwargs}
    kind, seed = args.pop("kind"), args.pop("seed")
    with pytest.raises(InvalidInputError, match=match):
        generate_scenario(kind, seed, **args)


def test_sensor_presets_are_the_devices() -> None:
    assert set(SENSORS) == {"paper", "sick-lms1xx", "hokuyo-utm30lx", "hokuyo-urg04lx", "rplidar-a2"}
    beams = {k: (v.beams, round(math.degrees(v.fov)), v.max_range) for k, v in SENSORS.items()}
    assert beams == {"paper": (720, 360, 18.0), "sick-lms1xx": (541, 270, 20.0), "hokuyo-utm30lx": (1081, 270, 30.0),
                     "hokuyo-urg04lx": (682, 240, 5.6), "rplidar-a2": (800, 360, 12.0)}
    assert SENSORS["paper"].time_increment == 0  # the paper's sensor is instantaneous
    for name in ("sick-lms1xx", "hokuyo-utm30lx", "hokuyo-urg04lx", "rplidar-a2"):
        s = SENSORS[name]
        assert s.time_increment > 0 and s.time_increment * (s.beams - 1) <= 0.1 and s.dropout > 0
