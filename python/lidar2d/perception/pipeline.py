"""The perception pipeline over a log: cluster, classify and track every frame.

The per-frame chain (valid returns in the robot frame, clusters, free ends, classification)
runs in the Rust core, all frames of a sensor in one call spread over the cores
(``lidar2d-core`` ``perceive::perceive_frames``); the tracker then folds the frames in, in
order, with the robot's pose estimate of each.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_poses, finite, integer
from ..errors import InvalidInputError
from ..se2 import between
from .classify import EXTRA
from .clustering import DEFAULT_JUMP_INCIDENCE, full_turn
from .config import ClassifierConfig
from .detections import KINDS, Detection, Detections
from .static_map import StaticMap, label_and_share, merge_mapped_pieces
from .tracking import Track, Tracker

if TYPE_CHECKING:
    from ..scan import Scan
    from ..sim.simulation import SimulationLog

Clustering = Literal["euclidean", "knn", "jump"]

#: The kinds the tracker follows (squares and circles).
_TRACKED_CODES = (KINDS.index("square"), KINDS.index("circle"))


@dataclass(frozen=True)
class PerceptionFrame:
    """The perception output of one frame.

    Attributes:
        labels: ``(B,)`` int64 cluster label per beam (``-1``: invalid beam or no cluster).
        detections: the frame's detections in the robot frame (from :func:`run_perception`
            a :class:`~lidar2d.perception.detections.Detections`, whose arrays are there
            too; any sequence of :class:`~lidar2d.Detection` otherwise).
        tracks: the tracker's live tracks after this frame (world frame; from
            :func:`run_perception` a :class:`~lidar2d.perception.tracking.Tracks`).
    """

    labels: NDArray[np.int64]
    detections: Sequence[Detection]
    tracks: Sequence[Track] = field(default_factory=list)


def workers_default() -> int:
    """The cores this process may use, at most ``OMP_NUM_THREADS`` when that is set (as in
    the worker processes of dask.distributed, which run one task per core already)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    cap = os.environ.get("OMP_NUM_THREADS", "")
    return max(1, min(cores, int(cap))) if cap.isdigit() else cores


def _same_sensor(a: Scan, b: Scan) -> bool:
    """Whether two scans share angles, range limits and mount (one batch of the core)."""
    return (
        (a.angles is b.angles or np.array_equal(a.angles, b.angles))
        and (a.min_range, a.max_range) == (b.min_range, b.max_range)
        and np.array_equal(a.mount, b.mount)
    )


def _sensor_runs(scans: Sequence[Scan]) -> list[range]:
    """Consecutive frames that share their sensor."""
    runs, start = [], 0
    for i in range(1, len(scans)):
        if not _same_sensor(scans[i], scans[start]):
            runs.append(range(start, i))
            start = i
    if scans:
        runs.append(range(start, len(scans)))
    return runs


def _sensor(scan: Scan) -> tuple[Any, ...]:
    """The core's sensor tuple: angles with their cosines and sines, range limits, mount
    ``(x, y, cos, sin)`` and the beam step."""
    angles = np.ascontiguousarray(scan.angles, dtype=np.float64)
    th = float(scan.mount[2])
    mount = (float(scan.mount[0]), float(scan.mount[1]), float(np.cos(th)), float(np.sin(th)))
    step = float(abs(angles[1] - angles[0])) if len(angles) > 1 else 0.0
    return angles, np.cos(angles), np.sin(angles), (scan.min_range, scan.max_range), mount, step


