"""The optional ``rosbags`` dependency (``pip install 'lidar2d[ros]'``), imported on first use."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import MissingDependencyError

_HINT = "reading and writing ROS bags needs the rosbags package: pip install 'lidar2d[ros]'"


def rosbags_module(name: str) -> ModuleType:
    """``rosbags.<name>``, or a :class:`MissingDependencyError` saying how to install it."""
    try:
        return importlib.import_module(f"rosbags.{name}")
    except ImportError:
        raise MissingDependencyError(_HINT) from None


def stamp_seconds(stamp: object) -> float:
    """A ``builtin_interfaces/Time`` (ROS 1 and 2 alike after rosbags) in s."""
    return stamp.sec + 1e-9 * stamp.nanosec  # type: ignore[attr-defined]
