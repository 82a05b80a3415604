"""lidar2d: 2D LIDAR localization and multi-object detection for differential-drive robots.

A Python library with a Rust core. Units are SI (m, s, rad); poses are ``(x, y, theta)``;
point arrays are ``(N, 2)`` float64 with their frame named in each docstring.
"""

from __future__ import annotations

from ._core import __version__
from .errors import DegenerateError, InvalidInputError, Lidar2dError
from .perception.classify import Detection, classify
from .perception.clustering import euclidean_clusters, jump_segments, knn_clusters
from .perception.evaluation import evaluate_perception, run_perception
from .perception.neighbors import knn
from .perception.tracking import Track, Tracker
from .scan import Scan
from .sim.lidar import Lidar
from .sim.pedestrians import Behavior, Crowd, Pedestrian, Pursuer, Wander, Waypoints
from .sim.robot import DiffDriveRobot, PathFollower, WheelOdometry
from .sim.scenario import Scenario
from .sim.simulation import Frame, ObjectState, Simulation, SimulationLog
from .sim.world import World
from .slam import Alignment, CorrelativeMatcher, OccupancyGrid, Slam, icp, match_scan
from .slam.pose_graph import PoseGraph
from . import eval, io  # noqa: E402  (subpackages: lidar2d.io.read_carmen, lidar2d.eval...)

__all__ = [
    "__version__",
    "DegenerateError",
    "Detection",
    "InvalidInputError",
    "Lidar2dError",
    "Alignment",
    "CorrelativeMatcher",
    "OccupancyGrid",
    "PoseGraph",
    "Scan",
    "Track",
    "Tracker",
    "classify",
    "euclidean_clusters",
    "evaluate_perception",
    "jump_segments",
    "knn",
    "knn_clusters",
    "run_perception",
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
    "Slam",
    "icp",
    "match_scan",
]
