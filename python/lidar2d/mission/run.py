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
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import FloatArray, integer
from ..errors import InvalidInputError
from ..eval.trajectory import ate
from ..perception.clustering import euclidean_clusters, knn_clusters
from ..perception.pipeline import PerceptionFrame, run_perception
from ..perception.scores import evaluate_perception
from ..sim.scenario import Scenario
from ..sim.simulation import Simulation, SimulationLog
from ..slam.slam import Slam
from .result import (
    MISSION_SLAM,
    MISSION_SLAM_OPTIONS,
    PAPER_FRAMES,
    PAPER_TABLE2,
    Clustering,
    ClusteringComparison,
    InitialGraph,
    MissionResult,
)

#: The frame of Fig. 8 (the paper's frame 230, or the last one of a shorter run).
FIG8_FRAME = 230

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
    slam = Slam(MISSION_SLAM, initial_pose=log.odometry_poses[0])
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
        force: replace the content of a non-empty ``out`` (the old content stays until the
            new one is complete).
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

        scenario_file = [] if isinstance(scenario, Scenario) or str(scenario) in Scenario.builtins() else [scenario]
        check_output_dir(out, force, scenario_file)  # fail before the work, not after it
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
    result.initial_graph = initial_graph(log)
    result.clustering_comparison = clustering_comparison(log, min(FIG8_FRAME, len(log) - 1), k=k)
    if table2:
        result.table2 = measure_table2(sc, seed, progress, euclidean=timings if clustering == "euclidean" else None)
    result.metrics = mission_metrics(result)
    if out is not None:
        from .outputs import write_outputs

        result.out = write_outputs(
            result, Path(out), force=force, animation=animation, progress=progress, rosbag=rosbag
        )
    return result


def initial_graph(log: SimulationLog, scans: int = 10) -> InitialGraph:
    """Fig. 4: SLAM (the mission's configuration) over the first ``scans`` scans with every
    scan a keyframe."""
    slam = Slam(MISSION_SLAM, movement_threshold=(0.0, 0.0), initial_pose=log.odometry_poses[0])
    n = min(scans, len(log))
    for i in range(n):
        slam.add_scan(log.scans[i], odometry=log.odometry_poses[i])
    return InitialGraph(scans=scans, poses=slam.poses(), grid=slam.occupancy_grid())


def clustering_comparison(
    log: SimulationLog, frame: int, tolerance: float = 0.15, k: int = 100, min_size: int = 3
) -> ClusteringComparison:
    """Fig. 8: K-NN and Euclidean clustering of frame ``frame``'s points (robot frame)."""
    pts = log.scans[frame].points("robot")
    return ClusteringComparison(
        frame=frame,
        points=pts,
        knn_labels=knn_clusters(pts, k, tolerance, min_size),
        euclidean_labels=euclidean_clusters(pts, tolerance, min_size),
        tolerance=tolerance,
        k=k,
    )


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
            "parameters": {k: MISSION_SLAM.option(k) for k in MISSION_SLAM_OPTIONS},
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
