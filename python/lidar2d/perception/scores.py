"""Perception scored against the simulator's ground truth.

:func:`evaluate_perception` scores per-frame results (or runs
:func:`~lidar2d.run_perception` first) with the log's per-beam hit ids, object poses and
sizes:

- clustering: purity, over-segmentation (objects split over several clusters) and
  under-segmentation (clusters mixing objects);
- detection: precision and recall of square/circle detections against boxes, circles and
  pedestrians within a distance gate (robot frame, true pose);
- classification: confusion matrix and accuracy (truth: wall -> "wall", box -> "square",
  circle and pedestrian -> "circle");
- size errors: circle radius, box sides, wall length;
- tracking: moving/static accuracy over confirmed track-frames (moving = pedestrian) and
  CLEAR-MOT (MOTA, MOTP, ID switches; Bernardin and Stiefelhagen 2008) in the world frame.

Only objects with at least ``min_hits`` beams in a frame are scored in that frame.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, finite, integer
from ..errors import InvalidInputError
from .detections import KINDS, Detections, as_detections
from .pipeline import PerceptionFrame, check_log, run_perception
from .tracking import Track, Tracks

if TYPE_CHECKING:
    from ..sim.simulation import SimulationLog

TRUE_CLASS = {"wall": "wall", "box": "square", "circle": "circle", "pedestrian": "circle"}
CLASSES = ("wall", "square", "circle")


_TRACKED_CODES = (KINDS.index("square"), KINDS.index("circle"))

#: Frames scored together: arrays over this many frames bound the memory of long logs.
_BATCH_FRAMES = 256


def _match(cost: FloatArray, gate: float) -> list[tuple[int, int]]:
    """Minimum-cost pairs with cost <= gate."""
    if cost.size == 0:
        return []
    rows, cols = _core.linear_assignment(np.where(cost <= gate, cost, 1e6 * gate))
    return [(int(r), int(c)) for r, c in zip(rows.tolist(), cols.tolist()) if cost[r, c] <= gate]


def _ratio(a: float, b: float) -> float:
    return float(a) / float(b) if b else float("nan")


def _mean(v: list[FloatArray]) -> float:
    return float(np.mean(np.concatenate(v))) if v and sum(len(x) for x in v) else float("nan")


@dataclass
class _Truth:
    """The log's objects: ids, kinds and sizes, with what scoring derives from them."""

    ids: NDArray[np.int64]
    kinds: list[str]
    sizes: FloatArray
    is_wall: NDArray[np.bool_] = field(init=False)
    true_class: NDArray[np.int64] = field(init=False)
    _sorted_ids: NDArray[np.int64] = field(init=False)
    _order: NDArray[np.int64] = field(init=False)

    def __post_init__(self) -> None:
        self.is_wall = np.array([k == "wall" for k in self.kinds], dtype=bool)
        self.true_class = np.array([CLASSES.index(TRUE_CLASS[k]) for k in self.kinds], dtype=np.int64)
        self._order = np.argsort(self.ids, kind="stable").astype(np.int64)
        self._sorted_ids = self.ids[self._order]

    def columns(self, hit_ids: NDArray[np.int64]) -> NDArray[np.int64]:
        """The object column of each beam's hit id, -1 for none or an unknown id."""
        if self.ids.size == 0:
            return np.full(hit_ids.shape, -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self._sorted_ids, hit_ids), self.ids.size - 1)
        return np.where(self._sorted_ids[pos] == hit_ids, self._order[pos], -1)


@dataclass
class _Frame:
    """One frame's results beside its ground truth: the hits per object and which objects
    are scored."""

    index: int
    detections: Detections
    tracks: Sequence[Track]
    hits: NDArray[np.int64]
    scored: NDArray[np.bool_]