def perceive_scans(
    scans: Sequence[Scan],
    *,
    method: Literal["fit", "paper"] = "fit",
    clustering: Clustering = "euclidean",
    tolerance: float = 0.15,
    k: int = 100,
    min_size: int = 3,
    classifier: ClassifierConfig | None = None,
    workers: int | None = None,
    timings: dict[str, float] | None = None,
    velocities: Any = None,
) -> list[tuple[NDArray[np.int64], Detections]]:
    """The per-frame chain on every scan, without tracking: per frame the beam labels and
    the robot-frame :class:`~lidar2d.perception.detections.Detections`. Arguments as
    :func:`run_perception`; ``timings`` gets the seconds of ``"clustering"`` and
    ``"classification"`` summed over frames (and so over worker threads). ``velocities``:
    ``(F, 3)`` the robot-frame velocity ``(vx, vy, w)`` (m/s, rad/s) of each scan's sweep
    (e.g. :func:`sweep_velocities` of the odometry; NaN rows: unknown); the returns of
    scans with :attr:`~lidar2d.Scan.beam_times` are then put where the robot was at the
    scan's time before they are clustered, as SLAM's front end does."""
    if method not in EXTRA:
        raise InvalidInputError(f"method must be 'fit' or 'paper', got {method!r}")
    if clustering not in ("euclidean", "knn", "jump"):
        raise InvalidInputError(f"clustering must be 'euclidean', 'knn' or 'jump', got {clustering!r}")
    tol = finite(tolerance, "tolerance", positive=True)
    kk = integer(k, "k", minimum=1)
    ms = integer(min_size, "min_size", minimum=1)
    threads = workers_default() if workers is None else integer(workers, "workers", minimum=1)
    config = ClassifierConfig() if classifier is None else classifier
    extra_key, extra_kind = EXTRA[method]
    vel = None
    if velocities is not None:
        vel = np.array(velocities, dtype=np.float64, copy=True)
        if vel.shape != (len(scans), 3):
            raise InvalidInputError(f"velocities must have shape ({len(scans)}, 3), got {vel.shape}")
        vel[~np.isfinite(vel).all(axis=1)] = 0.0  # unknown: as it is
    out: list[tuple[NDArray[np.int64], Detections]] = []
    t_clu = t_cls = 0.0
    for run in _sensor_runs(scans):
        first = scans[run.start]
        sensor = _sensor(first)
        wrap = full_turn(sensor[0])
        spec = (clustering, tol, kk, DEFAULT_JUMP_INCIDENCE, config.range_noise, wrap)
        ranges = np.stack([scans[i].ranges for i in run]) if len(run) else np.zeros((0, len(first)))
        times = first.beam_times
        same = times is not None and all(
            (t := scans[i].beam_times) is not None and (t is times or np.array_equal(t, times)) for i in run
        )
        sweeps = (vel[run.start:run.stop], times) if vel is not None and same else (None, None)
        labels, offsets, arrays, seconds = _core.perceive_frames(
            ranges, sensor, spec, ms, config if method == "fit" else None, threads, *sweeps
        )
        t0 = time.perf_counter()
        bounds = offsets.tolist()
        for f in range(len(run)):
            a, b = bounds[f], bounds[f + 1]
            rows = tuple(col[a:b] for col in arrays)
            out.append((labels[f], Detections.from_arrays(rows, "robot", extra_key, extra_kind)))
        t_clu += float(seconds[:, 0].sum())
        t_cls += float(seconds[:, 1].sum()) + time.perf_counter() - t0
    if timings is not None:
        timings["clustering"] = timings.get("clustering", 0.0) + t_clu
        timings["classification"] = timings.get("classification", 0.0) + t_cls
    return out


#: Fastest motion (m/s, rad/s) undone in a sweep: a faster step between two pose estimates
#: is a jump of the estimate (a loop closure, a relocalization), not the robot's motion.
DESKEW_TOP_SPEED = (3.0, 3.0)


def sweep_velocities(poses: FloatArray, times: FloatArray) -> FloatArray:
    """``(F, 3)`` the robot-frame velocity ``(vx, vy, w)`` (m/s, rad/s) of each frame, from
    its pose estimate (``poses (F, 3)``, world frame, at ``times (F,)``, s) and the one
    before (the one after, for the first); NaN where unknown (one frame, no time between
    them) or faster than :data:`DESKEW_TOP_SPEED` (a jump of the estimate)."""
    p, t = np.asarray(poses, dtype=np.float64), np.asarray(times, dtype=np.float64)
    n = len(p)
    if n < 2:
        return np.full((n, 3), np.nan)
    a = np.r_[0, np.arange(n - 1)]  # the frame before (the first: itself, with the next)
    b = np.r_[1, np.arange(1, n)]
    step = between(p[a], p[b])
    dt = t[b] - t[a]
    with np.errstate(divide="ignore", invalid="ignore"):
        v = step / dt[:, None]
    ok = (dt > 0) & (np.hypot(v[:, 0], v[:, 1]) <= DESKEW_TOP_SPEED[0]) & (np.abs(v[:, 2]) <= DESKEW_TOP_SPEED[1])
    return np.where(ok[:, None], v, np.nan)


