"""Localization of a robot in a map it already has: global localization, tracking, and
recovery when the robot is kidnapped.

Frames: scans are in the sensor frame and go to the robot frame with their mount; poses in
and out are robot poses ``(x, y, theta)`` in the map's world frame (the frame of the SLAM run
that made the map, or of the map_server origin); odometry poses are in the odom frame, and
only their increments are used.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validate import FloatArray, as_pose
from ..errors import InvalidInputError
from ..scan import Scan
from ..se2 import between, compose, inverse
from ..slam.grid import OccupancyGrid
from .config import LocalizerConfig
from .known_map import Fit, KnownMap

Status = Literal["searching", "tracking", "lost"]

#: Covariance added per scan whose pose is the motion prediction alone (lost): (10 cm)^2 and
#: (5 deg)^2, so that a lost pose is never reported as precise.
_LOST_GROWTH = np.diag([0.1**2, 0.1**2, math.radians(5.0) ** 2])


@dataclass(frozen=True)
class Localization:
    """The outcome of :meth:`Localizer.update` for one scan.

    Attributes:
        pose: ``(3,)`` robot pose ``(x, y, theta)`` in the map's world frame (m, m, rad), or
            ``None`` while searching without any candidate yet.
        covariance: ``(3, 3)`` covariance of ``pose`` (m^2, m rad, rad^2); infinite without a
            pose.
        status: ``"tracking"``: the scan fits the map at ``pose``, which is trusted.
            ``"lost"``: the scan does not fit the map (or has too few valid returns);
            ``pose`` is the motion prediction, untrusted, and after
            ``LocalizerConfig.loss_scans`` such scans in a row the global search starts.
            ``"searching"``: global localization under way; ``pose`` is the leading
            candidate, untrusted until the search confirms it.
        agreement: fraction of the scan's points near a wall of the map at ``pose`` (see
            :mod:`lidar2d.localization.known_map`); 0 without a pose.
        contradiction: fraction of its beams that cross a wall of the map at ``pose``.
        time: the scan's time (s).
        hypotheses: ``(K, 3)`` while searching: the places (world frame) still followed,
            the leading one (``pose``) first; the search goes on while there are two or
            more (a room and its twin) or the one has not fitted on ``confirm_scans``
            scans yet. ``(0, 3)`` otherwise.
    """

    pose: FloatArray | None
    covariance: FloatArray
    status: Status
    agreement: float
    contradiction: float
    time: float
    hypotheses: FloatArray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))


def _pose(value: Any) -> FloatArray:
    """An odometry pose: a finite ``(3,)`` float64 array as given (the common case, without a
    copy: it is only read), anything else checked and converted."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (3,):
        x, y, t = value.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(t):
            return value
    return as_pose(value, "odometry")


@dataclass(eq=False)
class _Hypothesis:
    """A place the robot may be at during the global search (cell frame), followed with the
    motion: its latest fit (or motion prediction), the agreement and contradiction of its
    last scans, the scans it fitted and the consecutive ones it did not."""

    fit: Fit
    checks: list[tuple[float, float]]
    fitted: int
    misses: int = 0

    def mean(self, n: int) -> tuple[float, float]:
        """Mean agreement and contradiction over the last ``n`` scans."""
        last = self.checks[-n:]
        return sum(a for a, _ in last) / len(last), sum(c for _, c in last) / len(last)