@dataclass
class _Batch:
    """Consecutive frames' results beside their ground truth, as arrays over all of them
    (scoring frame by frame cost about 50 numpy calls a frame, more than the pipeline).

    Frame ``f`` (``0 <= f < n``, log frame ``start + f``) owns rows
    ``row_start[f]:row_start[f + 1]`` of ``table``, its contingency table of clusters x
    objects over the valid beams (one row per cluster label, at least one per detection),
    and detections ``det_start[f]:det_start[f + 1]`` of ``kind_codes``, ``centers``
    (robot frame), ``sizes``, ``size_len`` and ``partial``; ``hits[f]`` counts the beams on each object, ``scored[f]`` marks those
    with at least ``min_hits``.
    """

    start: int
    detections: list[Detections]
    tracks: list[Sequence[Track]]
    table: NDArray[np.int64]
    row_start: NDArray[np.int64]
    hits: NDArray[np.int64]
    scored: NDArray[np.bool_]
    det_start: NDArray[np.int64]
    kind_codes: NDArray[np.int64]
    centers: FloatArray
    sizes: FloatArray
    size_len: NDArray[np.int64]
    partial: NDArray[np.bool_]

    def frames(self) -> Iterator[_Frame]:
        """The frames one by one (views into the batch)."""
        for f, (dets, tracks) in enumerate(zip(self.detections, self.tracks)):
            yield _Frame(self.start + f, dets, tracks, self.hits[f], self.scored[f])

    def segment_sums(self, rows: NDArray[Any]) -> NDArray[np.int64]:
        """``(n, objects)``: ``rows`` (one per table row) summed over each frame's rows."""
        cum = np.zeros((rows.shape[0] + 1, rows.shape[1]), dtype=np.int64)
        np.cumsum(rows, axis=0, out=cum[1:])
        return cum[self.row_start[1:]] - cum[self.row_start[:-1]]


