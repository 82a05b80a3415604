"""``read_log``: pick the reader of a laser log from its content."""

from __future__ import annotations

import os
from typing import Any

from ..errors import InvalidInputError
from ._text import numbered_lines
from .breezyslam import read_breezyslam
from .carmen import read_carmen
from .dpslam import read_dpslam
from .laserlog import LaserLog
from .rosbag import is_rosbag, read_rosbag


def read_log(path: str | os.PathLike[str], *, on_error: str = "raise", **rosbag: Any) -> LaserLog:
    """Read a ROS bag, a CARMEN, BreezySLAM ``.dat`` or DP-SLAM log, recognised by its content.

    A ROS 1 bag, a ROS 2 bag folder or an ``.mcap`` / rosbag2 ``.db3`` file is read by
    :func:`~lidar2d.io.read_rosbag`, with the keyword arguments ``rosbag`` (``scan_topic``,
    ``odom_topic``, ``base_frame``, ``odometry``, ``mount``). Of text logs, a first
    (non-comment) line starting with ``Odometry`` or ``Laser`` is DP-SLAM; one of at least 706
    integer-like fields is BreezySLAM; anything else is read as CARMEN. ``on_error`` is passed
    to the text readers (``"raise"`` or ``"skip"`` malformed lines).
    """
    if is_rosbag(path):
        return read_rosbag(path, **rosbag)
    if rosbag:
        raise InvalidInputError(f"{os.fspath(path)} is not a ROS bag; {', '.join(sorted(rosbag))}: for ROS bags only")
    first: list[str] | None = None
    for _, tok in numbered_lines(path):
        first = tok
        break
    if first is None:
        raise InvalidInputError(f"{os.fspath(path)}: empty log")
    if first[0] in ("Odometry", "Laser"):
        return read_dpslam(path, on_error=on_error)
    if len(first) >= 706 and all(t.replace(".", "", 1).lstrip("-").isdigit() for t in first[:24]):
        return read_breezyslam(path, on_error=on_error)
    return read_carmen(path, on_error=on_error)
