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

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core
from .._validate import FloatArray, finite, integer
from ..errors import InvalidInputError
from .pipeline import PerceptionFrame, run_perception

if TYPE_CHECKING:
    from ..sim.simulation import SimulationLog

TRUE_CLASS = {"wall": "wall", "box": "square", "circle": "circle", "pedestrian": "circle"}
CLASSES = ("wall", "square", "circle")


def _to_robot(pose: FloatArray, xy: FloatArray) -> FloatArray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = xy - pose[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def _match(cost: FloatArray, gate: float) -> list[tuple[int, int]]:
    """Minimum-cost pairs with cost <= gate."""
    if cost.size == 0:
        return []
    rows, cols = _core.linear_assignment(np.where(cost <= gate, cost, 1e6 * gate))
    return [(int(r), int(c)) for r, c in zip(rows, cols) if cost[r, c] <= gate]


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
        sides), ``wall_length_error`` (mean abs against the full wall, which occlusion
        shortens), each over correctly classified object-frames, with ``*_count``;
        ``moving_accuracy`` over confirmed track-frames matched to an object and its
        ``moving_count``; CLEAR-MOT ``mota``, ``motp`` (m), ``id_switches``,
        ``false_positives``, ``misses``, ``ground_truth``. Detections and tracks that match
        an object seen by fewer than ``min_hits`` beams (or by none, for a track coasting
        over an occluded object) are "don't care": neither hits nor false positives.
    """
    mh = integer(min_hits, "min_hits", minimum=1)
    g = finite(gate, "gate", positive=True)
    if frames is None:
        frames = run_perception(log, **pipeline)
    elif pipeline:
        raise InvalidInputError(f"pipeline options {sorted(pipeline)} need frames=None")
    if len(frames) != len(log.scans):
        raise InvalidInputError(f"frames must have one entry per frame ({len(log.scans)}), got {len(frames)}")
    ids = np.asarray(log.object_ids)
    kinds = list(log.object_kinds)
    sizes = np.asarray(log.object_sizes)
    col = {int(o): j for j, o in enumerate(ids)}
    is_wall = np.array([k == "wall" for k in kinds])
    true_cls = [CLASSES.index(TRUE_CLASS[k]) for k in kinds]
    pred_index = {"wall": 0, "square": 1, "circle": 2, "empty": 3}
    n_obj = len(ids)

    purity_num = purity_den = 0
    over_num = over_den = 0
    under_num = under_den = 0
    tp = n_det = n_gt_det = 0
    confusion = np.zeros((3, 5), dtype=np.int64)
    confusion_objects = np.zeros((3, 5), dtype=np.int64)
    radius_err: list[float] = []
    side_err: list[float] = []
    wall_err: list[float] = []
    moving_ok = moving_n = 0
    mot_gt = mot_fp = mot_miss = mot_sw = 0
    mot_dist: list[float] = []
    last_match: dict[int, int] = {}  # object column -> track id

    for fi, (scan, pf) in enumerate(zip(log.scans, frames)):
        pose = np.asarray(log.true_poses[fi])
        hit = np.asarray(scan.hit_ids)
        hcol = np.array([col.get(int(h), -1) for h in hit]) if hit.size else np.zeros(0, int)
        labels = np.asarray(pf.labels)
        if labels.shape != hit.shape:
            raise InvalidInputError(f"frames[{fi}].labels must have shape {hit.shape}, got {labels.shape}")
        valid = np.asarray(scan.valid) & (hcol >= 0)
        n_c = len(pf.detections)
        # Contingency table clusters x objects over valid beams.
        cl = labels[valid]
        ob = hcol[valid]
        table = np.zeros((max(n_c, int(cl.max(initial=-1)) + 1), n_obj), dtype=np.int64)
        inc = cl >= 0
        np.add.at(table, (cl[inc], ob[inc]), 1)
        hits_per_obj = np.bincount(ob, minlength=n_obj)
        scored = hits_per_obj >= mh
        # Clustering.
        purity_num += int(table.max(axis=1).sum()) if table.size else 0
        purity_den += int(table.sum())
        for c in range(table.shape[0]):
            present = np.flatnonzero(table[c] >= 2)
            if present.size:
                under_den += 1
                if present.size >= 2 and not np.all(is_wall[present]):
                    under_num += 1
        for j in np.flatnonzero(scored & ~is_wall):
            over_den += 1
            over_num += int(np.count_nonzero(table[:, j]) > 1)
        # Classification and sizes, per scored object via its majority cluster.
        for j in np.flatnonzero(scored):
            t = true_cls[j]
            if table.shape[0] == 0 or table[:, j].max() == 0:
                confusion[t, 4] += 1
                if not is_wall[j]:
                    confusion_objects[t, 4] += 1
                continue
            c = int(np.argmax(table[:, j]))
            d = pf.detections[c] if c < n_c else None
            p = 4 if d is None else pred_index[d.kind]
            confusion[t, p] += 1
            if not is_wall[j]:
                confusion_objects[t, p] += 1
            if d is None or p != t:
                continue
            if t == 2 and len(d.size) >= 1:
                radius_err.append(abs(d.size[0] - sizes[j, 0]))
            elif t == 1 and len(d.size) >= 2:
                side_err.extend(np.abs(np.sort(d.size[:2]) - np.sort(sizes[j, :2])).tolist())
            elif t == 0 and len(d.size) >= 1:
                wall_err.append(abs(d.size[0] - sizes[j, 0]))
        # Detection: square/circle detections vs non-wall objects, robot frame. Objects with
        # fewer than min_hits hits are "don't care": matching one is neither a hit nor a
        # false positive.
        seen = np.flatnonzero((hits_per_obj > 0) & ~is_wall)
        objs = np.flatnonzero(scored & ~is_wall)
        dets = [d for d in pf.detections if d.kind in ("square", "circle")]
        n_det += len(dets)
        n_gt_det += len(objs)
        if dets and seen.size:
            truth_xy = _to_robot(pose, np.asarray(log.object_poses[fi])[seen, :2])
            det_xy = np.array([d.center for d in dets])
            cost = np.linalg.norm(det_xy[:, None, :] - truth_xy[None, :, :], axis=2)
            for _, b in _match(cost, g):
                if scored[seen[b]]:
                    tp += 1
                else:
                    n_det -= 1
        # Tracking: confirmed tracks vs every non-wall object (a track may coast over an
        # occluded one), world frame; only scored objects count as ground truth.
        conf = [t for t in pf.tracks if t.confirmed]
        cand = np.flatnonzero(~is_wall)
        truth_w = np.asarray(log.object_poses[fi])[cand, :2]
        mot_gt += len(objs)
        pairs: dict[int, int] = {}
        if conf and cand.size:
            tr_xy = np.array([t.position for t in conf])
            cost = np.linalg.norm(truth_w[:, None, :] - tr_xy[None, :, :], axis=2)
            tid = [t.id for t in conf]
            # CLEAR-MOT: keep last frame's correspondences that are still within the gate.
            for a, cj in enumerate(cand):
                prev = last_match.get(int(cj))
                if prev is not None and prev in tid:
                    b = tid.index(prev)
                    if cost[a, b] <= g and b not in pairs.values():
                        pairs[a] = b
            rest_a = [a for a in range(len(cand)) if a not in pairs]
            rest_b = [b for b in range(len(conf)) if b not in pairs.values()]
            for ra, rb in _match(cost[np.ix_(rest_a, rest_b)], g):
                pairs[rest_a[ra]] = rest_b[rb]
        matched_scored = 0
        for a, b in pairs.items():
            obj = int(cand[a])
            if scored[obj]:
                matched_scored += 1
                if obj in last_match and last_match[obj] != tid[b]:
                    mot_sw += 1
                mot_dist.append(float(cost[a, b]))
                moving_n += 1
                moving_ok += int(conf[b].moving == (kinds[obj] == "pedestrian"))
            last_match[obj] = tid[b]
        mot_fp += len(conf) - len(pairs)
        mot_miss += len(objs) - matched_scored

    def ratio(a: float, b: float) -> float:
        return float(a) / float(b) if b else float("nan")

    def mean(v: list[float]) -> float:
        return float(np.mean(v)) if v else float("nan")

    return {
        "frames": len(frames),
        "purity": ratio(purity_num, purity_den),
        "over_segmentation": ratio(over_num, over_den),
        "under_segmentation": ratio(under_num, under_den),
        "precision": ratio(tp, n_det),
        "recall": ratio(tp, n_gt_det),
        "class_accuracy": ratio(np.trace(confusion[:, :3]), confusion.sum()),
        "class_accuracy_objects": ratio(np.trace(confusion_objects[:, :3]), confusion_objects.sum()),
        "confusion": confusion.tolist(),
        "confusion_labels": {"rows": list(CLASSES), "cols": [*CLASSES, "empty", "missed"]},
        "circle_radius_error": mean(radius_err),
        "circle_radius_error_count": len(radius_err),
        "box_side_error": mean(side_err),
        "box_side_error_count": len(side_err),
        "wall_length_error": mean(wall_err),
        "wall_length_error_count": len(wall_err),
        "moving_accuracy": ratio(moving_ok, moving_n),
        "moving_count": moving_n,
        "mota": 1.0 - ratio(mot_miss + mot_fp + mot_sw, mot_gt),
        "motp": mean(mot_dist),
        "id_switches": mot_sw,
        "false_positives": mot_fp,
        "misses": mot_miss,
        "ground_truth": mot_gt,
    }
