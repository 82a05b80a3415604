"""SLAM on the real logs (skipped without them): MIT CSAIL scored with the benchmark relations,
and the BreezySLAM / DP-SLAM loops mapped."""

from __future__ import annotations

import numpy as np

from lidar2d import Slam
from lidar2d.eval import relations_error
from lidar2d.eval.relations import read_relations
from lidar2d.io import read_breezyslam, read_carmen, read_dpslam
from lidar2d.slam.commands import run_log


def test_csail_local_accuracy_beats_odometry(data_root) -> None:
    d = data_root / "mit-csail"
    log = read_carmen(d / "mit-csail.clf")
    slam = Slam(loop_closure_max_attempts=0)
    run_log(log, slam, progress=False)
    traj = slam.trajectory()
    assert traj.shape == (len(log), 3) and np.all(np.isfinite(traj))
    rel = read_relations(d / "mit-csail.relations")
    short = rel[np.abs(rel[:, 1] - rel[:, 0]) < 1.0]
    ours = relations_error(log.times, traj, short)
    odo = relations_error(log.times, log.odometry, short)
    # Scan matching must beat the wheels, most of all in rotation.
    assert ours.translation.mean < odo.translation.mean
    assert ours.rotation.mean < 0.5 * odo.rotation.mean


def test_loop5_maps_the_loop(data_root, tmp_path) -> None:
    log = read_dpslam(data_root / "dpslam-loop5" / "loop5.log")
    slam = Slam(max_lidar_range=min(18.0, log.max_range))
    run_log(log, slam, progress=False)
    grid = slam.occupancy_grid()
    assert np.all(np.isfinite(slam.trajectory()))
    # The loop closes: the last keyframes are tied to the first ones by accepted closures.
    n = len(slam.poses())
    assert any(c.reference < 10 and c.current > n - 30 for c in slam.loop_closures())
    assert (grid.probabilities > 0.65).sum() > 1000
    grid.save_map_server(tmp_path / "loop5")
    assert (tmp_path / "loop5.pgm").stat().st_size > 0


def test_exp1_closes_its_loop(data_root) -> None:
    log = read_breezyslam(data_root / "breezyslam-mines" / "exp1.dat")
    slam = Slam(max_lidar_range=min(18.0, log.max_range))
    run_log(log, slam, progress=False)
    assert np.all(np.isfinite(slam.trajectory()))
    # The rover comes back past its start (keyframe 0) about 100 keyframes later.
    assert any(c.reference < 10 and c.current > 80 for c in slam.loop_closures())


def test_cli_writes_every_output(data_root, tmp_path, capsys) -> None:
    from lidar2d.cli import main
    from lidar2d.io import read_tum

    out = tmp_path / "out"
    log = data_root / "dpslam-loop5" / "loop5.log"
    assert main(["slam", str(log), "--out", str(out), "--quiet"]) == 0
    for name in ["map.png", "map.pgm", "map.yaml", "trajectory.tum", "graph.g2o", "slam.png"]:
        assert (out / name).stat().st_size > 0, name
    _times, poses = read_tum(out / "trajectory.tum")
    assert poses.shape == (551, 3) and np.all(np.isfinite(poses))
    printed = capsys.readouterr().out
    assert "loop5: 551 scans" in printed and "no clock in the log" in printed  # DP-SLAM has no times
    # A second run refuses to overwrite without --force.
    assert main(["slam", str(log), "--out", str(out), "--quiet"]) == 1
    assert main(["slam", str(log), "--out", str(out), "--quiet", "--force"]) == 0


def test_cli_slam_options(data_root, tmp_path, capsys) -> None:
    from lidar2d.cli import main
    from lidar2d.io import read_tum

    log = data_root / "dpslam-loop5" / "loop5.log"
    out = tmp_path / "out"
    args = ["slam", str(log), "--out", str(out), "--quiet", "--no-loop-closure", "--map-resolution", "10"]
    assert main(args) == 0
    assert "0 loop closures" in capsys.readouterr().out
    pgm = (out / "map.yaml").read_text()
    assert "resolution: 0.1" in pgm  # 10 cells per m
    assert read_tum(out / "trajectory.tum")[1].shape == (551, 3)
    # A bad value is an error naming the option, before anything is written.
    bad = tmp_path / "bad"
    assert main(["slam", str(log), "--out", str(bad), "--quiet", "--map-resolution", "0"]) == 1
    assert "map_resolution" in capsys.readouterr().err and not bad.exists()
