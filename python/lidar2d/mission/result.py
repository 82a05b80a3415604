"""What a mission produces (:class:`MissionResult`) and the paper's numbers it is set beside.

The package flows one way: :mod:`.run` computes everything into a :class:`MissionResult`,
:mod:`.figures` only draws it, :mod:`.outputs` writes it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ..slam.config import PAPER_OPTIONS, SlamConfig

if TYPE_CHECKING:
    from ..perception.pipeline import PerceptionFrame
    from ..sim.scenario import Scenario
    from ..sim.simulation import SimulationLog
    from ..slam.grid import OccupancyGrid
    from ..slam.slam import Slam

Clustering = Literal["euclidean", "knn"]

#: The paper's Table 2 (s): the whole 1485-frame mission in MATLAB.
PAPER_TABLE2 = {"euclidean": 443.1677, "knn_100": 11256.0, "knn_200": 16542.0}

#: The SLAM configuration of the mission: the paper's parameters (:meth:`SlamConfig.paper`),
#: and loop-closure candidates once the robot has travelled 10 m past a keyframe (the paper's
#: route is a 14 m lap; the default of 16 m suits long real logs).
MISSION_SLAM = SlamConfig.paper().replace(loop_closure_min_travel=10.0)
#: The settings the mission reports, by their option names.
MISSION_SLAM_OPTIONS = (*PAPER_OPTIONS, "loop_closure_min_travel")

#: What the paper reports at its frames 230 and 700 (radii and square sizes, m).
PAPER_FRAMES = {
    230: {"circle_radii": [0.16, 0.20], "square_sizes": [1.14, 0.78]},
    700: {"circle_radii": [0.13, 0.14], "square_sizes": [0.75, 1.0]},
}

#: The stages of a mission run, as keys of :attr:`MissionResult.timings`.
STAGES = ("simulation", "slam", "clustering", "classification", "tracking")


@dataclass(frozen=True)
class InitialGraph:
    """Fig. 4's content: SLAM over the first scans with every scan a keyframe.

    Attributes:
        scans: scans fed.
        poses: ``(N, 3)`` keyframe poses (world frame).
        grid: the occupancy grid built from them.
    """

    scans: int
    poses: FloatArray
    grid: OccupancyGrid


@dataclass(frozen=True)
class ClusteringComparison:
    """Fig. 8's content: K-NN and Euclidean clustering of one frame's points.

    Attributes:
        frame: the frame index.
        points: ``(M, 2)`` the frame's valid returns (m, robot frame).
        knn_labels: ``(M,)`` K-NN cluster labels (-1: none).
        euclidean_labels: ``(M,)`` Euclidean cluster labels.
        tolerance: clustering distance (m).
        k: neighbours of the K-NN clustering.
    """

    frame: int
    points: FloatArray
    knn_labels: NDArray[np.int64]
    euclidean_labels: NDArray[np.int64]
    tolerance: float
    k: int


@dataclass
class MissionResult:
    """Everything a mission produced.

    Attributes:
        scenario: the scenario run.
        log: the simulation (ground truth, odometry, scans).
        slam: the SLAM instance after the last scan (graph, map, loop closures).
        online_poses: ``(F, 3)`` SLAM's pose estimate of each frame as it was known at that
            frame (world frame); the tracker used these.
        trajectory: ``(F, 3)`` SLAM's final trajectory, after the last optimisation.
        perception: per frame, cluster labels, robot-frame detections and world-frame tracks
            (the fitted classifier, ``clustering`` method).
        timings: seconds per stage of the pipeline (:data:`STAGES`) and its ``total``.
        stage_seconds: wall seconds of each stage of the whole command (the pipeline's,
            scoring, Table 2, figures, animation, files), in the order they ran.
        metrics: SLAM, perception and timing metrics (the content of ``metrics.json``).
        table2: the paper's Table 2 measured in this run (``None`` unless asked).
        initial_graph: Fig. 4's pose graph and map of the first scans.
        clustering_comparison: Fig. 8's K-NN and Euclidean clusters of one frame.
        out: the output directory, when outputs were written.
    """

    scenario: Scenario
    log: SimulationLog
    slam: Slam
    online_poses: FloatArray
    trajectory: FloatArray
    perception: list[PerceptionFrame]
    timings: dict[str, float]
    stage_seconds: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    table2: dict[str, Any] | None = None
    initial_graph: InitialGraph | None = None
    clustering_comparison: ClusteringComparison | None = None
    out: Path | None = None