def deskewed_points(
    scans: Sequence[Scan], points: Sequence[FloatArray], poses: FloatArray, times: FloatArray
) -> list[FloatArray]:
    """Each scan's valid returns in the robot frame at the scan's time, the robot's motion
    during the sweep undone: beam ``i`` of a scan with :attr:`~lidar2d.Scan.beam_times` was
    measured ``beam_times[i]`` s after :attr:`~lidar2d.Scan.time`, and the robot moved
    meanwhile at the velocity between the pose estimates ``poses`` (``(F, 3)``, world frame)
    of that frame and the one before (the one after, for the first). A spinning 10 Hz
    scanner (an RPLIDAR A2) on a robot turning at 0.3 rad/s puts a wall 10 m away 0.3 m
    off by the end of its sweep; map labelling puts the returns in the world at the frame's
    pose, where such a wall misses its mapped cells.

    Scans without beam times keep their ``points`` (the robot-frame returns of each scan,
    as :meth:`Scan.points("robot") <lidar2d.Scan.points>`), as do frames whose step between
    pose estimates is faster than :data:`DESKEW_TOP_SPEED`.
    """
    out = list(points)
    velocities = sweep_velocities(poses, times)
    trig: tuple[Any, ...] | None = None
    for f, scan in enumerate(scans):
        v = tuple(velocities[f].tolist())
        if scan.beam_times is None or not np.isfinite(v).all():
            continue
        if trig is None or not (trig[0] is scan.angles or np.array_equal(trig[0], scan.angles)):
            trig = (scan.angles, np.cos(scan.angles), np.sin(scan.angles))
        pts, beams = _core.FrontEnd.robot_points(
            scan.ranges, trig[1], trig[2], scan.min_range, scan.max_range, scan.mount.tolist(), v, scan.beam_times
        )
        if len(beams) == len(out[f]):  # the same valid returns, as the labels expect
            out[f] = pts
    return out


def map_shares(
    frames: Sequence[tuple[Detections, FloatArray, NDArray[np.int64]]], poses: FloatArray, static: StaticMap
) -> list[FloatArray]:
    """Per frame, each square's and circle's share of its cluster's points that lie on a
    mapped static structure of ``static`` (:meth:`StaticMap.structure_of
    <lidar2d.perception.static_map.StaticMap.structure_of>`), for the tracker's moving/static
    label (0 for walls and empties, which are not tracked). ``frames`` as :func:`~lidar2d.perception.static_map.label_with_map` takes them
    (detections, robot-frame clustered points, their labels), ``poses`` ``(F, 3)`` in the
    map's frame; all frames in one lookup."""
    n_det = np.array([len(d) for d, _, _ in frames], dtype=np.int64)
    offset = np.concatenate([[0], np.cumsum(n_det)])
    n_pts = np.array([len(lab) for _, _, lab in frames], dtype=np.int64)
    if not n_pts.sum() or not offset[-1]:
        return [np.zeros(n) for n in n_det.tolist()]
    frame_of = np.repeat(np.arange(len(frames)), n_pts)
    pts = np.concatenate([p for _, p, _ in frames])
    lab = np.concatenate([lab for _, _, lab in frames]).astype(np.int64)
    kinds = np.concatenate([d.kind_codes for d, _, _ in frames])
    ok = (lab >= 0) & (lab < n_det[frame_of])
    # Only the tracked kinds' points: walls, most of a scan, are not tracked.
    ok[ok] = np.isin(kinds[lab[ok] + offset[frame_of[ok]]], _TRACKED_CODES)
    pose = poses[frame_of[ok]]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    p = pts[ok]
    world = np.column_stack([pose[:, 0] + c * p[:, 0] - s * p[:, 1], pose[:, 1] + s * p[:, 0] + c * p[:, 1]])
    g = lab[ok] + offset[frame_of[ok]]
    total = np.bincount(g, minlength=int(offset[-1]))
    on = np.bincount(g, weights=static.structure_of(world) >= 0, minlength=int(offset[-1]))
    share = on / np.maximum(total, 1)
    return [share[offset[i] : offset[i + 1]] for i in range(len(frames))]


