"""A :class:`SimulationLog` in a ROS bag: scans, odometry, transforms, the true and odometry
paths, and the ground truth as markers (``/truth``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..io._cdr import ARROW, CUBE, CYLINDER, DELETEALL, LINE_STRIP, TEXT_VIEW_FACING, Marker
from ..io.rosbag_writer import RosbagWriter, odom_in_map
from ..se2 import compose

if TYPE_CHECKING:
    from .simulation import SimulationLog

#: Marker colours (r, g, b) by class, shared by truth, detections and tracks.
COLORS = {
    "wall": (0.5, 0.5, 0.5),
    "square": (0.12, 0.47, 0.71),
    "box": (0.12, 0.47, 0.71),
    "circle": (1.0, 0.5, 0.05),
    "pedestrian": (0.17, 0.63, 0.17),
}
HEIGHT = 0.3
"""m: the height markers are drawn with (a 2D world has none)."""


def shape_marker(ns: str, id_: int, kind: str, center: Any, size: Any, angle: float, alpha: float) -> Marker:
    """The marker of a wall (``size`` = (length,)), a box / square (``(w, h)`` along ``angle``)
    or a circle / pedestrian (``(radius,)``) centred at ``center`` (m, rad)."""
    r, g, b = COLORS.get(kind, (1.0, 1.0, 1.0))
    x, y = float(center[0]), float(center[1])
    if kind == "wall":
        dx, dy = 0.5 * float(size[0]) * math.cos(angle), 0.5 * float(size[0]) * math.sin(angle)
        pts = ((x - dx, y - dy, 0.0), (x + dx, y + dy, 0.0))
        return Marker(ns, id_, LINE_STRIP, scale=(0.03, 0.0, 0.0), color=(r, g, b, alpha), points=pts)
    if kind in ("box", "square"):
        return Marker(ns, id_, CUBE, (x, y, 0.5 * HEIGHT, float(angle)), (float(size[0]), float(size[1]), HEIGHT), (r, g, b, alpha))
    d = 2.0 * float(size[0])
    return Marker(ns, id_, CYLINDER, (x, y, 0.5 * HEIGHT, 0.0), (d, d, HEIGHT), (r, g, b, alpha))


def velocity_marker(ns: str, id_: int, position: Any, velocity: Any, color: tuple[float, float, float]) -> Marker:
    """An arrow from ``position`` to where ``velocity`` (m/s) takes it in 1 s."""
    x, y = float(position[0]), float(position[1])
    vx, vy = float(velocity[0]), float(velocity[1])
    pts = ((x, y, HEIGHT), (x + vx, y + vy, HEIGHT))
    return Marker(ns, id_, ARROW, scale=(0.03, 0.06, 0.06), color=(*color, 1.0), points=pts)


def label_marker(ns: str, id_: int, position: Any, text: str) -> Marker:
    """Text above ``position``."""
    return Marker(ns, id_, TEXT_VIEW_FACING, (float(position[0]), float(position[1]), HEIGHT + 0.2, 0.0),
                  (0.0, 0.0, 0.15), (1.0, 1.0, 1.0, 1.0), text=text)


def truth_markers(log: SimulationLog, k: int, objects: Any = None) -> list[Marker]:
    """Frame ``k``'s ground truth (world = map frame): every object's shape, the pedestrians'
    velocities, a label per object that is not a wall; a DELETEALL first. ``objects``
    limits it to those indices (of ``log.object_ids``)."""
    out = []
    for j in range(len(log.object_ids)) if objects is None else objects:
        oid, kind, role = int(log.object_ids[j]), log.object_kinds[j], log.object_roles[j]
        pose, size = log.object_poses[k, j], log.object_sizes[j]
        out.append(shape_marker("truth", oid, kind, pose, size, float(pose[2]), 0.8))
        if kind == "pedestrian":
            out.append(velocity_marker("truth_velocity", oid, pose, log.object_velocities[k, j], COLORS[kind]))
        if kind != "wall":
            out.append(label_marker("truth_labels", oid, pose, f"{role} {oid}"))
    return out


def write_simulation(bag: RosbagWriter, log: SimulationLog, *, base_in_map: Any = None) -> None:
    """Write ``log`` into ``bag``: ``/scan``, ``/odom``, ``/tf`` (``map -> odom`` placing the
    robot at ``base_in_map``, by default the true poses), ``/tf_static``, ``/path/true``,
    ``/path/odometry`` (odometry alone from the first pose, in the map frame) and ``/truth``."""
    t = log.times
    f = bag.frames
    bag.mount(float(t[0]), log.mount)
    bag.scans(t, log.ranges, log.angles, min_range=log.min_range, max_range=log.max_range, beam_times=log.beam_times)
    bag.odometry(t, log.odometry_poses)
    placed = log.true_poses if base_in_map is None else np.asarray(base_in_map)
    om = odom_in_map(placed, log.odometry_poses)
    bag.transforms(t, log.odometry_poses, om)
    end = float(t[-1])
    bag.path("/path/true", end, t, log.true_poses, f.map)
    bag.path("/path/odometry", end, t, compose(om[0], log.odometry_poses), f.map)
    # Static objects keep their markers; the pedestrians' are made per frame.
    moving = [j for j, kind in enumerate(log.object_kinds) if kind == "pedestrian"]
    static = [Marker("truth", 0, 0, action=DELETEALL)]
    static += truth_markers(log, 0, [j for j in range(len(log.object_ids)) if j not in moving])
    for k in range(len(t)):
        bag.markers("/truth", float(t[k]), static + truth_markers(log, k, moving), f.map)
