"""Writing a run as a ROS 2 bag in MCAP storage, for Foxglove, RViz (``ros2 bag play``) and
any rosbags reader.

Frames follow REP 103 and REP 105: ``map -> odom -> base_link -> laser``. The map follows
nav2's map_server: ``nav_msgs/OccupancyGrid`` in ``map``, 0 free, 100 occupied, -1 unknown
(the trinary thresholds of ``map.pgm``), row 0 at the origin, published latched
(transient local) like ``/tf_static``. Message types are ROS 2 Humble's.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array
from ..errors import InvalidInputError
from ..scan import BeamStatus
from ..se2 import between, compose, inverse
from . import _cdr
from ._rosbags import rosbags_module

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
PATH = "nav_msgs/msg/Path"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"


@dataclass(frozen=True)
class Frames:
    """The frame names of a bag (REP 105)."""

    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"
    laser: str = "laser"


def odom_in_map(base_in_map: Any, base_in_odom: Any) -> FloatArray:
    """``(N, 3)`` poses of the odom frame in the map frame: ``map_T_base ⊕ (odom_T_base)^-1``,
    the transform a SLAM node publishes (REP 105)."""
    m = as_float_array(base_in_map, "base_in_map", 2)
    o = as_float_array(base_in_odom, "base_in_odom", 2)
    return compose(m, inverse(o))


class RosbagWriter:
    """A ROS 2 bag (MCAP storage) being written; use it as a context manager.

    Args:
        path: the bag folder to create (it must not exist); it will hold ``<name>.mcap`` and
            ``metadata.yaml``.
        frames: frame names.

    Times are seconds on the run's clock (the scans' times); every method stamps messages
    with them and writes them at that log time.
    """

    def __init__(self, path: str | os.PathLike[str], frames: Frames = Frames()) -> None:
        rosbag2 = rosbags_module("rosbag2")
        typesys = rosbags_module("typesys")
        self.folder = Path(path)
        self.frames = frames
        self._ts = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
        self._T = self._ts.types
        self._writer = rosbag2.Writer(self.folder, version=9, storage_plugin=rosbag2.StoragePlugin.MCAP)
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        """Messages written per topic."""

    def __enter__(self) -> RosbagWriter:
        self._writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self._writer.close()

    # -- plumbing ----------------------------------------------------------------------------

    def _connection(self, topic: str, msgtype: str, latched: bool) -> Any:
        conn = self._connections.get(topic)
        if conn is None:
            qos = (self._latched_qos(),) if latched else ()
            conn = self._writer.add_connection(topic, msgtype, typestore=self._ts, offered_qos_profiles=qos)
            self._connections[topic] = conn
        return conn

    @staticmethod
    def _latched_qos() -> Any:
        i = rosbags_module("interfaces")
        zero = i.QosTime(0, 0)
        return i.Qos(
            i.QosHistory.KEEP_LAST, 1, i.QosReliability.RELIABLE, i.QosDurability.TRANSIENT_LOCAL,
            zero, zero, i.QosLiveliness.AUTOMATIC, zero, False,
        )

    def write_raw(self, topic: str, msgtype: str, t: float, data: bytes, *, latched: bool = False) -> None:
        """Write a serialised (CDR) message at ``t`` s."""
        self._writer.write(self._connection(topic, msgtype, latched), round(t * 1e9), data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _write(self, topic: str, msgtype: str, t: float, msg: Any, *, latched: bool = False) -> None:
        self.write_raw(topic, msgtype, t, bytes(self._ts.serialize_cdr(msg, msgtype)), latched=latched)

    def _header(self, t: float, frame: str) -> Any:
        sec, nsec = _cdr.stamp(t)
        return self._T["std_msgs/msg/Header"](stamp=self._T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)

    def _pose(self, x: float, y: float, yaw: float) -> Any:
        g = self._T
        return g["geometry_msgs/msg/Pose"](
            position=g["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw)),
        )

    # -- topics --------------------------------------------------------------------------------

    def scans(
        self,
        times: Any,
        ranges: Any,
        angles: Any,
        *,
        min_range: float,
        max_range: float,
        beam_times: Any = None,
        intensities: Any = None,
        beam_status: Any = None,
        topic: str = "/scan",
    ) -> None:
        """``sensor_msgs/LaserScan`` per scan in the laser frame: ranges as float32, ``+inf``
        for no return, and REP 117's ``-inf`` / NaN back where ``beam_status`` says so."""
        t = as_float_array(times, "times", 1)
        r = np.asarray(ranges, dtype=np.float32)
        a = as_float_array(angles, "angles", 1)
        if r.shape != (t.shape[0], a.shape[0]):
            raise InvalidInputError(f"ranges must have shape {(t.shape[0], a.shape[0])}, got {r.shape}")
        step = float(a[1] - a[0]) if a.shape[0] > 1 else 0.0
        if a.shape[0] > 2 and not np.allclose(np.diff(a), step, rtol=0, atol=1e-9):
            raise InvalidInputError("a LaserScan needs evenly spaced beam angles")
        if beam_status is not None:
            r = r.copy()
            r[np.asarray(beam_status) == BeamStatus.TOO_CLOSE] = -np.inf
            r[np.asarray(beam_status) == BeamStatus.INVALID] = np.nan
        increment = 0.0
        if beam_times is not None:
            bt = np.asarray(beam_times, dtype=np.float64)
            if bt.shape[0] > 1 and np.allclose(np.diff(bt), bt[1] - bt[0], atol=1e-9) and bt[0] == 0.0:
                increment = float(bt[1] - bt[0])
        period = float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.0
        inten = None if intensities is None else np.asarray(intensities, dtype=np.float32)
        geometry = (float(a[0]), float(a[-1]), step, increment, period, float(min_range), float(max_range))
        for k, data in enumerate(_cdr.laser_scans(t, r, self.frames.laser, geometry, inten)):
            self.write_raw(topic, LASER_SCAN, t[k], data)

    def odometry(self, times: Any, poses: Any, *, topic: str = "/odom") -> None:
        """``nav_msgs/Odometry`` of the base frame in the odom frame; the twist (base frame) is
        the difference of consecutive poses."""
        t = as_float_array(times, "times", 1)
        p = as_float_array(poses, "poses", 2)
        step = between(p[:-1], p[1:])
        dt = np.diff(t)
        vel = np.vstack([np.zeros(3), step / np.where(dt > 0, dt, np.inf)[:, None]])
        f = self.frames
        for k, data in enumerate(_cdr.odometries(t, p, vel, f.odom, f.base)):
            self.write_raw(topic, ODOMETRY, t[k], data)

    def transforms(self, times: Any, base_in_odom: Any, odom_in_map: Any = None) -> None:
        """``/tf`` at each time: ``odom -> base_link`` and, when given, ``map -> odom``."""
        t = as_float_array(times, "times", 1)
        base = as_float_array(base_in_odom, "base_in_odom", 2)
        odom = None if odom_in_map is None else as_float_array(odom_in_map, "odom_in_map", 2)
        f = self.frames
        chain = [(f.odom, f.base, base)] if odom is None else [(f.map, f.odom, odom), (f.odom, f.base, base)]
        for k, data in enumerate(_cdr.tf_messages(t, chain)):
            self.write_raw("/tf", TF_MESSAGE, t[k], data)

    def mount(self, t: float, mount: Any) -> None:
        """``/tf_static``: ``base_link -> laser`` (latched)."""
        pose = np.asarray(mount, dtype=np.float64).reshape(1, 3)
        data = _cdr.tf_messages(np.array([t]), [(self.frames.base, self.frames.laser, pose)])[0]
        self.write_raw("/tf_static", TF_MESSAGE, t, data, latched=True)

    def path(self, topic: str, t: float, times: Any, poses: Any, frame: str) -> None:
        """A ``nav_msgs/Path`` stamped ``t``: a pose per row of ``poses`` at ``times``."""
        tt = as_float_array(times, "times", 1)
        p = as_float_array(poses, "poses", 2)
        self.write_raw(topic, PATH, t, _cdr.path(tt, p, t, frame))

    def grid(self, t: float, grid: Any, *, topic: str = "/map") -> None:
        """The :class:`~lidar2d.OccupancyGrid` as a latched ``nav_msgs/OccupancyGrid`` in the map
        frame: the cells of :meth:`~lidar2d.OccupancyGrid.image` (map.pgm) as 100 / 0 / -1."""
        g = self._T
        img = grid.image()[::-1]  # row 0 at the origin, the lowest y
        data = np.full(img.shape, -1, dtype=np.int8)
        data[img == 0] = 100
        data[img == 254] = 0
        x0, y0, yaw0 = (float(v) for v in grid.origin_pose)
        info = g["nav_msgs/msg/MapMetaData"](
            map_load_time=self._header(t, "").stamp,
            resolution=float(np.float32(1.0 / grid.resolution)),
            width=int(img.shape[1]),
            height=int(img.shape[0]),
            origin=self._pose(x0, y0, yaw0),
        )
        msg = g[OCCUPANCY_GRID](header=self._header(t, self.frames.map), info=info, data=data.reshape(-1))
        self._write(topic, OCCUPANCY_GRID, t, msg, latched=True)

    def markers(self, topic: str, t: float, markers: list[_cdr.Marker], frame: str) -> None:
        """A ``visualization_msgs/MarkerArray`` stamped ``t`` in ``frame``."""
        self.write_raw(topic, MARKER_ARRAY, t, _cdr.marker_array(markers, t, frame))


def staged_bag(path: str | os.PathLike[str], force: bool = False) -> Any:
    """A staging context for a bag folder: yields a path that does not exist yet, renamed to
    ``path`` when the block succeeds (see :func:`lidar2d._atomic.staged_directory`)."""
    from .._atomic import staged_directory

    return staged_directory(path, force=force, create=False)
