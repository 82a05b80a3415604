"""The paper's experiment end to end: simulate, localize, detect, track, score.

:func:`run_mission` follows section 3 of the paper: the robot drives its route in the
simulated room while SLAM (the paper's parameters) localizes it and builds the map, and every
frame's scan is clustered, classified and tracked. The result carries every intermediate
product, the per-stage timings, the metrics against the simulator's ground truth and,
when asked, the paper's Table 2 (the whole run timed with Euclidean and with K-NN clustering).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._validate import FloatArray, integer
from ..errors import InvalidInputError
from ..eval.trajectory import ate
from ..perception.pipeline import PerceptionFrame, run_perception
from ..perception.scores import evaluate_perception
from ..sim.scenario import Scenario
from ..sim.simulation import Simulation, SimulationLog
from ..slam.slam import Slam

Clustering = Literal["euclidean", "knn"]

#: The paper's Table 2 (s): the whole 1485-frame mission in MATLAB.
PAPER_TABLE2 = {"euclidean": 443.1677, "knn_100": 11256.0, "knn_200": 16542.0}

#: SLAM parameters of the paper's section 3.
PAPER_SLAM = {
    "max_lidar_range": 18.0,
    "map_resolution": 20.0,
    "loop_closure_threshold": 320.0,
    "loop_closure_search_radius": 8.0,
}

#: The SLAM configuration of the mission: the paper's parameters, and loop-closure candidates
#: once the robot has travelled 10 m past a keyframe (the paper's route is a 14 m lap; the
#: default of 16 m suits long real logs).
MISSION_SLAM: dict[str, Any] = {**PAPER_SLAM, "loop_closure_min_travel": 10.0}

STAGES = ("simulation", "slam", "clustering", "classification", "tracking")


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
        timings: seconds per stage (:data:`STAGES`) and ``total``, figures aside.
        metrics: SLAM, perception and timing metrics (the content of ``metrics.json``).
        table2: the paper's Table 2 measured in this run (``None`` unless asked).
        out: the output directory, when outputs were written.
    """

    scenario: Scenario
    log: SimulationLog
    slam: Slam
    online_poses: FloatArray
    trajectory: FloatArray
    perception: list[PerceptionFrame]
    timings: dict[str, float]
    metrics: dict[str, Any] = field(default_factory=dict)
    table2: dict[str, Any] | None = None
    out: Path | None = None


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return Scenario.load(scenario)
    raise InvalidInputError(f"scenario must be a Scenario, 'paper' or a TOML path, got {scenario!r}")


def _slam_pass(log: SimulationLog, slam: Slam, progress: bool) -> FloatArray:
    """Feed every scan with its odometry; return the online pose of each frame."""
    from tqdm.auto import tqdm

    online = np.empty((len(log), 3))
    frames = tqdm(range(len(log)), desc="slam", unit="frame", disable=not progress, leave=False)
    for i in frames:
        slam.add_scan(log.scans[i], odometry=log.odometry_poses[i])
        online[i] = slam.pose
    return online


def _timed(timings: dict[str, float], stage: str, fn: Callable[[], Any]) -> Any:
    t0 = time.perf_counter()
    value = fn()
    timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0
    return value


def _pipeline(
    scenario: Scenario,
    seed: int,
    clustering: Clustering,
    k: int,
    progress: bool,
) -> tuple[SimulationLog, Slam, FloatArray, list[PerceptionFrame], dict[str, float]]:
    """One whole mission run, timed per stage."""
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    log = _timed(timings, "simulation", lambda: Simulation(scenario, seed=seed).run(progress=progress))
    # The first odometry pose anchors the map, so SLAM, odometry and truth share one frame.
    slam = Slam(**MISSION_SLAM, initial_pose=log.odometry_poses[0])
    online = _timed(timings, "slam", lambda: _slam_pass(log, slam, progress))
    frames = run_perception(
        log,
        method="fit",
        poses=online,
        clustering=clustering,
        k=k,
        range_noise=scenario.lidar.range_noise,
        timings=timings,
    )
    timings["total"] = time.perf_counter() - t0
    return log, slam, online, frames, timings


def run_mission(
    scenario: Scenario | str | Path = "paper",
    *,
    clustering: Clustering = "euclidean",
    k: int = 100,
    seed: int | None = None,
    table2: bool = False,
    progress: bool = True,
    out: str | Path | None = None,
    force: bool = False,
    animation: bool = True,
    rosbag: bool = False,
) -> MissionResult:
    """Run the paper's experiment (or any scenario) end to end.

    Args:
        scenario: a :class:`~lidar2d.Scenario`, ``"paper"`` (the built-in default) or the
            path of a scenario TOML file.
        clustering: ``"euclidean"`` (the paper's method) or ``"knn"`` (its baseline) for the
            detection pipeline.
        k: neighbours of the K-NN clustering.
        seed: overrides the scenario's seed (noise, pedestrians' wandering).
        table2: also time the whole run with Euclidean clustering and with K-NN at
            K = 100 and 200 (the paper's Table 2).
        progress: show progress bars.
        out: when given, write the figures, map, trajectories, detections, tracks,
            ``metrics.json`` and ``report.md`` into this directory (atomically: an interrupted
            run leaves nothing behind).
        force: replace a non-empty ``out``.
        animation: with ``out``, also render the whole run as a GIF.
        rosbag: with ``out``, also write the run as a ROS 2 bag (MCAP) in ``out/rosbag``
            (needs ``pip install 'lidar2d[ros]'``).

    Returns:
        The :class:`MissionResult`.
    """
    sc = _scenario(scenario)
    if clustering not in ("euclidean", "knn"):
        raise InvalidInputError(f"clustering must be 'euclidean' or 'knn', got {clustering!r}")
    k = integer(k, "k", minimum=1)
    seed = sc.seed if seed is None else integer(seed, "seed")
    if out is not None:
        from .._atomic import check_output_dir

        check_output_dir(out, force)  # fail before the work, not after it
    if rosbag:
        from ..io._rosbags import rosbags_module

        rosbags_module("rosbag2")  # the extra is installed: fail before the work

    log, slam, online, frames, timings = _pipeline(sc, seed, clustering, k, progress)
    result = MissionResult(
        scenario=sc,
        log=log,
        slam=slam,
        online_poses=online,
        trajectory=slam.trajectory(),
        perception=frames,
        timings=timings,
    )
    if table2:
        result.table2 = measure_table2(sc, seed, progress, euclidean=timings if clustering == "euclidean" else None)
    result.metrics = mission_metrics(result)
    if out is not None:
        from .outputs import write_outputs

        result.out = write_outputs(
            result, Path(out), force=force, animation=animation, progress=progress, rosbag=rosbag
        )
    return result


