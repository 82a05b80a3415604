"""What the map knows about a frame's clusters: static structure from an occupancy grid.

A LIDAR frame sees pieces: a wall cut by a doorway, an occluder or dropout gives short
straight clusters that look like the face of a box, and a shelf longer than any box looks
like a wall. The occupancy grid that SLAM builds has seen the whole scene, so it tells them
apart:

- the grid's occupied cells (of its surface layer, :attr:`OccupancyGrid.surface
  <lidar2d.OccupancyGrid.surface>`, which beams grazing a wall do not erase) form connected
  *structures*; a closed box-sized one is an *object* (a box, a shelf of any length, a
  desk), with its rectangle; the rest is the building and its wall pieces;
- a cluster lying on the building is a wall when the mapped straight run through it is
  longer than any box (a straight piece's run goes on across doorways), or when it is a
  corner seen from inside on a structure longer than any box; a box's corner or a straight
  face that does not go on (a desk against a wall) keeps its label;
- a straight cluster on a structure narrower and no longer than a box (a line of cells:
  a corridor wall piece between two doorways that the map holds apart from the rest of
  its wall) is a wall when, across a doorway, the mapped line goes on for more than a
  box's length; another box's face in line with it does not go on so far;
- a cluster lying on an object that the classifier called a wall, or a circle too large
  for a circle, is a box of the object's rectangle (boxes of any aspect ratio); a partial
  view of a box (one face, or an occluded end) takes the object's rectangle too, so its
  size is what the map saw, not a guess from one face.

Clusters that lie on no mapped structure (walkers: the map clears their traces) keep the
classifier's label. Algorithm 1 (``method="paper"``) never uses the map: it is the paper's
baseline.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_poses
from ..errors import InvalidInputError
from .clustering import euclidean_clusters
from .config import ClassifierConfig
from .detections import KINDS, Detections

_WALL, _SQUARE, _CIRCLE = KINDS.index("wall"), KINDS.index("square"), KINDS.index("circle")


@dataclass(frozen=True)
class StaticMap:
    """The static structures of an occupancy grid, for :func:`label_with_map`.

    Build it with :meth:`from_grid`.

    Attributes:
        resolution: cells per metre of the grid.
        origin: ``(x, y)`` world position (m) of the lower-left corner of cell ``(0, 0)``.
        structure: ``(rows, cols)`` int64 structure id of each cell, -1 for none; cells
            next to an occupied cell carry its id too (a point's cell may be off by one
            through range noise and the pose estimate).
        occupied: ``(rows, cols)`` bool, the occupied cells.
        rectangles: ``(S, 5)`` each structure's oriented bounding rectangle ``(cx, cy,
            length, width, angle)`` (m, m, m, m, rad; world frame; length along angle).
    """

    resolution: float
    origin: FloatArray
    structure: NDArray[np.int64]
    occupied: NDArray[np.bool_]
    rectangles: FloatArray

    closed: NDArray[np.bool_]

    def objects(self, config: ClassifierConfig) -> NDArray[np.bool_]:
        """``(S,)`` the structures that are objects: closed outlines (three sides of their
        rectangle mapped; two walls meeting at a corner or a junction map two) whose
        shorter side is a box's (``[min_box_side, 1.15 * max_box_side]``), of any length;
        thinner ones are walls or wall pieces, wider ones the building."""
        short = self.rectangles[:, 2:4].min(axis=1)
        return self.closed & (short >= config.min_box_side) & (short <= 1.15 * config.max_box_side)

    @classmethod
    def from_grid(
        cls,
        grid: Any,
        *,
        min_logodds: float = 1.0,
        layer: Literal["surface", "logodds"] = "surface",
        config: ClassifierConfig | None = None,
    ) -> StaticMap:
        """The structures of ``grid`` (an :class:`~lidar2d.OccupancyGrid`, world frame).

        Args:
            grid: the occupancy grid, e.g. :meth:`lidar2d.Slam.occupancy_grid`.
            min_logodds: a cell is occupied above this log-odds; 1.0 (two hits with the
                default sensor model, or more hits than misses) keeps the trace a walker
                leaves in one keyframe out of the structures, and keeps the cells of a face
                that sparse beams hit only now and then.
            layer: the grid's layer to read: ``"surface"`` (:attr:`OccupancyGrid.surface
                <lidar2d.OccupancyGrid.surface>`), where beams grazing a wall or a shelf do
                not erase it, or ``"logodds"``, the occupancy localization uses (office
                corridor walls there are a few per cent occupied, shelves in pieces). In the
                surface layer a desk 5 cm from a wall joins the wall's structure;
                :func:`label_with_map` tells its face from the wall's by shape.
            config: the box sides the classifier expects (``min_box_side``,
                ``max_box_side``; default :class:`ClassifierConfig`): structures up to
                :data:`FACE_GAP` cells apart, none of them an object (see :meth:`objects`),
                whose union is a closed outline with a box's shorter side are one object: the faces of a
                box or shelf whose corners the scans left unmapped (a shelf of the
                standard suite's warehouse-rplidar-a2-1 was two structures, its north face
                alone a straight 8 m line, so every view of that face was a wall).
        """
        if not all(hasattr(grid, a) for a in ("logodds", "surface", "resolution", "origin_pose")):
            raise InvalidInputError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
        if layer not in ("surface", "logodds"):
            raise InvalidInputError(f"layer must be 'surface' or 'logodds', got {layer!r}")
        if abs(float(grid.origin_pose[2])) > 1e-12:
            raise InvalidInputError("grid must not be turned (origin yaw 0)")
        res = float(grid.resolution)
        origin = np.asarray(grid.origin_pose[:2], dtype=np.float64)
        occupied = np.asarray(getattr(grid, layer)) > min_logodds
        rows, cols = np.nonzero(occupied)
        centres = np.column_stack([(cols + 0.5) / res, (rows + 0.5) / res]) + origin
        # 8-connected cells: neighbours up to a diagonal apart.
        labels = euclidean_clusters(centres, 1.5 / res) if len(centres) else np.zeros(0, dtype=np.int64)
        rectangles, closed = _outlines(centres, labels, res)
        labels, rectangles, closed = _join_faces(
            centres, labels, rectangles, closed, res, ClassifierConfig() if config is None else config
        )
        structure = np.full(occupied.shape, -1, dtype=np.int64)
        for dr in (-1, 0, 1):  # grow by one cell: a point near a structure lies on it
            for dc in (-1, 0, 1):
                r, c = rows + dr, cols + dc
                ok = (r >= 0) & (r < occupied.shape[0]) & (c >= 0) & (c < occupied.shape[1])
                free = structure[r[ok], c[ok]] < 0
                structure[r[ok][free], c[ok][free]] = labels[ok][free]
        structure[rows, cols] = labels
        return cls(res, origin, structure, occupied, rectangles, closed)

    def cells(self, points: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """Row, column and inside-the-grid mask of world ``points``."""
        ij = np.floor((points - self.origin) * self.resolution).astype(np.int64)
        inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self.structure.shape[1]) & (
            ij[:, 1] < self.structure.shape[0]
        )
        return np.where(inside, ij[:, 1], 0), np.where(inside, ij[:, 0], 0), inside

    def structure_of(self, points: FloatArray) -> NDArray[np.int64]:
        """The structure id under each world point, -1 for none."""
        r, c, inside = self.cells(points)
        return np.where(inside, self.structure[r, c], -1)


#: Largest gap (cells) between two faces of one box that :meth:`StaticMap.from_grid` joins.
FACE_GAP = 3.2


def _outlines(centres: FloatArray, labels: NDArray[np.int64], res: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Each structure's rectangle and whether three of its sides are mapped (closed)."""
    n = int(labels.max()) + 1 if labels.size else 0
    rectangles = np.zeros((n, 5))
    closed = np.zeros(n, dtype=bool)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n + 1))
    for s in range(n):
        pts = centres[order[bounds[s] : bounds[s + 1]]]
        rectangles[s] = _rectangle(pts)
        closed[s] = _sides_seen(pts, rectangles[s], 1.0 / res) >= 3
    return rectangles, closed


def _corners(rect: FloatArray) -> FloatArray:
    cx, cy, length, width, angle = rect
    u, v = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
    return np.array([(cx, cy) + a * length / 2 * u + b * width / 2 * v for a in (-1, 1) for b in (-1, 1)])


def _join_faces(
    centres: FloatArray,
    labels: NDArray[np.int64],
    rectangles: FloatArray,
    closed: NDArray[np.bool_],
    res: float,
    config: ClassifierConfig,
) -> tuple[NDArray[np.int64], FloatArray, NDArray[np.bool_]]:
    """``labels``, ``rectangles`` and ``closed`` with the faces of one box joined (see
    :meth:`StaticMap.from_grid` ``config``)."""
    if not labels.size:
        return labels, rectangles, closed
    short = rectangles[:, 2:4].min(axis=1)
    objects = closed & (short >= config.min_box_side) & (short <= 1.15 * config.max_box_side)
    near = euclidean_clusters(centres, FACE_GAP / res)
    pairs = np.unique(np.column_stack([near, labels]), axis=0)
    pairs = pairs[~objects[pairs[:, 1]]]  # what is not an object already
    counts = np.bincount(pairs[:, 0])
    slack = 2.0 / res  # the members' rectangles hold their cells within about a cell
    joined = labels.copy()
    changed = False
    for g in np.flatnonzero(counts > 1).tolist():
        members = pairs[pairs[:, 0] == g, 1]
        # The union's size from its members' rectangles first (cheap), its cells only then.
        rough = _rectangle(np.concatenate([_corners(rectangles[m]) for m in members.tolist()]))
        if not config.min_box_side - slack <= min(rough[2], rough[3]) <= 1.15 * config.max_box_side + slack:
            continue
        union = np.isin(labels, members)
        rect = _rectangle(centres[union])
        side = min(rect[2], rect[3])
        if config.min_box_side <= side <= 1.15 * config.max_box_side and _sides_seen(centres[union], rect, 1.0 / res) >= 3:
            joined[union] = members[0]
            changed = True
    if not changed:
        return labels, rectangles, closed
    compact = np.unique(joined, return_inverse=True)[1].astype(np.int64).ravel()
    return (compact, *_outlines(centres, compact, res))


def _rectangle(pts: FloatArray) -> FloatArray:
    """``(cx, cy, length, width, angle)`` of the smallest-area rectangle around cell centres
    (length along angle): angles searched by half a degree over a quarter turn, then by a
    twentieth around the best (on a 12 m shelf a 0.05 degree error moves a corner 1 cm)."""
    if len(pts) < 2:
        return np.array([pts[0, 0], pts[0, 1], 0.0, 0.0, 0.0])

    def extents(angles: FloatArray) -> tuple[FloatArray, FloatArray]:
        c, s = np.cos(angles), np.sin(angles)
        a, b = pts[:, :1] * c + pts[:, 1:] * s, -pts[:, :1] * s + pts[:, 1:] * c
        return np.stack([a.min(axis=0), b.min(axis=0)]), np.stack([a.max(axis=0), b.max(axis=0)])

    coarse = np.deg2rad(np.arange(0.0, 90.0, 0.5))
    lo, hi = extents(coarse)
    best = coarse[np.argmin(np.prod(hi - lo, axis=0))]
    fine = best + np.deg2rad(np.arange(-0.5, 0.5001, 0.05))
    lo, hi = extents(fine)
    k = int(np.argmin(np.prod(hi - lo, axis=0)))
    angle, (lo_a, lo_b), (hi_a, hi_b) = float(fine[k]), lo[:, k], hi[:, k]
    length, width = hi_a - lo_a, hi_b - lo_b
    if width > length:  # length along the angle
        angle, length, width = angle + np.pi / 2, width, length
    ma, mb = (lo_a + hi_a) / 2, (lo_b + hi_b) / 2
    c, s = np.cos(fine[k]), np.sin(fine[k])
    return np.array([ma * c - mb * s, ma * s + mb * c, length, width, _wrap(angle)])


def _sides_seen(pts: FloatArray, rect: FloatArray, cell: float) -> int:
    """How many sides of ``rect`` have occupied cells (``pts``) along half their length or more."""
    cx, cy, length, width, angle = rect
    c, s = np.cos(angle), np.sin(angle)
    d = pts - (cx, cy)
    a, b = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    seen = 0
    for along, across, extent, half_span in ((a, b, width, length), (b, a, length, width)):
        for sign in (-1.0, 1.0):
            near = np.abs(across - sign * extent / 2) <= 1.5 * cell
            bins = np.unique(np.floor((along[near] + half_span / 2) / cell))
            seen += int(len(bins) * cell >= 0.5 * half_span)
    return seen


def label_with_map(
    frames: Sequence[tuple[Detections, FloatArray, NDArray[np.int64]]],
    poses: FloatArray,
    static: StaticMap,
    config: ClassifierConfig,
) -> list[Detections]:
    """Robot-frame detections relabelled with what ``static`` knows (see the module
    docstring), all frames at once (the per-point work in the core, ``maplabel.rs``).

    Args:
        frames: per frame its fitted classifier's ``detections`` (robot frame), its
            ``(M, 2)`` clustered points (robot frame) and their ``(M,)`` cluster labels
            (-1: none), as the detections.
        poses: ``(F, 3)`` robot pose estimates (world frame, the map's).
        static: the map's structures.
        config: the classifier's settings (box and circle limits, ``map_share``).

    Returns:
        One :class:`Detections` per frame: the input where nothing changed, a new one
        otherwise.
    """
    return label_and_share(frames, poses, static, config)[0]


def label_and_share(
    frames: Sequence[tuple[Detections, FloatArray, NDArray[np.int64]]],
    poses: FloatArray,
    static: StaticMap,
    config: ClassifierConfig,
) -> tuple[list[Detections], list[FloatArray], list[NDArray[np.bool_]]]:
    """:func:`label_with_map`, and per frame what
    :func:`~lidar2d.perception.pipeline.map_shares` gives for the relabelled detections
    (each square's and circle's share of its points on a mapped structure, 0 for the rest),
    from the same pass over the points in the core; and per frame which detections became
    boxes of a mapped object's rectangle (their size is the map's, not measured: see
    :meth:`Tracker.update <lidar2d.perception.tracking.Tracker.update>`'s ``map_sized``)."""
    if not frames:
        return [], [], []
    dets = [f[0] for f in frames]
    offset = np.concatenate([[0], np.cumsum([len(d) for d in dets])]).astype(np.int64)
    n = int(offset[-1])
    if n == 0:
        return dets, [np.zeros(0) for _ in dets], [np.zeros(0, dtype=bool) for _ in dets]
    kinds = np.concatenate([d.kind_codes for d in dets]).astype(np.int64)
    occluded = np.concatenate([d.occluded for d in dets])
    faces = np.concatenate([d.extra for d in dets])
    point_offset = np.concatenate([[0], np.cumsum([len(f[2]) for f in frames])]).astype(np.int64)
    pts = np.concatenate([f[1] for f in frames]) if point_offset[-1] else np.zeros((0, 2))
    lab = np.concatenate([f[2] for f in frames]).astype(np.int64)
    # The per-point work (every clustered point of every frame on the grid) runs in the core.
    partial = (kinds == _SQUARE) & (occluded | (faces < 2))
    n_s = len(static.rectangles)
    lengths = static.rectangles[:, 2].copy() if n_s else np.zeros(0)
    # Narrower than any box (as :meth:`StaticMap.objects` says): a line of cells, blurred
    # by noise to 2-4 cells, not a box's outline.
    thin = static.rectangles[:, 3] < config.min_box_side if n_s else np.zeros(0, dtype=bool)
    best, to_box, to_wall, line, share = _core.label_with_map(
        (np.ascontiguousarray(pts, dtype=np.float64), lab, point_offset, offset, as_poses(poses, "poses"), kinds, partial),
        (static.structure, static.occupied, (float(static.origin[0]), float(static.origin[1])), static.resolution),
        (static.objects(config), lengths, thin, config.map_share, 1.15 * config.max_box_side, 2.3 * config.max_radius),
    )
    rect = static.rectangles[np.maximum(best, 0)] if n_s else np.zeros((n, 5))
    mean, axis, lo, hi = line[:, :2], line[:, 2], line[:, 3], line[:, 4]
    u = np.column_stack([np.cos(axis), np.sin(axis)])
    changed = np.zeros(len(dets), dtype=bool)
    changed[np.searchsorted(offset, np.flatnonzero(to_wall | to_box), side="right") - 1] = True
    out = []
    for f, d in enumerate(dets):
        if not changed[f]:
            out.append(d)
            continue
        a, b = offset[f], offset[f + 1]
        walls, boxes = np.flatnonzero(to_wall[a:b]), np.flatnonzero(to_box[a:b])
        pf = poses[f]
        k_, centers, sizes = d.kind_codes.copy(), d.centers.copy(), d.sizes.copy()
        size_len, angles, occ = d.size_len.copy(), d.angles.copy(), d.occluded.copy()
        extra, extra_mask = d.extra.copy(), d.extra_mask.copy()
        for k in walls.tolist():
            gk = a + k
            mid = mean[gk] + (lo[gk] + hi[gk]) / 2 * u[gk]
            k_[k], size_len[k], sizes[k] = _WALL, 1, (hi[gk] - lo[gk], 0.0, 0.0)
            centers[k] = _to_robot(pf, mid)
            angles[k] = _wrap(axis[gk] - pf[2])
        for k in boxes.tolist():
            cx, cy, length, width, angle = rect[a + k]
            k_[k], size_len[k] = _SQUARE, 3
            sizes[k] = (length, width, _wrap(angle - pf[2]))
            centers[k] = _to_robot(pf, np.array([cx, cy]))
            angles[k], occ[k] = sizes[k, 2], False
            if d.extra_key == "faces":  # the map's rectangle is the whole outline: not partial
                extra[k], extra_mask[k] = 2.0, True
        for k in walls.tolist():
            extra_mask[k] = False
        out.append(Detections(
            k_, centers, sizes, size_len, d.residuals, angles, d.n_points, occ, d.frame, d.extra_key, extra,
            extra_mask,
        ))
    frames_of = [slice(offset[f], offset[f + 1]) for f in range(len(dets))]
    return out, [share[s] for s in frames_of], [to_box[s] for s in frames_of]


def merge_mapped_pieces(
    labels: NDArray[np.int64], detections: Detections, shares: FloatArray, map_sized: NDArray[np.bool_]
) -> tuple[NDArray[np.int64], Detections, FloatArray, NDArray[np.bool_]]:
    """One frame's pieces of one mapped object as one detection.

    A box or shelf seen in pieces (a walker in front of it, a sparse stretch of a grazing
    face) gives several clusters, and :func:`label_and_share` gives each the object's
    rectangle: one object, several detections, all but one of them false. The pieces are
    the ``map_sized`` detections with the same rectangle (centre and size); the first keeps
    its place and takes the others' beams and points.

    Args:
        labels: ``(B,)`` the frame's cluster label per beam (-1: none).
        detections, shares, map_sized: the frame's detections and, per detection, its share
            of points on the map and whether its size is a mapped object's, as
            :func:`label_and_share` gives them.

    Returns:
        ``labels``, ``detections``, ``shares`` and ``map_sized`` with the pieces merged (the
        inputs themselves when nothing is merged).
    """
    pieces = np.flatnonzero(map_sized)
    if len(pieces) < 2:
        return labels, detections, shares, map_sized
    rect = np.column_stack([detections.centers[pieces], detections.sizes[pieces]])
    _, first, group = np.unique(rect, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(pieces):
        return labels, detections, shares, map_sized
    target = np.arange(len(detections))
    target[pieces] = pieces[first[group.ravel()]]
    keep = target == np.arange(len(detections))
    index = np.cumsum(keep) - 1
    n_points = np.bincount(target, weights=detections.n_points, minlength=len(detections))
    on_map = np.bincount(target, weights=shares * detections.n_points, minlength=len(detections))
    d = detections
    merged = Detections(
        d.kind_codes[keep], d.centers[keep], d.sizes[keep], d.size_len[keep], d.residuals[keep], d.angles[keep],
        n_points[keep].astype(np.int64), d.occluded[keep], d.frame, d.extra_key, d.extra[keep], d.extra_mask[keep],
    )
    new_labels = np.where(labels >= 0, index[target[np.maximum(labels, 0)]], -1)
    return new_labels, merged, on_map[keep] / np.maximum(n_points[keep], 1), map_sized[keep]


def _to_robot(pose: FloatArray, xy: FloatArray) -> FloatArray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = xy - pose[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)
