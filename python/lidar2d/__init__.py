"""lidar2d: 2D LIDAR localization and multi-object detection for differential-drive robots.

A Python library with a Rust core. Units are SI (m, s, rad); poses are ``(x, y, theta)``;
point arrays are ``(N, 2)`` float64 with their frame named in each docstring.
"""

from __future__ import annotations

from ._core import __version__
from .errors import DegenerateError, InvalidInputError, Lidar2dError
from .perception.neighbors import knn
from .scan import Scan
from .sim.lidar import Lidar
from .sim.pedestrians import Behavior, Crowd, Pedestrian, Pursuer, Wander, Waypoints
from .sim.robot import DiffDriveRobot, PathFollower, WheelOdometry
from .sim.scenario import Scenario
from .sim.simulation import Frame, ObjectState, Simulation, SimulationLog
from .sim.world import World

__all__ = [
    "__version__",
    "DegenerateError",
    "InvalidInputError",
    "Lidar2dError",
    "Scan",
    "knn",
    "Behavior",
    "Crowd",
    "DiffDriveRobot",
    "Frame",
    "Lidar",
    "ObjectState",
    "PathFollower",
    "Pedestrian",
    "Pursuer",
    "Scenario",
    "Simulation",
    "SimulationLog",
    "Wander",
    "Waypoints",
    "WheelOdometry",
    "World",
]