def measure_table2(
    scenario: Scenario, seed: int, progress: bool, euclidean: dict[str, float] | None = None
) -> dict[str, Any]:
    """The whole mission timed with Euclidean clustering and with K-NN at K = 100 and 200.

    Each variant is a complete run (simulation, SLAM, clustering, classification, tracking),
    measured in this process one after the other; ``euclidean`` reuses a run already timed.
    """
    from tqdm.auto import tqdm

    variants = [("euclidean", "euclidean", 100), ("knn_100", "knn", 100), ("knn_200", "knn", 200)]
    rows: dict[str, dict[str, float]] = {}
    if euclidean is not None:
        rows["euclidean"] = dict(euclidean)
        variants = variants[1:]
    for name, method, k in tqdm(variants, desc="table 2", unit="run", disable=not progress, leave=False):
        rows[name] = _pipeline(scenario, seed, method, k, progress=False)[4]  # type: ignore[arg-type]
    base = rows["euclidean"]["total"]
    return {
        "seconds": {n: r["total"] for n, r in rows.items()},
        "clustering_seconds": {n: r["clustering"] for n, r in rows.items()},
        "ratio_to_euclidean": {n: r["total"] / base for n, r in rows.items()},
        "clustering_ratio_to_euclidean": {
            n: r["clustering"] / rows["euclidean"]["clustering"] for n, r in rows.items()
        },
        "paper_seconds": dict(PAPER_TABLE2),
        "paper_ratio_to_euclidean": {n: v / PAPER_TABLE2["euclidean"] for n, v in PAPER_TABLE2.items()},
        "frames": scenario.frames,
    }


def mission_metrics(result: MissionResult) -> dict[str, Any]:
    """SLAM, perception and timing metrics of a mission, as plain JSON-ready values."""
    log = result.log
    truth = log.true_poses
    slam_ate = ate(result.trajectory, truth)
    online_ate = ate(result.online_poses, truth)
    odom_ate = ate(log.odometry_poses, truth)
    slam = result.slam
    metrics: dict[str, Any] = {
        "scenario": result.scenario.name,
        "frames": len(log),
        "timings_s": {k: round(v, 6) for k, v in result.timings.items()},
        "slam": {
            "ate_rmse_m": slam_ate.rmse,
            "ate_rmse_online_m": online_ate.rmse,
            "odometry_ate_rmse_m": odom_ate.rmse,
            "ate_rotation_rmse_deg": slam_ate.rotation_rmse,
            "odometry_rotation_rmse_deg": odom_ate.rotation_rmse,
            "keyframes": len(slam.poses()),
            "loop_closures": len(slam.loop_closures()),
            "fallbacks": int(slam.fallbacks),
            "parameters": dict(MISSION_SLAM),
        },
        "perception": {
            "fit": evaluate_perception(log, result.perception),
            "paper": evaluate_perception(
                log,
                method="paper",
                poses=result.online_poses,
                range_noise=result.scenario.lidar.range_noise,
            ),
        },
        "paper_frames": paper_frame_comparison(result),
    }
    if result.table2 is not None:
        metrics["table2"] = result.table2
    return metrics


#: What the paper reports at its frames 230 and 700 (radii and square sizes, m).
PAPER_FRAMES = {
    230: {"circle_radii": [0.16, 0.20], "square_sizes": [1.14, 0.78]},
    700: {"circle_radii": [0.13, 0.14], "square_sizes": [0.75, 1.0]},
}


def paper_frame_comparison(result: MissionResult) -> dict[str, Any]:
    """Detections at the paper's frames 230 and 700 beside the truth and the paper's values."""
    log = result.log
    out: dict[str, Any] = {}
    for frame, paper in PAPER_FRAMES.items():
        if frame >= len(log):
            continue
        dets = result.perception[frame].detections
        objs = [o for o in log[frame].objects if o.kind in ("box", "circle", "pedestrian")]
        out[str(frame)] = {
            "paper": paper,
            "detected": [
                {"kind": d.kind, "center": [float(v) for v in d.center], "size": [float(v) for v in d.size]}
                for d in dets
                if d.kind in ("square", "circle")
            ],
            "truth": [
                {"id": int(o.id), "kind": o.kind, "role": o.role, "size": [float(v) for v in o.size]}
                for o in objs
            ],
        }
    return out
