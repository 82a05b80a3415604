"""Runs written as ROS 2 bags (MCAP), read back with rosbags: topics, types, counts, stamps,
frame ids and values."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from _bags import LASER_SCAN, TF, Msgs, write_bag
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import lidar2d
from lidar2d.errors import InvalidInputError
from lidar2d.io import _cdr, read_rosbag, read_tum
from lidar2d.mission import run_mission
from lidar2d.scan import BeamStatus
from lidar2d.se2 import compose

TS = get_typestore(Stores.ROS2_HUMBLE)


def _read(folder: Path) -> tuple[dict[str, tuple[str, int]], dict[str, list[tuple[float, object]]], list]:
    """``{topic: (type, count)}``, ``{topic: [(log time s, message)]}`` and the connections."""
    with AnyReader([folder]) as r:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        msgs: dict[str, list[tuple[float, object]]] = {}
        for c, t, raw in r.messages():
            msgs.setdefault(c.topic, []).append((1e-9 * t, r.deserialize(raw, c.msgtype)))
        return topics, msgs, list(r.connections)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    _, w, h, _ = data.split(maxsplit=4)[:4]
    w, h = int(w), int(h)
    return np.frombuffer(data[-w * h:], dtype=np.uint8).reshape(h, w)


# -- the encoders rosbags checks ------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    frame=st.text(max_size=9), ns=st.text(max_size=7), text=st.text(max_size=11),
    n_points=st.integers(0, 3), n_markers=st.integers(0, 4), t=st.floats(0, 2e9),
)
def test_marker_arrays_are_the_bytes_rosbags_writes(frame, ns, text, n_points, n_markers, t) -> None:
    markers = [
        _cdr.Marker(ns, i, _cdr.CUBE if i % 2 else _cdr.LINE_STRIP, (1.0 * i, 2.0, 0.1, 0.3 * i), (0.5, 0.25, 0.3),
                    (0.1, 0.2, 0.3, 0.4), tuple((0.5 * j, -j, 0.0) for j in range(n_points)), text)
        for i in range(n_markers)
    ]
    data = _cdr.marker_array(markers, t, frame)
    msg = TS.deserialize_cdr(data, "visualization_msgs/msg/MarkerArray")
    assert bytes(TS.serialize_cdr(msg, "visualization_msgs/msg/MarkerArray")) == data
    assert [m.text for m in msg.markers] == [text] * n_markers and all(m.header.frame_id == frame for m in msg.markers)
    if n_markers > 1:
        assert _yaw(msg.markers[1].pose.orientation) == pytest.approx(0.3)


@settings(max_examples=40, deadline=None)
@given(frame=st.text(max_size=12), n=st.integers(0, 6), t=st.floats(0, 2e9))
def test_paths_are_the_bytes_rosbags_writes(frame, n, t) -> None:
    times = t + 0.1 * np.arange(n)
    poses = np.column_stack([np.arange(n), -np.arange(n), np.linspace(-3, 3, n)])
    data = _cdr.path(times, poses, t, frame)
    msg = TS.deserialize_cdr(data, "nav_msgs/msg/Path")
    assert bytes(TS.serialize_cdr(msg, "nav_msgs/msg/Path")) == data
    assert len(msg.poses) == n
    for k, ps in enumerate(msg.poses):
        assert ps.header.frame_id == frame and ps.pose.position.x == poses[k, 0]
        assert _yaw(ps.pose.orientation) == pytest.approx(poses[k, 2])


@settings(max_examples=30, deadline=None)
@given(frame=st.text(max_size=9), child=st.text(max_size=9), n=st.integers(1, 4), beams=st.integers(1, 5),
       intensities=st.booleans(), t=st.floats(0, 2e9))
def test_scans_odometry_and_transforms_are_the_bytes_rosbags_writes(frame, child, n, beams, intensities, t) -> None:
    rng = np.random.default_rng(n * 10 + beams)
    times = t + 0.1 * np.arange(n)
    ranges = rng.uniform(0, 5, (n, beams)).astype(np.float32)
    ranges[0, 0] = -np.inf
    inten = rng.uniform(0, 9, (n, beams)).astype(np.float32) if intensities else None
    poses, twists = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    cases = [
        ("sensor_msgs/msg/LaserScan", _cdr.laser_scans(times, ranges, frame, (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7), inten)),
        ("nav_msgs/msg/Odometry", _cdr.odometries(times, poses, twists, frame, child)),
        ("tf2_msgs/msg/TFMessage", _cdr.tf_messages(times, [(frame, child, poses), (child, "x", twists)])),
    ]
    for msgtype, datas in cases:
        assert len(datas) == n
        for data in datas:
            msg = TS.deserialize_cdr(data, msgtype)
            assert bytes(TS.serialize_cdr(msg, msgtype)) == data, msgtype
    scan = TS.deserialize_cdr(cases[0][1][-1], "sensor_msgs/msg/LaserScan")
    np.testing.assert_array_equal(scan.ranges, ranges[-1])
    assert scan.header.frame_id == frame and scan.range_max == pytest.approx(0.7)
    odom = TS.deserialize_cdr(cases[1][1][0], "nav_msgs/msg/Odometry")
    assert odom.child_frame_id == child and _yaw(odom.pose.pose.orientation) == pytest.approx(math.remainder(poses[0, 2], 2 * math.pi))
    assert odom.twist.twist.angular.z == twists[0, 2]


# -- the mission ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    sc = dataclasses.replace(lidar2d.Scenario.paper(), frames=120)
    out = tmp_path_factory.mktemp("m") / "run"
    result = run_mission(sc, out=out, progress=False, animation=False, rosbag=True)
    return result, out, _read(out / "rosbag")


def test_mission_bag_topics_types_counts(mission) -> None:
    result, _, (topics, _, conns) = mission
    f = len(result.log)
    assert topics == {
        "/scan": ("sensor_msgs/msg/LaserScan", f),
        "/odom": ("nav_msgs/msg/Odometry", f),
        "/tf": ("tf2_msgs/msg/TFMessage", f),
        "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
        "/map": ("nav_msgs/msg/OccupancyGrid", len(result.slam.optimizations()) + 1),
        "/path/true": ("nav_msgs/msg/Path", 1),
        "/path/odometry": ("nav_msgs/msg/Path", 1),
        "/path/slam": ("nav_msgs/msg/Path", 1),
        "/detections": ("visualization_msgs/msg/MarkerArray", f),
        "/tracks": ("visualization_msgs/msg/MarkerArray", f),
        "/truth": ("visualization_msgs/msg/MarkerArray", f),
    }
    latched = {c.topic for c in conns if any(q.durability.name == "TRANSIENT_LOCAL" for q in c.ext.offered_qos_profiles)}
    assert latched == {"/map", "/tf_static"}  # as map_server and robot_state_publisher offer them


def test_mission_bag_stamps_frames_and_values(mission) -> None:
    result, out, (_, msgs, _) = mission
    log = result.log
    scans = [m for _, m in msgs["/scan"]]
    np.testing.assert_allclose([_stamp(m) for m in scans], log.times, atol=1e-9)
    np.testing.assert_allclose([t for t, _ in msgs["/scan"]], log.times, atol=1e-9)  # log time = stamp
    assert {m.header.frame_id for m in scans} == {"laser"}
    np.testing.assert_array_equal(np.stack([m.ranges for m in scans]), log.ranges.astype(np.float32))
    s0 = scans[0]
    assert s0.angle_min == pytest.approx(log.angles[0]) and s0.angle_max == pytest.approx(log.angles[-1])
    assert s0.angle_increment == pytest.approx(log.angles[1] - log.angles[0])
    assert (s0.range_min, s0.range_max) == pytest.approx((log.min_range, log.max_range))
    # /odom: the odometry, odom -> base_link.
    odom = [m for _, m in msgs["/odom"]]
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {("odom", "base_link")}
    got = np.array([(m.pose.pose.position.x, m.pose.pose.position.y, _yaw(m.pose.pose.orientation)) for m in odom])
    np.testing.assert_allclose(got, log.odometry_poses, atol=1e-9)
    # /tf: map -> odom -> base_link composes to SLAM's online pose; /tf_static: the mount.
    for k in (0, len(log) // 2, len(log) - 1):
        tf = msgs["/tf"][k][1].transforms
        assert [(x.header.frame_id, x.child_frame_id) for x in tf] == [("map", "odom"), ("odom", "base_link")]
        chain = [np.array([x.transform.translation.x, x.transform.translation.y, _yaw(x.transform.rotation)]) for x in tf]
        np.testing.assert_allclose(compose(chain[0], chain[1]), result.online_poses[k], atol=1e-9)
    static = msgs["/tf_static"][0][1].transforms[0]
    assert (static.header.frame_id, static.child_frame_id) == ("base_link", "laser")
    assert static.transform.translation.x == pytest.approx(log.mount[0])
    # /path/slam is trajectory_slam.tum, /path/true the truth.
    t_tum, p_tum = read_tum(out / "trajectory_slam.tum")
    path = msgs["/path/slam"][0][1]
    assert path.header.frame_id == "map" and _stamp(path) == pytest.approx(log.times[-1])
    got = np.array([(p.pose.position.x, p.pose.position.y, _yaw(p.pose.orientation)) for p in path.poses])
    np.testing.assert_allclose([_stamp(p) for p in path.poses], t_tum, atol=1e-6)
    np.testing.assert_allclose(got, p_tum, atol=1e-6)
    true = msgs["/path/true"][0][1]
    np.testing.assert_allclose([p.pose.position.x for p in true.poses], log.true_poses[:, 0])
    # The last /map is map.pgm (nav2: 100 occupied, 0 free, -1 unknown; row 0 at the origin).
    grid = msgs["/map"][-1][1]
    pgm = _pgm(out / "map.pgm")[::-1]
    data = np.asarray(grid.data, dtype=np.int8).reshape(grid.info.height, grid.info.width)
    expect = np.where(pgm == 0, 100, np.where(pgm == 254, 0, -1))
    np.testing.assert_array_equal(data, expect)
    meta = yaml.safe_load((out / "map.yaml").read_text())
    assert grid.header.frame_id == "map"
    assert meta["resolution"] == pytest.approx(grid.info.resolution)
    assert meta["origin"] == pytest.approx([grid.info.origin.position.x, grid.info.origin.position.y, 0.0])


def test_mission_bag_markers(mission) -> None:
    result, _, (_, msgs, _) = mission
    log = result.log
    k = 100
    dets = msgs["/detections"][k][1].markers
    expect = [d for d in result.perception[k].detections if d.kind != "empty"]
    assert dets[0].action == 3 and len(dets) == 1 + len(expect)  # DELETEALL, then one per detection
    assert {m.header.frame_id for m in dets} == {"base_link"}
    for m, d in zip(dets[1:], expect):
        assert m.type == {"wall": 4, "square": 1, "circle": 3}[d.kind]
        if d.kind == "circle":
            assert (m.pose.position.x, m.pose.position.y, m.scale.x) == pytest.approx((*d.center, 2 * d.size[0]))
    tracks = msgs["/tracks"][k][1].markers
    shapes = [m for m in tracks if m.ns == "tracks" and m.action == 0]
    assert sorted(m.id for m in shapes) == sorted(t.id for t in result.perception[k].tracks)
    labels = {m.id: m.text for m in tracks if m.ns == "track_labels"}
    for t in result.perception[k].tracks:
        assert labels[t.id].startswith(f"{t.id} {t.kind}")
    truth = msgs["/truth"][k][1].markers
    ped = next(j for j, kind in enumerate(log.object_kinds) if kind == "pedestrian")
    m = next(m for m in truth if m.ns == "truth" and m.id == int(log.object_ids[ped]))
    assert (m.pose.position.x, m.pose.position.y) == pytest.approx(tuple(log.object_poses[k, ped, :2]))
    assert m.header.frame_id == "map" and _stamp(m) == pytest.approx(log.times[k])


def test_simulation_write_rosbag_is_atomic_and_refuses_to_overwrite(tmp_path) -> None:
    log = lidar2d.Simulation(dataclasses.replace(lidar2d.Scenario.paper(), frames=5)).run(progress=False)
    bag = log.write_rosbag(tmp_path / "b")
    assert sorted(p.name for p in bag.iterdir()) == ["b.mcap", "metadata.yaml"]
    with pytest.raises(InvalidInputError, match="not empty"):
        log.write_rosbag(tmp_path / "b")
    log.write_rosbag(tmp_path / "b", force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no staging folder left
    topics, msgs, _ = _read(bag)
    assert topics["/scan"] == ("sensor_msgs/msg/LaserScan", 5) and "/map" not in topics
    # Without SLAM, map -> odom places the robot at its true pose.
    tf = msgs["/tf"][4][1].transforms
    chain = [np.array([x.transform.translation.x, x.transform.translation.y, _yaw(x.transform.rotation)]) for x in tf]
    np.testing.assert_allclose(compose(chain[0], chain[1]), log.true_poses[4], atol=1e-9)


def test_cli_simulate_rosbag(tmp_path, capsys) -> None:
    from lidar2d.cli import main

    assert main(["simulate", "--out", str(tmp_path / "s"), "--frames", "3", "--quiet", "--rosbag"]) == 0
    topics, _, _ = _read(tmp_path / "s" / "rosbag")
    assert topics["/truth"] == ("visualization_msgs/msg/MarkerArray", 3)


# -- SLAM on a recorded log ------------------------------------------------------------------------


def test_slam_bag_restores_rep117_and_reads_back(tmp_path) -> None:
    """A bag read, mapped and written again: the reader gets the same scans back."""
    from lidar2d.cli import main

    m = Msgs(False)
    rng = np.random.default_rng(3)
    msgs = [("/tf_static", TF, 0.0, m.tf(0.0, "base_link", "laser", 0.1, 0.0, 0.0))]
    for k in range(30):
        r = (2.0 + 0.1 * np.sin(np.arange(90) / 5 + 0.01 * k) + 0.001 * rng.normal(size=90)).astype(np.float32)
        r[5], r[6], r[7] = np.inf, -np.inf, np.nan
        msgs.append(("/scan", LASER_SCAN, 0.1 * k, m.scan(0.1 * k, r, angle_min=-np.pi, inc=2 * np.pi / 90,
                                                          intensities=np.full(90, k), time_increment=1e-4)))
    src = write_bag(tmp_path / "src", msgs, ros1=False)
    assert main(["slam", str(src), "--out", str(tmp_path / "o"), "--no-progress", "--rosbag"]) == 0
    a = read_rosbag(src)
    b = read_rosbag(tmp_path / "o" / "rosbag")
    np.testing.assert_array_equal(b.ranges, a.ranges)
    np.testing.assert_array_equal(b.beam_status, a.beam_status)
    assert (b.beam_status == BeamStatus.INVALID).sum() == 30
    np.testing.assert_array_equal(b.intensities, a.intensities)
    np.testing.assert_allclose(b.beam_times, a.beam_times)
    np.testing.assert_allclose(b.mount, a.mount, atol=1e-12)
    np.testing.assert_allclose(b.times, a.times, atol=1e-9)


def test_map_at_each_optimisation(data_root, tmp_path) -> None:
    from lidar2d.io import read_dpslam
    from lidar2d.slam.commands import run_log
    from lidar2d.slam.rosbag import map_at, write_log_rosbag

    log = read_dpslam(data_root / "dpslam-loop5" / "loop5.log")
    slam = lidar2d.Slam(max_lidar_range=min(18.0, log.max_range))
    run_log(log, slam, progress=False)
    opts = slam.optimizations()
    assert len(opts) >= 2 and all(a.time < b.time for a, b in itertools.pairwise(opts))
    counts = write_log_rosbag(tmp_path / "bag", log, slam)
    assert counts["/map"] == len(opts) + 1 and counts["/scan"] == len(log)
    _, msgs, _ = _read(tmp_path / "bag")
    maps = msgs["/map"]
    assert len(maps) == len(opts) + 1
    for (t, grid), opt in zip(maps, opts):
        assert t == pytest.approx(opt.time)
        img = map_at(slam, opt).image()[::-1]
        data = np.asarray(grid.data).reshape(grid.info.height, grid.info.width)
        np.testing.assert_array_equal(data == 100, img == 0)
    assert maps[-2][1].info.width <= maps[-1][1].info.width  # the map grows
