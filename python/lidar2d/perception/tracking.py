"""Multi-object tracking of detections in the world frame.

A constant-velocity Kalman filter per object (state ``x, y, vx, vy`` in the world frame),
vectorised over all tracks; detections are lifted to the world frame with the robot pose
estimate and matched to the predicted tracks by a minimum-cost assignment (the Rust
Jonker-Volgenant solver) inside a distance gate. A track is born tentative from an unmatched
detection, confirmed after ``confirm_hits`` matches, and deleted after ``max_misses``
consecutive frames without one (a tentative track after its first miss). Its moving/static
label switches to moving above ``moving_speed`` and back below ``static_speed``
(hysteresis, so noise around one threshold does not flicker). Walls are never moving and are
not tracked: only squares and circles are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_pose, finite, integer
from ..errors import InvalidInputError
from .classify import Detection, Kind

_TRACKED: tuple[Kind, ...] = ("square", "circle")


@dataclass(frozen=True)
class Track:
    """The state of one tracked object after an update.

    Attributes:
        id: unique track id (int, increasing in birth order).
        kind: majority class of the detections matched so far (``"square"`` or ``"circle"``).
        position: ``(2,)`` filtered position (m), world frame.
        velocity: ``(2,)`` filtered velocity (m/s), world frame.
        covariance: ``(4, 4)`` covariance of ``(x, y, vx, vy)``.
        size: mean ``size`` of the matched unoccluded detections (see :class:`Detection`).
        hits: frames with a matched detection; misses: consecutive frames without one.
        age: frames since birth.
        confirmed: at least ``confirm_hits`` matches.
        moving: the moving/static label (with hysteresis).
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

    @property
    def speed(self) -> float:
        """Speed (m/s) of the filtered velocity."""
        return float(np.hypot(*self.velocity))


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
            starts no track.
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
        self._time: float | None = None
        self._next_id = 0
        self._ids = np.zeros(0, dtype=np.int64)
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        self._hits = np.zeros(0, dtype=np.int64)
        self._misses = np.zeros(0, dtype=np.int64)
        self._age = np.zeros(0, dtype=np.int64)
        self._moving = np.zeros(0, dtype=bool)
        self._votes = np.zeros((0, len(_TRACKED)), dtype=np.int64)
        self._size_sum = np.zeros((0, 3))
        self._size_n = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return int(self._ids.shape[0])

    def _predict(self, dt: float) -> None:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.acceleration_noise**2
        g = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * q
        qm = np.zeros((4, 4))
        qm[np.ix_([0, 2], [0, 2])] = g
        qm[np.ix_([1, 3], [1, 3])] = g
        self._x = self._x @ f.T
        self._p = f @ self._p @ f.T + qm

    def update(self, detections: Sequence[Detection], robot_pose: object, time: float) -> list[Track]:
        """Advance to ``time`` (s) and fold in one frame's detections.

        Args:
            detections: the frame's :class:`Detection` list (any kinds; walls and empties are
                ignored). Centres in frame ``"world"`` are used as they are; any other frame
                (``"robot"``, or ``"sensor"`` with the sensor at the robot origin) is lifted
                to the world frame with ``robot_pose``.
            robot_pose: the robot pose estimate ``(x, y, theta)`` (m, m, rad), world frame.
            time: time of the frame (s); must not decrease.

        Returns:
            Every live track (tentative ones included; see :attr:`Track.confirmed`), in id order.
        """
        pose = as_pose(robot_pose, "robot_pose")
        t = finite(time, "time")
        if self._time is not None and t < self._time:
            raise InvalidInputError(f"time must not decrease: {t} after {self._time}")
        dt = 0.0 if self._time is None else t - self._time
        self._time = t
        keep = [i for i, d in enumerate(detections) if d.kind in _TRACKED]
        z = np.zeros((len(keep), 2))
        zkind = np.zeros(len(keep), dtype=np.int64)
        zsize = np.full((len(keep), 3), np.nan)
        zocc = np.array([detections[i].occluded for i in keep], dtype=bool)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        for row, i in enumerate(keep):
            d = detections[i]
            ctr = np.asarray(d.center, dtype=np.float64)
            z[row] = ctr if d.frame == "world" else (pose[0] + c * ctr[0] - s * ctr[1], pose[1] + s * ctr[0] + c * ctr[1])
            zkind[row] = _TRACKED.index(d.kind)
            zsize[row, : len(d.size)] = d.size
        if not np.all(np.isfinite(z)):
            raise InvalidInputError("detections must have finite centres")
        self._predict(dt)
        n_tracks = len(self)
        matched_det = np.full(n_tracks, -1, dtype=np.int64)
        if n_tracks and len(keep):
            diff = self._x[:, None, :2] - z[None, :, :]
            cost = np.hypot(diff[..., 0], diff[..., 1])
            track_kind = np.argmax(self._votes, axis=1)
            cost = cost + self.kind_mismatch_cost * (track_kind[:, None] != zkind[None, :])
            gated = np.where(cost <= self.gate, cost, 1e6 * self.gate)
            rows, cols = _core.linear_assignment(gated)
            ok = cost[rows, cols] <= self.gate
            matched_det[rows[ok]] = cols[ok]
        hit = matched_det >= 0
        # Kalman update of the matched tracks, batched.
        if hit.any():
            ti, di = np.flatnonzero(hit), matched_det[hit]
            p = self._p[ti]
            sigma = np.where(zocc[di], self.occluded_noise, self.measurement_noise)
            s_mat = p[:, :2, :2] + np.eye(2) * (sigma**2)[:, None, None]
            k = p[:, :, :2] @ np.linalg.inv(s_mat)
            innov = z[di] - self._x[ti, :2]
            self._x[ti] += np.einsum("tij,tj->ti", k, innov)
            self._p[ti] = p - k @ p[:, :2, :]
            self._votes[ti, zkind[di]] += 1
            full = ~zocc[di]  # partial outlines do not enter the size
            self._size_sum[ti[full]] += np.nan_to_num(zsize[di[full]])
            self._size_n[ti[full]] += 1
        self._hits += hit
        self._misses = np.where(hit, 0, self._misses + 1)
        self._age += 1
        confirmed = self._hits >= self.confirm_hits
        alive = np.where(confirmed, self._misses <= self.max_misses, self._misses == 0)
        speed = np.hypot(self._x[:, 2], self._x[:, 3])
        old = self._age >= self.min_age_moving
        self._moving = np.where(self._moving, speed >= self.static_speed, old & (speed > self.moving_speed))
        track_det = np.full(n_tracks, -1, dtype=np.int64)
        track_det[hit] = np.asarray(keep, dtype=np.int64)[matched_det[hit]] if keep else []
        # Births from unmatched detections.
        used = np.zeros(len(keep), dtype=bool)
        used[matched_det[hit]] = True
        new = np.flatnonzero(~used & ~zocc)
        nb = len(new)
        x0 = np.zeros((nb, 4))
        x0[:, :2] = z[new]
        p0 = np.zeros((nb, 4, 4))
        p0[:, 0, 0] = p0[:, 1, 1] = self.measurement_noise**2
        p0[:, 2, 2] = p0[:, 3, 3] = self.initial_speed_std**2
        votes0 = np.zeros((nb, len(_TRACKED)), dtype=np.int64)
        votes0[np.arange(nb), zkind[new]] = 1
        self._ids = np.concatenate([self._ids[alive], self._next_id + np.arange(nb)])
        self._next_id += nb
        self._x = np.concatenate([self._x[alive], x0])
        self._p = np.concatenate([self._p[alive], p0])
        self._hits = np.concatenate([self._hits[alive], np.ones(nb, dtype=np.int64)])
        self._misses = np.concatenate([self._misses[alive], np.zeros(nb, dtype=np.int64)])
        self._age = np.concatenate([self._age[alive], np.ones(nb, dtype=np.int64)])
        self._moving = np.concatenate([self._moving[alive], np.zeros(nb, dtype=bool)])
        self._votes = np.concatenate([self._votes[alive], votes0])
        self._size_sum = np.concatenate([self._size_sum[alive], np.nan_to_num(zsize[new])])
        self._size_n = np.concatenate([self._size_n[alive], np.ones(nb, dtype=np.int64)])
        track_det = np.concatenate([track_det[alive], np.asarray(keep, dtype=np.int64)[new] if keep else np.zeros(0, np.int64)])
        return self._tracks(track_det)

    def _tracks(self, track_det: NDArray[np.int64]) -> list[Track]:
        kinds = np.argmax(self._votes, axis=1)
        sizes = self._size_sum / np.maximum(self._size_n, 1)[:, None]
        out = []
        for i in range(len(self)):
            kind = _TRACKED[int(kinds[i])]
            n_size = 3 if kind == "square" else 1
            out.append(
                Track(
                    id=int(self._ids[i]),
                    kind=kind,
                    position=self._x[i, :2].copy(),
                    velocity=self._x[i, 2:].copy(),
                    covariance=self._p[i].copy(),
                    size=tuple(float(v) for v in sizes[i, :n_size]),
                    hits=int(self._hits[i]),
                    misses=int(self._misses[i]),
                    age=int(self._age[i]),
                    confirmed=bool(self._hits[i] >= self.confirm_hits),
                    moving=bool(self._moving[i]),
                    detection=int(track_det[i]),
                )
            )
        return out
