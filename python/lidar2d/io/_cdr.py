"""CDR (little-endian) encodings of the messages a run writes by the thousand (ROS 2 Humble
definitions): ``sensor_msgs/LaserScan``, ``nav_msgs/Odometry``, ``tf2_msgs/TFMessage`` and
``nav_msgs/Path`` as numpy records (every message of a run has the same layout),
``visualization_msgs/MarkerArray`` with one ``struct`` per marker.

rosbags serialises from nested Python objects: 0.25 ms per marker and about 0.5 ms per
odometry message on this machine (the paper mission writes 45,000 markers and 1485 messages
on each of five topics: over 10 s, five times its whole pipeline). Packed here, the bag costs
a fraction of that. The tests check every byte against rosbags' ``serialize_cdr``.
"""

from __future__ import annotations

import functools
import itertools
import math
import struct
from typing import Any, NamedTuple

import numpy as np

_HEADER = b"\x00\x01\x00\x00"  # CDR, little endian, no options

ARROW, CUBE, CYLINDER, LINE_STRIP, TEXT_VIEW_FACING = 0, 1, 3, 4, 9
ADD, DELETEALL = 0, 3


class Marker(NamedTuple):
    """One ``visualization_msgs/Marker`` (planar: z and the roll/pitch are fixed).

    Attributes:
        ns, id: the marker's namespace and id (RViz replaces a marker of the same pair).
        type: ``CUBE``, ``CYLINDER``, ``LINE_STRIP``, ``ARROW``, ``TEXT_VIEW_FACING``, ...
        pose: ``(x, y, z, yaw)`` m, rad in the array's frame.
        scale: ``(x, y, z)`` m (for a line, ``x`` is its width; for text, ``z`` its height).
        color: ``(r, g, b, a)`` in [0, 1].
        points: ``(x, y, z)`` points (lines, arrows), m.
        text: the text of a ``TEXT_VIEW_FACING`` marker.
        action: ``ADD`` or ``DELETEALL``.
    """

    ns: str
    id: int
    type: int
    pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    points: tuple[tuple[float, float, float], ...] = ()
    text: str = ""
    action: int = ADD


def stamp(t: float) -> tuple[int, int]:
    """``builtin_interfaces/Time`` ``(sec, nanosec)`` of ``t`` s (ns rounded)."""
    ns = round(t * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


@functools.lru_cache(maxsize=4096)
def _marker_layout(offset: int, frame: int, ns: int, points: int, text: int) -> tuple[struct.Struct, int]:
    """The ``struct`` of one Marker starting at ``offset`` (mod 8) with strings of these byte
    lengths (NUL included) and this many points, and the offset (mod 8) after it."""
    fmt = ["<"]
    pos = offset

    def put(code: str, size: int, align: int) -> None:
        nonlocal pos
        pad = -pos % align
        fmt.append(f"{pad}x{code}" if pad else code)
        pos += pad + size

    def string(n: int) -> None:
        put("I", 4, 4)
        put(f"{n}s", n, 1)

    put("iI", 8, 4)  # header stamp
    string(frame)
    string(ns)
    put("iii", 12, 4)  # id, type, action
    put("10d", 80, 8)  # pose, scale
    put("4f", 16, 4)  # color
    put("iI?", 9, 4)  # lifetime, frame_locked
    put("I", 4, 4)  # points
    if points:
        put(f"{3 * points}d", 24 * points, 8)
    put("I", 4, 4)  # colors
    string(1)  # texture_resource
    put("iI", 8, 4)  # texture: an empty CompressedImage
    string(1)
    string(1)  # its format
    put("I", 4, 4)  # its data
    put("I", 4, 4)  # uv_coordinates
    string(text)
    string(1)  # mesh_resource
    string(1)  # mesh_file.filename
    put("I", 4, 4)  # mesh_file.data
    put("?", 1, 1)  # mesh_use_embedded_materials
    return struct.Struct("".join(fmt)), pos % 8


@functools.lru_cache(maxsize=65536)
def _cstring(text: str) -> bytes:
    """A string's CDR bytes after its length: UTF-8 and a NUL (names and labels repeat)."""
    return text.encode("utf-8") + b"\x00"


def marker_array(markers: list[Marker], t: float, frame: str) -> bytes:
    """A ``visualization_msgs/MarkerArray`` of ``markers``, all stamped ``t`` s in ``frame``."""
    sec, nsec = stamp(t)
    name = _cstring(frame)
    parts = [_HEADER, struct.pack("<I", len(markers))]
    pos = 4
    empty = b"\x00"
    for m in markers:
        ns, text = _cstring(m.ns), _cstring(m.text)
        layout, end = _marker_layout(pos, len(name), len(ns), len(m.points), len(text))
        x, y, z, yaw = m.pose
        parts.append(layout.pack(
            sec, nsec, len(name), name, len(ns), ns, m.id, m.type, m.action,
            x, y, z, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw), *m.scale, *m.color,
            0, 0, False, len(m.points), *itertools.chain.from_iterable(m.points), 0,
            1, empty, 0, 0, 1, empty, 1, empty, 0, 0,
            len(text), text, 1, empty, 1, empty, 0, False,
        ))
        pos = end
    return b"".join(parts)


