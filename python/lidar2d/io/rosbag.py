"""Reader of ROS bags: ROS 1 ``.bag`` and ROS 2 (sqlite3 ``.db3`` or MCAP), through ``rosbags``.

A bag becomes a :class:`LaserLog`: the ``sensor_msgs/LaserScan`` messages of one topic make
the scans; odometry comes from a ``nav_msgs/Odometry`` topic or from ``/tf``
(``odom -> base_frame``, REP 105), checked for implausible messages
(:func:`~lidar2d.io.odometry.check_odometry`) and interpolated at each scan's stamp; the
laser's mount on the robot comes from ``/tf_static`` (or unchanging ``/tf``) transforms from
the base frame to the scan's ``frame_id``. Frames follow REP 103: x forward, y left, z up.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import as_pose
from ..errors import InputWarning, InvalidInputError, Lidar2dError
from ..scan import BeamStatus, beam_status_of, check_angle_max
from ..se2 import compose
from ._rosbags import rosbags_module, stamp_seconds
from ._tf import TransformTree, yaw_of
from .laserlog import LaserLog
from .odometry import OdometryCheck, check_odometry, odometry_at

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_TOPICS = ("/tf", "/tf_static")


def is_rosbag(path: str | os.PathLike[str]) -> bool:
    """True for a ROS 1 bag, a ROS 2 bag folder, an ``.mcap`` or a rosbag2 ``.db3`` file
    (recognised by name and, for files, by their first bytes)."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    try:
        with p.open("rb") as fh:
            head = fh.read(16)
    except OSError:
        return p.suffix in (".bag", ".mcap", ".db3")
    return head.startswith((b"#ROSBAG V2.0", b"\x89MCAP")) or (p.suffix == ".db3" and head.startswith(b"SQLite format 3"))


@dataclass
class _Scans:
    """The LaserScan messages read so far, and the layout of the first one."""

    topic: str
    where: str  # "<bag>: <topic>", for messages
    stamps: list[float] = field(default_factory=list)
    log_times: list[float] = field(default_factory=list)
    ranges: list[np.ndarray] = field(default_factory=list)
    intensities: list[np.ndarray] = field(default_factory=list)
    layout: tuple[Any, ...] | None = None
    frame: str = ""

    def add(self, msg: Any, log_time: float) -> None:
        layout = (
            len(msg.ranges), float(msg.angle_min), float(msg.angle_increment), float(msg.time_increment),
            float(msg.range_min), float(msg.range_max),
        )
        if self.layout is None:
            if layout[0] == 0:
                raise _MessageError("has no ranges")
            if not all(math.isfinite(v) for v in layout[1:]) or layout[2] == 0.0:
                raise _MessageError(f"has a non-finite or zero beam geometry {layout[1:]}")
            self.layout, self.frame = layout, msg.header.frame_id.lstrip("/")
            check_angle_max(layout[1], layout[2], float(msg.angle_max), layout[0], f"{self.where} message 0")
        elif layout != self.layout:
            names = ("beams", "angle_min", "angle_increment", "time_increment", "range_min", "range_max")
            diff = ", ".join(f"{n} {a} (message 0: {b})" for n, a, b in zip(names, layout, self.layout) if a != b)
            raise _MessageError(f"changes the scan layout: {diff}; lidar2d needs one layout per log")
        if msg.header.frame_id.lstrip("/") != self.frame:
            raise _MessageError(f"is in frame {msg.header.frame_id!r}, message 0 in {self.frame!r}")
        self.stamps.append(stamp_seconds(msg.header.stamp))
        self.log_times.append(log_time)
        self.ranges.append(msg.ranges)
        self.intensities.append(msg.intensities)


@dataclass
class _Odometry:
    topic: str
    child: str = ""
    stamps: list[float] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)  # x y qx qy qz qw

    def add(self, msg: Any) -> None:
        k = len(self.stamps)
        child = msg.child_frame_id.lstrip("/")
        if k == 0:
            self.child = child
        elif child != self.child:
            raise _MessageError(f"is for child frame {child!r}, message 0 for {self.child!r}")
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.stamps.append(stamp_seconds(msg.header.stamp))
        self.values.append((p.x, p.y, q.x, q.y, q.z, q.w))


