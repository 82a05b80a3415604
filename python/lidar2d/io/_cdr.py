"""CDR (little-endian) encodings of the two message types a run writes by the thousand:
``visualization_msgs/MarkerArray`` and ``nav_msgs/Path`` (ROS 2 Humble definitions).

rosbags serialises them from nested Python objects, 0.25 ms per marker on this machine (the
paper mission has 30 markers a frame, 45,000 in all: 11 s); packing the bytes directly takes
a few microseconds a marker. The tests check every byte against rosbags' ``serialize_cdr``.
"""

from __future__ import annotations

import functools
import math
import struct
from dataclasses import dataclass, field

import numpy as np

_HEADER = b"\x00\x01\x00\x00"  # CDR, little endian, no options

ARROW, CUBE, CYLINDER, LINE_STRIP, TEXT_VIEW_FACING = 0, 1, 3, 4, 9
ADD, DELETEALL = 0, 3


@dataclass(frozen=True)
class Marker:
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
    points: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)
    text: str = ""
    action: int = ADD


class _Buffer:
    """Bytes after the encapsulation header, aligned as CDR wants (offsets from its end)."""

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER]
        self.size = 0

    def _put(self, data: bytes) -> None:
        self.parts.append(data)
        self.size += len(data)

    def align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self._put(b"\x00" * pad)

    def pack(self, fmt: str, *values: float | int, align: int) -> None:
        self.align(align)
        self._put(struct.pack("<" + fmt, *values))

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        self.pack("I", len(data), align=4)
        self._put(data)

    def raw(self, data: bytes, align: int) -> None:
        self.align(align)
        self._put(data)

    def header(self, sec: int, nanosec: int, frame: str) -> None:
        self.pack("iI", sec, nanosec, align=4)
        self.string(frame)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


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


def marker_array(markers: list[Marker], t: float, frame: str) -> bytes:
    """A ``visualization_msgs/MarkerArray`` of ``markers``, all stamped ``t`` s in ``frame``."""
    sec, nsec = stamp(t)
    name = frame.encode("utf-8") + b"\x00"
    parts = [_HEADER, struct.pack("<I", len(markers))]
    pos = 4
    empty = b"\x00"
    for m in markers:
        ns = m.ns.encode("utf-8") + b"\x00"
        text = m.text.encode("utf-8") + b"\x00"
        layout, end = _marker_layout(pos, len(name), len(ns), len(m.points), len(text))
        x, y, z, yaw = m.pose
        parts.append(layout.pack(
            sec, nsec, len(name), name, len(ns), ns, m.id, m.type, m.action,
            x, y, z, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw), *m.scale, *m.color,
            0, 0, False, len(m.points), *(v for pt in m.points for v in pt), 0,
            1, empty, 0, 0, 1, empty, 1, empty, 0, 0,
            len(text), text, 1, empty, 1, empty, 0, False,
        ))
        pos = end
    return b"".join(parts)


def path(times: np.ndarray, poses: np.ndarray, t: float, frame: str) -> bytes:
    """A ``nav_msgs/Path`` in ``frame`` stamped ``t`` s: a ``PoseStamped`` per row of
    ``poses (N, 3)`` ``(x, y, yaw)`` at ``times (N,)`` s."""
    sec, nsec = stamp(t)
    buf = _Buffer()
    buf.header(sec, nsec, frame)
    buf.pack("I", len(times), align=4)
    if len(times) == 0:
        return buf.bytes()
    ns = np.round(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)
    half = 0.5 * np.asarray(poses[:, 2], dtype=np.float64)
    quat = np.column_stack([poses[:, 0], poses[:, 1], np.zeros((len(ns), 3)), np.sin(half), np.cos(half)])
    buf.header(int(ns[0] // 1_000_000_000), int(ns[0] % 1_000_000_000), frame)
    buf.pack("7d", *quat[0], align=8)
    # The first record ends 8-aligned, so every later one has the same layout (one frame
    # name): int32 sec, uint32 nanosec, the string, padding to 8, 7 float64.
    name = frame.encode("utf-8") + b"\x00"
    pad = -(12 + len(name)) % 8
    fields = [("sec", "<i4"), ("nanosec", "<u4"), ("len", "<u4"), ("name", f"V{len(name)}")]
    rows = np.zeros(len(ns) - 1, dtype=np.dtype([*fields, *([("pad", f"V{pad}")] if pad else []), ("pose", "<f8", 7)]))
    rows["sec"] = ns[1:] // 1_000_000_000
    rows["nanosec"] = ns[1:] % 1_000_000_000
    rows["len"] = len(name)
    rows["name"] = np.frombuffer(name, dtype=f"V{len(name)}")[0]
    rows["pose"] = quat[1:]
    buf.raw(rows.tobytes(), align=1)
    return buf.bytes()
