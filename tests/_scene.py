"""A tiny analytic ray caster for perception tests: walls and box edges as segments, circles,
each with an id, seen from a sensor pose. Independent of lidar2d's own simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def box_segments(center: tuple[float, float], w: float, h: float, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    e1, e2 = np.array([c, s]), np.array([-s, c])
    m = np.asarray(center, dtype=float)
    corners = [m + sx * w / 2 * e1 + sy * h / 2 * e2 for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return np.array([[corners[i], corners[(i + 1) % 4]] for i in range(4)])


@dataclass
class Scene:
    segments: list[np.ndarray] = field(default_factory=list)  # each (2, 2)
    segment_ids: list[int] = field(default_factory=list)
    circles: list[tuple[float, float, float]] = field(default_factory=list)
    circle_ids: list[int] = field(default_factory=list)

    def wall(self, a: tuple[float, float], b: tuple[float, float], oid: int) -> None:
        self.segments.append(np.array([a, b], dtype=float))
        self.segment_ids.append(oid)

    def box(self, center: tuple[float, float], w: float, h: float, angle: float, oid: int) -> None:
        for seg in box_segments(center, w, h, angle):
            self.segments.append(seg)
            self.segment_ids.append(oid)

    def circle(self, center: tuple[float, float], r: float, oid: int) -> None:
        self.circles.append((center[0], center[1], r))
        self.circle_ids.append(oid)

    def cast(
        self, origin: tuple[float, float], beams: int = 720, noise: float = 0.0, seed: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ranges (inf on a miss), beam angles (world frame, from -pi) and hit ids."""
        ang = -np.pi + np.arange(beams) * 2 * np.pi / beams
        d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        o = np.asarray(origin, dtype=float)
        best = np.full(beams, np.inf)
        ids = np.full(beams, -1)
        if self.segments:
            seg = np.array(self.segments)
            p, q = seg[:, 0] - o, seg[:, 1] - o
            e = q - p
            den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (p[None, :, 0] * e[None, :, 1] - p[None, :, 1] * e[None, :, 0]) / den
                u = (p[None, :, 0] * d[:, None, 1] - p[None, :, 1] * d[:, None, 0]) / den
            t = np.where((t > 0) & (u >= 0) & (u <= 1) & np.isfinite(t), t, np.inf)
            j = np.argmin(t, axis=1)
            tj = t[np.arange(beams), j]
            better = tj < best
            best[better] = tj[better]
            ids[better] = np.array(self.segment_ids)[j[better]]
        for (cx, cy, r), oid in zip(self.circles, self.circle_ids):
            c = np.array([cx, cy]) - o
            b = d @ c
            disc = b * b - (c @ c - r * r)
            t = np.where((disc >= 0) & (b > 0), b - np.sqrt(np.maximum(disc, 0)), np.inf)
            better = t < best
            best[better] = t[better]
            ids[better] = oid
        if noise > 0:
            rng = np.random.default_rng(seed)
            best = best + rng.normal(0, noise, beams) * np.isfinite(best)
        return best, ang, ids


def points_of(ranges: np.ndarray, angles: np.ndarray, origin: tuple[float, float]) -> np.ndarray:
    ok = np.isfinite(ranges)
    r, a = ranges[ok], angles[ok]
    return np.column_stack([origin[0] + r * np.cos(a), origin[1] + r * np.sin(a)])
