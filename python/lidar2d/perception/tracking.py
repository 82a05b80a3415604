"""Multi-object tracking of detections in the world frame.

A constant-velocity Kalman filter per object (state ``x, y, vx, vy`` in the world frame);
detections are lifted to the world frame with the robot pose estimate and matched to the
predicted tracks by a minimum-cost assignment (Jonker-Volgenant) inside a distance gate.
The filter, the assignment and the bookkeeping run in Rust (``lidar2d-core`` ``track``), and
so does the per-frame step around them (lifting, box reference points, the track classes
given back to detections: ``track_frames``), so that :meth:`Tracker.update_frames` tracks a
whole log in one call.
A track is born tentative from an unmatched detection, confirmed after ``confirm_hits`` matches, and deleted after ``max_misses``
consecutive frames without one (a tentative track after its first miss). Its moving/static
label switches to moving above ``moving_speed`` and back below ``static_speed``
(hysteresis, so noise around one threshold does not flicker). Given what a map says about
each detection (its share of points on mapped static structure, as
:func:`~lidar2d.run_perception` computes with a ``static_map``), the label weighs the
track's history on the map first: a track mostly on the map is static whatever its speed,
one off it is a mover from birth until its speed says otherwise. Walls are never moving and
are not tracked: only squares and circles are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_float_array, as_pose, as_poses, finite, integer
from ..errors import InvalidInputError
from ._records import RecordArrays
from .detections import KINDS, Detection, Detections, Kind

_TRACKED: tuple[Kind, ...] = ("square", "circle")
_SQUARE, _CIRCLE = KINDS.index("square"), KINDS.index("circle")


@dataclass(frozen=True)
class Track:
    """The state of one tracked object after an update.

    Attributes:
        id: unique track id (int, increasing in birth order).
        kind: majority class of the detections matched so far (``"square"`` or ``"circle"``).
        position: ``(2,)`` filtered position (m), world frame.
        velocity: ``(2,)`` filtered velocity (m/s), world frame.
        covariance: ``(4, 4)`` covariance of ``(x, y, vx, vy)``.
        size: the object's size from the detections matched so far: a box's ``(length,
            width, angle)`` (m, m, rad; the longer side first, ``angle`` its direction in
            the world frame), the mean sides of the matches whose two sides were measured
            (not :attr:`Detection.partial`), else of the whole sizes the map gave
            (:meth:`Tracker.update` ``map_sized``), or until there is either, a square of
            the longest side seen (a lower bound); a circle's ``(radius,)``, the mean over its
            unoccluded matches (else over all).
        partial: ``size`` is a lower bound: no match of the track's class was whole yet.
        hits: frames with a matched detection; misses: consecutive frames without one.
        age: frames since birth.
        confirmed: at least ``confirm_hits`` matches.
        moving: the moving/static label (with hysteresis; see :class:`Tracker`).
        detection: index of the detection matched in this update, -1 if none.
    """

    id: int
    kind: Kind
    position: FloatArray
    velocity: FloatArray
    covariance: FloatArray
    size: tuple[float, ...]
    hits: int
    misses: int
    age: int
    confirmed: bool
    moving: bool
    detection: int
    partial: bool = False

    @property
    def speed(self) -> float:
        """Speed (m/s) of the filtered velocity."""
        return float(np.hypot(*self.velocity))


class Tracks(RecordArrays[Track]):
    """The live tracks after an update, in id order: a read-only sequence of :class:`Track`
    backed by arrays, one row per track (what ``Tracker.update`` computes); the records are
    made on first access. The arrays are the tracker's output for other components, e.g. the
    moving/static mask that keeps walkers out of SLAM.

    Attributes:
        ids: ``(T,)`` int64 track ids.
        kind_codes: ``(T,)`` int64, 0 for ``"square"`` and 1 for ``"circle"``.
        positions: ``(T, 2)`` filtered positions (m), world frame.
        velocities: ``(T, 2)`` filtered velocities (m/s), world frame.
        covariances: ``(T, 4, 4)`` covariances of ``(x, y, vx, vy)``.
        sizes: ``(T, 3)`` sizes, see :attr:`Track.size` (a circle's radius in the first
            column).
        hits, misses, ages: ``(T,)`` int64, see :class:`Track`.
        confirmed, moving, partial: ``(T,)`` bool, see :class:`Track`.
        detections: ``(T,)`` int64 index of the detection matched in this update, -1 if none.
    """

    __slots__ = (
        "ages", "confirmed", "covariances", "detections", "hits", "ids", "kind_codes", "misses", "moving",
        "partial", "positions", "sizes", "velocities",
    )

    def __init__(
        self,
        ids: NDArray[np.int64],
        states: FloatArray,
        covariances: FloatArray,
        ints: NDArray[np.int64],
        flags: NDArray[np.bool_],
        sizes: FloatArray,
        detections: NDArray[np.int64],
    ) -> None:
        super().__init__()
        self.ids, self.positions, self.velocities = ids, states[:, :2], states[:, 2:]
        self.covariances, self.sizes, self.detections = covariances, sizes, detections
        self.hits, self.misses, self.ages, self.kind_codes = ints[:, 0], ints[:, 1], ints[:, 2], ints[:, 3]
        self.moving, self.confirmed, self.partial = flags[:, 0], flags[:, 1], flags[:, 2]

    def _make_records(self) -> list[Track]:
        ids, sizes, det = self.ids.tolist(), self.sizes.tolist(), self.detections.tolist()
        hits, misses, ages = self.hits.tolist(), self.misses.tolist(), self.ages.tolist()
        kinds = [_TRACKED[k] for k in self.kind_codes.tolist()]
        moving, confirmed, partial = self.moving.tolist(), self.confirmed.tolist(), self.partial.tolist()
        return [
            Track(
                ids[i], kinds[i], self.positions[i], self.velocities[i], self.covariances[i],
                tuple(sizes[i][: 3 if kinds[i] == "square" else 1]), hits[i], misses[i], ages[i], confirmed[i],
                moving[i], det[i], partial[i],
            )
            for i in range(len(ids))
        ]

    def __len__(self) -> int:
        return len(self.ids)

    def __repr__(self) -> str:
        return f"Tracks({len(self)} live, {int(self.confirmed.sum())} confirmed, {int(self.moving.sum())} moving)"


class Tracker:
    """Tracks squares and circles across frames (see the module docstring).

    Args:
        gate: largest distance (m) between a predicted track and a detection to match them.
        measurement_noise: standard deviation (m) of a detection's centre.
        acceleration_noise: standard deviation (m/s^2) of the white acceleration driving
            the constant-velocity model (pedestrians turn and change speed).
        initial_speed_std: standard deviation (m/s) of a new track's velocity.
        confirm_hits: matches that confirm a track.
        max_misses: consecutive misses that delete a confirmed track.
        moving_speed: speed (m/s) above which a track becomes moving.
        static_speed: speed (m/s) below which a moving track becomes static again.
        min_age_moving: frames a track must have lived before it may be called moving (its
            velocity estimate needs a few frames to settle).
        kind_mismatch_cost: added distance (m) for matching a detection of another class.
        occluded_noise: standard deviation (m) of the centre of an occluded detection (see
            :attr:`Detection.occluded`): a partly hidden box or circle has a partial outline
            and a shifted centre, so it keeps its track alive but barely moves it, and it
            starts no track; except a circle off the map (its ``mapped`` share below
            ``static_share``): a walker partly hidden behind something, whose circle fitted
            to the visible arc keeps its centre, moves and starts tracks like a whole one
            (with the map's moving/static, the suite's median MOTA went 0.832 -> 0.899).
        static_share: mean share, in (0, 1], of a track's points on mapped static structure
            (the ``mapped`` shares given to :meth:`update`) at or above which it is static;
            a track below it is a mover from its birth until, past ``min_age_moving``
            frames, its speed falls below ``moving_speed`` (a walker that stops for good),
            and moving again above it. Without shares the speed alone decides. A static
            object's centre slides while a passing robot sees more or less of it (0.2-0.5
            m/s on a one-face box), and a walker needs ``min_age_moving`` frames before its
            speed is known, while the map has mapped what stands still and cleared where
            people walked: with it the standard suite's median moving/static went 95.7 ->
            98.5 % (docs/notes/2026-12-17-perception-robust.md).
        box_reference_side: largest side (m) of a whole box detection (two sides measured,
            see :attr:`Detection.partial`) that is tracked by the centre of the square on
            its corner nearest the sensor with its longer side, the point a partial view's
            square guess gives, rather than by its own centre: a box seen partly in some
            frames and whole in others then keeps one reference point instead of one that
            jumps by half the difference of its sides (on the standard suite that jump cost
            0.2 points of moving/static accuracy and 0.002 of MOTA). Larger boxes, e.g. the
            map's rectangles of shelves, are tracked by their centre; the default is the
            largest box side the default classifier fits (``1.15 * max_box_side``); 0 turns
            this off. The detections keep their own centres.
    """

    def __init__(
        self,
        *,
        gate: float = 0.8,
        measurement_noise: float = 0.05,
        acceleration_noise: float = 0.5,
        initial_speed_std: float = 0.5,
        confirm_hits: int = 3,
        max_misses: int = 10,
        moving_speed: float = 0.15,
        static_speed: float = 0.08,
        min_age_moving: int = 5,
        kind_mismatch_cost: float = 0.3,
        occluded_noise: float = 0.5,
        static_share: float = 0.5,
        box_reference_side: float = 1.725,
    ) -> None:
        self.gate = finite(gate, "gate", positive=True)
        self.measurement_noise = finite(measurement_noise, "measurement_noise", positive=True)
        self.acceleration_noise = finite(acceleration_noise, "acceleration_noise", nonnegative=True)
        self.initial_speed_std = finite(initial_speed_std, "initial_speed_std", positive=True)
        self.confirm_hits = integer(confirm_hits, "confirm_hits", minimum=1)
        self.max_misses = integer(max_misses, "max_misses", minimum=1)
        self.moving_speed = finite(moving_speed, "moving_speed", positive=True)
        self.static_speed = finite(static_speed, "static_speed", nonnegative=True)
        if self.static_speed > self.moving_speed:
            raise InvalidInputError(
                f"static_speed ({self.static_speed}) must be <= moving_speed ({self.moving_speed})"
            )
        self.min_age_moving = integer(min_age_moving, "min_age_moving", minimum=0)
        self.kind_mismatch_cost = finite(kind_mismatch_cost, "kind_mismatch_cost", nonnegative=True)
        self.occluded_noise = finite(occluded_noise, "occluded_noise", positive=True)
        self.static_share = finite(static_share, "static_share", positive=True)
        if self.static_share > 1:
            raise InvalidInputError(f"static_share must be in (0, 1], got {self.static_share}")
        self.box_reference_side = finite(box_reference_side, "box_reference_side", nonnegative=True)
        self._time: float | None = None
        self._core = _core.TrackerCore(
            self.gate, self.measurement_noise, self.acceleration_noise, self.initial_speed_std,
            self.confirm_hits, self.max_misses, self.moving_speed, self.static_speed,
            self.min_age_moving, self.kind_mismatch_cost, self.occluded_noise, self.static_share,
        )

    def __len__(self) -> int:
        return len(self._core)

    def update(
        self,
        detections: Sequence[Detection],
        robot_pose: object,
        time: float,
        *,
        mapped: object = None,
        map_sized: object = None,
    ) -> Tracks:
        """Advance to ``time`` (s) and fold in one frame's detections.

        Args:
            detections: the frame's :class:`Detection` list, or its
                :class:`~lidar2d.perception.detections.Detections` as the pipeline gives them
                (any kinds; walls and empties are ignored). Centres in frame ``"world"`` are
                used as they are; any other frame (``"robot"``, or ``"sensor"`` with the
                sensor at the robot origin) is lifted to the world frame with ``robot_pose``.
            robot_pose: the robot pose estimate ``(x, y, theta)`` (m, m, rad), world frame.
            time: time of the frame (s); must not decrease.
            mapped: ``(len(detections),)`` share, in [0, 1], of each detection's points on
                mapped static structure (NaN: not known), e.g. from
                :meth:`StaticMap.structure_of <lidar2d.perception.static_map.StaticMap.structure_of>`;
                ``None``: no map (the speed alone tells moving from static).
            map_sized: ``(len(detections),)`` bool, the detections whose whole size is a
                mapped object's rectangle rather than measured in their scan (what
                :func:`~lidar2d.perception.static_map.label_and_share` relabelled as boxes):
                a box track's size is the mean of its measured whole views, and the mean
                of these map sizes only while it has none (the map's 5 cm cells put a
                rectangle a few cm off). Pieces of one object that the map gave the same
                rectangle in one frame (a shelf's face cut in two by a walker or a pillar in
                front of it) are one measurement: the first of them is tracked, the others
                are matched to no track (on warehouse-rplidar-a2-3 of the standard suite
                these repeats made 1796 of its 2113 false positives: tracks at a shelf's
                centre).
                ``None``: every size is measured.

        Returns:
            Every live track (tentative ones included; see :attr:`Track.confirmed`), in id
            order, as :class:`Tracks`.
        """
        ((_, tracks),) = self.update_frames(
            [detections], np.asarray(as_pose(robot_pose, "robot_pose"))[None], [finite(time, "time")],
            mapped=None if mapped is None else [mapped], map_sized=None if map_sized is None else [map_sized],
        )
        return tracks

    def update_frames(
        self,
        frames: Sequence[Sequence[Detection]],
        robot_poses: object,
        times: object,
        *,
        mapped: Sequence[object] | None = None,
        map_sized: Sequence[object] | None = None,
        class_hits: int = 0,
    ) -> list[tuple[Detections, Tracks]]:
        """:meth:`update` for consecutive frames in one call: the per-frame loop runs in
        the core with the GIL released (a log of 1485 frames in a few ms, against about
        0.2 ms of Python a frame for :meth:`update` one by one); the tracks are the same.

        Args:
            frames: per frame its detections, as :meth:`update` takes them.
            robot_poses: ``(F, 3)`` robot pose estimates (world frame), one per frame.
            times: ``(F,)`` frame times (s), non-decreasing and not before the last update.
            mapped: per frame the ``mapped`` shares of :meth:`update` (or ``None`` for a
                frame without); ``None``: no map.
            map_sized: per frame the ``map_sized`` flags of :meth:`update` (or ``None``).
            class_hits: with ``class_hits`` > 0, each frame's detections take the class and
                size of the confirmed tracks of at least ``class_hits`` matches they were
                matched to, as :func:`with_track_classes` gives them; 0 keeps them as given.

        Returns:
            Per frame its detections (as :class:`Detections`, with the track classes when
            ``class_hits`` > 0) and every live track after its update (see :meth:`update`).
            A call refused for bad input (e.g. a non-finite centre in any frame) tracks
            none of its frames.
        """
        if isinstance(frames, (Detections, Detection)) or not isinstance(frames, Sequence):
            raise InvalidInputError(f"frames must be a sequence of frames' detections, got {type(frames).__name__}")
        n = len(frames)
        poses = as_poses(robot_poses, "robot_poses") if n else np.zeros((0, 3))
        if poses.shape != (n, 3):
            raise InvalidInputError(f"robot_poses must have shape ({n}, 3), got {poses.shape}")
        t = as_float_array(times, "times", 1) if n else np.zeros(0)
        if t.shape != (n,):
            raise InvalidInputError(f"times must have shape ({n},), got {t.shape}")
        seq = np.concatenate([[] if self._time is None else [self._time], t])
        back = np.flatnonzero(np.diff(seq) < 0)
        if back.size:
            raise InvalidInputError(f"time must not decrease: {seq[back[0] + 1]} after {seq[back[0]]}")
        hits = integer(class_hits, "class_hits", minimum=0)
        if not n:
            return []
        frame_dets = [_as_frame(d) for d in frames]
        det = [d for d, _ in frame_dets]
        counts = np.array([len(d) for d in det], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        shares = _per_frame(mapped, counts, "mapped", np.float64)
        sized = _per_frame(map_sized, counts, "map_sized", np.bool_)
        kinds = _stack([d.kind_codes for d in det], (0,), np.int64)
        occluded = _stack([d.occluded for d in det], (0,), np.bool_)
        # Detection.partial over all frames at once: occluded, or a box seen by one face.
        faces = np.repeat([d.extra_key == "faces" for d in det], counts)
        one_face = faces & _stack([d.extra_mask for d in det], (0,), np.bool_) & (
            _stack([d.extra for d in det], (0,), np.float64) < 2
        )
        world = np.repeat([w is None and d.frame == "world" for d, w in frame_dets], counts)
        for f in np.flatnonzero([w is not None for _, w in frame_dets]).tolist():
            world[offsets[f] : offsets[f + 1]] = frame_dets[f][1]
        flags = np.column_stack([world, occluded, occluded | ((kinds == _SQUARE) & one_face), sized])
        rows, relabelled = self._core.update_frames(
            offsets, np.ascontiguousarray(poses), np.ascontiguousarray(t), kinds,
            np.ascontiguousarray(_stack([d.centers for d in det], (0, 2), np.float64)),
            np.ascontiguousarray(_stack([d.sizes for d in det], (0, 3), np.float64)),
            _stack([d.size_len for d in det], (0,), np.int64), flags, shares, self.box_reference_side, hits,
        )
        self._time = float(t[-1])
        at, ids, x, p, ints, bools, size, matched = rows
        p = p.reshape(-1, 4, 4)
        new_kinds, new_sizes, new_len, changed = relabelled
        out = []
        for f, d in enumerate(det):
            a, b = at[f], at[f + 1]
            tracks = Tracks(ids[a:b], x[a:b], p[a:b], ints[a:b], bools[a:b], size[a:b], matched[a:b])
            if changed[f]:
                s, e = offsets[f], offsets[f + 1]
                k = new_kinds[s:e]
                d = Detections(
                    k, d.centers, new_sizes[s:e], new_len[s:e], d.residuals, d.angles, d.n_points, d.occluded,
                    d.frame, d.extra_key, d.extra, d.extra_mask & (k == _SQUARE),
                )
            out.append((d, tracks))
        return out


def _as_frame(detections: object) -> tuple[Detections, NDArray[np.bool_] | None]:
    """One frame's detections as :class:`Detections`, and which centres are in the world
    frame (``None``: all or none, as the :class:`Detections`' frame says)."""
    if isinstance(detections, Detections):
        return detections, None
    if isinstance(detections, Detection) or not isinstance(detections, Sequence):
        raise InvalidInputError(f"detections must be a sequence of Detection, got {type(detections).__name__}")
    items = list(detections)
    for i, d in enumerate(items):
        if not isinstance(d, Detection):
            raise InvalidInputError(f"detections[{i}] must be a Detection, got {type(d).__name__}")
    return Detections.from_list(items), np.array([d.frame == "world" for d in items], dtype=bool)


def _per_frame(values: Sequence[object] | None, counts: NDArray[np.int64], name: str, dtype: type) -> NDArray[Any]:
    """``values``, one array a frame of ``counts`` entries (or ``None`` for a frame
    without: NaN shares, no map sizes), checked and concatenated."""
    n = len(counts)
    if values is not None and (not isinstance(values, Sequence) or len(values) != n):
        raise InvalidInputError(f"{name} must have one entry per frame ({n})")
    share = dtype is np.float64
    out = np.full(int(counts.sum()), np.nan) if share else np.zeros(int(counts.sum()), dtype=bool)
    if values is None:
        return out
    given = [f for f in range(n) if values[f] is not None]
    parts = [np.asarray(values[f], dtype=np.float64) if share else np.asarray(values[f]) for f in given]
    for f, a in zip(given, parts, strict=True):
        if a.shape != (counts[f],) or not (share or a.dtype == np.bool_):
            if share:
                raise InvalidInputError(f"mapped must have shape ({counts[f]},), got {a.shape}")
            raise InvalidInputError(f"map_sized must be a bool array of shape ({counts[f]},), got {a.dtype} {a.shape}")
    if not parts:
        return out
    stacked = np.concatenate(parts)
    if share and ((stacked < 0) | (stacked > 1)).any():  # NaN compares false: allowed
        raise InvalidInputError("mapped shares must be in [0, 1] (or NaN)")
    if len(given) == n:
        return stacked
    at = np.concatenate([[0], np.cumsum(counts)])
    rows = np.concatenate([np.arange(at[f], at[f + 1]) for f in given])
    out[rows] = stacked
    return out


def _stack(parts: list[NDArray[Any]], empty: tuple[int, ...], dtype: type) -> NDArray[Any]:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(empty, dtype=dtype)


def with_track_classes(detections: Detections, tracks: Tracks, min_hits: int) -> Detections:
    """``detections`` with the class and size of the confirmed track each one was matched
    to, for tracks of at least ``min_hits`` matches (a :class:`Detections` copy where
    anything changed; ``min_hits = 0`` changes nothing).

    A frame's square-or-circle call flips where few beams or a partial outline leave the
    fits close; a track's class is the majority over its frames. A detection that takes a
    track's class takes its size too (:attr:`Track.size`). A whole box detection (both sides
    measured) of a box track whose size is whole takes the track's length and width, the
    longer on its own longer side: the mean over the track's whole views, which one frame's
    noise or a face cut a little short moves less. Partial detections keep their own view.
    """
    if min_hits <= 0 or not len(tracks) or not len(detections):
        return detections
    sel = np.flatnonzero(tracks.confirmed & (tracks.detections >= 0) & (tracks.hits >= min_hits))
    det = tracks.detections[sel]
    want = np.where(tracks.kind_codes[sel] == 0, _SQUARE, _CIRCLE)
    change = detections.kind_codes[det] != want
    resize = ~change & (want == _SQUARE) & ~tracks.partial[sel] & ~detections.partial[det]
    if not (change.any() or resize.any()):
        return detections
    kinds, sizes, size_len = detections.kind_codes.copy(), detections.sizes.copy(), detections.size_len.copy()
    c_sel, c_det, c_want = sel[change], det[change], want[change]
    kinds[c_det] = c_want
    circle = c_want == _CIRCLE
    sizes[c_det] = np.where(circle[:, None], tracks.sizes[c_sel] * (1.0, 0.0, 0.0), tracks.sizes[c_sel])
    size_len[c_det] = np.where(circle, 1, 3)
    r_sel, r_det = sel[resize], det[resize]
    length, width = tracks.sizes[r_sel, 0], tracks.sizes[r_sel, 1]
    first_longer = sizes[r_det, 0] >= sizes[r_det, 1]
    sizes[r_det, 0] = np.where(first_longer, length, width)
    sizes[r_det, 1] = np.where(first_longer, width, length)
    return Detections(
        kinds, detections.centers, sizes, size_len, detections.residuals, detections.angles, detections.n_points,
        detections.occluded, detections.frame, detections.extra_key, detections.extra,
        detections.extra_mask & (kinds == _SQUARE),
    )
