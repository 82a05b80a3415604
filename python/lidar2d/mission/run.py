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
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, integer
from ..errors import InvalidInputError
from ..eval.trajectory import ate
from ..perception.clustering import euclidean_clusters, knn_clusters
from ..perception.config import ClassifierConfig
from ..perception.detections import Detections
from ..perception.pipeline import (
    PerceptionFrame,
    perceive_scans,
    run_perception,
    sweep_velocities,
    track_frames,
    workers_default,
)
from ..perception.scores import evaluate_perception
from ..perception.static_map import StaticMap
from ..sim.scenario import Scenario
from ..sim.simulation import Simulation, SimulationLog
from ..slam.slam import Slam
from .clock import StageClock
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
    workers: int | None = None,
    clock: StageClock | None = None,
) -> tuple[SimulationLog, Slam, FloatArray, list[PerceptionFrame], dict[str, float]]:
    """One whole mission run, timed per stage (each stage reported to ``clock`` as it ends)."""
    timings: dict[str, float] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    log = _timed(timings, "simulation", lambda: Simulation(scenario, seed=seed).run(progress=progress))
    c1 = time.process_time()
    if clock:
        clock.add("simulation", timings["simulation"], f"{len(log)} frames", cpu=c1 - c0)
    # Clustering and classification need no pose: they run on a second thread while SLAM
    # runs on this one (the core releases the GIL); map labelling and tracking wait for
    # SLAM's poses.
    classifier = ClassifierConfig().replace(range_noise=scenario.lidar.range_noise)
    chain_timings: dict[str, float] = {}

    # The odometry's velocity undoes the motion during each sweep (SLAM's poses come later).
    velocities = sweep_velocities(log.odometry_poses, np.asarray(log.times, dtype=np.float64))

    def chain() -> tuple[list[tuple[NDArray[np.int64], Detections]], list[FloatArray]]:
        perceived = perceive_scans(
            log.scans, clustering=clustering, k=k, classifier=classifier, workers=workers, timings=chain_timings,
            velocities=velocities,
        )
        return perceived, [scan.points("robot") for scan in log.scans]

    pool = ThreadPoolExecutor(1, thread_name_prefix="perception")
    beside_slam = pool.submit(chain)
    pool.shutdown(wait=False)
    # The first odometry pose anchors the map, so SLAM, odometry and truth share one frame.
    slam = Slam(MISSION_SLAM, initial_pose=log.odometry_poses[0])
    s0 = time.thread_time()
    online = _timed(timings, "slam", lambda: _slam_pass(log, slam, progress))
    slam_cpu = time.thread_time() - s0
    if clock:
        detail = f"{len(slam.poses())} keyframes, {len(slam.loop_closures())} loop closures"
        clock.add("slam", timings["slam"], detail, cpu=slam_cpu)
    t1 = time.perf_counter()
    # What SLAM mapped tells wall pieces and long boxes apart (perception/static_map.py).
    static = _timed(timings, "classification", lambda: StaticMap.from_grid(slam.occupancy_grid()))
    perceived, points = beside_slam.result()
    for stage, seconds in chain_timings.items():
        timings[stage] = timings.get(stage, 0.0) + seconds
    frames = track_frames(
        log, perceived, poses=online, classifier=classifier, static_map=static, points=points, timings=timings
    )
    timings["total"] = time.perf_counter() - t0
    if clock:
        clock.add(
            "perception", time.perf_counter() - t1,
            f"clustering {timings['clustering']:.2f} s, classification {timings['classification']:.2f} s "
            f"(summed over threads, beside SLAM), tracking {timings['tracking']:.2f} s",
            cpu=time.process_time() - c1 - slam_cpu,
        )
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
    workers: int | None = None,
) -> MissionResult:
    """Run the paper's experiment (or any scenario) end to end.

    Each stage's wall time is printed on stderr as it ends (with ``progress``) and kept in
    :attr:`MissionResult.stage_seconds`.

    Args:
        scenario: a :class:`~lidar2d.Scenario`, ``"paper"`` (the built-in default) or the
            path of a scenario TOML file.
        clustering: ``"euclidean"`` (the paper's method) or ``"knn"`` (its baseline) for the
            detection pipeline.
        k: neighbours of the K-NN clustering.
        seed: overrides the scenario's seed (noise, pedestrians' wandering).
        table2: also time the whole run with K-NN clustering at K = 100 and 200, each a
            complete single-threaded run in a process of its own beside this one, and with
            Euclidean clustering (this run itself when ``clustering`` is Euclidean): the
            paper's Table 2 (see :func:`measure_table2`). With ``workers`` > 1 those runs
            are spawned processes, which import the calling script again: a script must
            guard its entry point (``if __name__ == "__main__":``).
        progress: show progress bars and each stage's time.
        out: when given, write the figures, map, trajectories, detections, tracks,
            ``metrics.json`` and ``report.md`` into this directory (atomically: an interrupted
            run leaves nothing behind).
        force: replace the content of a non-empty ``out`` (the old content stays until the
            new one is complete).
        animation: with ``out``, also render the whole run as a GIF.
        rosbag: with ``out``, also write the run as a ROS 2 bag (MCAP) in ``out/rosbag``
            (needs ``pip install 'lidar2d[ros]'``).
        workers: cores to use (default: all this process may use): the perception's threads
            and the processes of Table 2's runs.

    Returns:
        The :class:`MissionResult`.
    """
    sc = _scenario(scenario)
    if clustering not in ("euclidean", "knn"):
        raise InvalidInputError(f"clustering must be 'euclidean' or 'knn', got {clustering!r}")
    k = integer(k, "k", minimum=1)
    seed = sc.seed if seed is None else integer(seed, "seed")
    cores = workers_default() if workers is None else integer(workers, "workers", minimum=1)
    if out is not None:
        from .._atomic import check_output_dir

        scenario_file = [] if isinstance(scenario, Scenario) or str(scenario) in Scenario.builtins() else [scenario]
        check_output_dir(out, force, scenario_file)  # fail before the work, not after it
    if rosbag:
        from ..io._rosbags import rosbags_module

        rosbags_module("rosbag2")  # the extra is installed: fail before the work

    clock = StageClock(progress)
    # Table 2's runs start first, in their own processes, and run beside this one.
    # The mission's own run, when Euclidean, is Table 2's Euclidean row.
    runs = Table2Runs(sc, seed, cores, own_euclidean=clustering == "euclidean") if table2 else None
    try:
        return _mission(sc, seed, clustering, k, cores, runs, clock, out, force, animation, rosbag, progress)
    finally:
        if runs is not None:
            runs.close()


