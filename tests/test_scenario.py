from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import lidar2d
from lidar2d import Scenario

_DOC = Path(__file__).resolve().parents[1] / "docs" / "scenario.md"


def _minimal() -> dict:
    return {
        "name": "t",
        "dt": 0.1,
        "frames": 10,
        "seed": 1,
        "world": {"walls": [[[0, 0], [4, 0]]], "boxes": [{"center": [1, 1], "size": 0.5}],
                  "circles": [{"center": [2, 2], "radius": 0.2, "role": "target"}]},
        "robot": {"pose": [0.5, 0.5, 0.0], "waypoints": [[3, 0.5]], "speed": 0.2},
        "lidar": {"beams": 90},
        "pedestrians": [{"pose": [3, 3, 0], "behavior": "pursuer"}],
    }


def test_paper_scenario_has_the_papers_numbers() -> None:
    s = Scenario.paper()
    assert (s.name, s.frames, s.dt) == ("paper", 1485, 0.1)
    assert s.robot.speed == 0.10
    r = s.robot
    assert (r.mass, r.offset, r.inertia, r.wheel_radius, r.half_width) == (4.0, 0.25, 2.0, 0.15, 2.0)
    assert [p.speed for p in s.pedestrians] == [0.30, 0.30]
    assert all(0.15 <= p.radius <= 0.20 for p in s.pedestrians)
    assert sorted(b.size[0] for b in s.world.boxes) == [0.8, 1.1]
    assert [c.role for c in s.world.circles] == ["target"]
    assert (s.lidar.beams, s.lidar.fov, s.lidar.max_range) == (720, 2 * math.pi, 18.0)
    # The route is a loop: it ends where it starts.
    assert r.waypoints[0] == r.waypoints[-1] == tuple(r.pose[:2])


def test_from_dict_defaults_and_square_size() -> None:
    s = Scenario.from_dict(_minimal())
    assert s.world.boxes[0].size == (0.5, 0.5)
    assert s.robot.model == "dynamic" and s.lidar.max_range == 18.0
    assert s.pedestrians[0].speed == 0.3


def test_toml_file_round_trip(tmp_path: Path) -> None:
    text = """
name = "file"
dt = 0.05
frames = 3
[robot]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
[lidar]
beams = 10
range_noise = 0.02
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    s = Scenario.from_toml(path)
    assert (s.name, s.dt, s.frames, s.lidar.beams, s.lidar.range_noise) == ("file", 0.05, 3, 10, 0.02)
    assert Scenario.load(path) == s and Scenario.load("paper") == Scenario.paper()


def test_documented_example_is_the_built_in_scenario() -> None:
    blocks = re.findall(r"```toml\n(.*?)```", _DOC.read_text(), flags=re.S)
    assert blocks, "docs/scenario.md has no toml example"
    assert Scenario.from_dict(tomllib.loads(blocks[-1])) == Scenario.paper()


def _set(d: dict, path: str, value: object) -> dict:
    d = copy.deepcopy(d)
    keys = re.findall(r"[^.\[\]]+", path)
    node = d
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    node[int(last) if last.isdigit() else last] = value
    return d


@pytest.mark.parametrize(
    "path,value,match",
    [
        ("robot.speed", 0.0, "robot.speed must be > 0"),
        ("robot.speed", -1.0, "robot.speed must be > 0"),
        ("world.wals", [], "unknown key world.wals"),
        ("robot.colour", "red", "unknown key robot.colour"),
        ("dt", 0.0, "dt must be > 0"),
        ("dt", math.nan, "dt must be finite"),
        ("frames", 0, "frames must be >= 1"),
        ("frames", 2.5, "frames must be an integer"),
        ("lidar.beams", 0, "lidar.beams must be >= 1"),
        ("lidar.max_range", 0.0, "lidar.max_range must be > 0"),
        ("lidar.max_range", math.inf, "lidar.max_range must be finite"),
        ("lidar.dropout", 1.5, "lidar.dropout must be < 1"),
        ("robot.pose", [0.0, math.nan, 0.0], r"robot.pose\[1\] must be finite"),
        ("robot.pose", [0.0, 0.0], "robot.pose must be a list of 3 numbers"),
        ("robot.model", "holonomic", "robot.model must be one of"),
        ("world.boxes[0].size", [-1.0, 1.0], r"world.boxes\[0\].size must be > 0"),
        ("world.circles[0].radius", -0.1, r"world.circles\[0\].radius must be > 0"),
        ("world.walls[0]", [[0, 0], [0, 0]], r"world.walls\[0\] has zero length"),
        ("pedestrians[0].behavior", "dance", r"pedestrians\[0\].behavior must be one of"),
        ("pedestrians[0].radius", 0.0, r"pedestrians\[0\].radius must be > 0"),
        ("pedestrians[0].speed", "fast", r"pedestrians\[0\].speed must be a number"),
        ("robot.odometry_noise", {"translation": -0.1}, "robot.odometry_noise.translation must be >= 0"),
        ("robot.odometry_noise", {"drift": 0.1}, "unknown key robot.odometry_noise.drift"),
        ("seed", True, "seed must be an integer"),
    ],
)
def test_bad_scenarios_name_the_key(path: str, value: object, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        Scenario.from_dict(_set(_minimal(), path, value))


def test_waypoint_walker_needs_waypoints_and_robot_is_required() -> None:
    d = _set(_minimal(), "pedestrians[0].behavior", "waypoints")
    with pytest.raises(lidar2d.InvalidInputError, match=r"pedestrians\[0\].waypoints is required"):
        Scenario.from_dict(d)
    d = _minimal()
    del d["robot"]
    with pytest.raises(lidar2d.InvalidInputError, match="robot is required"):
        Scenario.from_dict(d)


def test_invalid_toml_names_the_file(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("dt = = 1")
    with pytest.raises(lidar2d.InvalidInputError, match=r"bad\.toml: invalid TOML"):
        Scenario.from_toml(p)
