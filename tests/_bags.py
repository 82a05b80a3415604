"""Small ROS bags built message by message with rosbags, independently of lidar2d's writer."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

rosbags = __import__("pytest").importorskip("rosbags", reason="rosbags is not installed (pip install 'lidar2d[ros]')")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"


class Msgs:
    """Message constructors of one ROS version's typestore."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if ros1:  # the noetic store has no tf2_msgs
            from rosbags.typesys import get_types_from_msg

            self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
        self.T = self.ts.types

    def header(self, t: float, frame: str) -> Any:
        sec = math.floor(t)
        stamp = self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))
        kw = {"seq": 0} if self.ros1 else {}
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **kw)

    def quaternion(self, yaw: float, roll: float = 0.0) -> Any:
        cr, sr, cy, sy = math.cos(roll / 2), math.sin(roll / 2), math.cos(yaw / 2), math.sin(yaw / 2)
        return self.T["geometry_msgs/msg/Quaternion"](x=sr * cy, y=sr * sy, z=cr * sy, w=cr * cy)

    def scan(self, t: float, ranges: Any, *, frame: str = "laser", angle_min: float = -1.0, inc: float = 0.5,
             time_increment: float = 0.0, range_min: float = 0.1, range_max: float = 10.0,
             intensities: Any = (), angle_max: float | None = None) -> Any:
        r = np.asarray(ranges, dtype=np.float32)
        return self.T[LASER_SCAN](
            header=self.header(t, frame),
            angle_min=angle_min,
            angle_max=angle_min + (len(r) - 1) * inc if angle_max is None else angle_max,
            angle_increment=inc,
            time_increment=time_increment,
            scan_time=0.0,
            range_min=range_min,
            range_max=range_max,
            ranges=r,
            intensities=np.asarray(intensities, dtype=np.float32),
        )

    def odometry(self, t: float, x: float, y: float, yaw: float, child: str = "base_link") -> Any:
        g = self.T
        pose = g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=self.quaternion(yaw))
        zero = g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        return g[ODOMETRY](
            header=self.header(t, "odom"),
            child_frame_id=child,
            pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](
                twist=g["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
            ),
        )

    def tf(self, t: float, parent: str, child: str, x: float, y: float, yaw: float, *, z: float = 0.0,
           roll: float = 0.0) -> Any:
        g = self.T
        tr = g["geometry_msgs/msg/TransformStamped"](
            header=self.header(t, parent),
            child_frame_id=child,
            transform=g["geometry_msgs/msg/Transform"](
                translation=g["geometry_msgs/msg/Vector3"](x=x, y=y, z=z), rotation=self.quaternion(yaw, roll)
            ),
        )
        return g[TF](transforms=[tr])


def write_bag(path: Path, messages: list[tuple[str, str, float, Any]], *, ros1: bool, storage: str = "mcap") -> Path:
    """Write ``(topic, msgtype, log time s, message)`` into a ROS 1 ``.bag`` or a ROS 2 bag
    folder (``storage`` "mcap" or "sqlite3"); returns the path to read."""
    msgs = Msgs(ros1)
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
    conns: dict[str, Any] = {}
    with writer:
        for topic, msgtype, t, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=msgs.ts)
            data = msgs.ts.serialize_ros1(msg, msgtype) if ros1 else msgs.ts.serialize_cdr(msg, msgtype)
            writer.write(conns[topic], round(t * 1e9), data)
    return path