def _mission(
    sc: Scenario,
    seed: int,
    clustering: Clustering,
    k: int,
    cores: int,
    runs: Table2Runs | None,
    clock: StageClock,
    out: str | Path | None,
    force: bool,
    animation: bool,
    rosbag: bool,
    progress: bool,
) -> MissionResult:
    """:func:`run_mission` after its checks, stage by stage."""
    log, slam, online, frames, timings = _pipeline(sc, seed, clustering, k, progress, cores, clock)
    result = MissionResult(
        scenario=sc,
        log=log,
        slam=slam,
        online_poses=online,
        trajectory=slam.trajectory(),
        perception=frames,
        timings=timings,
        stage_seconds=clock.seconds,
    )
    with clock.stage("figure data"):
        result.initial_graph = initial_graph(log)
        result.clustering_comparison = clustering_comparison(log, min(FIG8_FRAME, len(log) - 1), k=k)
    with clock.stage("algorithm 1"):
        # The paper's classifier on the same scans and poses, for its scores beside ours.
        algorithm1 = run_perception(
            log, method="paper", poses=online, range_noise=sc.lidar.range_noise, workers=cores
        )
    with clock.stage("scoring"):
        result.metrics = mission_metrics(result, algorithm1=algorithm1)

    def table2() -> None:
        if runs is not None:
            t0 = time.perf_counter()
            own = {**timings, "cpu": sum(clock.cpu_seconds[s] for s in ("simulation", "slam", "perception"))}
            result.table2 = runs.table(euclidean=own if clustering == "euclidean" else None)
            result.metrics["table2"] = result.table2
            clock.add("table 2", time.perf_counter() - t0, f"waited for {runs.describe()}")

    if out is not None:
        from .outputs import write_outputs

        # Table 2's runs go on while the figures and the animation are drawn.
        result.out = write_outputs(
            result, Path(out), force=force, animation=animation, progress=progress, rosbag=rosbag, clock=clock,
            complete=table2,
        )
    else:
        table2()
    if progress:
        wall, cpu = clock.elapsed()
        clock.add("whole command", wall, cpu=cpu)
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


#: Table 2's rows: name, clustering method and K, the longest run first.
TABLE2_RUNS = (("knn_200", "knn", 200), ("knn_100", "knn", 100), ("euclidean", "euclidean", 100))


def _table2_run(scenario: Scenario, seed: int, clustering: Clustering, k: int) -> dict[str, float]:
    """One complete single-threaded run for Table 2: wall seconds per stage and ``"cpu"``,
    the CPU seconds of the whole run (its own cost, whatever else shares the cores)."""
    c0 = time.process_time()
    timings = _pipeline(scenario, seed, clustering, k, progress=False, workers=1)[4]
    timings["cpu"] = time.process_time() - c0
    return timings


