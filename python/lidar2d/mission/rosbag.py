"""A mission as a ROS 2 bag (MCAP): the simulation, SLAM's map, paths and transforms, and
the perception's detections and tracks as markers. Written by ``lidar2d mission --rosbag``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..io._cdr import DELETEALL, Marker
from ..io.rosbag_writer import RosbagWriter
from ..sim.rosbag import COLORS, label_marker, shape_marker, velocity_marker, write_simulation
from ..slam.rosbag import write_slam

if TYPE_CHECKING:
    from ..perception.detections import Detection
    from ..perception.tracking import Track
    from .result import MissionResult


def detection_markers(detections: Sequence[Detection]) -> list[Marker]:
    """A frame's detections (robot frame: ``base_link``): walls as lines, squares as boxes,
    circles as cylinders, coloured by class; a DELETEALL first."""
    out = [Marker("detections", 0, 0, action=DELETEALL)]
    for i, d in enumerate(detections):
        if d.kind == "empty":
            continue
        size = d.size[:1] if d.kind in ("wall", "circle") else d.size[:2]
        out.append(shape_marker("detections", i, d.kind, d.center, size, 0.0 if d.kind == "circle" else d.angle, 0.9))
    return out


def track_markers(tracks: Sequence[Track]) -> list[Marker]:
    """A frame's tracks (map frame): the shape of their class (solid when moving, faint when
    static, fainter when not yet confirmed), a velocity arrow when moving, the id and state as
    text; a DELETEALL first."""
    out = [Marker("tracks", 0, 0, action=DELETEALL)]
    for tr in tracks:
        alpha = (1.0 if tr.moving else 0.5) if tr.confirmed else 0.2
        size = tr.size[:1] if tr.kind == "circle" else tr.size[:2]
        out.append(shape_marker("tracks", tr.id, tr.kind, tr.position, size, 0.0, alpha))
        if tr.moving:
            out.append(velocity_marker("track_velocity", tr.id, tr.position, tr.velocity, COLORS.get(tr.kind, (1.0, 1.0, 1.0))))
        state = ("moving" if tr.moving else "static") if tr.confirmed else "tentative"
        out.append(label_marker("track_labels", tr.id, tr.position, f"{tr.id} {tr.kind} {state}"))
    return out


def write_mission_rosbag(result: MissionResult, path: str | Path) -> dict[str, int]:
    """Write ``result`` as a ROS 2 bag folder ``path`` (MCAP); returns the messages per topic.

    Topics: everything of :meth:`~lidar2d.SimulationLog.write_rosbag` (with ``map -> odom``
    from SLAM's online estimate, as a live SLAM node publishes it), ``/map`` and
    ``/path/slam`` (:func:`~lidar2d.slam.rosbag.write_slam`), ``/detections``
    (``base_link``) and ``/tracks`` (``map``) per frame.
    """
    log = result.log
    with RosbagWriter(path) as bag:
        write_simulation(bag, log, base_in_map=result.online_poses)
        write_slam(bag, result.slam, log.times)
        for k, frame in enumerate(result.perception):
            t = float(log.times[k])
            bag.markers("/detections", t, detection_markers(frame.detections), bag.frames.base)
            bag.markers("/tracks", t, track_markers(frame.tracks), bag.frames.map)
    return dict(bag.counts)
