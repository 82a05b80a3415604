"""read_rosbag: synthetic ROS 1 and ROS 2 bags with known content, bad bags, then the real bags."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from _bags import LASER_SCAN, ODOMETRY, TF, Msgs, write_bag

from lidar2d import Scan, Slam
from lidar2d.errors import InputWarning, InvalidInputError
from lidar2d.io import check_odometry, read_log, read_rosbag
from lidar2d.scan import BeamStatus

B = 8  # beams of the synthetic scans
T0 = 1_700_000_000.0  # an epoch-like clock, as real bags have


def _ranges(k: int) -> np.ndarray:
    return 1.0 + 0.1 * k + 0.01 * np.arange(B)


def _motion(t: float) -> tuple[float, float, float]:
    """Odometry of the synthetic robot: a straight line and a steady turn (m, rad)."""
    s = t - T0
    return 0.2 * s, 0.05 * s, 0.1 * s


def _scenario(ros1: bool, *, odom: str = "topic", mount: bool = True, n: int = 6) -> list:
    m = Msgs(ros1)
    msgs = []
    if mount:
        msgs.append(("/tf_static", TF, T0, m.tf(T0, "base_link", "laser", 0.2, -0.05, 0.3, z=0.3)))
    for j in range(5 * n + 5):  # odometry at 10 Hz, scans at 2 Hz between its stamps
        t = T0 + 0.1 * j
        x, y, yaw = _motion(t)
        if odom == "topic":
            msgs.append(("/odom", ODOMETRY, t, m.odometry(t, x, y, yaw)))
        elif odom == "tf":
            msgs.append(("/tf", TF, t, m.tf(t, "odom", "base_link", x, y, yaw)))
    for k in range(n):
        t = T0 + 0.03 + 0.5 * k
        r = _ranges(k).astype(np.float32)
        r[1], r[2], r[3] = np.inf, -np.inf, np.nan
        msgs.append(("/scan", LASER_SCAN, t, m.scan(t, r, time_increment=0.001, intensities=np.arange(B) + k)))
    return sorted(msgs, key=lambda row: row[2])


@pytest.fixture(params=["ros1", "mcap", "sqlite3"])
def bag(request, tmp_path):
    kind = request.param
    name = "x.bag" if kind == "ros1" else f"x_{kind}"
    return write_bag(tmp_path / name, _scenario(kind == "ros1"), ros1=kind == "ros1", storage=kind)


def test_scans_odometry_and_mount(bag) -> None:
    log = read_rosbag(bag)
    n = len(log)
    assert n == 6
    np.testing.assert_allclose(log.times, T0 + 0.03 + 0.5 * np.arange(n), atol=1e-6)
    np.testing.assert_allclose(log.angles, -1.0 + 0.5 * np.arange(B), atol=1e-6)
    assert log.min_range == pytest.approx(0.1) and log.max_range == pytest.approx(10.0)
    # REP 117: the three codes become +inf, told apart by beam_status.
    assert np.isinf(log.ranges[:, 1:4]).all()
    np.testing.assert_allclose(log.ranges[2, 4:], _ranges(2)[4:], rtol=1e-6)
    assert list(log.beam_status[0, :5]) == [0, BeamStatus.NO_RETURN, BeamStatus.TOO_CLOSE, BeamStatus.INVALID, 0]
    np.testing.assert_allclose(log.intensities[3], np.arange(B) + 3)
    np.testing.assert_allclose(log.beam_times, 0.001 * np.arange(B), atol=1e-9)
    # The mount from /tf_static, the odometry interpolated at each scan's stamp (linear motion:
    # interpolation is exact up to the heading's chord).
    np.testing.assert_allclose(log.mount, [0.2, -0.05, 0.3], atol=1e-6)
    expect = np.array([_motion(t) for t in log.times])
    np.testing.assert_allclose(log.odometry, expect, atol=1e-5)
    assert log.odometry_dropped == 0
    scan = log[2]
    assert isinstance(scan, Scan) and scan.beam_status is not None and scan.intensities is not None
    assert str(log.extra["scan_frame"]) == "laser" and str(log.extra["odom_topic"]) == "/odom"


def test_read_log_recognises_bags(bag) -> None:
    np.testing.assert_array_equal(read_log(bag).ranges, read_rosbag(bag).ranges)


def test_odometry_from_tf_equals_the_topic(tmp_path) -> None:
    a = read_rosbag(write_bag(tmp_path / "a.bag", _scenario(True, odom="topic"), ros1=True))
    b = read_rosbag(write_bag(tmp_path / "b.bag", _scenario(True, odom="tf"), ros1=True))
    assert str(b.extra["odom_topic"]) == "/tf"
    np.testing.assert_allclose(b.odometry, a.odometry, atol=1e-9)


def test_no_odometry_and_no_transforms(tmp_path) -> None:
    log = read_rosbag(write_bag(tmp_path / "s.bag", _scenario(True, odom="none", mount=False), ros1=True))
    assert log.odometry is None and np.all(log.mount == 0)
    assert str(log.extra["base_frame"]) == "laser"  # the scan frame is the robot frame


def test_upside_down_laser_is_mirrored(tmp_path) -> None:
    m = Msgs(False)
    msgs = [("/tf_static", TF, T0, m.tf(T0, "base_link", "laser", 0.1, 0.0, 0.5, roll=math.pi))]
    ranges = np.full(B, 2.0)
    msgs.append(("/scan", LASER_SCAN, T0 + 0.1, m.scan(T0 + 0.1, ranges)))
    log = read_rosbag(write_bag(tmp_path / "u", msgs, ros1=False))
    # A beam at sensor angle a points at 0.5 - a in the base frame.
    pts = log[0].points("robot")
    a = -1.0 + 0.5 * np.arange(B)
    np.testing.assert_allclose(pts, np.column_stack([0.1 + 2 * np.cos(0.5 - a), 2 * np.sin(0.5 - a)]), atol=1e-6)


def test_implausible_odometry_is_flagged_and_never_reaches_the_scans(tmp_path) -> None:
    msgs = _scenario(True)
    clean = read_rosbag(write_bag(tmp_path / "clean.bag", msgs, ros1=True))
    m = Msgs(True)
    corrupt = []
    odom_rows = [i for i, row in enumerate(msgs) if row[0] == "/odom"]
    for i, row in enumerate(msgs):
        topic, ty, t, msg = row
        if i == odom_rows[7]:  # the bag's kind of fault: a position of 1e30 m
            msg = m.odometry(t, 1e30, 0.0, 0.0)
        elif i == odom_rows[12]:  # a field zeroed: a 0.45 m excursion and back
            msg = m.odometry(t, 0.0, _motion(t)[1], _motion(t)[2])
        elif i == odom_rows[20]:  # NaN
            msg = m.odometry(t, float("nan"), 0.0, 0.0)
        corrupt.append((topic, ty, t, msg))
    log = read_rosbag(write_bag(tmp_path / "bad.bag", corrupt, ros1=True))
    assert log.odometry_dropped == 3
    np.testing.assert_array_equal(np.flatnonzero(log.extra["odom_implausible"]), [7, 12, 20])
    # The dropped messages were between others on a straight line: nothing changes.
    np.testing.assert_allclose(log.odometry, clean.odometry, atol=1e-5)


def test_check_odometry_keeps_real_motion_and_an_odometry_reset() -> None:
    t = np.arange(40) * 0.1
    p = np.column_stack([1.5 * t, np.zeros_like(t), np.zeros_like(t)])  # 1.5 m/s, fast indoors
    p[25:, 0] -= 10.0  # the driver restarts: a reset, not 3 implausible messages
    check = check_odometry(t, p)
    assert check.count == 0 and check.resets == [25]
    p[10, 2] = 0.5  # heading snaps and comes back: a spike (5 rad/s is possible, out and back not)
    p[20, 2] = 1.0  # 10 rad/s: a jump
    check = check_odometry(t, p)
    assert list(np.flatnonzero(check.spike)) == [10] and list(np.flatnonzero(check.jump)) == [20]
    assert check.resets == [25]


# -- bad bags -----------------------------------------------------------------------------------


def _error(path, **kw) -> str:
    with pytest.raises(InvalidInputError) as exc:
        read_rosbag(path, **kw)
    return str(exc.value)


def test_truncated_empty_and_foreign_files(tmp_path) -> None:
    good = write_bag(tmp_path / "g.bag", _scenario(True), ros1=True)
    data = good.read_bytes()
    (tmp_path / "t.bag").write_bytes(data[: len(data) // 2])
    assert "not a readable ROS bag" in _error(tmp_path / "t.bag") and "reindex" in _error(tmp_path / "t.bag")
    (tmp_path / "e.bag").write_bytes(b"")
    assert "e.bag" in _error(tmp_path / "e.bag")
    (tmp_path / "n.bag").write_text("FLASER 1 2 3\n")
    assert "not a readable ROS bag" in _error(tmp_path / "n.bag")
    mcap = write_bag(tmp_path / "m", _scenario(False), ros1=False)
    f = next(mcap.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:-600])
    assert "m" in _error(mcap)


def test_topics_missing_ambiguous_or_of_the_wrong_type(tmp_path) -> None:
    m = Msgs(True)
    msgs = _scenario(True) + [("/scan2", LASER_SCAN, T0 + 9, m.scan(T0 + 9, np.ones(B)))]
    two = write_bag(tmp_path / "two.bag", msgs, ros1=True)
    msg = _error(two)
    assert "several sensor_msgs/msg/LaserScan topics" in msg and "/scan2 (sensor_msgs/msg/LaserScan, 1)" in msg
    assert len(read_rosbag(two, scan_topic="/scan")) == 6
    assert "no topic /front" in _error(two, scan_topic="/front")
    assert "topic /odom is nav_msgs/msg/Odometry, not sensor_msgs/msg/LaserScan" in _error(two, scan_topic="/odom")
    assert "not nav_msgs/msg/Odometry" in _error(two, scan_topic="/scan", odom_topic="/scan2")
    odom_only = write_bag(tmp_path / "o.bag", [r for r in msgs if r[0] == "/odom"], ros1=True)
    assert "no sensor_msgs/msg/LaserScan topics" in _error(odom_only)
    empty = write_bag(tmp_path / "empty", [], ros1=False)
    assert "no topics" in _error(empty)


def test_bad_stamps_layouts_and_frames(tmp_path) -> None:
    m = Msgs(True)
    base = [r for r in _scenario(True) if r[0] != "/scan"]
    back = base + [("/scan", LASER_SCAN, T0 + 1, m.scan(T0 + 1, np.ones(B))),
                   ("/scan", LASER_SCAN, T0 + 2, m.scan(T0 + 0.5, np.ones(B)))]
    assert "/scan stamps do not increase: message 1" in _error(write_bag(tmp_path / "b.bag", back, ros1=True))
    layout = base + [("/scan", LASER_SCAN, T0 + 1, m.scan(T0 + 1, np.ones(B))),
                     ("/scan", LASER_SCAN, T0 + 2, m.scan(T0 + 2, np.ones(B + 1)))]
    assert "/scan message 1 changes the scan layout: beams 9 (message 0: 8)" in _error(write_bag(tmp_path / "l.bag", layout, ros1=True))
    odom_back = [r for r in _scenario(True)]
    odom_back.append(("/odom", ODOMETRY, T0 + 99, m.odometry(T0, 0.0, 0.0, 0.0)))
    assert "/odom stamps go backwards" in _error(write_bag(tmp_path / "ob.bag", odom_back, ros1=True))
    no_tf = write_bag(tmp_path / "f.bag", _scenario(True, mount=False), ros1=True)
    msg = _error(no_tf)
    assert "no transform from the base frame 'base_link' to the scan frame 'laser'" in msg and "mount=" in msg
    assert read_rosbag(no_tf, mount=(0.1, 0, 0)).mount[0] == pytest.approx(0.1)
    assert read_rosbag(no_tf, odometry=False).odometry is None
    truncated_scan = base + [("/scan", LASER_SCAN, T0 + 1, m.scan(T0 + 1, np.ones(B)))]
    path = write_bag(tmp_path / "x.bag", truncated_scan, ros1=True)
    assert read_rosbag(path).odometry is not None


def test_angle_max_is_checked(tmp_path) -> None:
    m = Msgs(False)
    msgs = [("/scan", LASER_SCAN, T0, m.scan(T0, np.ones(B), angle_max=9.0))]
    with pytest.warns(InputWarning, match="angle_max 9.000000 rad disagrees"):
        log = read_rosbag(write_bag(tmp_path / "a", msgs, ros1=False))
    np.testing.assert_allclose(log.angles, -1.0 + 0.5 * np.arange(B), atol=1e-6)


# -- the real bags --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bags(data_root):
    d = data_root / "ros-bags"
    if not d.is_dir():
        pytest.skip(f"no ros-bags folder in {data_root}")
    return d


def _read(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)  # the real scanner's angle_max and timing
        return read_rosbag(path, **kw)


def test_real_bags_read(bags) -> None:
    with pytest.warns(InputWarning) as caught:
        real = read_rosbag(bags / "oko-real-lidar-odom.bag", mount=(0, 0, 0))
    text = " ".join(str(w.message) for w in caught)
    assert "angle_max 3.407800 rad disagrees" in text
    # 64 x 0.015625 s: a 0.98 s sweep, where scans come every 0.81 s.
    assert "makes a 0.984 s sweep, longer than the 0.807 s between scans" in text and real.beam_times is None
    assert len(real) == 291 and real.angles.shape == (64,) and real.max_range == pytest.approx(3.0)
    # The eight corrupt messages of 1e22-1e32 m are among those dropped, with the subtler ones
    # (a field zeroed, a heading snapping to 0 and back) that the spike test finds.
    implausible = real.extra["odom_implausible"]
    huge = ~(np.abs(real.extra["odom_poses"][:, :2]) < 1e6).all(axis=1)
    assert huge.sum() == 8 and implausible[huge].all()
    assert real.odometry_dropped == implausible.sum() < 0.1 * len(implausible)
    assert np.abs(real.odometry[:, :2]).max() < 1.0  # a 1 m arena
    step = np.hypot(*np.diff(real.odometry[:, :2], axis=0).T)
    assert step.max() < 0.1  # 1.25 scans/s of a robot slower than 0.05 m/s
    sim = _read(bags / "oko-gazebo-tb3-scan.bag")
    assert len(sim) == 538 and sim.odometry is None and sim.angles.shape == (128,)


def test_real_bags_as_ros2_sqlite3_and_mcap(bags, tmp_path) -> None:
    from rosbags.convert import convert

    for name, kw in (("oko-real-lidar-odom.bag", {"mount": (0, 0, 0)}), ("oko-gazebo-tb3-scan.bag", {})):
        src = bags / name
        ref = _read(src, **kw)
        for storage in ("sqlite3", "mcap"):
            dst = tmp_path / f"{src.stem}_{storage}"
            convert([src], dst, dst_storage=storage, dst_version=9, compress=None, compress_mode="file",
                    default_typestore=None, typestore=None, exclude_topics=[], include_topics=[],
                    exclude_msgtypes=[], include_msgtypes=[])
            got = _read(dst, **kw)
            np.testing.assert_array_equal(got.times, ref.times)
            np.testing.assert_array_equal(got.ranges, ref.ranges)
            if ref.odometry is None:
                assert got.odometry is None
            else:
                np.testing.assert_array_equal(got.odometry, ref.odometry)
            assert got.odometry_dropped == ref.odometry_dropped


def _map_consistency(slam: Slam, log) -> float:
    """The share of valid returns (at their final SLAM poses) that fall on an occupied cell or
    next to one: 1 for a map every scan agrees with, low for a map drawn twice, rotated."""
    from scipy.ndimage import binary_dilation

    grid = slam.occupancy_grid()
    occ = binary_dilation(grid.probabilities > 0.65, iterations=1)
    hits = total = 0
    for scan, pose in zip(log, slam.trajectory()):
        pts = scan.points("world", pose)
        ij = np.floor((pts - grid.origin) * grid.resolution).astype(int)
        inside = (ij >= 0).all(axis=1) & (ij[:, 0] < occ.shape[1]) & (ij[:, 1] < occ.shape[0])
        hits += int(occ[ij[inside, 1], ij[inside, 0]].sum())
        total += len(pts)
    return hits / total


def test_slam_on_the_real_bags(bags) -> None:
    from lidar2d.slam.commands import run_log

    results = {}
    for name, kw in (("real_odom", {"mount": (0, 0, 0)}), ("real_scans", {"odometry": False}), ("gazebo", {})):
        path = bags / ("oko-gazebo-tb3-scan.bag" if name == "gazebo" else "oko-real-lidar-odom.bag")
        log = _read(path, **kw)
        slam = Slam(max_lidar_range=log.max_range)
        run_log(log, slam, progress=False)
        traj = slam.trajectory()
        assert np.isfinite(traj).all()
        results[name] = (_map_consistency(slam, log), np.hypot(*np.diff(traj[:, :2], axis=0).T).max())
    # One map each: the real robot's arena with its odometry checked, and by scan matching
    # alone (its recorded beam timing, which bent the scans, is refused); the Gazebo hexagon.
    # No step of the trajectory comes from the corrupt odometry (the robot is slower than 5 cm/s).
    for name, (consistency, step) in results.items():
        assert consistency > 0.95, name
        assert step < 0.1, name


def test_cli_slam_on_a_bag(bags, tmp_path, capsys) -> None:
    from lidar2d.cli import main

    bag = str(bags / "oko-real-lidar-odom.bag")
    assert main(["slam", bag, "--out", str(tmp_path / "x"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "lidar2d slam: warning:" in err and "no transform from the base frame 'base_link'" in err
    assert main(["slam", bag, "--out", str(tmp_path / "o"), "--no-progress", "--mount", "0", "0", "0"]) == 0
    assert "65 implausible odometry messages dropped" in capsys.readouterr().out
    assert (tmp_path / "o" / "map.pgm").is_file() and (tmp_path / "o" / "trajectory.tum").is_file()
    assert main(["slam", bag, "--out", str(tmp_path / "n"), "--no-progress", "--no-odometry"]) == 0
    assert "implausible" not in capsys.readouterr().out
    log = str(data_root_log := bags.parent / "dpslam-loop5" / "loop5.log")
    assert data_root_log.is_file()
    assert main(["slam", log, "--out", str(tmp_path / "c"), "--scan-topic", "/scan"]) == 1
    assert "is not a ROS bag; --scan-topic: for ROS bags only" in capsys.readouterr().err
