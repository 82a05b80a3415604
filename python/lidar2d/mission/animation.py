"""The whole run as a GIF: world, trajectories, scan, detections and robot every few frames.

Fast by construction: the static world and the legend are drawn once and kept as a pixel
buffer; each frame restores it and draws only what changed (blitting: one Line2D for the
scan, one LineCollection for every outline), then the frame's pixels go to Pillow,
quantized to one palette computed once. Redrawing the whole figure per frame cost about
0.3 s a frame. Text is the slowest thing Agg draws (a 60-character title took 12 of a
frame's 19 ms), so the outlines carry their state in their style (solid: moving, dashed:
static or not tracked), and the one line of text per frame, a title that counts them, is
drawn by Pillow into the frame's pixels with matplotlib's own font.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._atomic import atomic_write
from ..errors import InvalidInputError
from ..se2 import transform_points
from .figures import KIND_COLORS, _pyplot, draw_world, frame_outlines

if TYPE_CHECKING:
    from .result import MissionResult

#: Colours of the GIF's palette: the figure uses a few flat colours and anti-aliased edges.
_PALETTE_COLORS = 96


def _world_limits(result: MissionResult, margin: float = 0.5) -> tuple[float, float, float, float]:
    """A fixed view: the world's shapes and both trajectories, with a margin (m)."""
    world = result.log.world
    xy = [np.asarray(result.log.true_poses)[:, :2], np.asarray(result.online_poses)[:, :2]]
    for (x0, y0), (x1, y1) in world.walls:
        xy.append(np.array([[x0, y0], [x1, y1]]))
    for cx, cy, bw, bh, _ in world.boxes:
        r = 0.5 * float(np.hypot(bw, bh))
        xy.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
    for cx, cy, r in world.circles:
        xy.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
    pts = np.concatenate(xy)
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _legend(ax: Any) -> None:
    """What the colours and line styles mean (drawn once, in the background)."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=KIND_COLORS["square"], lw=2, label="square"),
        Line2D([], [], color=KIND_COLORS["circle"], lw=2, label="circle"),
        Line2D([], [], color=KIND_COLORS["wall"], lw=3, label="wall"),
        Line2D([], [], color="k", lw=1.5, label="moving"),
        Line2D([], [], color="k", lw=1.5, ls="--", label="static / new"),
        Line2D([], [], color="tab:green", lw=1, label="true path"),
        Line2D([], [], color="tab:blue", lw=1, label="SLAM path"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)


def _swatch(width: int) -> np.ndarray:
    """A ``(width, 3)`` row of every colour the frames draw, in equal runs."""
    from matplotlib.colors import to_rgb

    colors = [*KIND_COLORS.values(), "tab:green", "tab:blue", "tab:purple", "white", "black"]
    rgb = (np.array([to_rgb(c) for c in colors]) * 255).astype(np.uint8)
    return rgb[np.arange(width) * len(colors) // width]


class _Frames:
    """The figure, its static background and the artists that change per frame."""

    def __init__(self, result: MissionResult) -> None:
        from matplotlib.collections import LineCollection

        plt = _pyplot()
        self.result = result
        self.fig, ax = plt.subplots(figsize=(7.4, 5.2), dpi=80)
        self.fig.subplots_adjust(left=0.08, right=0.8)
        self.ax = ax
        draw_world(ax, result.log.world, alpha=0.3)
        x0, x1, y0, y1 = _world_limits(result)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_autoscale_on(False)

        def dynamic(artist: Any) -> Any:
            artist.set_animated(True)
            return artist

        (self.true_path,) = ax.plot([], [], color="tab:green", lw=1, animated=True)
        (self.online_path,) = ax.plot([], [], color="tab:blue", lw=1, animated=True)
        (self.scan,) = ax.plot([], [], ".", color="tab:purple", ms=1.5, animated=True)
        self.outlines = dynamic(ax.add_collection(LineCollection([], linewidths=2)))
        (self.robot,) = ax.plot([], [], "o", color="tab:blue", ms=6, animated=True)
        (self.heading,) = ax.plot([], [], "-", color="tab:blue", lw=2, animated=True)
        ax.set_title(" ", fontsize=9)  # room for the title Pillow draws
        _legend(ax)
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)
        top = ax.get_window_extent().y1  # pixels from the bottom
        self.title_xy = (0.5 * (ax.get_window_extent().x0 + ax.get_window_extent().x1),
                         self.fig.bbox.height - top - 6)

    def render(self, i: int) -> tuple[np.ndarray, str]:
        """The RGB pixels ``(H, W, 3)`` of frame ``i`` and its title."""
        r, log, canvas = self.result, self.result.log, self.fig.canvas
        pose = r.online_poses[i]
        self.true_path.set_data(*log.true_poses[: i + 1, :2].T)
        self.online_path.set_data(*r.online_poses[: i + 1, :2].T)
        self.scan.set_data(*transform_points(pose, log.scans[i].points("robot")).T)
        drawn = frame_outlines(r, i)
        self.outlines.set_segments([xy for xy, _, _, _ in drawn])
        self.outlines.set_colors([KIND_COLORS[kind] for _, _, kind, _ in drawn])
        self.outlines.set_linewidths([3.0 if kind == "wall" else 2.0 for _, _, kind, _ in drawn])
        self.outlines.set_linestyles(
            ["-" if kind == "wall" or label.endswith(", moving") else "--" for _, label, kind, _ in drawn]
        )
        kinds = [kind for _, _, kind, _ in drawn]
        moving = sum(label.endswith(", moving") for _, label, _, _ in drawn)
        self.robot.set_data([pose[0]], [pose[1]])
        self.heading.set_data([pose[0], pose[0] + 0.4 * np.cos(pose[2])], [pose[1], pose[1] + 0.4 * np.sin(pose[2])])
        title = (
            f"frame {i}  t = {log.times[i]:.1f} s: {kinds.count('square')} squares, "
            f"{kinds.count('circle')} circles ({moving} moving)"
        )
        canvas.restore_region(self.background)
        for artist in (self.true_path, self.online_path, self.scan, self.outlines, self.robot, self.heading):
            self.ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy(), title

    def close(self) -> None:
        _pyplot().close(self.fig)


def animation(result: MissionResult, path: Path, every: int = 10, fps: int = 15, progress: bool = False) -> None:
    """A GIF of the run: world, robot, scan and detections every ``every`` frames, at
    ``fps`` frames per second."""
    from matplotlib.font_manager import FontProperties, findfont
    from PIL import Image, ImageDraw, ImageFont
    from tqdm.auto import tqdm

    frames = list(range(0, len(result.log), every))
    movie = _Frames(result)
    font = ImageFont.truetype(findfont(FontProperties()), size=round(9 * movie.fig.dpi / 72))
    images = []
    palette = None
    try:
        for i in tqdm(frames, desc="animation", unit="frame", disable=not progress, leave=False):
            rgb, title = movie.render(i)
            if palette is None:
                # One palette for the whole GIF, from the first frame and a swatch of every
                # colour drawn later (its anti-aliased edges come from the same colours).
                swatch = np.repeat(np.repeat(_swatch(rgb.shape[1])[None], 8, axis=0), 1, axis=1)
                source = Image.fromarray(np.concatenate([rgb, swatch]))
                palette = source.quantize(_PALETTE_COLORS, method=Image.Quantize.MEDIANCUT)
            img = Image.fromarray(rgb)
            ImageDraw.Draw(img).text(movie.title_xy, title, fill=(0, 0, 0), font=font, anchor="md")
            images.append(img.quantize(palette=palette, dither=Image.Dither.NONE))
    finally:
        movie.close()
    if not images:
        raise InvalidInputError("the run has no frame to animate")

    def save(tmp: Path) -> None:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0,
        )

    atomic_write(path, save)