class Table2Runs:
    """The runs of Table 2, each a complete single-threaded mission (simulation, SLAM,
    clustering, classification, tracking), started when made: in ``workers`` processes side
    by side, or one after the other in this process (at :meth:`table`) with one worker.
    With ``own_euclidean``, the Euclidean row is the caller's own run (given to
    :meth:`table`), not run again."""

    def __init__(self, scenario: Scenario, seed: int, workers: int, own_euclidean: bool = False) -> None:
        self.scenario, self.seed = scenario, seed
        self.runs = tuple(r for r in TABLE2_RUNS if not (own_euclidean and r[0] == "euclidean"))
        self.processes = min(workers, len(self.runs)) if workers > 1 else 0
        self._futures: dict[str, Any] = {}
        self._pool: Any = None
        if self.processes:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            # "spawn": a fresh interpreter per worker, safe whatever threads this one runs.
            self._pool = ProcessPoolExecutor(self.processes, mp_context=multiprocessing.get_context("spawn"))
            for name, method, k in self.runs:
                self._futures[name] = self._pool.submit(_table2_run, scenario, seed, method, k)

    def close(self) -> None:
        """Stops runs still going (after an error or an interrupt) and the processes."""
        if self._pool is None:
            return
        self._pool.shutdown(wait=False, cancel_futures=True)
        # A running task cannot be cancelled: end its process rather than wait for it.
        for process in list((getattr(self._pool, "_processes", None) or {}).values()):
            process.terminate()
        self._pool = None

    def describe(self) -> str:
        where = f"side by side in {self.processes} processes" if self.processes else "one after the other"
        own = " (Euclidean: this run)" if len(self.runs) < len(TABLE2_RUNS) else ""
        return f"{len(self.runs)} complete runs, single-threaded, {where}{own}"

    def table(self, euclidean: dict[str, float] | None = None) -> dict[str, Any]:
        """The measured Table 2 (waits for the runs); ``euclidean``: the caller's own run's
        stage timings and ``"cpu"`` seconds, when it was made with ``own_euclidean``."""
        rows: dict[str, dict[str, float]] = {}
        if len(self.runs) < len(TABLE2_RUNS):
            if euclidean is None:
                raise InvalidInputError("Table2Runs(own_euclidean=True).table needs the euclidean run's timings")
            rows["euclidean"] = euclidean
        for name, method, k in self.runs:
            if self._futures:
                rows[name] = self._futures[name].result()
            else:
                rows[name] = _table2_run(self.scenario, self.seed, method, k)  # type: ignore[arg-type]
        order = [name for name, _, _ in reversed(TABLE2_RUNS)]
        rows = {n: rows[n] for n in order}
        base = rows["euclidean"]
        return {
            "seconds": {n: r["cpu"] for n, r in rows.items()},
            "wall_seconds": {n: r["total"] for n, r in rows.items()},
            "clustering_seconds": {n: r["clustering"] for n, r in rows.items()},
            "ratio_to_euclidean": {n: r["cpu"] / base["cpu"] for n, r in rows.items()},
            "clustering_ratio_to_euclidean": {n: r["clustering"] / base["clustering"] for n, r in rows.items()},
            "paper_seconds": dict(PAPER_TABLE2),
            "paper_ratio_to_euclidean": {n: v / PAPER_TABLE2["euclidean"] for n, v in PAPER_TABLE2.items()},
            "frames": self.scenario.frames,
            "processes": self.processes,
        }


def measure_table2(scenario: Scenario, seed: int, workers: int | None = None) -> dict[str, Any]:
    """The paper's Table 2 measured: the whole mission with Euclidean clustering and with
    K-NN at K = 100 and 200, each a complete single-threaded run in its own process (side by
    side on ``workers`` cores; one after the other here with one). ``seconds`` are each
    run's CPU seconds (its cost, even when runs share cores), ``wall_seconds`` its wall
    time; ``clustering_seconds`` the clustering stage alone."""
    cores = workers_default() if workers is None else integer(workers, "workers", minimum=1)
    return Table2Runs(scenario, seed, cores).table()


def mission_metrics(result: MissionResult, algorithm1: list[PerceptionFrame] | None = None) -> dict[str, Any]:
    """SLAM, perception and timing metrics of a mission, as plain JSON-ready values;
    ``algorithm1``: the frames of the paper's classifier on the mission's scans and online
    poses (run here when ``None``)."""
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
            "paper": evaluate_perception(log, algorithm1)
            if algorithm1 is not None
            else evaluate_perception(
                log, method="paper", poses=result.online_poses, range_noise=result.scenario.lidar.range_noise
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