class _MessageError(Exception):
    """A bad message; the text says what is wrong with it."""


def _odometry_topic(path: Path, topics: dict[str, tuple[str, int]], given: str | None, listing: str) -> str | None:
    """The odometry topic: ``given`` (checked to be Odometry unless it is /tf), else the
    bag's only nav_msgs/Odometry topic, else None (odometry from /tf, if it has any)."""
    if given is not None:
        if given not in TF_TOPICS:
            _check_type(path, topics, given, ODOMETRY, listing)
        return given
    candidates = sorted(t for t, (ty, _) in topics.items() if ty == ODOMETRY)
    if len(candidates) > 1:
        raise InvalidInputError(
            f"{path}: several {ODOMETRY} topics ({', '.join(candidates)}); pass odom_topic "
            f"(--odom-topic). The bag's topics: {listing}"
        )
    return candidates[0] if candidates else None


def _read_messages(
    path: Path, reader: Any, topics: dict[str, tuple[str, int]], scans: _Scans, odom: _Odometry | None, tree: TransformTree
) -> None:
    """Reads the scans, the odometry and the transforms of the bag into ``scans``, ``odom``
    and ``tree``; a bad message raises InvalidInputError naming its topic and number."""
    wanted = {scans.topic, *TF_TOPICS} | ({odom.topic} if odom else set())
    for topic, index, log_time, msg in _messages(path, reader, wanted):
        try:
            if topic == scans.topic:
                scans.add(msg, log_time)
            elif odom is not None and topic == odom.topic:
                odom.add(msg)
            elif topics[topic][0] == TF_MESSAGE:
                for tr in msg.transforms:
                    t, r = tr.transform.translation, tr.transform.rotation
                    tree.add(
                        stamp_seconds(tr.header.stamp), tr.header.frame_id, tr.child_frame_id,
                        (t.x, t.y, t.z, r.x, r.y, r.z, r.w), static=topic == "/tf_static",
                    )
        except _MessageError as exc:
            raise InvalidInputError(f"{path}: {topic} message {index} {exc}") from None
        except Lidar2dError as exc:
            raise InvalidInputError(f"{path}: {topic} message {index}: {exc}") from None
        except (AttributeError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{path}: {topic} message {index} is malformed: {exc}") from None


def read_rosbag(
    path: str | os.PathLike[str],
    *,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    base_frame: str = "base_link",
    odometry: bool = True,
    mount: Any = None,
) -> LaserLog:
    """Read a ROS 1 or ROS 2 bag into a :class:`LaserLog`.

    Args:
        path: a ROS 1 ``.bag``, a ROS 2 bag folder (``metadata.yaml``), or one ``.mcap`` or
            ``.db3`` file of a ROS 2 bag.
        scan_topic: the ``sensor_msgs/LaserScan`` topic; by default the bag's only one.
        odom_topic: a ``nav_msgs/Odometry`` topic, or ``"/tf"`` for the transforms from the
            odom frame to ``base_frame``; by default the bag's only Odometry topic, else
            ``/tf`` when it holds such transforms, else no odometry.
        base_frame: the robot frame (REP 105) whose poses the odometry gives and on which
            the laser's mount is looked up.
        odometry: False reads no odometry (scan matching alone).
        mount: the laser's pose ``(x, y, theta)`` on ``base_frame`` (m, rad), for bags whose
            transforms do not hold it; by default it comes from the transforms.

    Returns:
        The log: ``times`` are the scans' header stamps (s; the time of each scan's first
        beam), ``ranges`` hold ``+inf`` for REP 117's ``+inf``, ``-inf`` and NaN, told apart
        by ``beam_status``; ``intensities`` when the scans have them; ``beam_times`` from
        ``time_increment`` (deskewing); ``odometry`` the odom-frame pose of ``base_frame`` at
        each scan, from the plausible messages only (``odometry_dropped`` counts the
        others); ``mount`` the laser on ``base_frame``. Without odometry and without a
        transform to the scan frame, the scan frame is the robot frame (mount zero).
        ``extra`` holds the odometry messages as read (``odom_times (M,)`` s, ``odom_poses
        (M, 3)``, ``odom_implausible (M,)`` bool) and the names read (``scan_topic``,
        ``odom_topic``, ``scan_frame``, ``base_frame``, as 0-d string arrays).

    Raises:
        InvalidInputError: the bag cannot be read (truncated, empty, not a bag), a topic is
            missing, ambiguous or of the wrong type (the message lists the bag's topics), a
            message is malformed, stamps do not increase, or the scan frame has no transform
            to ``base_frame`` while odometry is used (pass ``mount``).
    """
    path = Path(path)
    base_frame = base_frame.lstrip("/")
    user_mount = None if mount is None else as_pose(mount, "mount")
    with _open(path) as reader:
        topics = {t: (info.msgtype or "?", info.msgcount) for t, info in reader.topics.items()}
        listing = _describe(topics)
        if not topics:
            raise InvalidInputError(f"{path}: the bag holds no topics")
        scan_topic = _pick(path, topics, scan_topic, LASER_SCAN, listing)
        if odometry:
            odom_topic = _odometry_topic(path, topics, odom_topic, listing)
        scans = _Scans(scan_topic, f"{path}: {scan_topic}")
        odom = _Odometry(odom_topic) if odometry and odom_topic not in (None, *TF_TOPICS) else None
        tree = TransformTree()
        _read_messages(path, reader, topics, scans, odom, tree)
    if not scans.stamps:
        raise InvalidInputError(f"{path}: topic {scan_topic} holds no messages")
    times = _scan_times(path, scans)
    use_tf = odometry and (odom_topic in TF_TOPICS or (odom_topic is None and tree.odometry(base_frame) is not None))
    odo_times, odo_poses, odo_topic = _odometry_messages(path, odom, tree, base_frame, use_tf)
    extra: dict[str, np.ndarray] = {}
    poses = check = None
    if odo_times is not None and odo_poses is not None:
        check = _checked(path, odo_topic, odo_times, odo_poses)
        poses = odometry_at(odo_times, odo_poses, check, times)
        extra.update(odom_times=odo_times, odom_poses=odo_poses, odom_implausible=check.implausible)
    mount_pose, mirrored, robot_frame = _mount(path, tree, base_frame, scans.frame, user_mount, poses is not None)
    assert scans.layout is not None
    n, a0, da, _, rmin, rmax = scans.layout
    angles = a0 + da * np.arange(n)
    raw = np.stack(scans.ranges).astype(np.float64)
    status = beam_status_of(raw)
    intensities = _intensities(path, scans, n)
    beam_times = _beam_times(path, scans, times)
    if mirrored:  # upside down: a beam at angle a points at mount yaw - a
        angles = -angles
    extra.update(
        scan_topic=np.array(scan_topic),
        odom_topic=np.array(odo_topic or ""),
        scan_frame=np.array(scans.frame),
        base_frame=np.array(robot_frame),
    )
    return LaserLog(
        path.name.split(".")[0] if path.is_file() else path.name,
        times=times,
        ranges=np.where(np.isfinite(raw), raw, np.inf),
        angles=angles,
        max_range=rmax,
        odometry=poses,
        min_range=rmin,
        mount=mount_pose,
        beam_times=beam_times,
        intensities=intensities,
        beam_status=status if (status > BeamStatus.NO_RETURN).any() else None,
        odometry_dropped=0 if check is None else check.count,
        extra=extra,
    )


@contextmanager
def _open(path: Path) -> Iterator[Any]:
    highlevel = rosbags_module("highlevel")
    typesys = rosbags_module("typesys")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or directory")
    try:
        reader = highlevel.AnyReader([path], default_typestore=typesys.get_typestore(typesys.Stores.ROS2_HUMBLE))
        reader.open()
    except (highlevel.AnyReaderError, *_reader_errors()) as exc:
        hint = " (an interrupted recording? `rosbag reindex` repairs ROS 1 bags)" if "index" in str(exc).lower() else ""
        raise InvalidInputError(f"{path}: not a readable ROS bag: {exc}{hint}") from None
    try:
        yield reader
    finally:
        reader.close()


def _reader_errors() -> tuple[type[Exception], ...]:
    r1 = rosbags_module("rosbag1")
    r2 = rosbags_module("rosbag2")
    return (r1.ReaderError, r2.ReaderError, KeyError, ValueError)


def _messages(path: Path, reader: Any, topics: set[str]) -> Iterator[tuple[str, int, float, Any]]:
    """``(topic, index on the topic, log time s, message)`` in log-time order."""
    highlevel = rosbags_module("highlevel")
    conns = [c for c in reader.connections if c.topic in topics]
    counts: dict[str, int] = {}
    it = reader.messages(connections=conns)
    while True:
        try:
            conn, log_time, raw = next(it)
        except StopIteration:
            return
        except (highlevel.AnyReaderError, *_reader_errors(), EOFError, OSError) as exc:
            where = ", ".join(f"{t} after {k} messages" for t, k in sorted(counts.items())) or "before any message"
            raise InvalidInputError(f"{path}: the bag is damaged ({where}): {exc}") from None
        k = counts.get(conn.topic, 0)
        counts[conn.topic] = k + 1
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:  # any decoding failure of rosbags: a truncated or foreign message
            raise InvalidInputError(f"{path}: {conn.topic} message {k} cannot be decoded as {conn.msgtype}: {exc}") from None
        yield conn.topic, k, 1e-9 * log_time, msg


def _describe(topics: dict[str, tuple[str, int]]) -> str:
    return ", ".join(f"{t} ({ty}, {n})" for t, (ty, n) in sorted(topics.items())) or "none"


def _check_type(path: Path, topics: dict[str, tuple[str, int]], topic: str, msgtype: str, listing: str) -> None:
    if topic not in topics:
        raise InvalidInputError(f"{path}: no topic {topic}; the bag's topics: {listing}")
    if topics[topic][0] != msgtype:
        raise InvalidInputError(f"{path}: topic {topic} is {topics[topic][0]}, not {msgtype}; the bag's topics: {listing}")


def _pick(path: Path, topics: dict[str, tuple[str, int]], topic: str | None, msgtype: str, listing: str) -> str:
    if topic is not None:
        _check_type(path, topics, topic, msgtype, listing)
        return topic
    found = sorted(t for t, (ty, _) in topics.items() if ty == msgtype)
    if len(found) == 1:
        return found[0]
    what = "several" if found else "no"
    raise InvalidInputError(f"{path}: {what} {msgtype} topics; pass scan_topic (--scan-topic). The bag's topics: {listing}")


def _scan_times(path: Path, scans: _Scans) -> np.ndarray:
    t = np.array(scans.stamps)
    if not t.any():
        warnings.warn(
            f"{path}: {scans.topic} has no header stamps (all zero); using the bag's receive times",
            InputWarning,
            stacklevel=3,
        )
        t = np.array(scans.log_times)
    step = np.diff(t)
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise InvalidInputError(
            f"{path}: {scans.topic} stamps do not increase: message {k} is stamped {t[k]:.9f} s, "
            f"message {k - 1} {t[k - 1]:.9f} s"
        )
    return t


def _beam_times(path: Path, scans: _Scans, times: np.ndarray) -> np.ndarray | None:
    """``i * time_increment``, unless the sweep it gives outlasts the time between scans: a
    sensor cannot do that, and deskewing with such a timing bends the scans wrongly."""
    assert scans.layout is not None
    n, dt = scans.layout[0], scans.layout[3]
    if dt == 0.0:
        return None
    sweep = abs(dt) * (n - 1)
    period = float(np.median(np.diff(times))) if len(times) > 1 else math.inf
    if sweep > 1.1 * period:
        warnings.warn(
            f"{path}: {scans.topic} time_increment {dt:g} s makes a {sweep:.3f} s sweep, longer than the "
            f"{period:.3f} s between scans: the timing is not credible, so the scans carry no beam "
            "times (no deskewing)",
            InputWarning,
            stacklevel=3,
        )
        return None
    return dt * np.arange(n)


def _odometry_messages(
    path: Path, odom: _Odometry | None, tree: TransformTree, base: str, use_tf: bool
) -> tuple[np.ndarray | None, np.ndarray | None, str | None]:
    """The odometry messages as ``(times (M,), poses (M, 3) of base, source)``, or Nones."""
    if odom is not None:
        if not odom.stamps:
            raise InvalidInputError(f"{path}: topic {odom.topic} holds no messages")
        v = np.array(odom.values, dtype=np.float64)
        with np.errstate(all="ignore"):  # corrupt values are flagged later
            poses = np.column_stack([v[:, 0], v[:, 1], yaw_of(v[:, 2], v[:, 3], v[:, 4], v[:, 5])])
        if odom.child not in ("", base):
            offset = tree.static_offset(odom.child, base)
            if offset is None:
                raise InvalidInputError(
                    f"{path}: {odom.topic} gives the pose of {odom.child!r}, and the transforms do not "
                    f"link it to the base frame {base!r} ({tree.describe()}); pass base_frame={odom.child!r}"
                )
            with np.errstate(all="ignore"):
                poses = compose(poses, offset)
        return np.array(odom.stamps), poses, odom.topic
    if not use_tf:
        return None, None, None
    found = tree.odometry(base)
    if found is None:
        raise InvalidInputError(f"{path}: /tf holds no changing transform above {base!r} ({tree.describe()})")
    _, times, poses = found
    return times, poses, "/tf"


def _checked(path: Path, topic: str | None, times: np.ndarray, poses: np.ndarray) -> OdometryCheck:
    if np.any(np.diff(times) < 0):
        k = int(np.flatnonzero(np.diff(times) < 0)[0]) + 1
        raise InvalidInputError(
            f"{path}: {topic} stamps go backwards: message {k} is stamped {times[k]:.9f} s, "
            f"message {k - 1} {times[k - 1]:.9f} s"
        )
    check = check_odometry(times, poses)
    if check.count == len(times):
        raise InvalidInputError(f"{path}: every {topic} message is implausible ({check.summary()})")
    if check.count > len(times) // 2:
        warnings.warn(f"{path}: most {topic} messages are implausible: {check.summary()}", InputWarning, stacklevel=3)
    return check


def _mount(
    path: Path, tree: TransformTree, base: str, frame: str, user: np.ndarray | None, with_odometry: bool
) -> tuple[np.ndarray, bool, str]:
    """The laser's mount, whether it is upside down, and the robot frame it is given in."""
    if user is not None:
        return user, False, base
    found = tree.mount(base, frame)
    if found is not None:
        return found.pose, found.mirrored, base
    if not with_odometry:
        return np.zeros(3), False, frame  # scan matching alone: the robot frame is the scan frame
    raise InvalidInputError(
        f"{path}: no transform from the base frame {base!r} to the scan frame {frame!r} in /tf_static "
        f"or /tf (the bag's transforms: {tree.describe()}). Give the laser's pose on the robot "
        "(mount=(x, y, theta); lidar2d slam --mount X Y THETA), the base frame (base_frame=...), "
        "or read without odometry (odometry=False; --no-odometry)"
    )


def _intensities(path: Path, scans: _Scans, beams: int) -> np.ndarray | None:
    sizes = {len(i) for i in scans.intensities}
    if sizes == {0}:
        return None
    if sizes == {beams}:
        arr = np.stack(scans.intensities).astype(np.float64)
        if np.isfinite(arr).all():
            return arr
    warnings.warn(
        f"{path}: {scans.topic} intensities are missing, non-finite or of another length than the ranges "
        "in some messages; they are left out",
        InputWarning,
        stacklevel=3,
    )
    return None
