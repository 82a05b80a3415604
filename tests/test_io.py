"""Readers of real logs: synthetic files with known content, then the real logs."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

import lidar2d
from lidar2d.io import (
    LaserLog,
    carmen_flaser_angles,
    read_breezyslam,
    read_carmen,
    read_dpslam,
    read_tum,
    write_tum,
)


def _flaser(ranges, pose, odom, ipc, logger):
    r = " ".join(f"{v:g}" for v in ranges)
    p = " ".join(f"{v:g}" for v in (*pose, *odom))
    return f"FLASER {len(ranges)} {r} {p} {ipc:.6f} host {logger:.6f}\n"


@pytest.fixture
def carmen_file(tmp_path, rng):
    ranges = rng.uniform(0.5, 20.0, (4, 181))
    ranges[1, 7] = 81.91
    odom = rng.normal(size=(4, 3))
    lines = ["# comment\n", "PARAM robot_frontlaser_offset -0.04 nohost 0\n"]
    for i in range(4):
        lines.append(_flaser(ranges[i], odom[i] + 1.0, odom[i], 1000.0 + i, 0.5 * i))
        lines.append(f"ODOM {i} 0 0.1 0 0 0 {1000.5 + i:.6f} host {0.5 * i:.6f}\n")
    lines.append("NEFF 12\n")
    path = tmp_path / "x.clf"
    path.write_text("".join(lines))
    return path, ranges, odom


def test_flaser_fields(carmen_file):
    path, ranges, odom = carmen_file
    log = read_carmen(path)
    assert isinstance(log, LaserLog) and len(log) == 4
    np.testing.assert_allclose(log.times, 1000.0 + np.arange(4))
    np.testing.assert_allclose(log.extra["logger_times"], 0.5 * np.arange(4))
    np.testing.assert_allclose(log.odometry, odom, atol=1e-5)
    np.testing.assert_allclose(log.extra["poses"], odom + 1.0, atol=1e-5)
    expect = ranges.copy()
    expect[1, 7] = np.inf
    np.testing.assert_allclose(log.ranges, expect, rtol=1e-5)
    np.testing.assert_allclose(log.angles, np.deg2rad(np.arange(-90, 91)))
    np.testing.assert_allclose(log.mount, [-0.04, 0, 0])
    assert log.beam_times is None and log[0].beam_times is None  # 1 deg scans: one sweep
    np.testing.assert_allclose(log.extra["odom_times"], 1000.5 + np.arange(4))
    np.testing.assert_allclose(log.extra["odom_poses"][:, 0], np.arange(4))
    assert log.skipped_lines == []


def test_flaser_scan_access(carmen_file):
    path, _ranges, _ = carmen_file
    log = read_carmen(path)
    scan = log[1]
    assert isinstance(scan, lidar2d.Scan)
    assert scan.time == pytest.approx(1001.0) and scan.max_range == log.max_range
    assert not scan.valid[7] and scan.valid.sum() == 180
    assert [s.time for s in log] == list(log.times)
    with pytest.raises(IndexError):
        log[4]


def test_gzip_equals_plain(carmen_file, tmp_path):
    path, _, _ = carmen_file
    gz = tmp_path / "x.clf.gz"
    gz.write_bytes(gzip.compress(path.read_bytes()))
    a, b = read_carmen(path), read_carmen(gz)
    np.testing.assert_array_equal(a.ranges, b.ranges)
    np.testing.assert_array_equal(a.odometry, b.odometry)


@pytest.mark.parametrize(
    "bad",
    [
        "FLASER 181 1 2 3\n",
        "FLASER x 1 2\n",
        _flaser([1.0] * 181, (0, 0, 0), (0, 0, 0), 5, 5).replace(" 0 0 0 0 0 0 ", " 0 0 a 0 0 0 "),
        _flaser([1.0] * 180, (0, 0, 0), (0, 0, 0), 5, 5),
        "ODOM 1 2 3\n",
    ],
)
def test_malformed_line_raises_or_is_skipped(carmen_file, bad):
    path, _, _ = carmen_file
    lines = path.read_text().splitlines(keepends=True)
    lines.insert(3, bad)
    path.write_text("".join(lines))
    with pytest.raises(lidar2d.InvalidInputError, match="line 4"):
        read_carmen(path)
    log = read_carmen(path, on_error="skip")
    assert log.skipped_lines == [4] and len(log) == 4


def test_flaser_angle_conventions():
    np.testing.assert_allclose(np.rad2deg(carmen_flaser_angles(361))[[0, 180, 360]], [-90, 0, 90])
    np.testing.assert_allclose(np.rad2deg(carmen_flaser_angles(360))[-1], 89.5)
    np.testing.assert_allclose(np.rad2deg(carmen_flaser_angles(180))[-1], 89.0)
    with pytest.raises(lidar2d.InvalidInputError, match="angular_resolution"):
        carmen_flaser_angles(541)
    np.testing.assert_allclose(np.rad2deg(carmen_flaser_angles(541, 0.25))[-1], 45.0)


def test_robotlaser1(tmp_path):
    n = 5
    ranges = [1.0, 2.0, 30.0, 0.0, 4.0]
    robot = (2.0, 1.0, math.pi / 2)
    laser = (2.0, 1.2, math.pi / 2)  # 0.2 m ahead of the robot, which faces +y
    line = (
        f"ROBOTLASER1 0 -1.0 2.0 0.5 30.0 0.01 0 {n} " + " ".join(map(str, ranges))
        + " 0 " + " ".join(map(str, (*laser, *robot))) + " 0.3 0.1 0.5 0.5 0 77.5 host 1.5\n"
    )
    path = tmp_path / "r.log"
    path.write_text(line * 2)
    log = read_carmen(path)
    np.testing.assert_allclose(log.angles, [-1.0, -0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(log.ranges[0], [1, 2, np.inf, np.inf, 4])
    np.testing.assert_allclose(log.odometry[0], robot)
    np.testing.assert_allclose(log.mount, [0.2, 0.0, 0.0], atol=1e-12)
    assert log.max_range == 30.0 and log.times[0] == 77.5


def test_breezyslam_synthetic(tmp_path):
    # 2000 ticks on both wheels: both turn 180 deg, the robot moves R * 2 * pi forward;
    # then the right wheel alone gains 1000 ticks: a turn of (R / L) * pi / 2.
    enc = [(0, 0), (2000, 2000), (2000, 3000)]
    rows = []
    for k, (left, right) in enumerate(enc):
        rng_mm = [0, 5, 1000] + [2000] * 679
        rows.append(" ".join(map(str, [k * 100000, 0, left, right] + [0] * 20 + rng_mm + [0])))
    path = tmp_path / "e.dat"
    path.write_text("\n".join(rows) + "\n")
    log = read_breezyslam(path)
    r, half_axle = 0.077, 0.165
    np.testing.assert_allclose(log.odometry[1], [r * 2 * np.pi, 0, 0], atol=1e-12)
    dth = (r / half_axle) * np.pi / 2
    ds = r * np.pi / 2
    expect = [r * 2 * np.pi + ds * np.cos(dth / 2), ds * np.sin(dth / 2), dth]
    np.testing.assert_allclose(log.odometry[2], expect, atol=1e-12)
    np.testing.assert_allclose(log.times, [0, 0.1, 0.2])
    np.testing.assert_allclose(log.ranges[0, :3], [np.inf, np.inf, 1.0])
    np.testing.assert_allclose(np.rad2deg(log.angles[[0, -1]]), [-120, 120])
    np.testing.assert_allclose(log.mount, [0.145, 0, 0])
    path.write_text("\n".join(rows[:2] + ["1 2 3"]) + "\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 3"):
        read_breezyslam(path)
    assert read_breezyslam(path, on_error="skip").skipped_lines == [3]


def test_dpslam_synthetic(tmp_path):
    lines = ["Odometry 1 2 0.5", "Laser 3 1.0 8.191 2.5", "Odometry 2 2 0.6", "Laser 3 8.183 8.165 8.187"]
    path = tmp_path / "l.log"
    path.write_text("\n".join(lines) + "\n")
    log = read_dpslam(path)
    np.testing.assert_allclose(log.odometry, [[1, 2, 0.5], [2, 2, 0.6]])
    np.testing.assert_allclose(log.ranges[0], [1.0, np.inf, 2.5])
    np.testing.assert_allclose(log.ranges[1], [np.inf, 8.165, np.inf])  # saturation codes
    np.testing.assert_allclose(np.rad2deg(log.angles), [-90, 0, 90])
    path.write_text("\n".join(["Laser 3 1 1 1"] + lines) + "\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 1"):
        read_dpslam(path)
    assert len(read_dpslam(path, on_error="skip")) == 2


def test_tum_round_trip(tmp_path, rng):
    t = np.cumsum(rng.uniform(0.05, 0.2, 50)) + 1.134e9
    poses = np.column_stack([rng.normal(size=(50, 2)) * 10, rng.uniform(-np.pi, np.pi, 50)])
    write_tum(tmp_path / "t.txt", t, poses)
    t2, p2 = read_tum(tmp_path / "t.txt")
    np.testing.assert_allclose(t2, t, atol=1e-6)
    np.testing.assert_allclose(p2[:, :2], poses[:, :2], rtol=1e-8)
    d = np.angle(np.exp(1j * (p2[:, 2] - poses[:, 2])))
    np.testing.assert_allclose(d, 0, atol=1e-8)
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 1"):
        read_tum(tmp_path / "bad.txt")


def test_real_csail(data_root):
    log = read_carmen(data_root / "mit-csail" / "mit-csail.clf")
    assert len(log) == 1988 and log.ranges.shape == (1988, 361)
    assert int(np.isinf(log.ranges).sum()) == 23711  # every 81.91 code (FORMAT.md)
    assert np.nanmin(log.ranges) == pytest.approx(0.27)
    np.testing.assert_array_equal(log.odometry, log.extra["poses"])
    assert log.duration == pytest.approx(424.0, abs=0.1)
    # 0.5 deg SICK scans interlace two mirror revolutions: odd beams 13.3 ms after even ones.
    np.testing.assert_allclose(np.diff(log[0].beam_times[:3]), [1 / 75, -1 / 75])
    rel = np.loadtxt(data_root / "mit-csail" / "mit-csail.relations")
    stamps = rel[:, :2].ravel()
    nearest = np.abs(log.times[np.searchsorted(log.times, stamps).clip(0, 1987)] - stamps)
    before = np.abs(log.times[(np.searchsorted(log.times, stamps) - 1).clip(0, 1987)] - stamps)
    # relations keep 5 decimals (<= 5 us rounding); doubles near 1.1e9 s carry ~2.4e-7 s of ulp
    assert np.minimum(nearest, before).max() <= 5e-6 + 2.4e-7


def test_real_other_logs(data_root):
    exp1 = read_breezyslam(data_root / "breezyslam-mines" / "exp1.dat")
    assert exp1.ranges.shape == (756, 682) and np.all(np.isfinite(exp1.odometry))
    assert np.all(np.diff(exp1.times) > 0)
    # The Hokuyo sweeps its 240 deg counter-clockwise (beam order) in 681 mirror steps.
    assert exp1.beam_times[-1] - exp1.beam_times[0] == pytest.approx(0.0665, abs=1e-4)
    loop5 = read_dpslam(data_root / "dpslam-loop5" / "loop5.log")
    assert loop5.ranges.shape == (551, 181)
    # 8.183, 8.187 and 8.191 are saturation codes (6468 + 186 + 72 beams), 8.178 the largest return.
    assert int(np.isinf(loop5.ranges).sum()) == 6468 + 186 + 72 + int((loop5.ranges <= 0).sum())
    assert loop5.ranges[np.isfinite(loop5.ranges)].max() == pytest.approx(8.178)
    intel = read_carmen(data_root / "intel" / "intel-corrected.log.gz")
    assert len(intel) == 910 and intel.extra["odom_poses"].shape == (14541, 3)
    # Intel's SICK reports no return as 81.83 (4172 beams); the largest real return is 25.4 m.
    assert int(np.isinf(intel.ranges).sum()) == 4172 and intel.ranges[np.isfinite(intel.ranges)].max() < 26


def test_read_log_dispatches(data_root):
    from lidar2d.io import read_log

    for rel, beams in [
        ("mit-csail/mit-csail.clf", 361),
        ("breezyslam-mines/exp1.dat", 682),
        ("dpslam-loop5/loop5.log", 181),
        ("intel/intel-corrected.log.gz", 180),
    ]:
        assert read_log(data_root / rel).angles.shape == (beams,)


def test_nan_ranges_are_no_return_nan_poses_are_malformed(tmp_path):
    good = _flaser([1.0, float("nan"), -1.0] + [2.0] * 178, (0, 0, 0), (0, 0, 0), 5, 5)
    bad = _flaser([1.0] * 181, (0, 0, 0), (float("nan"), 0, 0), 6, 6)
    path = tmp_path / "n.clf"
    path.write_text(good + bad)
    with pytest.raises(lidar2d.InvalidInputError, match="line 2: non-finite"):
        read_carmen(path)
    log = read_carmen(path, on_error="skip")
    assert log.skipped_lines == [2]
    np.testing.assert_array_equal(log.ranges[0, :3], [1.0, np.inf, np.inf])
    (tmp_path / "d.log").write_text("Odometry 0 0 nan\nLaser 2 1 nan\nOdometry 0 0 0\nLaser 2 1 nan\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 1"):
        read_dpslam(tmp_path / "d.log")
    d = read_dpslam(tmp_path / "d.log", on_error="skip")
    assert d.skipped_lines == [1, 2] and d.ranges.tolist() == [[1.0, np.inf]]