class Localizer:
    """Localizes a robot in a known map from its scans (and, when it has them, odometry).

    Args:
        map: the :class:`~lidar2d.OccupancyGrid` to localize in: from :class:`~lidar2d.Slam`
            or read with :meth:`~lidar2d.OccupancyGrid.load_map_server`.
        initial_pose: the robot's pose ``(x, y, theta)`` at the first scan (world frame), if
            known roughly: the first scan is searched for within ``local_window`` /
            ``local_angular_window`` of it. ``None``: global localization.
        config: a :class:`LocalizerConfig`; keyword arguments override its fields.

    Without an initial pose the localizer searches the whole map: every scan is matched over
    the map's free space and every heading by the branch-and-bound correlative matcher, and
    its best places (``search_peaks``) are refined on the map's distance field. Each place
    that fits becomes a hypothesis, followed with the motion and refitted on every scan; a
    hypothesis that stops fitting, or that another one beats over ``rival_scans`` scans (a
    higher agreement with the map and a lower contradiction, and a quality higher by
    ``rival_margin``), is dropped. Once one hypothesis is left and has fitted
    on ``confirm_scans`` scans, it is trusted and the localizer tracks: places that look
    alike (twin rooms) keep it searching until the motion tells them apart. Tracking predicts each pose from
    the odometry increment (or constant velocity without odometry), aligns the scan to the
    map's distance field by robust Gauss-Newton (points far from every wall, such as people,
    do not pull), and checks the fit; when it fails, a correlative search around the
    prediction tries again. ``loss_scans`` consecutive scans that do not fit make the robot
    lost, and the global search starts again (a kidnapped robot, a wrong initial pose).

    Raises:
        InvalidInputError: ``map`` is not an occupancy grid or has no wall or no free cell;
            ``initial_pose`` lies outside the map, in a wall or in unknown space.
    """

    def __init__(
        self,
        map: OccupancyGrid,
        *,
        initial_pose: Any = None,
        config: LocalizerConfig | None = None,
        **settings: Any,
    ) -> None:
        if not isinstance(map, OccupancyGrid):
            raise InvalidInputError(f"map must be a lidar2d.OccupancyGrid, got {type(map).__name__}")
        base = LocalizerConfig() if config is None else config
        if not isinstance(base, LocalizerConfig):
            raise InvalidInputError(f"config must be a LocalizerConfig, got {type(base).__name__}")
        unknown = sorted(set(settings) - {f.name for f in dataclasses.fields(LocalizerConfig)})
        if unknown:
            raise InvalidInputError(f"unknown Localizer setting(s): {', '.join(unknown)}")
        self.config = dataclasses.replace(base, **settings) if settings else base
        self._map = KnownMap(map, self.config)
        self._to_cells = inverse(self._map.frame)
        self._mode: Literal["searching", "tracking"] = "searching"
        self._fit: Fit | None = None  # the last trusted fit (cell frame) and its time
        self._fit_time = 0.0
        self._pose: FloatArray | None = None  # the current estimate, trusted or not
        self._covariance = np.full((3, 3), np.inf)
        self._bad = 0
        self._check_initial = False
        self._hypotheses: list[_Hypothesis] = []
        self._last_odom: FloatArray | None = None
        self._velocity: tuple[FloatArray, float] | None = None  # (step, dt) of the last move
        self._last_time: float | None = None  # of the previous scan
        self._time: float | None = None  # of the scan being localized
        self._beams: tuple[FloatArray, FloatArray, FloatArray] | None = None  # angles, mount, directions
        self.status: Status = "searching"
        """The status of the last update (``"searching"`` before the first)."""
        if initial_pose is not None:
            start = compose(self._to_cells, as_pose(initial_pose, "initial_pose"))
            where = self._map.cell_state(start)
            if where != "free":
                place = {"outside": "outside the map", "occupied": "inside a wall"}.get(where, "in unknown space")
                raise InvalidInputError(f"initial_pose {tuple(np.round(as_pose(initial_pose), 3))} lies {place}")
            self._mode, self._pose, self._check_initial = "tracking", start, True
            self.status = "tracking"

    # -- the public API --------------------------------------------------------------------

    def update(self, scan: Scan, odometry: Any = None) -> Localization:
        """Localize the robot at ``scan``.

        Args:
            scan: a :class:`~lidar2d.Scan`; its mount maps it into the robot frame.
            odometry: the robot's odom-frame pose ``(x, y, theta)`` at the scan's time; its
                increment since the previous scan predicts the motion (constant velocity
                without it).
        """
        if not isinstance(scan, Scan):
            raise InvalidInputError(f"scan must be a lidar2d.Scan, got {type(scan).__name__}")
        odom = None if odometry is None else _pose(odometry)
        motion = self._motion(odom)
        self._time = scan.time
        points = self._robot_points(scan)
        origin = (float(scan.mount[0]), float(scan.mount[1]))
        if self._mode == "tracking":
            result = self._track(points, origin, motion, scan.time)
        else:
            result = self._search(points, origin, motion, scan.time)
        if odom is not None:
            self._last_odom = odom
        self._last_time = scan.time
        return result

    @property
    def pose(self) -> FloatArray | None:
        """The last pose estimate (world frame), trusted or not (see :attr:`status`)."""
        return None if self._pose is None else compose(self._map.frame, self._pose)

    def global_search(self, scan: Scan) -> tuple[FloatArray, float] | None:
        """One correlative search of ``scan`` over the whole map (free space, every heading),
        refined on the distance field, without confirmation or any change of state: where
        could the robot be? Returns ``(pose (world frame), score in [0, 1])`` or ``None``
        when no place scores above ``search_min_score``."""
        if not isinstance(scan, Scan):
            raise InvalidInputError(f"scan must be a lidar2d.Scan, got {type(scan).__name__}")
        points = self._robot_points(scan)
        if points.shape[0] < self.config.min_points:
            return None
        found = self._map.search(self._search_points(points))
        if found is None:
            return None
        fit = self._map.fit(points, (float(scan.mount[0]), float(scan.mount[1])), found[0])
        return compose(self._map.frame, fit.pose), found[1]

    # -- tracking --------------------------------------------------------------------------

    def _track(self, points: FloatArray, origin: tuple[float, float], motion: FloatArray | None, time: float) -> Localization:
        guesses = self._guesses(motion)
        if points.shape[0] < self.config.min_points:
            return self._lost(guesses[0], None, time)
        attempt: Fit | None = None
        if not self._check_initial:
            kept, attempt = self._map.track(points, origin, guesses)
            if kept and self._reachable(self._pose, attempt, time):
                return self._trusted(attempt, time)
        # Every guess is off (a rough initial pose, a slip): a correlative search around the
        # first.
        found = self._map.search(self._search_points(points), guesses[0], min_score=0.0)
        if found is not None:
            kept, refined = self._map.track(points, origin, np.array([found[0]]))
            if kept and self._near(guesses[0], refined.pose) and (self._check_initial or self._reachable(self._pose, refined, time)):
                self._check_initial = False
                return self._trusted(refined, time)
            attempt = refined
        return self._lost(guesses[0], attempt, time)

    def _reachable(self, previous: FloatArray | None, fit: Fit, time: float) -> bool:
        """Whether the robot can have moved from the ``previous`` estimate to ``fit`` since
        the previous scan, at ``max_speed`` / ``max_turn_rate``: a fit farther away is
        another place that looks alike (a kidnapped robot set down at the symmetric pose of
        a room), not motion. (From a lost robot's prediction, too: it finds its way back by
        the global search.)"""
        if previous is None or self._last_time is None:
            return True
        c = self.config
        d = between(previous, fit.pose)
        dt = max(time - self._last_time, 0.0)
        return math.hypot(d[0], d[1]) <= c.max_speed * dt + c.inlier_distance and abs(d[2]) <= c.max_turn_rate * dt + c.merge_angle

    def _guesses(self, motion: FloatArray | None) -> FloatArray:
        """``(K, 3)``: where the robot may be now, the most trusted first: moved by the
        odometry increment, by constant velocity, not moved. Real odometry stalls and then
        jumps (MIT CSAIL's catches up by up to 85 deg), so a later guess can rescue a scan."""
        assert self._pose is not None
        guesses = [] if motion is None else [compose(self._pose, motion)]
        cv = self._constant_velocity()
        if cv is not None:
            guesses.append(compose(self._pose, cv))
        guesses.append(self._pose)
        return np.array(guesses)

    def _near(self, a: FloatArray, b: FloatArray) -> bool:
        d = between(a, b)
        return math.hypot(d[0], d[1]) <= self.config.local_window and abs(d[2]) <= self.config.local_angular_window

    def _trusted(self, fit: Fit, time: float) -> Localization:
        if self._fit is not None and time > self._fit_time:
            self._velocity = (between(self._fit.pose, fit.pose), time - self._fit_time)
        self._mode, self._fit, self._fit_time, self._pose, self._bad = "tracking", fit, time, fit.pose, 0
        self._covariance = fit.covariance
        return self._report("tracking", fit, time)

    def _lost(self, predicted: FloatArray, attempt: Fit | None, time: float) -> Localization:
        """The scan did not fit: the pose is the prediction; reported with the best attempt."""
        self._bad += 1
        self._pose = predicted
        self._covariance = self._covariance + _LOST_GROWTH
        self._velocity = None
        if self._bad >= self.config.loss_scans:
            self._mode, self._fit, self._hypotheses = "searching", None, []
        return self._report("lost", attempt, time)

    # -- global localization -----------------------------------------------------------------

    def _search(self, points: FloatArray, origin: tuple[float, float], motion: FloatArray | None, time: float) -> Localization:
        c = self.config
        hyps = self._hypotheses
        if points.shape[0] >= c.min_points:
            hyps = self._follow(hyps, points, origin, motion, time)
            hyps = self._found(hyps, points, origin)
            hyps = self._prune(hyps)
        elif motion is not None:
            for h in hyps:
                h.fit = dataclasses.replace(h.fit, pose=compose(h.fit.pose, motion))
        self._hypotheses = hyps
        lead = hyps[0] if hyps else None
        if lead is not None and len(hyps) == 1 and lead.fitted >= c.confirm_scans and lead.misses == 0:
            self._hypotheses = []
            self._fit, self._velocity = None, None
            return self._trusted(lead.fit, time)
        self._mode = "searching"
        if lead is None:
            self._pose, self._covariance = None, np.full((3, 3), np.inf)
            return self._report("searching", None, time)
        self._pose, self._covariance = lead.fit.pose, lead.fit.covariance
        return self._report("searching", lead.fit, time, hyps)

    def _quality(self, check: tuple[float, float]) -> float:
        """How well a place explains the scans: agreement less ``contradiction_weight``
        times contradiction."""
        return check[0] - self.config.contradiction_weight * check[1]

    def _beats(self, a: tuple[float, float], b: tuple[float, float], margin: float) -> bool:
        """Whether the place with the (agreement, contradiction) ``a`` is better than the one
        with ``b`` by both measures, and by more than ``margin`` in quality. By both: a map's
        flaws bias one measure at the true place (walls a grid carved away lower its
        agreement, glass and doors raise its contradiction), and a look-alike place must
        not win on the other measure alone."""
        return a[0] >= b[0] and a[1] <= b[1] and self._quality(a) - self._quality(b) > margin

    def _follow(
        self, hyps: list[_Hypothesis], points: FloatArray, origin: tuple[float, float], motion: FloatArray | None, time: float
    ) -> list[_Hypothesis]:
        """Each hypothesis moved by the motion and refitted; one that has not fitted on
        ``loss_scans`` scans in a row is dropped."""
        kept = []
        for h in hyps:
            last = h.fit.pose
            guesses = [last] if motion is None else [compose(last, motion), last]
            ok, fit = self._map.track(points, origin, np.array(guesses))
            ok = ok and self._reachable(last, fit, time)
            h.checks = [*h.checks, (fit.agreement, fit.contradiction)][-self.config.rival_scans :]
            if ok:
                h.fit, h.fitted, h.misses = fit, h.fitted + 1, 0
            else:
                h.fit = dataclasses.replace(fit, pose=guesses[0])
                h.misses += 1
            if h.misses < self.config.loss_scans:
                kept.append(h)
        return kept

    def _found(self, hyps: list[_Hypothesis], points: FloatArray, origin: tuple[float, float]) -> list[_Hypothesis]:
        """The hypotheses with the places of this scan's global search that fit the map, are
        new, and that no hypothesis :meth:`_beats` by twice ``rival_margin`` already (the
        search finds the same poor look-alikes scan after scan)."""
        c = self.config
        held = [h.mean(c.rival_scans) for h in hyps]
        for pose, _ in self._map.peaks(self._search_points(points)):
            fit = self._map.fit(points, origin, pose)
            check = (fit.agreement, fit.contradiction)
            if (
                self._map.fits(fit)
                and not any(self._same_place(h.fit.pose, fit.pose) for h in hyps)
                and not any(self._beats(m, check, 2.0 * c.rival_margin) for m in held)
            ):
                hyps.append(_Hypothesis(fit, [check], 1))
        return hyps

    def _prune(self, hyps: list[_Hypothesis]) -> list[_Hypothesis]:
        """The hypotheses best first (by quality over the last ``rival_scans`` scans),
        without those that converged onto a better one's place and those followed for
        ``rival_scans`` scans that another one :meth:`_beats` over them by more than
        ``rival_margin``."""
        c = self.config
        n = c.rival_scans
        hyps = sorted(hyps, key=lambda h: self._quality(h.mean(n)), reverse=True)
        kept: list[_Hypothesis] = []
        for h in hyps:
            if any(self._same_place(k.fit.pose, h.fit.pose) for k in kept):
                continue
            mine = h.mean(n)
            if len(h.checks) >= n and any(
                len(k.checks) >= n and self._beats(k.mean(n), mine, c.rival_margin) for k in kept
            ):
                continue
            kept.append(h)
        return kept[: c.max_hypotheses]

    def _same_place(self, a: FloatArray, b: FloatArray) -> bool:
        d = between(a, b)
        return math.hypot(d[0], d[1]) <= self.config.merge_distance and abs(d[2]) <= self.config.merge_angle

    # -- helpers -------------------------------------------------------------------------------

    def _motion(self, odom: FloatArray | None) -> FloatArray | None:
        """The odometry increment since the last scan (robot frame), if there is odometry."""
        if odom is not None and self._last_odom is not None:
            return between(self._last_odom, odom)
        return None

    def _constant_velocity(self) -> FloatArray | None:
        """The last trusted motion, scaled to the time since the last scan."""
        if self._velocity is None or self._last_time is None or self._time is None:
            return None
        step, dt = self._velocity
        scale = (self._time - self._last_time) / dt
        return step * scale if 0.0 < scale <= 3.0 else None

    def _robot_points(self, scan: Scan) -> FloatArray:
        """Valid returns within ``max_range``, in the robot frame."""
        r = scan.ranges
        keep = np.isfinite(r) & (r >= scan.min_range) & (r <= min(scan.max_range, self.config.max_range))
        # Scans of one sensor share their beam angles and mount: the beams' robot-frame
        # directions are cached (the log's own arrays are checked by identity first).
        cached = self._beams
        if cached is None or not (
            (cached[0] is scan.angles or np.array_equal(cached[0], scan.angles))
            and (cached[1] is scan.mount or np.array_equal(cached[1], scan.mount))
        ):
            a = scan.angles + scan.mount[2]
            cached = self._beams = (scan.angles, scan.mount, np.column_stack([np.cos(a), np.sin(a)]))
        rr = r[keep]
        points = cached[2][keep] * rr[:, None]
        if scan.mount[0] or scan.mount[1]:
            points += scan.mount[:2]
        return points

    def _search_points(self, points: FloatArray) -> FloatArray:
        """At most ``search_points`` of the points within ``search_range``, evenly spread."""
        c = self.config
        near = points[np.einsum("ij,ij->i", points, points) <= c.search_range**2]
        return near[:: max(1, math.ceil(near.shape[0] / c.search_points))]

    def _report(self, status: Status, fit: Fit | None, time: float, hyps: Sequence[_Hypothesis] = ()) -> Localization:
        self.status = status
        frame = self._map.frame
        pose = None if self._pose is None else compose(frame, self._pose)
        places = np.array([compose(frame, h.fit.pose) for h in hyps]).reshape(-1, 3)
        cov = self._covariance.copy()
        if frame[2] and np.all(np.isfinite(cov)):
            # The covariance turns with the map's frame (a map_server origin with a yaw).
            c, s = math.cos(frame[2]), math.sin(frame[2])
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            cov = rot @ cov @ rot.T
        return Localization(
            pose=pose,
            covariance=cov,
            status=status,
            agreement=0.0 if fit is None else fit.agreement,
            contradiction=0.0 if fit is None else fit.contradiction,
            time=float(time),
            hypotheses=places,
        )