def _batch(
    start: int, scans: Sequence[Any], frames: Sequence[PerceptionFrame], truth: _Truth, min_hits: int
) -> _Batch:
    n_obj = truth.ids.size
    hit_ids, labels, valid, detections, tracks = [], [], [], [], []
    for f, (scan, pf) in enumerate(zip(scans, frames)):
        hit = np.asarray(scan.hit_ids, dtype=np.int64)
        lab = np.asarray(pf.labels)
        if lab.shape != hit.shape:
            raise InvalidInputError(f"frames[{start + f}].labels must have shape {hit.shape}, got {lab.shape}")
        hit_ids.append(hit.ravel())
        labels.append(lab.ravel())
        valid.append(np.asarray(scan.valid).ravel())
        detections.append(as_detections(pf.detections))
        tracks.append(pf.tracks)
    n = len(detections)
    beams = np.array([h.size for h in hit_ids], dtype=np.int64)
    frame_of_beam = np.repeat(np.arange(n, dtype=np.int64), beams)
    hcol = truth.columns(np.concatenate(hit_ids)) if n else np.zeros(0, dtype=np.int64)
    ok = np.concatenate(valid) & (hcol >= 0) if n else np.zeros(0, dtype=bool)
    fr, cl, ob = frame_of_beam[ok], np.concatenate(labels)[ok].astype(np.int64), hcol[ok]
    # Rows per frame: its largest cluster label among the valid beams + 1, at least its
    # number of detections.
    top = np.full(n, -1, dtype=np.int64)
    np.maximum.at(top, fr, cl)
    n_det = np.array([len(d) for d in detections], dtype=np.int64)
    rows = np.maximum(n_det, top + 1)
    row_start = np.concatenate([[0], np.cumsum(rows)]).astype(np.int64)
    inc = cl >= 0
    cells = (row_start[fr[inc]] + cl[inc]) * n_obj + ob[inc]
    table = np.bincount(cells, minlength=int(row_start[-1]) * n_obj).reshape(int(row_start[-1]), n_obj)
    hits = np.bincount(fr * n_obj + ob, minlength=n * n_obj).reshape(n, n_obj)

    def stacked(name: str, shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
        parts = [getattr(d, name) for d in detections]
        return np.concatenate(parts) if parts else np.zeros(shape, dtype=dtype)

    return _Batch(
        start=start,
        detections=detections,
        tracks=tracks,
        table=table.astype(np.int64, copy=False),
        row_start=row_start,
        hits=hits.astype(np.int64, copy=False),
        scored=hits >= min_hits,
        det_start=np.concatenate([[0], np.cumsum(n_det)]).astype(np.int64),
        kind_codes=stacked("kind_codes", (0,), np.int64),
        centers=stacked("centers", (0, 2), np.float64),
        sizes=stacked("sizes", (0, 3), np.float64),
        size_len=stacked("size_len", (0,), np.int64),
        partial=stacked("partial", (0,), np.bool_),
    )


def _majority_clusters(
    b: _Batch, fi: NDArray[np.int64], js: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """For object ``js[i]`` in frame ``fi[i]``: the row (cluster) of that frame holding most
    of its hits, the first of equal ones, and whether it holds any."""
    c = np.zeros(js.size, dtype=np.int64)
    found = np.zeros(js.size, dtype=bool)
    rows = np.diff(b.row_start)
    has_rows = np.flatnonzero(rows)
    if has_rows.size == 0 or b.table.shape[1] == 0:
        return c, found
    # Segments of frames without rows are empty: reduceat over the others' starts.
    starts = b.row_start[has_rows]
    peak = np.maximum.reduceat(b.table, starts, axis=0)
    segment = np.full(rows.size, -1, dtype=np.int64)
    segment[has_rows] = np.arange(has_rows.size)
    frame_of_row = np.repeat(np.arange(rows.size), rows)
    row_in_frame = np.arange(b.table.shape[0]) - b.row_start[frame_of_row]
    at_peak = np.where(b.table == peak[segment[frame_of_row]], row_in_frame[:, None], b.table.shape[0])
    first = np.minimum.reduceat(at_peak, starts, axis=0)
    seg = segment[fi]
    m = seg >= 0
    c[m] = first[seg[m], js[m]]
    found[m] = peak[seg[m], js[m]] > 0
    return c, found


class _Clustering:
    """Purity, over- and under-segmentation."""

    def __init__(self, truth: _Truth) -> None:
        self.truth = truth
        self.purity = [0, 0]
        self.over = [0, 0]
        self.under = [0, 0]

    def add(self, b: _Batch) -> None:
        t = b.table
        self.purity[0] += int(t.max(axis=1).sum()) if t.size else 0
        self.purity[1] += int(t.sum())
        present = t >= 2
        n_present = present.sum(axis=1)
        with_object = (present & ~self.truth.is_wall).any(axis=1)
        self.under[0] += int(np.count_nonzero((n_present >= 2) & with_object))
        self.under[1] += int(np.count_nonzero(n_present))
        objects = b.scored & ~self.truth.is_wall
        clusters_per_object = b.segment_sums(t > 0)
        self.over[0] += int(np.count_nonzero(clusters_per_object[objects] > 1))
        self.over[1] += int(np.count_nonzero(objects))

    def result(self) -> dict[str, Any]:
        return {
            "purity": _ratio(*self.purity),
            "over_segmentation": _ratio(*self.over),
            "under_segmentation": _ratio(*self.under),
        }


class _Detection:
    """Precision and recall of square/circle detections against the objects, robot frame."""

    def __init__(self, truth: _Truth, object_poses: FloatArray, true_poses: FloatArray, gate: float) -> None:
        self.truth, self.object_poses, self.true_poses, self.gate = truth, object_poses, true_poses, gate
        self.tp = self.n_det = self.n_truth = 0

    def add(self, b: _Batch) -> None:
        # Objects with fewer than min_hits hits are "don't care": matching one is neither a
        # hit nor a false positive.
        objects = ~self.truth.is_wall
        tracked = (b.kind_codes == _TRACKED_CODES[0]) | (b.kind_codes == _TRACKED_CODES[1])
        self.n_det += int(np.count_nonzero(tracked))
        self.n_truth += int(np.count_nonzero(b.scored & objects))
        seen = (b.hits > 0) & objects
        counted = np.concatenate([[0], np.cumsum(tracked)])
        todo = np.flatnonzero((counted[b.det_start[1:]] > counted[b.det_start[:-1]]) & seen.any(axis=1))
        if todo.size == 0:
            return
        # Every object in the robot frame of each frame to match, at once.
        pose = self.true_poses[b.start + todo]
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        d = self.object_poses[b.start + todo][:, :, :2] - pose[:, None, :2]
        truth_xy = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
        for k, f in enumerate(todo.tolist()):
            dets = slice(b.det_start[f], b.det_start[f + 1])
            det_xy = b.centers[dets][tracked[dets]]
            obj = np.flatnonzero(seen[f])
            cost = np.linalg.norm(det_xy[:, None, :] - truth_xy[k, obj][None, :, :], axis=2)
            for _, j in _match(cost, self.gate):
                if b.scored[f, obj[j]]:
                    self.tp += 1
                else:
                    self.n_det -= 1

    def result(self) -> dict[str, Any]:
        return {"precision": _ratio(self.tp, self.n_det), "recall": _ratio(self.tp, self.n_truth)}


class _Classification:
    """Confusion over scored object-frames, each object judged by its majority cluster's
    detection; and the size errors of the correctly classified ones."""

    def __init__(self, truth: _Truth) -> None:
        self.truth = truth
        self.confusion = np.zeros((3, 5), dtype=np.int64)
        self.confusion_objects = np.zeros((3, 5), dtype=np.int64)
        self.errors: dict[str, list[FloatArray]] = {
            "circle_radius": [], "box_side": [], "box_side_two_faces": [], "wall_length": [],
        }

    def add(self, b: _Batch) -> None:
        fi, js = np.nonzero(b.scored)  # frame by frame, objects in column order
        t = self.truth.true_class[js]
        c, found = _majority_clusters(b, fi, js)
        n_c = b.det_start[fi + 1] - b.det_start[fi]
        has_det = found & (c < n_c)
        det = b.det_start[fi] + c  # the majority cluster's detection, where has_det
        # Predicted column: the detection's kind (wall, square, circle, empty), else missed.
        p = np.full(js.size, 4, dtype=np.int64)
        p[has_det] = b.kind_codes[det[has_det]]
        np.add.at(self.confusion, (t, p), 1)
        objects = ~self.truth.is_wall[js]
        np.add.at(self.confusion_objects, (t[objects], p[objects]), 1)
        ok = has_det & (p == t)
        d, j = det[ok], js[ok]
        size, n_size, true_size = b.sizes[d], b.size_len[d], self.truth.sizes[j]
        kind = t[ok]
        circle = (kind == 2) & (n_size >= 1)
        self.errors["circle_radius"].append(np.abs(size[circle, 0] - true_size[circle, 0]))
        box = (kind == 1) & (n_size >= 2)
        sides = np.abs(np.sort(size[box, :2], axis=1) - np.sort(true_size[box, :2], axis=1))
        self.errors["box_side"].append(sides.ravel())
        # Boxes whose two faces were seen whole: the size a LIDAR can measure, not a guess
        # of the hidden side (a partial view's size is a lower bound, see Detection.partial).
        whole = ~b.partial[d][box]
        self.errors["box_side_two_faces"].append(sides[whole].ravel())
        wall = (kind == 0) & (n_size >= 1)
        self.errors["wall_length"].append(np.abs(size[wall, 0] - true_size[wall, 0]))

    def result(self) -> dict[str, Any]:
        cm, co = self.confusion, self.confusion_objects
        out: dict[str, Any] = {
            "class_accuracy": _ratio(np.trace(cm[:, :3]), cm.sum()),
            "class_accuracy_objects": _ratio(np.trace(co[:, :3]), co.sum()),
            "confusion": cm.tolist(),
            "confusion_labels": {"rows": list(CLASSES), "cols": [*CLASSES, "empty", "missed"]},
        }
        for name, errs in self.errors.items():
            out[f"{name}_error"] = _mean(errs)
            out[f"{name}_error_count"] = sum(len(e) for e in errs)
        return out


def _track_arrays(tracks: Sequence[Track]) -> tuple[list[int], FloatArray, list[bool]]:
    """Ids, positions and moving flags of the confirmed tracks."""
    if isinstance(tracks, Tracks):
        keep = np.flatnonzero(tracks.confirmed)
        return tracks.ids[keep].tolist(), tracks.positions[keep], tracks.moving[keep].tolist()
    conf = [t for t in tracks if t.confirmed]
    pos = np.array([t.position for t in conf], dtype=np.float64).reshape(len(conf), 2)
    return [t.id for t in conf], pos, [bool(t.moving) for t in conf]


class _Tracking:
    """Moving/static accuracy and CLEAR-MOT over confirmed tracks against every non-wall
    object (a track may coast over an occluded one), world frame; only scored objects
    count as ground truth."""

    def __init__(self, truth: _Truth, object_poses: FloatArray, gate: float) -> None:
        self.truth, self.object_poses, self.gate = truth, object_poses, gate
        self.pedestrian = np.array([k == "pedestrian" for k in truth.kinds], dtype=bool)
        self.candidates = np.flatnonzero(~truth.is_wall)
        self.gt = self.fp = self.misses = self.switches = 0
        self.moving_ok = self.moving_n = 0
        self.dist: list[FloatArray] = []
        self.last_match: dict[int, int] = {}  # object column -> track id

    def _pairs(self, cost: FloatArray, tid: list[int]) -> dict[int, int]:
        """Candidate -> track pairs: last frame's correspondences still within the gate
        kept (CLEAR-MOT), the rest assigned at minimum cost."""
        pairs: dict[int, int] = {}
        index = {t: b for b, t in reversed(list(enumerate(tid)))}
        for a, cj in enumerate(self.candidates.tolist()):
            prev = self.last_match.get(cj)
            if prev is not None and prev in index:
                b = index[prev]
                if cost[a, b] <= self.gate and b not in pairs.values():
                    pairs[a] = b
        rest_a = [a for a in range(len(self.candidates)) if a not in pairs]
        taken = set(pairs.values())
        rest_b = [b for b in range(len(tid)) if b not in taken]
        for ra, rb in _match(cost[np.ix_(rest_a, rest_b)], self.gate):
            pairs[rest_a[ra]] = rest_b[rb]
        return pairs

    def add(self, f: _Frame) -> None:
        tid, tr_xy, moving = _track_arrays(f.tracks)
        cand = self.candidates
        scored = f.scored
        self.gt += int(np.count_nonzero(scored & ~self.truth.is_wall))
        pairs: dict[int, int] = {}
        cost = np.zeros((0, 0))
        if tid and cand.size:
            truth_w = self.object_poses[f.index][cand, :2]
            cost = np.linalg.norm(truth_w[:, None, :] - tr_xy[None, :, :], axis=2)
            pairs = self._pairs(cost, tid)
        matched = []
        for a, b in pairs.items():
            obj = int(cand[a])
            if scored[obj]:
                matched.append(cost[a, b])
                if obj in self.last_match and self.last_match[obj] != tid[b]:
                    self.switches += 1
                self.moving_n += 1
                self.moving_ok += int(moving[b] == bool(self.pedestrian[obj]))
            self.last_match[obj] = tid[b]
        self.dist.append(np.array(matched, dtype=np.float64))
        self.fp += len(tid) - len(pairs)
        self.misses += int(np.count_nonzero(scored & ~self.truth.is_wall)) - len(matched)

    def result(self) -> dict[str, Any]:
        return {
            "moving_accuracy": _ratio(self.moving_ok, self.moving_n),
            "moving_count": self.moving_n,
            "mota": 1.0 - _ratio(self.misses + self.fp + self.switches, self.gt),
            "motp": _mean(self.dist),
            "id_switches": self.switches,
            "false_positives": self.fp,
            "misses": self.misses,
            "ground_truth": self.gt,
        }


def evaluate_perception(
    log: SimulationLog,
    frames: Sequence[PerceptionFrame] | None = None,
    *,
    min_hits: int = 5,
    gate: float = 0.5,
    **pipeline: Any,
) -> dict[str, Any]:
    """Score perception on a simulation log against its ground truth.

    Args:
        log: the :class:`~lidar2d.sim.simulation.SimulationLog`.
        frames: per-frame results (e.g. from :func:`run_perception`: beam labels, robot-frame
            detections, world-frame tracks); when ``None`` the pipeline is run here with
            ``**pipeline`` passed to :func:`run_perception` (``method``, ``poses``, ...).
        min_hits: an object is scored in a frame when at least this many beams hit it.
        gate: distance (m) within which a detection or a track matches an object.

    Returns:
        A dict of plain floats, ints and lists:
        ``frames``; clustering ``purity`` (share of clustered beams that belong to their
        cluster's majority object; the room's walls meet at corners, so wall clusters
        holding two walls count as impure), ``over_segmentation`` (fraction of scored
        non-wall object-frames whose hits span several clusters), ``under_segmentation``
        (fraction of clusters holding >= 2 points of each of two objects that are not both
        walls); detection ``precision``, ``recall``; ``class_accuracy`` and
        ``confusion`` (rows: true wall/square/circle; columns: predicted
        wall/square/circle/empty/missed) over scored object-frames, plus
        ``class_accuracy_objects`` (boxes, circles, pedestrians only); size errors
        ``circle_radius_error`` (mean abs, m), ``box_side_error`` (mean abs over both
        sides), ``box_side_two_faces_error`` (the same over boxes seen by two whole faces,
        not :attr:`~lidar2d.Detection.partial`), ``wall_length_error`` (mean abs against the full wall, which occlusion
        shortens), each over correctly classified object-frames, with ``*_count``;
        ``moving_accuracy`` over confirmed track-frames matched to an object and its
        ``moving_count``; CLEAR-MOT ``mota``, ``motp`` (m), ``id_switches``,
        ``false_positives``, ``misses``, ``ground_truth``. Detections and tracks that match
        an object seen by fewer than ``min_hits`` beams (or by none, for a track coasting
        over an occluded object) are "don't care": neither hits nor false positives.
    """
    check_log(log, ("scans", "times", "true_poses", "hit_ids", "object_ids"))
    mh = integer(min_hits, "min_hits", minimum=1)
    g = finite(gate, "gate", positive=True)
    if frames is None:
        frames = run_perception(log, **pipeline)
    elif pipeline:
        raise InvalidInputError(f"pipeline options {sorted(pipeline)} need frames=None")
    if len(frames) != len(log.scans):
        raise InvalidInputError(f"frames must have one entry per frame ({len(log.scans)}), got {len(frames)}")
    truth = _Truth(np.asarray(log.object_ids, dtype=np.int64), list(log.object_kinds), np.asarray(log.object_sizes))
    object_poses = np.asarray(log.object_poses)
    true_poses = np.asarray(log.true_poses)
    families = (
        _Clustering(truth),
        _Detection(truth, object_poses, true_poses, g),
        _Classification(truth),
        _Tracking(truth, object_poses, g),
    )
    clustering, detection, classification, tracking = families
    for start in range(0, len(frames), _BATCH_FRAMES):
        span = range(start, min(start + _BATCH_FRAMES, len(frames)))
        batch = _batch(start, [log.scans[i] for i in span], [frames[i] for i in span], truth, mh)
        clustering.add(batch)
        classification.add(batch)
        detection.add(batch)
        for f in batch.frames():
            tracking.add(f)
    out: dict[str, Any] = {"frames": len(frames)}
    for family in families:
        out.update(family.result())
    return _ordered(out)


#: The keys of :func:`evaluate_perception`'s result, in their documented order.
_KEYS = (
    "frames", "purity", "over_segmentation", "under_segmentation", "precision", "recall", "class_accuracy",
    "class_accuracy_objects", "confusion", "confusion_labels", "circle_radius_error", "circle_radius_error_count",
    "box_side_error", "box_side_error_count", "box_side_two_faces_error", "box_side_two_faces_error_count",
    "wall_length_error", "wall_length_error_count", "moving_accuracy",
    "moving_count", "mota", "motp", "id_switches", "false_positives", "misses", "ground_truth",
)


def _ordered(out: dict[str, Any]) -> dict[str, Any]:
    return {k: out[k] for k in _KEYS}
