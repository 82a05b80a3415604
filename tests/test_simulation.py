from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import lidar2d
from lidar2d import Scenario, Simulation, SimulationLog
from lidar2d.cli import main


@pytest.fixture(scope="module")
def paper_log() -> SimulationLog:
    return Simulation(Scenario.paper(), seed=0).run(progress=False)


def test_log_follows_the_contract(paper_log: SimulationLog) -> None:
    log = paper_log
    f = len(log)
    k = len(log.object_ids)
    assert f == 1485 and log.dt == 0.1
    np.testing.assert_allclose(log.times, 0.1 * np.arange(f))
    assert log.true_poses.shape == log.odometry_poses.shape == (f, 3)
    assert len(log.scans) == f and all(s.hit_ids is not None for s in log.scans[:5])
    assert log.object_ids.dtype == np.int64
    assert log.object_kinds == ["wall"] * 4 + ["box"] * 2 + ["circle"] + ["pedestrian"] * 2
    assert log.object_roles[6] == "target" and log.object_roles[7] == "pursuer"
    assert log.object_sizes.shape == (k, 2) and log.object_poses.shape == (f, k, 3)
    assert log.object_velocities.shape == (f, k, 2)
    np.testing.assert_array_equal(log.object_velocities[:, :7], 0.0)
    np.testing.assert_array_equal(log.odometry_poses[0], log.true_poses[0])
    scan = log.scans[10]
    np.testing.assert_array_equal(scan.pose, log.true_poses[10])
    np.testing.assert_array_equal(scan.mount, [0.0, 0.0, 0.0])
    frame = log[10]
    assert frame.index == 10 and frame.time == pytest.approx(1.0) and frame.scan is scan
    assert [o.kind for o in frame.objects] == log.object_kinds
    assert log[-1].index == f - 1
    assert sum(1 for _ in log) == f


def test_hit_ids_are_object_ids_and_points_lie_on_the_objects(paper_log: SimulationLog) -> None:
    log = paper_log
    valid_ids = set(log.object_ids.tolist()) | {-1}
    for k in (0, 230, 700, 1484):
        scan = log.scans[k]
        assert set(np.unique(scan.hit_ids).tolist()) <= valid_ids
        hit = scan.valid
        pts = scan.points("world")
        ids = scan.hit_ids[hit]
        static = ids < len(log.world)
        d, _ = log.world.surface_distances(pts[static])
        on = np.abs(d[np.arange(static.sum()), ids[static]])
        assert on.max() < 6 * 0.01  # the 0.01 m range noise
        for j in np.flatnonzero(np.array(log.object_kinds) == "pedestrian"):
            mine = pts[ids == log.object_ids[j]]
            r = np.hypot(*(mine - log.object_poses[k, j, :2]).T)
            assert np.all(np.abs(r - log.object_sizes[j, 0]) < 6 * 0.01)


def test_every_object_is_seen_at_the_papers_frames(paper_log: SimulationLog) -> None:
    for k in (230, 700):
        seen = set(np.unique(paper_log.hit_ids[k]).tolist())
        assert set(paper_log.object_ids.tolist()) <= seen, k


def test_robot_loops_back_and_odometry_drifts(paper_log: SimulationLog) -> None:
    log = paper_log
    assert np.hypot(*(log.true_poses[-1, :2] - log.true_poses[0, :2])) < 0.1
    drift = np.hypot(*(log.odometry_poses[:, :2] - log.true_poses[:, :2]).T)
    assert drift.max() > 0.3
    speed = np.hypot(*np.diff(log.true_poses[:, :2], axis=0).T) / log.dt
    assert np.median(speed) == pytest.approx(0.10, rel=0.02)
    ped = np.hypot(*log.object_velocities[:, 7:].transpose(2, 0, 1))
    assert 0.2 < ped.mean() < 0.35 and ped.std() > 0.03


def test_same_seed_same_log_other_seed_other_log() -> None:
    sc = Scenario.paper()
    a = Simulation(sc, seed=5).run(frames=40, progress=False)
    b = Simulation(sc, seed=5).run(frames=40, progress=False)
    c = Simulation(sc, seed=6).run(frames=40, progress=False)
    np.testing.assert_array_equal(a.ranges, b.ranges)
    np.testing.assert_array_equal(a.object_poses, b.object_poses)
    assert not np.array_equal(a.ranges, c.ranges)


