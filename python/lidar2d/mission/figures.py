"""The paper's Figures 4-8 and an animation of the whole run, drawn with matplotlib (Agg).

Every function takes the :class:`~lidar2d.mission.result.MissionResult` and a path, draws
what the run computed (nothing is computed here) and writes the file atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._atomic import atomic_write
from ..errors import InvalidInputError
from ..perception.classify import Detection
from ..se2 import transform_points
from ..sim.world import World

if TYPE_CHECKING:
    from .result import MissionResult

KIND_COLORS = {"wall": "tab:gray", "square": "tab:orange", "circle": "tab:green", "empty": "k"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    plt = _pyplot()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format=path.suffix[1:], bbox_inches="tight"))
    plt.close(fig)


def draw_world(ax: Any, world: World, alpha: float = 1.0) -> None:
    """Walls, boxes and static circles of ``world`` (world frame, m)."""
    from matplotlib.patches import Circle, Polygon

    for (x0, y0), (x1, y1) in world.walls:
        ax.plot([x0, x1], [y0, y1], color="k", lw=2, alpha=alpha)
    for cx, cy, bw, bh, a in world.boxes:
        c, s = np.cos(a), np.sin(a)
        corners = np.array([[-bw, -bh], [bw, -bh], [bw, bh], [-bw, bh]]) / 2
        ax.add_patch(Polygon(corners @ np.array([[c, s], [-s, c]]) + [cx, cy], fc="0.85", ec="k", alpha=alpha))
    roles = world.roles[len(world.walls) + len(world.boxes) :]
    for (cx, cy, r), role in zip(world.circles, roles):
        ax.add_patch(Circle((cx, cy), r, fc="gold" if role == "target" else "0.85", ec="k", alpha=alpha))


def _show_map(ax: Any, grid: Any, margin: float = 0.5) -> None:
    """The occupancy grid, with the view cropped to the cells that are known."""
    img = grid.image()
    ax.imshow(img, cmap="gray", origin="upper", extent=grid.extent, vmin=0, vmax=255)
    rows, cols = np.nonzero(img != 205)
    if rows.size:
        x0, _, _, y1 = grid.extent
        res = 1.0 / grid.resolution
        ax.set_xlim(x0 + cols.min() * res - margin, x0 + (cols.max() + 1) * res + margin)
        ax.set_ylim(y1 - (rows.max() + 1) * res - margin, y1 - rows.min() * res + margin)


def _robot_marker(ax: Any, pose: np.ndarray, color: str = "tab:blue") -> None:
    ax.plot(pose[0], pose[1], "o", color=color, ms=6)
    ax.arrow(pose[0], pose[1], 0.4 * np.cos(pose[2]), 0.4 * np.sin(pose[2]), width=0.03, color=color)


#: Vertices of a circle's outline: enough for a smooth circle at figure scale.
_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 49)


def detection_outline(det: Detection, pose: np.ndarray) -> tuple[np.ndarray, str, np.ndarray] | None:
    """The world-frame outline of a robot-frame detection seen at robot pose ``pose``, as a
    polyline ``(K, 2)``, with its label (empty for walls) and centre; ``None`` for what is not drawn
    (empty clusters, and wall clusters around a corner, whose points show them better)."""
    center = transform_points(pose, np.asarray(det.center, dtype=float).reshape(1, 2))[0]
    if det.kind == "circle":
        r = det.size[0]
        xy = center + r * np.column_stack([np.cos(_CIRCLE), np.sin(_CIRCLE)])
        return xy, f"circle r={r:.2f} m", center
    if det.kind == "square":
        w, h, a = det.size
        c, s = np.cos(a + pose[2]), np.sin(a + pose[2])
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]]) / 2
        return corners @ np.array([[c, s], [-s, c]]) + center, f"square {w:.2f} x {h:.2f} m", center
    if det.kind == "wall" and det.residual <= 0.05:
        a = det.angle + pose[2]
        d = 0.5 * det.size[0] * np.array([np.cos(a), np.sin(a)])
        return np.stack([center - d, center + d]), "", center
    return None


def frame_outlines(result: MissionResult, frame: int) -> list[tuple[np.ndarray, str, str, np.ndarray]]:
    """Every drawn detection of ``frame``: ``(outline, label, kind, centre)``, the label of a square
    or circle followed by the moving/static label of the confirmed track it updated."""
    pose = result.online_poses[frame]
    pf = result.perception[frame]
    moving = {t.detection: t.moving for t in pf.tracks if t.confirmed and t.detection >= 0}
    out: list[tuple[np.ndarray, str, str, np.ndarray]] = []
    for j, det in enumerate(pf.detections):
        drawn = detection_outline(det, pose)
        if drawn is None:
            continue
        xy, label, center = drawn
        if label and j in moving:
            label += ", moving" if moving[j] else ", static"
        out.append((xy, label, det.kind, center))
    return out


def _draw_detections(ax: Any, result: MissionResult, frame: int) -> None:
    for xy, label, kind, center in frame_outlines(result, frame):
        color = KIND_COLORS[kind]
        if kind == "wall":
            ax.plot(*xy.T, color=color, lw=3, alpha=0.6)
        else:
            ax.plot(*xy.T, color=color, lw=2)
            ax.annotate(label, center, xytext=(6, 6), textcoords="offset points", fontsize=7, color=color)


def fig4_pose_graph(result: MissionResult, path: Path) -> None:
    """Fig. 4: the pose graph and map of the first scans (:attr:`MissionResult.initial_graph`)."""
    plt = _pyplot()
    graph = result.initial_graph
    if graph is None:
        raise InvalidInputError("the result has no initial pose graph (run_mission computes it)")
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    _show_map(ax, graph.grid)
    poses = graph.poses
    ax.plot(*poses[:, :2].T, "-", color="tab:blue", lw=1)
    ax.plot(*poses[:, :2].T, "o", color="tab:blue", ms=5, label=f"pose-graph nodes ({len(poses)})")
    ax.set_title(f"Fig. 4: pose graph of the first {graph.scans} scans")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    _save(fig, path)


def fig5_map(result: MissionResult, path: Path) -> None:
    """Fig. 5: the final map with the true, odometry and SLAM trajectories and loop closures."""
    plt = _pyplot()
    log = result.log
    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=110)
    _show_map(ax, result.slam.occupancy_grid())
    ax.plot(*log.true_poses[:, :2].T, color="tab:green", lw=2, label="true")
    ax.plot(*log.odometry_poses[:, :2].T, color="tab:red", lw=1, ls="--", label="odometry")
    ax.plot(*result.trajectory[:, :2].T, color="tab:blue", lw=1, label="SLAM")
    kf = result.slam.poses()
    for lc in result.slam.loop_closures():
        a, b = kf[lc.reference], kf[lc.current]
        ax.plot([a[0], b[0]], [a[1], b[1]], color="magenta", lw=1)
    ax.plot([], [], color="magenta", lw=1, label=f"loop closures ({len(result.slam.loop_closures())})")
    m = result.metrics.get("slam", {})
    if m:
        ax.set_title(
            f"Fig. 5: map and trajectories (ATE: SLAM {100 * m['ate_rmse_m']:.1f} cm, "
            f"odometry {100 * m['odometry_ate_rmse_m']:.1f} cm)"
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    _save(fig, path)


def fig_detections(result: MissionResult, frame: int, path: Path, title: str) -> None:
    """Figs. 6 and 7: the scan of ``frame`` and its detections (shape, size, moving/static)."""
    plt = _pyplot()
    log = result.log
    pose = result.online_poses[frame]
    pf = result.perception[frame]
    scan = log.scans[frame]
    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=110)
    draw_world(ax, log.world, alpha=0.25)
    pts = transform_points(pose, scan.points("robot"))
    labels = pf.labels[scan.valid]
    ax.scatter(*pts[labels < 0].T, s=2, color="0.6")
    ax.scatter(*pts[labels >= 0].T, s=3, c=labels[labels >= 0] % 10, cmap="tab10")
    _draw_detections(ax, result, frame)
    _robot_marker(ax, pose)
    ax.set_title(f"{title}: frame {frame}, t = {log.times[frame]:.1f} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    _save(fig, path)


def fig8_clustering(result: MissionResult, path: Path) -> None:
    """Fig. 8: K-NN clustering (a) beside Euclidean clustering (b) on the same frame
    (:attr:`MissionResult.clustering_comparison`)."""
    plt = _pyplot()
    cmp = result.clustering_comparison
    if cmp is None:
        raise InvalidInputError("the result has no clustering comparison (run_mission computes it)")
    pts = cmp.points
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), dpi=110, sharex=True, sharey=True)
    for ax, (name, labels) in zip(
        axes,
        [(f"(a) K-NN clustering, K = {cmp.k}", cmp.knn_labels), ("(b) Euclidean clustering", cmp.euclidean_labels)],
    ):
        ax.scatter(*pts[labels < 0].T, s=2, color="0.7")
        ax.scatter(*pts[labels >= 0].T, s=3, c=labels[labels >= 0] % 10, cmap="tab10")
        ax.set_title(f"{name}: {int(labels.max()) + 1 if labels.size else 0} clusters")
        ax.set_xlabel("x (m, robot frame)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y (m, robot frame)")
    fig.suptitle(f"Fig. 8: clustering methods on frame {cmp.frame} (tolerance {cmp.tolerance} m)")
    _save(fig, path)
