"""The figure of a localization run: the map, the trusted trajectory, where the robot was
(re)localized and lost, and the places the global search followed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..slam.grid import OccupancyGrid
from .run import LocalizationRun


def plot_localization(grid: OccupancyGrid, run: LocalizationRun, path: Path, title: str = "") -> None:
    """Draw ``run`` over ``grid`` (world frame) into ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import Affine2D

    fig, ax = plt.subplots(figsize=(9, 9))
    # Walls are one cell thick: pool the image by its darkest pixel so that they survive the
    # figure's resolution.
    img = grid.image()
    f = max(1, math.ceil(max(img.shape) / 1000))
    rows, cols = (img.shape[0] // f) * f, (img.shape[1] // f) * f
    pooled = img[img.shape[0] - rows :, :cols].reshape(rows // f, f, cols // f, f).min(axis=(1, 3))
    x0, y0, yaw = (float(v) for v in grid.origin_pose)
    extent = (x0, x0 + cols / grid.resolution, y0, y0 + rows / grid.resolution)
    shown = ax.imshow(pooled, cmap="gray", vmin=0, vmax=255, extent=extent, interpolation="nearest")
    if yaw:
        # A map_server origin with a yaw turns the image about its lower-left corner.
        shown.set_transform(Affine2D().rotate_around(x0, y0, yaw) + ax.transData)
    poses = run.poses()
    tracked = run.tracking()
    places = np.concatenate([np.zeros((0, 3))] + [r.hypotheses for r in run.results])
    if len(places):
        ax.plot(places[:, 0], places[:, 1], ".", color="tab:orange", ms=3, label="hypotheses while searching")
    # Gaps where the pose was not trusted break the line.
    line = np.where(tracked[:, None], poses[:, :2], np.nan)
    ax.plot(line[:, 0], line[:, 1], "-", color="tab:blue", lw=1.0, label="trajectory (tracking)")
    found = run.localized_at()
    if found:
        ax.plot(poses[found, 0], poses[found, 1], "o", color="tab:green", ms=8, mfc="none", mew=2, label="(re)localized")
    lost = [i for i in run.lost_at() if run.results[i].pose is not None]
    if lost:
        ax.plot(poses[lost, 0], poses[lost, 1], "x", color="tab:red", ms=9, mew=2, label="lost")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper right")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