def test_save_load_round_trip_without_pickle(tmp_path: Path) -> None:
    log = Simulation(Scenario.paper()).run(frames=30, progress=False)
    path = tmp_path / "log.npz"
    log.save(path)
    with np.load(path, allow_pickle=False) as z:
        assert "ranges" in z.files and z["ranges"].dtype == np.float64
    back = SimulationLog.load(path)
    assert len(back) == 30 and back.name == log.name and back.dt == log.dt
    for key in ("times", "true_poses", "odometry_poses", "ranges", "hit_ids", "angles", "object_ids",
                "object_sizes", "object_poses", "object_velocities"):
        np.testing.assert_array_equal(getattr(back, key), getattr(log, key))
    assert back.object_kinds == log.object_kinds and back.object_roles == log.object_roles
    assert back.world.roles == log.world.roles
    np.testing.assert_array_equal(back.scans[7].ranges, log.scans[7].ranges)
    assert list(tmp_path.iterdir()) == [path]


def test_load_rejects_other_files(tmp_path: Path) -> None:
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(lidar2d.InvalidInputError, match="format version"):
        SimulationLog.load(p)
    np.savez(p, format_version=np.array(1), times=np.zeros(3))
    with pytest.raises(lidar2d.InvalidInputError, match="missing arrays angles, dt"):
        SimulationLog.load(p)


def test_progress_bar_and_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    sim = Simulation(Scenario.paper())
    assert len(sim.run(frames=3, progress=True)) == 3
    assert "simulate paper" in capsys.readouterr().err
    with pytest.raises(lidar2d.InvalidInputError, match="frames must be >= 1"):
        sim.run(frames=0)
    with pytest.raises(lidar2d.InvalidInputError, match="scenario must be a Scenario"):
        Simulation({"dt": 0.1})  # type: ignore[arg-type]


