"""The whole run as a GIF: world, trajectories, scan, detections and robot every few frames.

Fast by construction: matplotlib draws the static part once (world, axes, legend) and it is
reduced to a palette image; every frame is a copy of it on which Pillow draws what changed
(paths, scan, outlines, robot, title) straight in palette indices, through the axes' own
data-to-pixel transform. No figure is redrawn and no frame is quantized: a frame costs about
a millisecond where redrawing the figure cost 0.3 s and blitting with Agg 19 ms. The
dynamic colours have palette entries of their own, so they are exact. Pillow draws neither
dashes nor anti-aliased lines: an outline's state is its width (thick: a moving track,
thin: static or not yet tracked).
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
    from PIL import Image

    from .result import MissionResult

#: Palette entries for the static background; the dynamic colours take entries after them.
_BACKGROUND_COLORS = 200

#: Colours drawn per frame (matplotlib names), by role.
_INK = {
    **{f"kind:{kind}": color for kind, color in KIND_COLORS.items()},
    "true": "tab:green",
    "slam": "tab:blue",
    "scan": "tab:purple",
    "text": "black",
}

#: Outline widths in pixels.
_WALL_WIDTH, _MOVING_WIDTH, _OTHER_WIDTH = 3, 3, 1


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
    """What the colours and line widths mean (drawn once, in the background)."""
    from matplotlib.lines import Line2D

    px = 72 / ax.figure.dpi  # points per pixel
    handles = [
        Line2D([], [], color=KIND_COLORS["square"], lw=_MOVING_WIDTH * px, label="square"),
        Line2D([], [], color=KIND_COLORS["circle"], lw=_MOVING_WIDTH * px, label="circle"),
        Line2D([], [], color=KIND_COLORS["wall"], lw=_WALL_WIDTH * px, label="wall"),
        Line2D([], [], color="k", lw=_MOVING_WIDTH * px, label="moving"),
        Line2D([], [], color="k", lw=_OTHER_WIDTH * px, label="static / new"),
        Line2D([], [], color=_INK["true"], lw=px, label="true path"),
        Line2D([], [], color=_INK["slam"], lw=px, label="SLAM path"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)


class _Frames:
    """The background as a palette image, the palette index of each dynamic colour, and the
    affine map from world metres to image pixels."""

    def __init__(self, result: MissionResult) -> None:
        from matplotlib.colors import to_rgb
        from matplotlib.font_manager import FontProperties, findfont
        from PIL import Image, ImageFont

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(7.4, 5.2), dpi=80)
        try:
            fig.subplots_adjust(left=0.08, right=0.8)
            draw_world(ax, result.log.world, alpha=0.3)
            x0, x1, y0, y1 = _world_limits(result)
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_aspect("equal")
            ax.set_title(" ", fontsize=9)  # room for the title drawn per frame
            _legend(ax)
            fig.canvas.draw()
            rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
            # Display coordinates have their origin at the bottom left, images at the top left.
            to_display = ax.transData.get_affine().get_matrix()
            box = ax.get_window_extent()
            self.font = ImageFont.truetype(findfont(FontProperties()), size=round(9 * fig.dpi / 72))
        finally:
            plt.close(fig)
        height = rgb.shape[0]
        flip = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, height], [0.0, 0.0, 1.0]])
        self.to_pixels = (flip @ to_display)[:2]
        self.title_xy = (0.5 * (box.x0 + box.x1), height - box.y1 - 6)
        background = Image.fromarray(rgb).quantize(
            _BACKGROUND_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
        )
        palette = background.getpalette() or []
        used = min(len(palette) // 3, _BACKGROUND_COLORS)
        inks = [round(255 * c) for name in _INK.values() for c in to_rgb(name)]
        background.putpalette(palette[: 3 * used] + inks)
        self.ink = {role: used + i for i, role in enumerate(_INK)}
        self.background = background
        self.result = result

    def _pixels(self, xy: np.ndarray) -> list[float]:
        """World points ``(N, 2)`` (m) as the flat pixel list Pillow draws."""
        return (xy @ self.to_pixels[:, :2].T + self.to_pixels[:, 2]).ravel().tolist()

    def render(self, i: int) -> Image.Image:
        """Frame ``i`` as a palette image."""
        from PIL import ImageDraw

        r, log = self.result, self.result.log
        pose = r.online_poses[i]
        img = self.background.copy()
        draw = ImageDraw.Draw(img)
        for role, path in (("true", log.true_poses), ("slam", r.online_poses)):
            if i > 0:
                draw.line(self._pixels(path[: i + 1, :2]), fill=self.ink[role], width=1)
        scan = np.asarray(self._pixels(transform_points(pose, log.scans[i].points("robot")))).reshape(-1, 2)
        dots = np.concatenate([scan + (dx, dy) for dx in (0.0, 1.0) for dy in (0.0, 1.0)])
        draw.point(dots.ravel().tolist(), fill=self.ink["scan"])
        drawn = frame_outlines(r, i)
        for xy, label, kind, _ in drawn:
            if kind == "wall":
                width = _WALL_WIDTH
            else:
                width = _MOVING_WIDTH if label.endswith(", moving") else _OTHER_WIDTH
            draw.line(self._pixels(xy), fill=self.ink[f"kind:{kind}"], width=width, joint="curve")
        cx, cy = self._pixels(np.asarray(pose[:2], dtype=float).reshape(1, 2))
        draw.ellipse((cx - 3, cy - 3, cx + 3, cy + 3), fill=self.ink["slam"])
        tip = pose[:2] + 0.4 * np.array([np.cos(pose[2]), np.sin(pose[2])])
        draw.line([cx, cy, *self._pixels(tip.reshape(1, 2))], fill=self.ink["slam"], width=2)
        kinds = [kind for _, _, kind, _ in drawn]
        moving = sum(label.endswith(", moving") for _, label, _, _ in drawn)
        title = (
            f"frame {i}  t = {log.times[i]:.1f} s: {kinds.count('square')} squares, "
            f"{kinds.count('circle')} circles ({moving} moving)"
        )
        draw.text(self.title_xy, title, fill=self.ink["text"], font=self.font, anchor="md")
        return img


def animation(result: MissionResult, path: Path, every: int = 10, fps: int = 15, progress: bool = False) -> None:
    """A GIF of the run: world, robot, scan and detections every ``every`` frames, at
    ``fps`` frames per second."""
    from tqdm.auto import tqdm

    frames = list(range(0, len(result.log), every))
    if not frames:
        raise InvalidInputError("the run has no frame to animate")
    movie = _Frames(result)
    images = [
        movie.render(i) for i in tqdm(frames, desc="animation", unit="frame", disable=not progress, leave=False)
    ]

    def save(tmp: Path) -> None:
        # optimize=False: every frame shares one palette already; Pillow's per-frame palette
        # pruning took 80 % of the save for a third off the file.
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0,
            optimize=False,
        )

    atomic_write(path, save)
