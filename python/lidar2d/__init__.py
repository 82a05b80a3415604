"""lidar2d: 2D LIDAR localization and multi-object detection for differential-drive robots.

A Python library with a Rust core. Units are SI (m, s, rad); poses are ``(x, y, theta)``;
point arrays are ``(N, 2)`` float64 with their frame named in each docstring.

- Simulation: :class:`Scenario`, :class:`Simulation`, :class:`World`, :class:`Lidar`,
  :class:`DiffDriveRobot`, :class:`Pedestrian` and its behaviours.
- Perception: :func:`euclidean_clusters`, :func:`knn_clusters`, :func:`jump_segments`,
  :func:`knn`, :func:`classify` (:class:`ClassifierConfig`), :class:`Tracker`, :func:`evaluate_perception`.
- SLAM: :func:`icp` (:class:`IcpConfig`), :func:`match_scan`, :class:`PoseGraph`,
  :class:`OccupancyGrid`, :class:`Slam` (:class:`SlamConfig`).
- Localization in a known map: :class:`Localizer`, :class:`Localization`,
  :class:`LocalizerConfig`.
- Real logs and metrics: :mod:`lidar2d.io`, :mod:`lidar2d.eval`.
"""

from __future__ import annotations

from . import eval, io, se2
from ._core import __version__
from .errors import CollisionError, DegenerateError, InvalidInputError, Lidar2dError
from .localization import Localization, Localizer, LocalizerConfig
from .perception.classify import Detection, classify
from .perception.clustering import euclidean_clusters, jump_segments, knn_clusters
from .perception.config import ClassifierConfig
from .perception.neighbors import knn
from .perception.pipeline import run_perception
from .perception.scores import evaluate_perception
from .perception.tracking import Track, Tracker
from .scan import BeamStatus, Scan
from .sim.lidar import Lidar
from .sim.pedestrians import Behavior, Crowd, Pedestrian, Pursuer, Wander, Waypoints
from .sim.robot import DiffDriveRobot, PathFollower, WheelOdometry
from .sim.scenario import Scenario
from .sim.simulation import Frame, ObjectState, Simulation, SimulationLog
from .sim.world import World
from .slam import (
    Alignment,
    CorrelativeMatcher,
    IcpConfig,
    OccupancyGrid,
    Slam,
    SlamConfig,
    icp,
    match_scan,
)
from .slam.pose_graph import PoseGraph

__all__ = [
    # SLAM
    "Alignment",
    # simulation
    "BeamStatus",
    "Behavior",
    "ClassifierConfig",
    "CollisionError",
    "CorrelativeMatcher",
    "Crowd",
    # errors
    "DegenerateError",
    # perception
    "Detection",
    "DiffDriveRobot",
    "Frame",
    "IcpConfig",
    "InvalidInputError",
    "Lidar",
    "Lidar2dError",
    "Localization",
    "Localizer",
    "LocalizerConfig",
    "ObjectState",
    "OccupancyGrid",
    "PathFollower",
    "Pedestrian",
    "PoseGraph",
    "Pursuer",
    # data
    "Scan",
    "Scenario",
    "Simulation",
    "SimulationLog",
    "Slam",
    "SlamConfig",
    "Track",
    "Tracker",
    "Wander",
    "Waypoints",
    "WheelOdometry",
    "World",
    "__version__",
    "classify",
    "euclidean_clusters",
    # subpackages
    "eval",
    "evaluate_perception",
    "icp",
    "io",
    "jump_segments",
    "knn",
    "knn_clusters",
    "match_scan",
    "run_perception",
    "se2",
]
