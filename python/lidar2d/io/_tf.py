"""The transform tree of a ROS bag (``/tf``, ``/tf_static``), reduced to what a 2D log needs.

Frames follow REP 103 (x forward, y left, z up) and REP 105 (``map -> odom -> base_link``).
Each child frame has one parent; an edge is static when it came from ``/tf_static`` or never
changed on ``/tf`` (ROS 1's ``static_transform_publisher`` repeats itself there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import FloatArray
from ..errors import InvalidInputError
from ..se2 import compose

#: A laser plane tilted more than this from the base frame's (deg) is not a 2D scan in it.
MAX_TILT_DEG = 10.0


def quaternion_matrix(qx: float, qy: float, qz: float, qw: float) -> FloatArray:
    """The 3x3 rotation of a quaternion (normalised first; a zero quaternion is invalid)."""
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion ({qx}, {qy}, {qz}, {qw}) is not a rotation")
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_of(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Rotation about z (rad) of quaternions (arrays or floats)."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@dataclass
class _Edge:
    parent: str
    static: bool
    times: list[float] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)  # x y z qx qy qz qw

    def constant(self) -> bool:
        return self.static or all(v == self.values[0] for v in self.values)


@dataclass(frozen=True)
class PlanarMount:
    """A sensor's pose in a base frame, projected on the base frame's plane.

    Attributes:
        pose: ``(x, y, theta)`` m, m, rad.
        mirrored: the sensor is upside down (rolled by 180 deg): its beam angles must be
            negated for ``pose`` to hold.
    """

    pose: FloatArray
    mirrored: bool


class TransformTree:
    """The frames and transforms of a bag; ``add`` them as they are read."""

    def __init__(self) -> None:
        self._edges: dict[str, _Edge] = {}

    def add(self, stamp: float, parent: str, child: str, value: tuple[float, ...], static: bool) -> None:
        """Record the transform ``parent -> child`` (translation m, quaternion) at ``stamp`` s."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        edge = self._edges.get(child)
        if edge is None:
            edge = self._edges[child] = _Edge(parent, static)
        elif edge.parent != parent:
            raise InvalidInputError(
                f"frame {child!r} has two parents in the transforms: {edge.parent!r} and {parent!r}"
            )
        if static:  # a latched transform: the last one published holds
            edge.static = True
            edge.times, edge.values = [stamp], [value]
        else:
            edge.times.append(stamp)
            edge.values.append(value)

    def __bool__(self) -> bool:
        return bool(self._edges)

    def describe(self) -> str:
        """The edges as ``parent -> child`` (static ones marked), for error messages."""
        if not self._edges:
            return "no transforms"
        return ", ".join(
            f"{e.parent} -> {c}{' (static)' if e.static else ''}" for c, e in sorted(self._edges.items())
        )

    def has_frame(self, frame: str) -> bool:
        frame = frame.lstrip("/")
        return frame in self._edges or any(e.parent == frame for e in self._edges.values())

    def _chain(self, ancestor: str, frame: str) -> list[tuple[str, _Edge]] | None:
        """Edges from ``ancestor`` down to ``frame`` (child, edge), or None if not related."""
        chain: list[tuple[str, _Edge]] = []
        f = frame
        while f != ancestor:
            edge = self._edges.get(f)
            if edge is None or len(chain) > len(self._edges):
                return None
            chain.append((f, edge))
            f = edge.parent
        return chain[::-1]

    def _matrix(self, ancestor: str, frame: str) -> np.ndarray | None:
        """The 4x4 transform of ``frame`` in ``ancestor`` through constant edges, else None."""
        chain = self._chain(ancestor, frame)
        if chain is None or not all(e.constant() for _, e in chain):
            return None
        m = np.eye(4)
        for _, e in chain:
            x, y, z, qx, qy, qz, qw = e.values[0]
            step = np.eye(4)
            step[:3, :3] = quaternion_matrix(qx, qy, qz, qw)
            step[:3, 3] = (x, y, z)
            m = m @ step
        return m

    def static_offset(self, parent: str, frame: str) -> FloatArray | None:
        """Planar ``(x, y, yaw)`` of ``frame`` in ``parent`` through constant edges, or None."""
        parent, frame = parent.lstrip("/"), frame.lstrip("/")
        if parent == frame:
            return np.zeros(3)
        m = self._matrix(parent, frame)
        if m is None:
            return None
        return np.array([m[0, 3], m[1, 3], math.atan2(m[1, 0], m[0, 0])])

    def mount(self, base: str, sensor: str) -> PlanarMount | None:
        """The planar mount of ``sensor`` on ``base`` through constant edges, or None when
        the tree does not link them. Raises when the sensor's plane is not the base's."""
        base, sensor = base.lstrip("/"), sensor.lstrip("/")
        if base == sensor:
            return PlanarMount(np.zeros(3), False)
        m = self._matrix(base, sensor)
        if m is None:
            return None
        z = m[2, 2]  # the sensor's z axis along the base's
        if abs(z) < math.cos(math.radians(MAX_TILT_DEG)):
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, abs(z)))))
            raise InvalidInputError(
                f"the transform {base} -> {sensor} tilts the scan plane by {tilt:.1f} deg "
                f"(more than {MAX_TILT_DEG:.0f} deg): not a 2D scan in the {base} plane"
            )
        # Upside down, the sensor's x-y block is a reflection [[c, s], [s, -c]]: a beam at
        # angle a points at yaw - a in the base frame.
        return PlanarMount(np.array([m[0, 3], m[1, 3], math.atan2(m[1, 0], m[0, 0])]), bool(z < 0))

    def odometry(self, base: str, root: str = "odom") -> tuple[str, FloatArray, FloatArray] | None:
        """Odometry of ``base`` from the transforms: ``(odom frame, times (M,), poses (M, 3))``.

        The chain goes up from ``base`` to the frame named ``root`` (REP 105), or to the top of
        the tree when there is none, and must hold exactly one changing edge; the poses are
        taken at that edge's stamps. None when ``base`` has no changing ancestor edge.
        """
        base = base.lstrip("/")
        up: list[tuple[str, _Edge]] = []
        f = base
        while f in self._edges and f != root and len(up) <= len(self._edges):
            up.append((f, self._edges[f]))
            f = self._edges[f].parent
        top = f
        dynamic = [(c, e) for c, e in up if not e.constant()]
        if not dynamic:
            return None
        if len(dynamic) > 1:
            names = ", ".join(f"{e.parent} -> {c}" for c, e in dynamic)
            raise InvalidInputError(
                f"the transforms from {top} to {base} change along more than one edge ({names}); "
                "give the odometry topic (nav_msgs/Odometry) instead"
            )
        child, edge = dynamic[0]
        above = self.static_offset(top, edge.parent)
        below = self.static_offset(child, base)
        assert above is not None and below is not None  # constant edges by construction
        v = np.array(edge.values, dtype=np.float64).reshape(-1, 7)
        poses = np.column_stack([v[:, 0], v[:, 1], yaw_of(v[:, 3], v[:, 4], v[:, 5], v[:, 6])])
        return top, np.array(edge.times), compose(compose(above, poses), below)