class Layout:
    """The fixed layout of a message whose strings and sequences have the same length in
    every message: numpy record fields with CDR's alignment padding (offsets count from the
    end of the 4-byte encapsulation header)."""

    def __init__(self) -> None:
        self.fields: list[tuple[str, Any]] = []
        self.constants: dict[str, bytes] = {}
        self.size = 0

    def add(self, name: str, dtype: str, count: int | None = None) -> None:
        """A field of ``dtype`` (e.g. ``"<f8"``), an array of ``count`` when given, aligned to
        the size of one value."""
        item = np.dtype(dtype).itemsize
        pad = -self.size % item
        if pad:
            self.fields.append((f"_pad{len(self.fields)}", f"V{pad}"))
        self.fields.append((name, dtype if count is None else (dtype, (count,))))
        self.size += pad + item * (1 if count is None else count)

    def string(self, name: str, text: str) -> None:
        """A string field holding ``text`` in every message."""
        data = text.encode("utf-8") + b"\x00"
        self.add(f"{name}_len", "<u4")
        self.constants[f"{name}_len"] = struct.pack("<I", len(data))
        self.fields.append((name, f"V{len(data)}"))
        self.constants[name] = data
        self.size += len(data)

    def header(self, name: str, frame: str) -> None:
        """A ``std_msgs/Header``: ``<name>_sec``, ``<name>_nanosec`` and the frame."""
        self.add(f"{name}_sec", "<i4")
        self.add(f"{name}_nanosec", "<u4")
        self.string(f"{name}_frame", frame)

    def records(self, n: int) -> np.ndarray:
        """``n`` zeroed records with the constant fields filled."""
        rows = np.zeros(n, dtype=np.dtype(self.fields))
        for name, data in self.constants.items():
            rows[name] = np.frombuffer(data, dtype=rows.dtype[name])[0]
        return rows


def messages(rows: np.ndarray) -> list[bytes]:
    """The CDR bytes of each record."""
    blob = rows.tobytes()
    size = rows.dtype.itemsize
    return [_HEADER + blob[i * size : (i + 1) * size] for i in range(rows.shape[0])]


def set_stamps(rows: np.ndarray, name: str, times: np.ndarray) -> None:
    """Fill ``<name>_sec`` and ``<name>_nanosec`` from ``times`` (s, ns rounded)."""
    ns = np.round(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)
    rows[f"{name}_sec"] = ns // 1_000_000_000
    rows[f"{name}_nanosec"] = ns % 1_000_000_000


