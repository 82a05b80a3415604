"""Multi-object tracking of detections in the world frame.

A constant-velocity Kalman filter per object (state ``x, y, vx, vy`` in the world frame);
detections are lifted to the world frame with the robot pose estimate and matched to the
predicted tracks by a minimum-cost assignment (Jonker-Volgenant) inside a distance gate.
The filter, the assignment and the bookkeeping run in Rust (``lidar2d-core`` ``track``).
A track is born tentative from an unmatched detection, confirmed after ``confirm_hits`` matches, and deleted after ``max_misses``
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
        self._core = _core.TrackerCore(
            self.gate, self.measurement_noise, self.acceleration_noise, self.initial_speed_std,
            self.confirm_hits, self.max_misses, self.moving_speed, self.static_speed,
            self.min_age_moving, self.kind_mismatch_cost, self.occluded_noise,
        )

    def __len__(self) -> int:
        return len(self._core)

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
        keep = [i for i, d in enumerate(detections) if d.kind in _TRACKED]
        m = len(keep)
        z = np.zeros((m, 2))
        zkind = np.zeros(m, dtype=np.int64)
        zsize = np.zeros((m, 3))
        zocc = np.zeros(m, dtype=bool)
        world = np.zeros(m, dtype=bool)
        for row, i in enumerate(keep):
            d = detections[i]
            z[row] = d.center
            zkind[row] = _TRACKED.index(d.kind)
            zsize[row, : len(d.size)] = d.size
            zocc[row] = d.occluded
            world[row] = d.frame == "world"
        return self._update_arrays(z, zkind, zsize, zocc, world, np.asarray(keep, dtype=np.int64), pose, t)

    def _update_arrays(
        self,
        z: FloatArray,
        zkind: NDArray[np.int64],
        zsize: FloatArray,
        zocc: NDArray[np.bool_],
        world: NDArray[np.bool_] | None,
        keep: NDArray[np.int64],
        pose: FloatArray,
        t: float,
    ) -> list[Track]:
        """:meth:`update` on the tracked detections given as arrays (centres ``z``, class
        index into ``("square", "circle")``, sizes padded with zeros, occluded flags, frame
        ``"world"`` flags or ``None`` for none, their indices ``keep`` in the frame's
        detection list), with ``pose`` and ``t`` already validated."""
        if self._time is not None and t < self._time:
            raise InvalidInputError(f"time must not decrease: {t} after {self._time}")
        m = len(keep)
        if not np.isfinite(z).all():
            raise InvalidInputError("detections must have finite centres")
        c, s = np.cos(pose[2]), np.sin(pose[2])
        lifted = np.empty((m, 2))
        lifted[:, 0] = pose[0] + c * z[:, 0] - s * z[:, 1]
        lifted[:, 1] = pose[1] + s * z[:, 0] + c * z[:, 1]
        z = lifted if world is None else np.where(world[:, None], z, lifted)
        if not np.isfinite(zsize).all():
            zsize = np.nan_to_num(zsize)
        ids, x, p, ints, flags, size, det = self._core.update(z, zkind, zsize, zocc, t)
        self._time = t
        det = np.where(det >= 0, keep[np.maximum(det, 0)] if m else -1, -1)
        return self._tracks(ids, x, p.reshape(-1, 4, 4), ints, flags, size, det)

    def _tracks(
        self,
        ids: NDArray[np.int64],
        x: FloatArray,
        p: FloatArray,
        ints: NDArray[np.int64],
        flags: NDArray[np.bool_],
        size: FloatArray,
        det: NDArray[np.int64],
    ) -> list[Track]:
        ids_l, ints_l, flags_l, size_l, det_l = ids.tolist(), ints.tolist(), flags.tolist(), size.tolist(), det.tolist()
        out = []
        new, set_dict = object.__new__, object.__setattr__
        for i in range(len(ids_l)):
            hits, misses, age, kind_i = ints_l[i]
            kind = _TRACKED[kind_i]
            moving, confirmed = flags_l[i][0], flags_l[i][1]
            tr = new(Track)
            # Trusted values: fill the frozen dataclass's __dict__ without its (slow) __init__.
            set_dict(tr, "__dict__", {
                "id": ids_l[i], "kind": kind, "position": x[i, :2], "velocity": x[i, 2:], "covariance": p[i],
                "size": tuple(size_l[i][: 3 if kind == "square" else 1]), "hits": hits, "misses": misses,
                "age": age, "confirmed": confirmed, "moving": moving, "detection": det_l[i],
            })
            out.append(tr)
        return out
