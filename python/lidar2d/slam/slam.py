"""Graph SLAM for a 2D LIDAR: scan-to-local-map ICP, correlative loop closure, a robust pose
graph, and an occupancy grid rebuilt from the optimised poses.

Frames: scans are in the sensor frame and turned into the robot frame with their mount;
poses are robot poses ``(x, y, theta)`` in the world frame, which is the pose of the first
scan (odometry poses are in the odom frame; only their increments are used).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .._validate import FloatArray, as_pose, finite, integer
from ..errors import InvalidInputError
from ..scan import Scan
from ..se2 import compose, inverse, transform_points, wrap
from .grid import OccupancyGrid
from .icp import Alignment, IcpTarget
from .matcher import CorrelativeMatcher, match_scan
from .pose_graph import PoseGraph


class SlamWarning(UserWarning):
    """SLAM fell back on its prediction (odometry or constant velocity) for a scan."""


def _relative(a: FloatArray, b: FloatArray) -> FloatArray:
    """Pose ``b`` in the frame of pose ``a``, composed as ``inverse(a) ⊕ b`` (see
    :mod:`lidar2d.se2` for why not ``between``)."""
    return compose(inverse(a), b)


@dataclass(frozen=True)
class LoopClosure:
    """An accepted loop closure: keyframe ``current`` seen from keyframe ``reference``.

    Attributes:
        reference, current: keyframe (pose-graph node) ids.
        measurement: ``(3,)`` pose of ``current`` in the frame of ``reference`` (m, rad).
        score: the correlative matcher's score (0-720, see :mod:`lidar2d.slam.matcher`).
        rmse: residual (m) of the verifying ICP.
    """

    reference: int
    current: int
    measurement: FloatArray
    score: float
    rmse: float


@dataclass(frozen=True)
class Optimization:
    """One pose-graph optimisation.

    Attributes:
        time: the time (s) of the scan that triggered it.
        keyframe_poses: ``(K, 3)`` the poses of the keyframes then (world frame), after it.
    """

    time: float
    keyframe_poses: FloatArray


class Slam:
    """Online 2D graph SLAM. Parameter names follow MATLAB's ``lidarSLAM``.

    Args:
        max_lidar_range: returns beyond this range (m) are ignored for matching and clear
            cells up to it in the map (MATLAB ``MaxLidarRange``; paper: 18).
        map_resolution: cells per meter of the occupancy grid (``MapResolution``; paper: 20).
        loop_closure_threshold: minimum correlative match score for a loop closure
            candidate, on the 0-720 scale of :mod:`lidar2d.slam.matcher`; higher is stricter
            (``LoopClosureThreshold``; paper: 320).
        loop_closure_search_radius: keyframes within this distance (m) of the current estimate
            are loop closure candidates, and the matcher searches a window of at most this
            half-width (see ``loop_closure_max_drift``; ``LoopClosureSearchRadius``; paper: 8).
        loop_closure_max_attempts: candidates tried per keyframe (``LoopClosureMaxAttempts``).
        movement_threshold: ``(m, rad)``: a scan becomes a keyframe once the robot has moved
            this far or turned this much since the last one (``MovementThreshold``).
        optimization_interval: accepted loop closures between pose-graph optimisations
            (``OptimizationInterval``).
        loop_closure_auto_rollback: after an optimisation, remove new loop edges whose
            residual exceeds ``rollback_chi2`` and optimise again; when the new closures bend
            an odometry edge beyond ``rollback_chi2``, drop them all and restore the poses
            (``LoopClosureAutoRollback``).
        local_map_keyframes: the recent keyframes whose points form the local map each scan
            is matched against (scan-to-map ICP drifts less than scan-to-scan).
        local_map_voxel: the local map keeps one point (the mean) per square of this size (m).
        icp_max_correspondence_distance: ICP outlier gate (m).
        loop_closure_angular_window: half-width (rad) of the matcher's rotation window.
        loop_closure_min_travel: a keyframe is a loop closure candidate only once the robot
            has travelled this far (m, along its path) since it.
        loop_closure_interval: loop closures are searched at every this many keyframes, and
            two keyframes after one whose candidate awaits confirmation.
        loop_closure_max_drift: a closure may move the current pose by at most 0.5 m plus
            this fraction of the path travelled since the last accepted closure (m per m),
            and the correlative search looks no farther (capped by
            ``loop_closure_search_radius``). Scan matching alone drifts about 1 %, but up to
            8 % where it leans on biased wheel odometry (a corridor); a look-alike place
            further along a corridor soon after a closure asks for more.
        max_correction: ``(m, rad)``: a scan match farther than this from the motion
            prediction is distrusted (a false match in a corridor or in clutter).
        rollback_chi2: the residual chi-square of a loop edge counted as blown up.
        initial_pose: world-frame pose ``(x, y, theta)`` given to the first scan, which
            anchors the map frame (e.g. the first odometry pose, so that map and odom frames
            coincide at the start).
        deskew: undo the robot's motion during each scan for scans that carry
            :attr:`~lidar2d.Scan.beam_times` (e.g. interlaced 0.5 deg SICK scans from
            :func:`~lidar2d.io.read_carmen`), at the velocity of the motion prediction.

    Each scan is matched (point-to-line ICP) against the voxelised points of the last
    ``local_map_keyframes`` keyframes, starting from the odometry increment, and from constant
    velocity and from standing still when that fails or disagrees (real odometry stalls and
    jumps). Keyframes are pose-graph nodes; consecutive ones are joined by edges whose
    uncertainty grows with the step. Every ``loop_closure_interval``-th keyframe looks for a
    loop: the nearest keyframe within ``loop_closure_search_radius`` that the robot left at least
    ``loop_closure_min_travel`` ago is searched with the correlative branch-and-bound matcher
    (10 cells/m, points within 10 m), verified by ICP (half the points within 0.3 m, rmse
    <= 5 cm, not degenerate, a correction within ``loop_closure_max_drift``), and accepted once
    two successive candidates ask for the same correction (0.3 m, 3 deg). The graph is
    optimised with a Cauchy kernel.

    The estimate never becomes NaN: when matching fails (too few valid returns, too few
    inliers, a match too far from every guess) the pose falls back on the first guess, and in
    degenerate geometry (a corridor, one wall) the guess is kept along the unconstrained
    direction; :attr:`status` says so and a :class:`SlamWarning` is issued. Scans with fewer
    than 20 valid returns never become keyframes.
    """

    def __init__(
        self,
        max_lidar_range: float = 18.0,
        map_resolution: float = 20.0,
        loop_closure_threshold: float = 320.0,
        loop_closure_search_radius: float = 8.0,
        loop_closure_max_attempts: int = 1,
        movement_threshold: tuple[float, float] = (0.2, math.radians(10.0)),
        optimization_interval: int = 1,
        *,
        loop_closure_auto_rollback: bool = True,
        local_map_keyframes: int = 10,
        local_map_voxel: float = 0.05,
        icp_max_correspondence_distance: float = 0.3,
        loop_closure_angular_window: float = math.radians(30.0),
        loop_closure_min_travel: float = 16.0,
        max_correction: tuple[float, float] = (0.3, math.radians(15.0)),
        loop_closure_interval: int = 5,
        loop_closure_max_drift: float = 0.1,
        rollback_chi2: float = 50.0,
        initial_pose: Any = (0.0, 0.0, 0.0),
        deskew: bool = True,
    ) -> None:
        self.max_lidar_range = finite(max_lidar_range, "max_lidar_range", positive=True)
        self.map_resolution = finite(map_resolution, "map_resolution", positive=True)
        self.loop_closure_threshold = finite(loop_closure_threshold, "loop_closure_threshold", nonnegative=True)
        self.loop_closure_search_radius = finite(loop_closure_search_radius, "loop_closure_search_radius", nonnegative=True)
        self.loop_closure_max_attempts = integer(loop_closure_max_attempts, "loop_closure_max_attempts", minimum=0)
        if len(movement_threshold) != 2:
            raise InvalidInputError("movement_threshold must be (meters, radians)")
        self.movement_threshold = (
            finite(movement_threshold[0], "movement_threshold[0]", nonnegative=True),
            finite(movement_threshold[1], "movement_threshold[1]", nonnegative=True),
        )
        self.optimization_interval = integer(optimization_interval, "optimization_interval", minimum=1)
        self.loop_closure_auto_rollback = bool(loop_closure_auto_rollback)
        self.local_map_keyframes = integer(local_map_keyframes, "local_map_keyframes", minimum=1)
        self.local_map_voxel = finite(local_map_voxel, "local_map_voxel", positive=True)
        self.icp_max_correspondence_distance = finite(
            icp_max_correspondence_distance, "icp_max_correspondence_distance", positive=True
        )
        self.loop_closure_angular_window = finite(loop_closure_angular_window, "loop_closure_angular_window", nonnegative=True)
        self.loop_closure_min_travel = finite(loop_closure_min_travel, "loop_closure_min_travel", nonnegative=True)
        self.loop_closure_interval = integer(loop_closure_interval, "loop_closure_interval", minimum=1)
        self.loop_closure_max_drift = finite(loop_closure_max_drift, "loop_closure_max_drift", nonnegative=True)
        self.max_correction = (
            finite(max_correction[0], "max_correction[0]", positive=True),
            finite(max_correction[1], "max_correction[1]", positive=True),
        )
        self.rollback_chi2 = finite(rollback_chi2, "rollback_chi2", positive=True)
        self.initial_pose = as_pose(initial_pose, "initial_pose")
        self.deskew = bool(deskew)

        self._graph = PoseGraph()
        self._kf_scans: list[Scan] = []
        self._kf_poses: list[FloatArray] = []  # world frame, kept equal to the graph's
        self._scan_ref: list[int] = []  # per scan: its keyframe
        self._scan_rel: list[FloatArray] = []  # per scan: pose in its keyframe's frame
        self._closures: list[LoopClosure] = []
        self._optimizations: list[Optimization] = []
        self._online: list[FloatArray] = []  # per scan: its pose as estimated then
        self._closure_edges: list[int] = []
        self._pending_closures = 0
        self._candidate: tuple[LoopClosure, FloatArray] | None = None
        self._submaps: dict[int, tuple[CorrelativeMatcher, IcpTarget]] = {}
        self._path: FloatArray | None = None  # see _path_length
        # The keyframes' points and poses in Rust too: a local map is built there in one call.
        self._localmap = _core.LocalMapCore(self.local_map_voxel)
        self._local: IcpTarget | None = None
        self._local_stale = False  # built when next needed: an optimisation may move it first
        self._beams: tuple[FloatArray, FloatArray, FloatArray] | None = None  # angles, cos, sin
        self._grid: OccupancyGrid | None = None
        self._grid_dirty = False
        self._last_pose: FloatArray | None = None
        self._prev_pose: FloatArray | None = None
        self._last_odom: FloatArray | None = None
        self._last_time: float | None = None
        self.status = "empty"
        """Outcome of the last :meth:`add_scan`: ``"first"``, ``"matched"``, or
        ``"fallback: <reason>"`` when the pose came from the prediction, wholly or along a
        direction the scan could not constrain."""
        self.fallbacks = 0
        """Scans whose status was a fallback."""

    # -- the pipeline --------------------------------------------------------------------

    def add_scan(self, scan: Scan, odometry: Any = None) -> bool:
        """Add a scan (and optionally the odometry pose read with it); True if it became a keyframe.

        Args:
            scan: a :class:`~lidar2d.Scan`; its mount maps it into the robot frame.
            odometry: the absolute odom-frame robot pose ``(x, y, theta)`` at the scan's time;
                SLAM uses the increment since the previous scan as its motion prediction.
        """
        if not isinstance(scan, Scan):
            raise InvalidInputError(f"scan must be a lidar2d.Scan, got {type(scan).__name__}")
        odom = None if odometry is None else as_pose(odometry, "odometry")
        # 1. Predict the pose: odometry increment, constant velocity, standing still.
        guesses = self._predict(odom)
        # 2. Preprocess: valid returns within the range limit, in the robot frame at the
        #    scan's time (undoing the motion during the sweep when the beam times are known).
        points = self._robot_points(scan, self._velocity(scan, guesses[0]))
        # 3. First scan: it anchors the world frame and the graph.
        if self._last_pose is None:
            return self._start(scan, points, odom)
        # 4. Register: ICP of the scan against the local map of recent keyframes.
        pose, reason = self._register(points, guesses)
        # 5. Fall back on the prediction when registration failed, and say so.
        self._record_status(reason)
        # 6. Keyframe decision: enough motion since the last keyframe, and enough points
        #    to be worth mapping?
        keyframe = self._moved_enough(pose) and points.shape[0] >= _MIN_POINTS
        self._advance(pose, odom, scan.time)
        if not keyframe:
            self._scan_ref.append(len(self._kf_poses) - 1)
            self._scan_rel.append(_relative(self._kf_poses[-1], pose))
            return False
        # 7. Add the keyframe: graph node, odometry edge, local map, occupancy grid.
        self._add_keyframe(scan, points, pose)
        # 8. Loop closure: correlative search in old keyframes, verified by ICP.
        self._close_loops(points, pose)
        # 9. Optimise the graph after enough closures; roll back closures that blow up.
        if self._pending_closures >= self.optimization_interval:
            self._optimize()
        return True

    # -- steps -----------------------------------------------------------------------------

    def _robot_points(self, scan: Scan, velocity: tuple[float, float, float] | None) -> FloatArray:
        r = scan.ranges
        keep = np.isfinite(r) & (r >= scan.min_range) & (r <= min(scan.max_range, self.max_lidar_range))
        # Scans of one sensor share their beam angles: their cosines and sines are cached.
        if self._beams is None or not np.array_equal(self._beams[0], scan.angles):
            self._beams = (scan.angles, np.cos(scan.angles), np.sin(scan.angles))
        rr = r[keep]
        points = transform_points(scan.mount, np.column_stack([rr * self._beams[1][keep], rr * self._beams[2][keep]]))
        if velocity is None or scan.beam_times is None:
            return points
        # Beam i was measured at time + tau_i, from the robot pose (v tau_i, w tau_i) relative
        # to the one at the scan's time (constant velocity over the few ms of a sweep).
        vx, vy, w = velocity
        tau = scan.beam_times[keep]
        c, s = np.cos(w * tau), np.sin(w * tau)
        x, y = points[:, 0], points[:, 1]
        return np.column_stack([c * x - s * y + vx * tau, s * x + c * y + vy * tau])

    def _velocity(self, scan: Scan, predicted: FloatArray) -> tuple[float, float, float] | None:
        """Robot-frame velocity ``(vx, vy, w)`` (m/s, rad/s) from the last pose to the motion
        prediction, for undoing the motion during a sweep; ``None`` when unknown or implausible
        (odometry that stalled and jumps)."""
        if not self.deskew or scan.beam_times is None or self._last_pose is None or self._last_time is None:
            return None
        dt = scan.time - self._last_time
        if not dt > 0.0:
            return None
        step = _relative(self._last_pose, predicted)
        vx, vy, w = step[0] / dt, step[1] / dt, step[2] / dt
        if math.hypot(vx, vy) > _MAX_DESKEW_SPEED[0] or abs(w) > _MAX_DESKEW_SPEED[1]:
            return None
        return vx, vy, w

    def _predict(self, odom: FloatArray | None) -> list[FloatArray]:
        """Motion predictions, the most trusted first: the odometry increment, constant
        velocity, standing still. Real odometry stalls and then jumps (MIT CSAIL repeats a
        reading and then catches up by up to 85 deg), so a later guess can rescue a match."""
        if self._last_pose is None:
            return [np.zeros(3)]
        guesses = []
        if odom is not None and self._last_odom is not None:
            guesses.append(compose(self._last_pose, _relative(self._last_odom, odom)))
        if self._prev_pose is not None:
            guesses.append(compose(self._last_pose, _relative(self._prev_pose, self._last_pose)))
        guesses.append(self._last_pose.copy())
        return guesses

    def _start(self, scan: Scan, points: FloatArray, odom: FloatArray | None) -> bool:
        pose = self.initial_pose.copy()
        self.status = "first"
        self._advance(pose, odom, scan.time)
        self._add_keyframe(scan, points, pose)
        return True

    def _register(self, points: FloatArray, guesses: list[FloatArray]) -> tuple[FloatArray, str | None]:
        """Pose from ICP started at the first guess that gives a trusted match, or the first
        guess with the reason no match was trusted."""
        predicted = guesses[0]
        if points.shape[0] < _MIN_POINTS:
            return predicted, f"only {points.shape[0]} valid returns; kept the motion prediction"
        if self._local_stale:
            self._build_local_map()
        if self._local is None or len(self._local) < _MIN_POINTS:
            return predicted, "empty local map; kept the motion prediction"
        reason = ""
        best: tuple[int, FloatArray, str | None] | None = None
        # When the guesses disagree (odometry stalled or jumped), a clean-looking match from
        # the first one may still be a wrong local minimum: let them all compete.
        spread = _relative(guesses[0], guesses[-2]) if len(guesses) > 2 else np.zeros(3)
        compete = math.hypot(spread[0], spread[1]) > self.max_correction[0] or abs(spread[2]) > self.max_correction[1]
        last = self._last_pose if self._last_pose is not None else guesses[-1]
        for guess in guesses:
            start = guess
            turn = abs(_relative(last, guess)[2])
            if compete or turn > math.radians(5.0):
                # A fast turn moves far points beyond the gate: a coarse pass with a wide gate
                # brings them in before the fine one.
                coarse = self._local._align(
                    points, guess, "point_to_line", "cauchy", 0.5, 3 * self.icp_max_correspondence_distance, 10, 1e-4
                )
                if coarse.inliers >= points.shape[0] // 2 and _finite_pose(coarse.pose):
                    start = coarse.pose
            # Points and poses are valid by construction: the unchecked call (same result).
            a: Alignment = self._local._align(
                points, start, "point_to_line", "cauchy", 0.2, self.icp_max_correspondence_distance, 20, 1e-5
            )
            if a.inliers < max(_MIN_POINTS, points.shape[0] // 2) or not _finite_pose(a.pose):
                reason = f"{a.inliers} of {points.shape[0]} points matched"
                continue
            jump = _relative(guess, a.pose)
            if math.hypot(jump[0], jump[1]) > self.max_correction[0] or abs(jump[2]) > self.max_correction[1]:
                reason = f"ICP moved {math.hypot(jump[0], jump[1]):.2f} m / {math.degrees(abs(jump[2])):.1f} deg from the prediction"
                continue
            # A direction with a large variance is not constrained (a corridor, one wall): keep
            # the prediction there and the match across it.
            small, big, (wx, wy) = _eig2(a.covariance)
            pose, note = a.pose, None
            if _degenerate((small, big)):
                pose = a.pose.copy()
                along = wx * (pose[0] - guess[0]) + wy * (pose[1] - guess[1])
                pose[0] -= wx * along
                pose[1] -= wy * along
                note = "degenerate geometry (kept the prediction along the unconstrained direction)"
            # A clean match ends the search; a mediocre one competes with the other guesses.
            if a.inliers >= 0.9 * points.shape[0] and not compete:
                return pose, note
            # An earlier (more trusted) guess keeps the lead unless clearly out-matched.
            if best is None or a.inliers > 1.05 * best[0]:
                best = (a.inliers, pose, note)
        if best is not None:
            return best[1], best[2]
        return predicted, f"{reason}; kept the motion prediction"

    def _record_status(self, reason: str | None) -> None:
        if reason is None:
            self.status = "matched"
            return
        self.status = f"fallback: {reason}"
        self.fallbacks += 1
        warnings.warn(f"scan {len(self._scan_ref)}: {reason}", SlamWarning, stacklevel=3)

    def _moved_enough(self, pose: FloatArray) -> bool:
        rel = _relative(self._kf_poses[-1], pose)
        return bool(math.hypot(rel[0], rel[1]) >= self.movement_threshold[0] or abs(rel[2]) >= self.movement_threshold[1])

    def _advance(self, pose: FloatArray, odom: FloatArray | None, time: float) -> None:
        self._prev_pose, self._last_pose = self._last_pose, pose
        self._online.append(pose.copy())
        self._last_time = time
        if odom is not None:
            self._last_odom = odom

    def _add_keyframe(self, scan: Scan, points: FloatArray, pose: FloatArray) -> None:
        # SLAM's poses and informations are valid by construction: the graph's unchecked
        # calls (the core still rejects non-finite values).
        k = self._graph._add_node(pose.tolist())
        if k > 0:
            meas = _relative(self._kf_poses[-1], pose)
            self._graph._add_edge(k - 1, k, meas.tolist(), _odometry_information(meas).tolist(), "odometry")
        self._localmap.push(points, (float(pose[0]), float(pose[1]), float(pose[2])))
        self._kf_scans.append(scan)
        self._kf_poses.append(pose.copy())
        self._scan_ref.append(k)
        self._scan_rel.append(np.zeros(3))
        self._rebuild_local_map()
        if self._grid is not None and not self._grid_dirty:
            self._grid.insert_scan(scan, pose)

    def _rebuild_local_map(self) -> None:
        """The keyframes changed or moved: the local map is rebuilt when next needed."""
        self._local, self._local_stale = None, True

    def _build_local_map(self) -> None:
        """The local map: the voxel means of the last ``local_map_keyframes`` keyframes'
        world points as an ICP target (``None`` when empty)."""
        first = max(0, len(self._kf_poses) - self.local_map_keyframes)
        built = self._localmap.build(first, len(self._kf_poses))
        self._local = None if built is None else _prepared_target(*built)
        self._local_stale = False

    def _close_loops(self, points: FloatArray, pose: FloatArray) -> None:
        k = len(self._kf_poses) - 1
        # A candidate that awaits its confirming successor is looked for again soon, while the
        # revisited place is still in view.
        awaiting = (
            self._candidate is not None
            and self._candidate[0].current == k - _CONFIRM_GAP
            and not (self._closures and self._closures[-1].current == k - _CONFIRM_GAP)
        )
        if self.loop_closure_max_attempts == 0 or (k % self.loop_closure_interval and not awaiting):
            return
        # Candidates: keyframes near the current estimate that the robot left long ago (by
        # path length), so that a match is a revisit and not the ordinary overlap of
        # consecutive keyframes.
        centers = np.array(self._kf_poses)
        path = self._path_length()
        old = path[k] - path < self.loop_closure_min_travel
        dist = np.hypot(centers[:, 0] - pose[0], centers[:, 1] - pose[1])
        dist[old] = np.inf
        order = np.argsort(dist)
        order = order[dist[order] <= self.loop_closure_search_radius][: self.loop_closure_max_attempts]
        for ref in order:
            self._try_closure(int(ref), k, points, pose)

    def _path_length(self) -> FloatArray:
        """Path length (m) along the keyframes up to each one; extended for new keyframes,
        recomputed after an optimisation moves them (the same sums either way)."""
        n, path = len(self._kf_poses), self._path
        start = 0 if path is None else path.shape[0] - 1
        if start < n - 1:
            steps = np.diff(np.array(self._kf_poses[start:])[:, :2], axis=0)
            head = [0.0] if path is None else path[-1:]
            tail = np.cumsum(np.concatenate([head, np.hypot(steps[:, 0], steps[:, 1])]))
            path = tail if path is None else np.concatenate([path, tail[1:]])
        elif path is None:
            path = np.zeros(n)
        self._path = path
        return path

    def _submap_points(self, ref: int) -> FloatArray:
        """World-frame points of the keyframes around ``ref``, within the closure reach."""
        lo, hi = max(0, ref - 5), min(len(self._kf_poses), ref + 6)
        pts = self._localmap.points(lo, hi)
        d = pts - self._kf_poses[ref][:2]
        return pts[np.einsum("ij,ij->i", d, d) <= _CLOSURE_REACH**2]

    def _submap(self, ref: int) -> tuple[CorrelativeMatcher, IcpTarget]:
        """Keyframe ``ref``'s submap for the correlative search and for the verifying ICP;
        cached until the next optimisation moves the keyframes."""
        if ref not in self._submaps:
            pts = self._submap_points(ref)
            # A 5-level pyramid (32-cell blocks): the search finds the same best pose as with
            # deeper ones, and the table (padded by a block) is much smaller to build.
            self._submaps[ref] = (
                CorrelativeMatcher(pts, resolution=10.0, depth=5),
                IcpTarget(_voxel_mean(pts, self.local_map_voxel)),
            )
        return self._submaps[ref]

    def _try_closure(self, ref: int, k: int, points: FloatArray, pose: FloatArray) -> None:
        submap, target = self._submap(ref)
        # The correlative search needs the shape, not every beam: at most 150 points.
        near = points[np.einsum("ij,ij->i", points, points) <= _CLOSURE_REACH**2]
        sparse = near[:: max(1, near.shape[0] // 150)]
        # Only corrections the drift since the last closure can explain are accepted, so the
        # search stops there too (plus the verifying ICP's 0.3 m): faster, and a look-alike
        # farther away can no longer outscore the true place.
        path = self._path_length()
        since = path[k] - (path[self._closures[-1].current] if self._closures else 0.0)
        reach = _drift_reach(since, self.loop_closure_max_drift)
        found = match_scan(
            submap,
            sparse,
            pose,
            linear_window=min(self.loop_closure_search_radius, reach + 0.3),
            angular_window=self.loop_closure_angular_window,
            min_score=self.loop_closure_threshold,
        )
        if found is None:
            return
        # Verify the candidate with a fine ICP against the submap's points.
        a = target.align(points, found.pose, max_correspondence_distance=0.3, kernel_width=0.1, tolerance=1e-5)
        if a.inliers < 0.5 * points.shape[0] or a.rmse > 0.05:
            return
        # A corridor matches anywhere along itself: refuse closures the geometry cannot pin.
        if _degenerate(_eig2(a.covariance)[:2]):
            return
        if np.linalg.norm(a.pose[:2] - found.pose[:2]) > 0.3:
            return
        # The correction must be one that the drift since the last closure can explain.
        fix = _relative(pose, a.pose)
        if math.hypot(fix[0], fix[1]) > reach:
            return
        closure = LoopClosure(ref, k, _relative(self._kf_poses[ref], a.pose), found.score, a.rmse)
        # A single match can be a look-alike place; two successive matches that ask for the
        # same correction of the trajectory (a world-frame transform) are accepted together.
        correction = compose(a.pose, inverse(pose))
        previous, self._candidate = self._candidate, (closure, correction)
        if previous is None or k - previous[0].current > 3 * self.loop_closure_interval:
            return
        diff = _relative(previous[1], correction)
        if math.hypot(diff[0], diff[1]) > 0.3 or abs(diff[2]) > math.radians(3.0):
            return
        for c in (previous[0], closure):
            if c.current in {x.current for x in self._closures}:
                continue
            e = self._graph.add_edge(c.reference, c.current, tuple(float(v) for v in c.measurement), _LOOP_INFORMATION, kind="loop")
            self._closures.append(c)
            self._closure_edges.append(e)
            self._pending_closures += 1

    def _optimize(self) -> None:
        before = np.asarray(self._graph.poses())
        self._graph.optimize(max_iterations=20, robust_kernel="cauchy", kernel_width=1.0)
        recent = list(range(len(self._closures) - self._pending_closures, len(self._closures)))
        if self.loop_closure_auto_rollback:
            # Roll back the new closures when the optimised graph cannot agree with them:
            # their own residual stays large, or they bend the odometry chain beyond what
            # scan matching allows (a false closure the robust kernel could not absorb).
            poses = np.asarray(self._graph.poses())
            ids, _, _, _, is_loop = self._graph.edges()
            chi2 = np.asarray(self._graph.edge_errors())[ids]
            bent = chi2[~is_loop].max(initial=0.0) > self.rollback_chi2
            bad = [i for i in recent if bent or self._closure_chi2(poses, self._closures[i]) > self.rollback_chi2]
            for i in reversed(bad):
                self._graph.remove_edge(self._closure_edges[i])
                del self._closure_edges[i]
                del self._closures[i]
            if bent:
                for n, p in enumerate(before):
                    self._graph.set_pose(n, p)
            elif bad:
                self._graph.optimize(max_iterations=20, robust_kernel="cauchy", kernel_width=1.0)
        self._pending_closures = 0
        optimised = np.asarray(self._graph.poses())
        self._optimizations.append(Optimization(float(self._last_time or 0.0), optimised.copy()))
        # Rows of the fresh array poses() returns (never written in place): no copy each.
        self._kf_poses = list(optimised)
        self._localmap.set_poses(optimised)
        self._path = None
        # The last pose follows its keyframe, keeping its velocity; the local map and the grid
        # follow the graph.
        last = self._last_pose if self._last_pose is not None else np.zeros(3)
        step = None if self._prev_pose is None else _relative(self._prev_pose, last)
        self._last_pose = compose(self._kf_poses[self._scan_ref[-1]], self._scan_rel[-1])
        self._prev_pose = None if step is None else compose(self._last_pose, inverse(step))
        self._rebuild_local_map()
        self._submaps.clear()
        self._grid_dirty = True

    @staticmethod
    def _closure_chi2(poses: np.ndarray, c: LoopClosure) -> float:
        e = _relative(c.measurement, _relative(poses[c.reference], poses[c.current]))
        e[2] = wrap(float(e[2]))
        return float(e @ _LOOP_INFORMATION @ e)

    # -- results -----------------------------------------------------------------------------

    @property
    def pose(self) -> FloatArray | None:
        """The world-frame pose ``(x, y, theta)`` of the last scan added as estimated then
        (before later loop closures), or ``None`` before the first scan."""
        return None if self._last_pose is None else self._last_pose.copy()

    def poses(self) -> FloatArray:
        """``(K, 3)`` keyframe poses (world frame, m, rad), optimised."""
        return np.array(self._kf_poses).reshape(-1, 3)

    def trajectory(self) -> FloatArray:
        """``(N, 3)`` a world-frame pose for every scan added, each following its keyframe."""
        if not self._scan_ref:
            return np.zeros((0, 3))
        kf = np.array(self._kf_poses)[np.array(self._scan_ref)]
        return compose(kf, np.array(self._scan_rel))

    def online_trajectory(self) -> FloatArray:
        """``(N, 3)`` the world-frame pose of every scan as estimated when it was added, before
        later loop closures moved it (what a live system published)."""
        return np.array(self._online).reshape(-1, 3)

    def pose_graph(self) -> PoseGraph:
        """The pose graph (nodes are keyframes, edges odometry and loop closures)."""
        return self._graph

    def loop_closures(self) -> list[LoopClosure]:
        """The accepted loop closures, oldest first."""
        return list(self._closures)

    def optimizations(self) -> list[Optimization]:
        """Every pose-graph optimisation so far, oldest first (the map at each one is the
        keyframes' scans up to then at these poses)."""
        return list(self._optimizations)

    def keyframe_scans(self) -> list[Scan]:
        """The scans of the keyframes, in keyframe order."""
        return list(self._kf_scans)

    def occupancy_grid(self) -> OccupancyGrid:
        """The occupancy grid of the keyframes at their optimised poses."""
        if self._grid is None or self._grid_dirty:
            self._grid = OccupancyGrid(self.map_resolution, self.max_lidar_range)
            for scan, pose in zip(self._kf_scans, self._kf_poses):
                self._grid.insert_scan(scan, pose)
            self._grid_dirty = False
        return self._grid


def _degenerate(evals: tuple[float, float]) -> bool:
    """A translational covariance (eigenvalues small, big) far longer than wide: the scan
    pins one direction only (a corridor, one wall)."""
    return evals[1] > 100.0 * max(evals[0], 1e-12)


def _drift_reach(travelled: float, max_drift: float) -> float:
    """The largest correction (m) of the current pose that drift over ``travelled`` m can
    explain: 0.5 m plus ``max_drift`` per m travelled."""
    return 0.5 + max_drift * travelled


def _finite_pose(pose: FloatArray) -> bool:
    """All three values of a ``(3,)`` pose are finite (numpy's reductions cost more here)."""
    x, y, t = pose.tolist()
    return math.isfinite(x) and math.isfinite(y) and math.isfinite(t)


def _eig2(cov: FloatArray) -> tuple[float, float, tuple[float, float]]:
    """Eigenvalues (small, big) of the symmetric 2x2 block ``cov[:2, :2]`` and the unit
    eigenvector of the big one, in closed form (LAPACK costs more than the ICP's Python
    around it for a 2x2)."""
    a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    half = 0.5 * (a - c)
    root = math.hypot(half, b)
    big = 0.5 * (a + c) + root
    # The small one from the determinant: no cancellation when the two differ a lot.
    small = (a * c - b * b) / big if big > 0.0 else 0.5 * (a + c) - root
    if b == 0.0:
        vec = (1.0, 0.0) if a >= c else (0.0, 1.0)
    else:
        # Of the two equivalent forms, the one whose components do not cancel.
        x, y = (big - c, b) if a >= c else (b, big - a)
        n = math.hypot(x, y)
        vec = (x / n, y / n)
    return small, big, vec


def _prepared_target(inner: _core.IcpTarget, points: FloatArray) -> IcpTarget:
    """The :class:`IcpTarget` of ``points`` around the core target already built on them
    (the local map's, built in Rust): what ``IcpTarget(points)`` would build again."""
    target = IcpTarget.__new__(IcpTarget)
    points.setflags(write=False)
    target.points = points
    target._inner = inner
    return target


def _voxel_mean(points: FloatArray, size: float) -> FloatArray:
    """One point per ``size`` m square cell, the mean of those in it: overlapping keyframes
    would otherwise stack points so densely that neighbourhoods lose their line shape."""
    return _core.voxel_mean(np.ascontiguousarray(points, dtype=np.float64), size)


_MIN_POINTS = 20
"""Fewer valid returns than this cannot be matched reliably."""
_CONFIRM_GAP = 2
"""An unconfirmed loop closure candidate is looked for again this many keyframes later: soon
enough that the place is still in view, far enough (about 0.4 m) for a second view rather
than the same one (neighbouring keyframes agree on a look-alike as readily as on the truth)."""
_MAX_DESKEW_SPEED = (3.0, 3.0)
"""m/s, rad/s: a faster motion prediction is an odometry glitch, not motion to undo."""
_CLOSURE_REACH = 10.0
"""Loop closures match the points within this range (m) of the two keyframes: the far
returns are few and sparse, and they would make the submap's lookup table four times larger."""

# Information of loop closure edges: sigma 3 cm and 0.5 deg (ICP's own covariance is optimistic: it ignores correlated range errors).
def _odometry_information(step: FloatArray) -> FloatArray:
    """Information of a keyframe-to-keyframe edge: sigma 2 cm + 5 % of the distance and
    0.3 deg + 5 % of the turn. Scan matching fails most on fast turns, so those edges give
    way first when a loop closure pulls."""
    dist, turn = math.hypot(step[0], step[1]), abs(step[2])
    st, sr = 0.02 + 0.05 * dist, math.radians(0.3) + 0.05 * turn
    return np.diag([1 / st**2, 1 / st**2, 1 / sr**2])
_LOOP_INFORMATION = np.diag([1 / 0.03**2, 1 / 0.03**2, 1 / math.radians(0.5) ** 2])