def test_cli_simulate_writes_log_and_png_and_refuses_to_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "paper", "--out", str(out), "--frames", "20", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "simulation.png"]
    assert len(SimulationLog.load(out / "log.npz")) == 20
    assert (out / "simulation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["simulate", "--out", str(out), "--frames", "5", "--quiet"]) == 1
    assert len(SimulationLog.load(out / "log.npz")) == 20
    assert main(["simulate", "--out", str(out), "--frames", "5", "--quiet", "--force"]) == 0
    assert len(SimulationLog.load(out / "log.npz")) == 5
    assert main(["simulate", "--scenario", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 1


def _square_room(**robot: object) -> dict:
    walls = [[[-6, -6], [6, -6]], [[6, -6], [6, 6]], [[6, 6], [-6, 6]], [[-6, 6], [-6, -6]]]
    return {"dt": 0.1, "frames": 500, "world": {"walls": walls}, "lidar": {"beams": 90},
            "robot": {"speed": 0.3, "model": "kinematic", **robot}}


def test_route_starts_at_the_pose_and_visits_every_waypoint_in_order() -> None:
    # Regression: the follower projected the start onto the first two segments and, the
    # second being nearer, jumped to the end of the route and never moved.
    waypoints = [(4.0, 0.0), (4.0, 1.0), (0.0, 1.0)]
    sc = Scenario.from_dict(_square_room(pose=[0, 0, 0], waypoints=[list(w) for w in waypoints]))
    p = Simulation(sc).run(progress=False).true_poses
    visits = [int(np.hypot(*(p[:, :2] - w).T).argmin()) for w in waypoints]
    gaps = [float(np.hypot(*(p[k, :2] - w))) for k, w in zip(visits, waypoints)]
    assert visits == sorted(visits) and visits[0] > 100, visits  # in order, after driving there
    assert max(gaps[:2]) < 0.2 and gaps[2] < 0.02, gaps  # corners rounded by the lookahead
    first_leg = p[: visits[0]]
    assert np.abs(first_leg[first_leg[:, 0] < 3.5, 1]).max() < 1e-6  # straight from the pose


def test_route_that_comes_back_along_itself_is_not_skipped() -> None:
    # Out 4 m and back 0.3 m beside: the way back passes within the lookahead of the way out.
    waypoints = [(0.0, 0.0), (4.0, 0.0), (4.0, 0.3), (0.0, 0.3)]
    sc = Scenario.from_dict(_square_room(pose=[0, 0, 0], waypoints=[list(w) for w in waypoints]))
    p = Simulation(sc).run(progress=False).true_poses
    assert p[:, 0].max() > 3.8  # reached the far end before coming back
    assert np.hypot(*(p[-1, :2] - waypoints[-1])) < 0.02


@pytest.mark.parametrize(
    ("world", "where"),
    [
        ({"boxes": [{"center": [1.5, 0.0], "size": [0.5, 0.5]}]}, "world.boxes[0]"),
        ({"circles": [{"center": [2.0, 0.2], "radius": 0.2}]}, "world.circles[0]"),
        ({"walls": [[[1.0, -1.0], [1.0, 1.0]]]}, "world.walls[4]"),
        ({"polylines": [[[2.0, -2.0], [2.0, 2.0], [3.0, 2.0]]]}, "world.polylines[0] (segment 0)"),
    ],
)
def test_a_robot_driving_into_a_shape_raises_naming_the_frame_and_the_shape(world: dict, where: str) -> None:
    d = _square_room(pose=[0, 0, 0], waypoints=[[4, 0]])
    d["world"] = {**d["world"], **world, "walls": d["world"]["walls"] + world.get("walls", [])}
    with pytest.raises(lidar2d.CollisionError, match=r"collides at frame \d+ \(t = .*" + re.escape(where)):
        Simulation(Scenario.from_dict(d)).run(progress=False)


def test_a_point_robot_that_jumps_through_a_wall_between_frames_is_caught() -> None:
    d = _square_room(pose=[0, 0, 0], waypoints=[[4, 0]], radius=0.0, speed=5.0)
    d["world"]["walls"].append([[1.02, -1.0], [1.02, 1.0]])
    d["dt"] = 0.5
    with pytest.raises(lidar2d.CollisionError, match=r"drives through world\.walls"):
        Simulation(Scenario.from_dict(d)).run(progress=False)


def test_sweeping_scans_carry_beam_times_and_see_from_the_moving_sensor() -> None:
    # A 36-beam sensor sweeping a full turn in one 0.1 s frame while the robot drives at
    # 2 m/s: beam j sees the walls from where the robot is at j * 2.5 ms.
    d = _square_room(pose=[-3, 0, 0], waypoints=[[5, 0]], speed=2.0)
    d["lidar"] = {"beams": 40, "time_increment": 0.0025}
    d["frames"] = 30
    log = Simulation(Scenario.from_dict(d)).run(progress=False)
    assert log.beam_times is not None and log.scans[5].beam_times is not None
    np.testing.assert_allclose(log.scans[5].beam_times, 0.0025 * np.arange(40))
    k = 20  # cruising at 2 m/s along y = 0
    x0, x1 = log.true_poses[k, 0], log.true_poses[k + 1, 0]
    t = log.scans[k].beam_times / log.dt
    x = x0 + t * (x1 - x0)
    a = log.angles
    # Analytic ranges to the walls x = +-6, y = +-6 from (x_j, 0) along angle a_j.
    with np.errstate(divide="ignore"):
        tx = np.where(np.cos(a) > 0, (6 - x) / np.cos(a), (-6 - x) / np.cos(a))
        ty = 6 / np.abs(np.sin(a))
    np.testing.assert_allclose(log.ranges[k], np.minimum(tx, ty), atol=1e-9)
    still = _square_room(pose=[-3, 0, 0], waypoints=[[5, 0]], speed=2.0)
    still["lidar"] = {"beams": 40}
    still["frames"] = 30
    plain = Simulation(Scenario.from_dict(still)).run(progress=False)
    assert plain.beam_times is None
    assert np.abs(plain.ranges[k] - log.ranges[k]).max() > 0.1  # the sweep is visible


def test_sweep_longer_than_a_frame_is_refused() -> None:
    d = _square_room(pose=[0, 0, 0], waypoints=[[4, 0]])
    d["lidar"] = {"beams": 100, "time_increment": 0.002}
    with pytest.raises(lidar2d.InvalidInputError, match=r"lidar.time_increment \* \(lidar.beams - 1\)"):
        Scenario.from_dict(d)


def test_sweeping_log_round_trips_its_beam_times(tmp_path: Path) -> None:
    d = _square_room(pose=[0, 0, 0], waypoints=[[4, 0]])
    d["lidar"] = {"beams": 40, "time_increment": 0.001}
    d["frames"] = 5
    log = Simulation(Scenario.from_dict(d)).run(progress=False)
    log.save(tmp_path / "log.npz")
    back = SimulationLog.load(tmp_path / "log.npz")
    np.testing.assert_array_equal(back.beam_times, log.beam_times)
    assert back.scans[2].beam_times is not None
