"""Pictures of a simulation: the world, the true and odometry trajectories, one scan."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from .simulation import SimulationLog


def plot_log(log: SimulationLog, path: str | Path, frame: int | None = None) -> None:
    """Save a PNG of the world, the trajectories and the scan of ``frame`` (default middle).

    Written to a temporary name and renamed, so ``path`` never holds a partial file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    k = len(log) // 2 if frame is None else frame
    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=110)
    w = log.world
    for (x0, y0), (x1, y1) in w.walls:
        ax.plot([x0, x1], [y0, y1], color="k", lw=2)
    for cx, cy, bw, bh, a in w.boxes:
        c, s = np.cos(a), np.sin(a)
        corners = np.array([[-bw, -bh], [bw, -bh], [bw, bh], [-bw, bh]]) / 2
        pts = corners @ np.array([[c, s], [-s, c]]) + [cx, cy]
        ax.add_patch(Polygon(pts, closed=True, fc="0.75", ec="k"))
    for (cx, cy, r), role in zip(w.circles, w.roles[len(w.walls) + len(w.boxes) :]):
        ax.add_patch(Circle((cx, cy), r, fc="gold" if role == "target" else "0.75", ec="k"))
    ax.plot(*log.true_poses[:, :2].T, color="tab:blue", lw=1.5, label="robot (true)")
    ax.plot(*log.odometry_poses[:, :2].T, color="tab:red", lw=1, ls="--", label="robot (odometry)")
    ped = [j for j, kind in enumerate(log.object_kinds) if kind == "pedestrian"]
    for n, j in enumerate(ped):
        ax.plot(*log.object_poses[:, j, :2].T, lw=0.8, alpha=0.7, label=f"pedestrian {n + 1} ({log.object_roles[j]})")
        x, y = log.object_poses[k, j, :2]
        ax.add_patch(Circle((x, y), log.object_sizes[j, 0], fc="none", ec="tab:green", lw=1.5))
    pts = log.scans[k].points("world")
    ax.scatter(pts[:, 0], pts[:, 1], s=2, color="tab:purple", label=f"scan, frame {k}")
    ax.plot(*log.true_poses[k, :2], marker="o", color="tab:blue")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{log.name}: {len(log)} frames, dt = {log.dt} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)


__all__ = ["plot_log"]
