"""Everything a mission writes into its output directory, and its report.

Files (all written into a staging directory renamed into place at the end):

- ``fig4_pose_graph.png`` .. ``fig8_clustering.png``, ``mission.gif``: the paper's figures;
- ``map.png``, ``map.pgm`` + ``map.yaml`` (ROS map_server), ``graph.g2o``;
- ``trajectory_slam.tum``, ``trajectory_online.tum``, ``trajectory_true.tum``,
  ``trajectory_odometry.tum`` (TUM: ``t x y z qx qy qz qw``);
- ``detections.jsonl`` and ``tracks.jsonl``: one JSON object per frame;
- ``metrics.json`` and ``report.md``;
- with ``rosbag``, ``rosbag/`` (a ROS 2 bag in MCAP storage, see :mod:`lidar2d.mission.rosbag`).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._atomic import atomic_write, staged_directory, write_text
from ..io.tum import write_tum
from ..sim.scenario import Scenario
from ..slam.config import SlamConfig
from . import figures
from .animation import animation as animate
from .clock import StageClock

if TYPE_CHECKING:
    from .result import MissionResult


def _jsonable(value: Any) -> Any:
    """Plain JSON values; NaN and inf become null (JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _jsonl_rows(result: MissionResult) -> tuple[str, str]:
    det_lines, track_lines = [], []
    times = result.log.times
    for i, pf in enumerate(result.perception):
        dets = [
            {
                "kind": d.kind,
                "frame": d.frame,
                "center": d.center,
                "size": d.size,
                "angle": d.angle,
                "n_points": d.n_points,
                "residual": d.residual,
            }
            for d in pf.detections
        ]
        tracks = [
            {
                "id": t.id,
                "kind": t.kind,
                "position": t.position,
                "velocity": t.velocity,
                "size": t.size,
                "confirmed": t.confirmed,
                "moving": t.moving,
            }
            for t in pf.tracks
        ]
        det_lines.append(json.dumps(_jsonable({"frame": i, "time": float(times[i]), "detections": dets})))
        track_lines.append(json.dumps(_jsonable({"frame": i, "time": float(times[i]), "tracks": tracks})))
    return "\n".join(det_lines) + "\n", "\n".join(track_lines) + "\n"


def write_outputs(
    result: MissionResult,
    out: Path,
    *,
    force: bool = False,
    animation: bool = True,
    progress: bool = False,
    rosbag: bool = False,
    clock: StageClock | None = None,
    complete: Callable[[], None] | None = None,
) -> Path:
    """Write every output of ``result`` into ``out`` (see the module docstring); ``clock``
    times the figures, the animation and the files as stages of the command. ``complete``,
    when given, is called after the figures, the animation and the bag, before the files
    that hold the whole result (``metrics.json``, ``report.md``): work still running (Table
    2's runs) finishes meanwhile."""
    clock = StageClock(False) if clock is None else clock
    with staged_directory(out, force=force) as stage:
        with clock.stage("figures"):
            _figures(result, stage)
        if animation:
            with clock.stage("animation"):
                animate(result, stage / "mission.gif", progress=progress)
        if rosbag:
            from .rosbag import write_mission_rosbag

            with clock.stage("rosbag"):
                write_mission_rosbag(result, stage / "rosbag")
        if complete is not None:
            complete()
        with clock.stage("files"):
            _files(result, stage, clock)
    return out


def _figures(result: MissionResult, stage: Path) -> None:
    """Figs. 4-8."""
    figures.fig4_pose_graph(result, stage / "fig4_pose_graph.png")
    figures.fig5_map(result, stage / "fig5_map.png")
    for n, frame in ((6, 230), (7, 700)):
        if frame < len(result.log):
            figures.fig_detections(result, frame, stage / f"fig{n}_frame{frame}.png", f"Fig. {n}")
    figures.fig8_clustering(result, stage / "fig8_clustering.png")


def _files(result: MissionResult, stage: Path, clock: StageClock) -> None:
    """The map, the graph, the trajectories, detections and tracks, metrics and report;
    ``metrics.json`` also holds the command's stage times so far."""
    log = result.log
    grid = result.slam.occupancy_grid()
    grid.save_png(stage / "map.png")
    grid.save_map_server(stage / "map")
    atomic_write(stage / "graph.g2o", result.slam.pose_graph().write_g2o)
    for name, poses in (
        ("slam", result.trajectory),
        ("online", result.online_poses),
        ("true", log.true_poses),
        ("odometry", log.odometry_poses),
    ):
        atomic_write(stage / f"trajectory_{name}.tum", functools.partial(write_tum, times=log.times, poses=poses))
    dets, tracks = _jsonl_rows(result)
    write_text(stage / "detections.jsonl", dets)
    write_text(stage / "tracks.jsonl", tracks)
    metrics = {**result.metrics, "command_timings_s": {k: round(v, 3) for k, v in clock.seconds.items()}}
    write_text(stage / "metrics.json", json.dumps(_jsonable(metrics), indent=2) + "\n")
    write_text(stage / "report.md", report(result))


def _pct(x: Any) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{100 * x:.1f} %"


def _m(x: Any, unit: str = "m", scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{scale * x:.{digits}f} {unit}"


def is_paper_scene(scenario: Scenario) -> bool:
    """The paper's scene (room, robot and route, LIDAR, pedestrians), whatever its length."""
    paper = Scenario.paper()
    return all(getattr(scenario, k) == getattr(paper, k) for k in ("dt", "world", "robot", "lidar", "pedestrians"))


def describe(scenario: Scenario) -> str:
    """One line on what a scenario holds: the robot's speed, the walkers and the obstacles."""
    walkers = scenario.pedestrians
    who = "no pedestrians"
    if walkers:
        lo, hi = min(p.speed for p in walkers), max(p.speed for p in walkers)
        speed = f"{lo:.2f}" if lo == hi else f"{lo:.2f}-{hi:.2f}"
        behaviours = ", ".join(sorted({p.behavior for p in walkers}))
        who = f"{len(walkers)} pedestrian{'s' * (len(walkers) != 1)} at {speed} m/s ({behaviours})"
    w = scenario.world
    return (
        f"robot {scenario.robot.speed:.2f} m/s, {who}, {len(w.boxes)} box{'es' * (len(w.boxes) != 1)}, "
        f"{len(w.circles)} circle{'s' * (len(w.circles) != 1)}, a {scenario.lidar.beams}-beam "
        f"{math.degrees(scenario.lidar.fov):.0f} deg LIDAR of {scenario.lidar.max_range:g} m"
    )


def report(result: MissionResult) -> str:
    """The mission report (Markdown). It describes the scenario it ran; for the paper's scene it
    sets every result beside the paper's numbers."""
    m = result.metrics
    is_paper = is_paper_scene(result.scenario)
    lines = [
        f"# Mission report: {m['scenario']}",
        "",
        (
            f"{m['frames']} frames of the paper's experiment: {describe(result.scenario)}."
            if is_paper
            else f"{m['frames']} frames of scenario {m['scenario']!r}: {describe(result.scenario)}. "
            "The paper's numbers are for its own scene and are left out."
        ),
        "",
        "## Time per stage (figures aside)",
        "",
        "| stage | seconds |",
        "|---|---|",
        *[f"| {k} | {v:.3f} |" for k, v in m["timings_s"].items()],
        "",
        *(_table2_section(m["table2"], is_paper) if "table2" in m else []),
        *_slam_section(m["slam"]),
        *_perception_section(m["perception"]["fit"], m["perception"]["paper"]),
        *(_paper_frames_section(m["paper_frames"]) if is_paper else []),
        "## Figures",
        "",
        "![Fig. 4](fig4_pose_graph.png)",
        "",
        "![Fig. 8](fig8_clustering.png)",
        "",
    ]
    return "\n".join(lines)


def _table2_section(t2: dict[str, Any], is_paper: bool) -> list[str]:
    """The paper's Table 2 with ours beside it (the paper's columns on its own scene only)."""
    paper_cols = ("| paper (s) | paper ratio ", "|---|---") if is_paper else ("", "")
    lines = [
        "## Table 2: the whole mission with each clustering method",
        "",
        f"| method {paper_cols[0]}| lidar2d (s) | lidar2d ratio | clustering only (s) |",
        f"|---{paper_cols[1]}|---|---|---|",
    ]
    for name, label in (("euclidean", "Euclidean"), ("knn_100", "K-NN, K = 100"), ("knn_200", "K-NN, K = 200")):
        theirs = f"{t2['paper_seconds'][name]:.1f} | {t2['paper_ratio_to_euclidean'][name]:.1f} | " if is_paper else ""
        lines.append(
            f"| {label} | {theirs}{t2['seconds'][name]:.3f} | {t2['ratio_to_euclidean'][name]:.2f} | "
            f"{t2['clustering_seconds'][name]:.3f} |"
        )
    return [*lines, ""]


def _slam_section(s: dict[str, Any]) -> list[str]:
    return [
        f"## SLAM (paper parameters: {_paper_parameters()})",
        "",
        "| | value |",
        "|---|---|",
        f"| ATE RMSE, SLAM (final) | {_m(s['ate_rmse_m'], 'cm', 100, 2)} |",
        f"| ATE RMSE, SLAM (online) | {_m(s['ate_rmse_online_m'], 'cm', 100, 2)} |",
        f"| ATE RMSE, odometry alone | {_m(s['odometry_ate_rmse_m'], 'cm', 100, 2)} |",
        f"| keyframes | {s['keyframes']} |",
        f"| loop closures | {s['loop_closures']} |",
        f"| scans that fell back on odometry | {s['fallbacks']} |",
        "",
        "![map](fig5_map.png)",
        "",
    ]


def _perception_section(fit: dict[str, Any], paper: dict[str, Any]) -> list[str]:
    rows = [
        ("class accuracy", "class_accuracy", _pct),
        ("class accuracy (boxes, circles, pedestrians)", "class_accuracy_objects", _pct),
        ("detection precision", "precision", _pct),
        ("detection recall", "recall", _pct),
        ("circle radius error", "circle_radius_error", lambda v: _m(v, "cm", 100, 2)),
        ("box side error", "box_side_error", lambda v: _m(v, "cm", 100, 2)),
        ("wall length error", "wall_length_error", lambda v: _m(v, "m", 1, 2)),
        ("moving/static accuracy", "moving_accuracy", _pct),
        ("MOTA", "mota", lambda v: "n/a" if v is None else f"{v:.3f}"),
        ("MOTP", "motp", lambda v: _m(v, "cm", 100, 2)),
        ("ID switches", "id_switches", lambda v: str(v)),
        ("clustering purity", "purity", _pct),
    ]
    return [
        "## Detection, classification and tracking (objects with >= 5 hits)",
        "",
        "| metric | fitted classifier | paper's Algorithm 1 |",
        "|---|---|---|",
        *[f"| {label} | {fmt(fit.get(key))} | {fmt(paper.get(key))} |" for label, key, fmt in rows],
    ]


def _paper_frames_section(frames: dict[str, Any]) -> list[str]:
    """The paper's frames 230 and 700: its sizes, ours and the truth."""

    def sizes(xs: list[float]) -> str:
        return ", ".join(f"{x:.3f}" for x in xs) or "none"

    lines = ["", "## The paper's frames 230 and 700", ""]
    for frame, cmp in frames.items():
        circles = sorted(d["size"][0] for d in cmp["detected"] if d["kind"] == "circle")
        squares = sorted(max(d["size"][:2]) for d in cmp["detected"] if d["kind"] == "square")
        true_c = sorted(o["size"][0] for o in cmp["truth"] if o["kind"] in ("circle", "pedestrian"))
        true_s = sorted(max(o["size"]) for o in cmp["truth"] if o["kind"] == "box")
        lines += [
            f"**Frame {frame}.** Paper: radii {sizes(cmp['paper']['circle_radii'])}, squares "
            f"{sizes(cmp['paper']['square_sizes'])} (no ground truth). lidar2d: radii {sizes(circles)}, "
            f"squares (longer side) {sizes(squares)}; truth: radii {sizes(true_c)}, squares {sizes(true_s)}.",
            "",
            f"![frame {frame}](fig{6 if frame == '230' else 7}_frame{frame}.png)",
            "",
        ]
    return lines


def _paper_parameters() -> str:
    """The paper's SLAM parameters in words, from :meth:`SlamConfig.paper`."""
    p = SlamConfig.paper()
    return (
        f"max range {p.max_lidar_range:g} m, {p.map_resolution:g} cells/m, "
        f"loop closure threshold {p.loop_closure.threshold:g}, radius {p.loop_closure.search_radius:g} m"
    )