def _check_static_map(static_map: Any) -> None:
    if static_map is not None and not isinstance(static_map, StaticMap):
        raise InvalidInputError(f"static_map must be a StaticMap, got {type(static_map).__name__}")


def check_log(log: Any, needs: tuple[str, ...] = ("scans", "times", "true_poses")) -> None:
    """Refuse what is not a simulation log (any object with the attributes ``needs``)."""
    if not all(hasattr(log, a) for a in needs):
        raise InvalidInputError(f"log must be a SimulationLog (with {', '.join(needs)}), got {type(log).__name__}")


def run_perception(
    log: SimulationLog,
    *,
    method: Literal["fit", "paper"] = "fit",
    poses: Any = None,
    clustering: Clustering = "euclidean",
    tolerance: float = 0.15,
    k: int = 100,
    min_size: int = 3,
    range_noise: float | None = None,
    classifier: ClassifierConfig | None = None,
    tracker: Tracker | None = None,
    static_map: StaticMap | None = None,
    workers: int | None = None,
    timings: dict[str, float] | None = None,
) -> list[PerceptionFrame]:
    """Cluster, classify and track every frame of ``log``.

    Per frame: the scan's valid returns in the robot frame are clustered; for ``"fit"``,
    each cluster's free ends (:func:`~lidar2d.perception.clustering.free_ends`) tell boxes
    from wall pieces between occluders and mark partial outlines; the detections go to the
    tracker with the frame's pose. The frames are clustered and classified on ``workers``
    threads (independent frames: the result does not depend on their number), then tracked
    in order.

    Args:
        log: a simulation log (any log with ``scans``, ``times``, ``true_poses``).
        method: the classifier, ``"fit"`` or ``"paper"`` (see :func:`~lidar2d.classify`).
        poses: ``(F, 3)`` robot pose estimates (world frame) given to the tracker, e.g. SLAM's;
            the true poses by default.
        clustering: ``"euclidean"`` (:func:`~lidar2d.euclidean_clusters`), ``"knn"``
            (:func:`~lidar2d.knn_clusters` with ``k``) or ``"jump"``
            (:func:`~lidar2d.jump_segments`, with the range noise as its ``sigma``).
        tolerance: clustering distance (m).
        k: neighbours for ``clustering="knn"``.
        min_size: smallest cluster kept (points).
        range_noise: the LIDAR's range noise (m) for the classifier; replaces
            ``classifier.range_noise`` when given.
        classifier: the fitted classifier's settings (``ClassifierConfig()`` by default),
            also the free-end margin.
        tracker: a configured :class:`~lidar2d.Tracker` (a default one otherwise).
        static_map: the static structures of the scene's occupancy grid
            (:meth:`StaticMap.from_grid <lidar2d.perception.static_map.StaticMap.from_grid>`,
            e.g. of :meth:`lidar2d.Slam.occupancy_grid`, in the frame of ``poses``): with
            ``method="fit"``, wall pieces become walls and boxes take the map's rectangle
            (:func:`~lidar2d.perception.static_map.label_with_map`), and the tracker's
            moving/static label weighs each detection's share of points on the map
            (:func:`map_shares`, :class:`~lidar2d.Tracker` ``static_share``). Ignored by
            ``method="paper"`` (Algorithm 1 is the paper's baseline).
        workers: threads for clustering and classification (default
            :func:`workers_default`: the cores this process may use).
        timings: when given, seconds spent in each stage are added to its keys
            ``"clustering"`` (scan points, clustering and free ends) and
            ``"classification"`` (both summed over frames, so over the worker threads), and
            ``"tracking"`` (wall time), created as needed.

    Returns:
        One :class:`PerceptionFrame` per frame.
    """
    check_log(log)
    f = len(log.scans)
    est = log.true_poses if poses is None else as_poses(poses, "poses")
    if est.shape != (f, 3):
        raise InvalidInputError(f"poses must have shape ({f}, 3), got {est.shape}")
    _check_static_map(static_map)  # before the frames are perceived, not after
    config = (ClassifierConfig() if classifier is None else classifier).replace(range_noise=range_noise)
    perceived = perceive_scans(
        log.scans, method=method, clustering=clustering, tolerance=tolerance, k=k, min_size=min_size,
        classifier=config, workers=workers, timings=timings,
    )
    return track_frames(
        log, perceived, method=method, poses=est, classifier=config, tracker=tracker, static_map=static_map,
        timings=timings,
    )