def _quaternions(yaw: np.ndarray) -> np.ndarray:
    """``(N, 4)`` (x, y, z, w) of rotations about z."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(half)
    return np.column_stack([z, z, np.sin(half), np.cos(half)])


def laser_scans(
    times: np.ndarray, ranges: np.ndarray, frame: str, geometry: tuple[float, ...], intensities: np.ndarray | None
) -> list[bytes]:
    """``sensor_msgs/LaserScan`` per row of ``ranges (N, B)`` (float32) stamped ``times``;
    ``geometry`` is (angle_min, angle_max, angle_increment, time_increment, scan_time,
    range_min, range_max); ``intensities`` ``(N, B)`` or None (empty)."""
    n, beams = ranges.shape
    lay = Layout()
    lay.header("h", frame)
    lay.add("geometry", "<f4", 7)
    lay.add("n", "<u4")
    lay.add("ranges", "<f4", beams)
    lay.add("m", "<u4")
    m = 0 if intensities is None else beams
    if m:
        lay.add("intensities", "<f4", m)
    rows = lay.records(n)
    set_stamps(rows, "h", times)
    rows["geometry"] = geometry
    rows["n"] = beams
    rows["ranges"] = ranges
    rows["m"] = m
    if m:
        rows["intensities"] = intensities
    return messages(rows)


def odometries(times: np.ndarray, poses: np.ndarray, twists: np.ndarray, frame: str, child: str) -> list[bytes]:
    """``nav_msgs/Odometry`` per row of ``poses (N, 3)`` and body-frame ``twists (N, 3)``
    ``(vx, vy, wz)``, zero covariances."""
    lay = Layout()
    lay.header("h", frame)
    lay.string("child", child)
    lay.add("pose", "<f8", 7)
    lay.add("pose_cov", "<f8", 36)
    lay.add("twist", "<f8", 6)
    lay.add("twist_cov", "<f8", 36)
    rows = lay.records(len(times))
    set_stamps(rows, "h", times)
    rows["pose"][:, :2] = poses[:, :2]
    rows["pose"][:, 3:] = _quaternions(poses[:, 2])
    rows["twist"][:, :2] = twists[:, :2]
    rows["twist"][:, 5] = twists[:, 2]
    return messages(rows)


def tf_messages(times: np.ndarray, chain: list[tuple[str, str, np.ndarray]]) -> list[bytes]:
    """``tf2_msgs/TFMessage`` per time holding one transform per ``(parent, child, poses
    (N, 3))`` of ``chain``, each stamped with the message's time."""
    lay = Layout()
    lay.add("count", "<u4")
    for k, (parent, child, _) in enumerate(chain):
        lay.header(f"h{k}", parent)
        lay.string(f"child{k}", child)
        lay.add(f"tf{k}", "<f8", 7)
    rows = lay.records(len(times))
    rows["count"] = len(chain)
    for k, (_, _, poses) in enumerate(chain):
        set_stamps(rows, f"h{k}", times)
        rows[f"tf{k}"][:, :2] = poses[:, :2]
        rows[f"tf{k}"][:, 3:] = _quaternions(poses[:, 2])
    return messages(rows)


def path(times: np.ndarray, poses: np.ndarray, t: float, frame: str) -> bytes:
    """A ``nav_msgs/Path`` in ``frame`` stamped ``t`` s: a ``PoseStamped`` per row of
    ``poses (N, 3)`` ``(x, y, yaw)`` at ``times (N,)`` s."""
    head = Layout()
    head.header("h", frame)
    head.add("count", "<u4")
    first = head.records(1)
    set_stamps(first, "h", np.array([t]))
    first["count"] = len(times)
    out = [_HEADER, first.tobytes()]
    if len(times):
        # Each PoseStamped: a header, then 7 float64 aligned to 8. The first starts where the
        # path's header ended (4-aligned); it ends 8-aligned, and so does every one after it.
        lead = Layout()
        lead.size = head.size
        lead.header("h", frame)
        lead.add("pose", "<f8", 7)
        rest = Layout()
        rest.header("h", frame)
        rest.add("pose", "<f8", 7)
        quat = _quaternions(poses[:, 2])
        for lay, sl in ((lead, slice(0, 1)), (rest, slice(1, None))):
            rows = lay.records(len(times[sl]))
            set_stamps(rows, "h", times[sl])
            rows["pose"][:, :2] = poses[sl, :2]
            rows["pose"][:, 3:] = quat[sl]
            out.append(rows.tobytes())
    return b"".join(out)
