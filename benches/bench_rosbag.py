"""ROS bags: reading against CARMEN, and what writing the mission's MCAP costs.

    LIDAR2D_DATA=../shared/data python benches/bench_rosbag.py [--repeat 5]

Reading: MIT CSAIL's 1988 scans (361 beams) with their odometry, read from the CARMEN log by
`read_carmen`, and from the same scans and odometry written here as a ROS 1 bag, a ROS 2
MCAP bag and a ROS 2 sqlite3 bag (LaserScan + nav_msgs/Odometry + /tf_static, by rosbags) by
`read_rosbag`. Writing: `write_mission_rosbag` on the paper mission's result (what
`lidar2d mission --rosbag` adds), beside the mission's own pipeline time.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def median_times(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median wall and CPU (this process) seconds of ``fn``. On a shared machine the CPU time
    is the figure an idle one would show as wall time for single-threaded work."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def write_bag(log, path: Path, kind: str) -> Path:
    """The log's scans and odometry as a ROS 1 ("ros1") or ROS 2 ("mcap", "sqlite3") bag,
    written by rosbags (not by lidar2d)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:  # the noetic store has no tf2_msgs
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    T = ts.types
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    writer = Writer1(path) if ros1 else Writer(path, version=9, storage_plugin=plugin)
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    seq = {"seq": 0} if ros1 else {}

    def header(t: float, frame: str):
        ns = round(t * 1e9)
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **seq)

    def quat(yaw: float):
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    with writer:
        c_scan = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        c_odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_tf = writer.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
        m = log.mount
        tr = T["geometry_msgs/msg/TransformStamped"](
            header=header(log.times[0], "base_link"), child_frame_id="laser",
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=m[0], y=m[1], z=0.0), rotation=quat(m[2])
            ),
        )
        writer.write(c_tf, round(log.times[0] * 1e9), ser(T["tf2_msgs/msg/TFMessage"](transforms=[tr]), "tf2_msgs/msg/TFMessage"))
        zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        inc = float(log.angles[1] - log.angles[0])
        for k in range(len(log)):
            t = float(log.times[k])
            x, y, yaw = log.odometry[k]
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=quat(yaw))
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
                ),
            )
            writer.write(c_odom, round(t * 1e9), ser(odom, "nav_msgs/msg/Odometry"))
            scan = T["sensor_msgs/msg/LaserScan"](
                header=header(t, "laser"), angle_min=float(log.angles[0]), angle_max=float(log.angles[-1]),
                angle_increment=inc, time_increment=0.0, scan_time=0.0, range_min=0.0,
                range_max=float(log.max_range), ranges=log.ranges[k].astype(np.float32),
                intensities=np.zeros(0, np.float32),
            )
            writer.write(c_scan, round(t * 1e9) + 1, ser(scan, "sensor_msgs/msg/LaserScan"))
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import warnings

    from lidar2d.errors import InputWarning
    from lidar2d.io import read_carmen, read_rosbag

    root = Path(os.environ.get("LIDAR2D_DATA", "../shared/data"))
    clf = root / "mit-csail" / "mit-csail.clf"
    if not clf.is_file():
        print(f"{clf} not found: set LIDAR2D_DATA", file=sys.stderr)
        return 1
    print(f"machine load: {os.getloadavg()[0]:.1f} (1-minute average, {os.cpu_count()} cores)")
    log = read_carmen(clf)
    tmp = Path(tempfile.mkdtemp())
    try:
        bags = {k: write_bag(log, tmp / ("csail.bag" if k == "ros1" else f"csail_{k}"), k) for k in ("ros1", "mcap", "sqlite3")}
        carmen, carmen_cpu = median_times(lambda: read_carmen(clf), args.repeat)
        print(f"\n| reader ({len(log)} scans x {log.angles.shape[0]} beams + odometry) | wall (s) | CPU (s) | vs CARMEN (wall) |")
        print("|---|---|---|---|")
        print(f"| read_carmen (text, {clf.stat().st_size / 1e6:.1f} MB) | {carmen:.3f} | {carmen_cpu:.3f} | 1.00 |")
        for kind, path in bags.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", InputWarning)
                got = read_rosbag(path)
                np.testing.assert_array_equal(got.ranges, np.where(np.isfinite(log.ranges), log.ranges.astype(np.float32), np.inf))
                sec, cpu = median_times(lambda p=path: read_rosbag(p), args.repeat)
            size = sum(f.stat().st_size for f in ([path] if path.is_file() else path.iterdir()))
            print(f"| read_rosbag, {kind} ({size / 1e6:.1f} MB) | {sec:.3f} | {cpu:.3f} | {sec / carmen:.2f} |")

        from lidar2d.mission import run_mission
        from lidar2d.mission.rosbag import write_mission_rosbag

        results = []
        pipe = median_times(lambda: results.append(run_mission(progress=False)), 3)
        result = results[-1]
        n = 0

        def write() -> None:
            nonlocal n
            n += 1
            write_mission_rosbag(result, tmp / f"mission{n}")

        wall, cpu = median_times(write, max(3, args.repeat // 2))
        bag = tmp / "mission1"
        size = sum(f.stat().st_size for f in bag.iterdir())
        print("\n| the paper mission | wall (s) | CPU (s) |")
        print("|---|---|---|")
        print(f"| `run_mission()`: simulation, SLAM, perception, scoring | {pipe[0]:.3f} | {pipe[1]:.3f} |")
        print(f"| `write_mission_rosbag` (`--rosbag`; {len(result.slam.optimizations()) + 1} maps, {size / 1e6:.1f} MB) | {wall:.3f} | {cpu:.3f} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\nmachine load after: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