def track_frames(
    log: SimulationLog,
    perceived: Sequence[tuple[NDArray[np.int64], Detections]],
    *,
    method: Literal["fit", "paper"] = "fit",
    poses: Any = None,
    classifier: ClassifierConfig | None = None,
    tracker: Tracker | None = None,
    static_map: StaticMap | None = None,
    points: Sequence[FloatArray] | None = None,
    timings: dict[str, float] | None = None,
) -> list[PerceptionFrame]:
    """The second half of :func:`run_perception`: the frames that :func:`perceive_scans`
    clustered and classified (robot frame, no pose needed), labelled with ``static_map``
    and tracked in order with ``poses``. Split so that a caller can run
    :func:`perceive_scans` while it is still estimating the poses (the mission runs it
    beside SLAM). Arguments as :func:`run_perception`; ``classifier`` must be the one
    ``perceived`` was made with; ``points`` are the scans' ``scan.points("robot")`` when
    already at hand (map labelling needs them)."""
    check_log(log)
    f = len(log.scans)
    if len(perceived) != f:
        raise InvalidInputError(f"perceived must have one entry per scan ({f}), got {len(perceived)}")
    est = log.true_poses if poses is None else as_poses(poses, "poses")
    if est.shape != (f, 3):
        raise InvalidInputError(f"poses must have shape ({f}, 3), got {est.shape}")
    config = ClassifierConfig() if classifier is None else classifier
    _check_static_map(static_map)
    mapped: Sequence[FloatArray | None] = [None] * f
    map_sized: Sequence[NDArray[np.bool_] | None] = [None] * f
    if static_map is not None and method == "fit":
        t0 = time.perf_counter()
        pts = [scan.points("robot") for scan in log.scans] if points is None else points
        if len(pts) != f:
            raise InvalidInputError(f"points must have one entry per scan ({f}), got {len(pts)}")
        # The map is in the world: put each return where it was measured.
        pts = deskewed_points(log.scans, pts, est, np.asarray(log.times, dtype=np.float64))
        inputs = [(d, p, labels[scan.valid]) for scan, p, (labels, d) in zip(log.scans, pts, perceived)]
        relabelled, shares, sized = label_and_share(inputs, est, static_map, config)
        # Pieces of one mapped object are one detection (a shelf seen past a walker).
        merged = [
            merge_mapped_pieces(labels, dets, share, size)
            for (labels, _), dets, share, size in zip(perceived, relabelled, shares, sized)
        ]
        perceived = [(labels, dets) for labels, dets, _, _ in merged]
        mapped = [m[2] for m in merged]
        map_sized = [m[3] for m in merged]
        if timings is not None:
            timings["classification"] = timings.get("classification", 0.0) + time.perf_counter() - t0
    trk = Tracker() if tracker is None else tracker
    t0 = time.perf_counter()
    # One core call for the whole log: no Python per frame.
    tracked = trk.update_frames(
        [dets for _, dets in perceived], est, np.asarray(log.times, dtype=np.float64), mapped=mapped,
        map_sized=map_sized, class_hits=config.track_class_hits if method == "fit" else 0,
    )
    out = [
        PerceptionFrame(labels, with_classes if method == "fit" else dets, tracks)
        for (labels, dets), (with_classes, tracks) in zip(perceived, tracked)
    ]
    if timings is not None:
        timings["tracking"] = timings.get("tracking", 0.0) + time.perf_counter() - t0
    return out
