from __future__ import annotations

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
