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

from .._validate import FloatArray, as_pose, finite, integer
from ..errors import InvalidInputError
from ..scan import Scan, compose, transform_points
from .grid import OccupancyGrid
from .icp import Alignment, IcpTarget
from .matcher import CorrelativeMatcher, match_scan

from .pose_graph import PoseGraph


class SlamWarning(UserWarning):
    """SLAM fell back on its prediction (odometry or constant velocity) for a scan."""


def _inverse(p: FloatArray) -> FloatArray:
    c, s = math.cos(p[2]), math.sin(p[2])
    return np.array([-(c * p[0] + s * p[1]), s * p[0] - c * p[1], -p[2]])


def _between(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a^-1 b``: pose ``b`` expressed in the frame of pose ``a``."""
    return compose(_inverse(a), b)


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
            are loop closure candidates, and the matcher searches a window of this half-width
            (``LoopClosureSearchRadius``; paper: 8).
        loop_closure_max_attempts: candidates tried per keyframe (``LoopClosureMaxAttempts``).
        movement_threshold: ``(m, rad)``: a scan becomes a keyframe once the robot has moved
            this far or turned this much since the last one (``MovementThreshold``).
        optimization_interval: accepted loop closures between pose-graph optimisations
            (``OptimizationInterval``).
        loop_closure_auto_rollback: remove loop edges whose residual after optimisation
            exceeds ``rollback_chi2`` and optimise again (``LoopClosureAutoRollback``).
        local_map_keyframes: the recent keyframes whose points form the local map each scan
            is matched against (scan-to-map ICP drifts less than scan-to-scan).
        local_map_voxel: the local map keeps one point (the mean) per square of this size (m).
        icp_max_correspondence_distance: ICP outlier gate (m).
        loop_closure_angular_window: half-width (rad) of the matcher's rotation window.
        loop_closure_min_travel: a keyframe is a loop closure candidate only once the robot
            has travelled this far (m, along its path) since it.
        loop_closure_interval: loop closures are searched at every this many keyframes.
        max_correction: ``(m, rad)``: a scan match farther than this from the motion
            prediction is distrusted (a false match in a corridor or in clutter).
        rollback_chi2: the residual chi-square of a loop edge counted as blown up.

    The estimate never becomes NaN: when matching fails (too few valid returns, too few
    inliers, degenerate geometry) the pose falls back on the prediction (odometry increment,
    or constant velocity without odometry), :attr:`status` says so and a
    :class:`SlamWarning` is issued.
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
        local_map_keyframes: int = 5,
        local_map_voxel: float = 0.05,
        icp_max_correspondence_distance: float = 0.5,
        loop_closure_angular_window: float = math.radians(30.0),
        loop_closure_min_travel: float = 16.0,
        max_correction: tuple[float, float] = (0.3, math.radians(15.0)),
        loop_closure_interval: int = 3,
        rollback_chi2: float = 50.0,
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
        self.max_correction = (
            finite(max_correction[0], "max_correction[0]", positive=True),
            finite(max_correction[1], "max_correction[1]", positive=True),
        )
        self.rollback_chi2 = finite(rollback_chi2, "rollback_chi2", positive=True)

        self._graph = PoseGraph()
        self._kf_points: list[FloatArray] = []  # robot-frame points of each keyframe
        self._kf_scans: list[Scan] = []
        self._kf_poses: list[FloatArray] = []  # world frame, kept equal to the graph's
        self._scan_ref: list[int] = []  # per scan: its keyframe
        self._scan_rel: list[FloatArray] = []  # per scan: pose in its keyframe's frame
        self._closures: list[LoopClosure] = []
        self._closure_edges: list[int] = []
        self._pending_closures = 0
        self._local: IcpTarget | None = None
        self._grid: OccupancyGrid | None = None
        self._grid_dirty = False
        self._last_pose: FloatArray | None = None
        self._prev_pose: FloatArray | None = None
        self._last_odom: FloatArray | None = None
        self.status = "empty"
        """Outcome of the last :meth:`add_scan`: ``"first"``, ``"matched"``, or
        ``"fallback: <reason>"`` when the pose came from the prediction alone."""
        self.fallbacks = 0
        """Scans whose pose came from the prediction alone."""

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
        # 1. Preprocess: valid returns within the range limit, in the robot frame.
        points = self._robot_points(scan)
        # 2. Predict the pose: odometry increment, else constant velocity.
        predicted = self._predict(odom)
        # 3. First scan: it anchors the world frame and the graph.
        if self._last_pose is None:
            return self._start(scan, points, odom)
        # 4. Register: ICP of the scan against the local map of recent keyframes.
        pose, reason = self._register(points, predicted)
        # 5. Fall back on the prediction when registration failed, and say so.
        self._record_status(reason)
        # 6. Keyframe decision: enough motion since the last keyframe?
        keyframe = self._moved_enough(pose)
        self._advance(pose, odom)
        if not keyframe:
            self._scan_ref.append(len(self._kf_poses) - 1)
            self._scan_rel.append(_between(self._kf_poses[-1], pose))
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

    def _robot_points(self, scan: Scan) -> FloatArray:
        r = scan.ranges
        keep = np.isfinite(r) & (r >= scan.min_range) & (r <= min(scan.max_range, self.max_lidar_range))
        rr, aa = r[keep], scan.angles[keep]
        return transform_points(scan.mount, np.column_stack([rr * np.cos(aa), rr * np.sin(aa)]))

    def _predict(self, odom: FloatArray | None) -> FloatArray:
        if self._last_pose is None:
            return np.zeros(3)
        if odom is not None and self._last_odom is not None:
            return compose(self._last_pose, _between(self._last_odom, odom))
        if self._prev_pose is None:
            return self._last_pose.copy()
        return compose(self._last_pose, _between(self._prev_pose, self._last_pose))

    def _start(self, scan: Scan, points: FloatArray, odom: FloatArray | None) -> bool:
        pose = np.zeros(3)
        self.status = "first"
        self._advance(pose, odom)
        self._add_keyframe(scan, points, pose)
        return True

    def _register(self, points: FloatArray, predicted: FloatArray) -> tuple[FloatArray, str | None]:
        """Pose from ICP, or the prediction with the reason ICP was not trusted."""
        if points.shape[0] < 20:
            return predicted, f"only {points.shape[0]} valid returns"
        if self._local is None or len(self._local) < 20:
            return predicted, "empty local map"
        a: Alignment = self._local.align(
            points,
            predicted,
            max_correspondence_distance=self.icp_max_correspondence_distance,
            kernel_width=0.2,
            max_iterations=20,
            tolerance=1e-5,
        )
        if a.inliers < max(20, points.shape[0] // 4) or not np.all(np.isfinite(a.pose)):
            return predicted, f"{a.inliers} of {points.shape[0]} points matched"
        jump = _between(predicted, a.pose)
        if math.hypot(jump[0], jump[1]) > self.max_correction[0] or abs(jump[2]) > self.max_correction[1]:
            return predicted, f"ICP moved {math.hypot(jump[0], jump[1]):.2f} m / {math.degrees(abs(jump[2])):.1f} deg from the prediction"
        # A direction with a large variance is not constrained (a corridor, one wall): keep
        # the prediction there and the match across it.
        cov = a.covariance[:2, :2]
        evals, evecs = np.linalg.eigh(cov)
        if evals[-1] > 1e-2:
            weak = evecs[:, -1]
            corrected = a.pose.copy()
            corrected[:2] -= weak * float(weak @ (a.pose[:2] - predicted[:2]))
            return corrected, "degenerate geometry (kept the prediction along the unconstrained direction)"
        return a.pose, None

    def _record_status(self, reason: str | None) -> None:
        if reason is None:
            self.status = "matched"
            return
        self.status = f"fallback: {reason}"
        self.fallbacks += 1
        warnings.warn(f"scan {len(self._scan_ref)}: {reason}; using the motion prediction", SlamWarning, stacklevel=3)

    def _moved_enough(self, pose: FloatArray) -> bool:
        rel = _between(self._kf_poses[-1], pose)
        return bool(math.hypot(rel[0], rel[1]) >= self.movement_threshold[0] or abs(rel[2]) >= self.movement_threshold[1])

    def _advance(self, pose: FloatArray, odom: FloatArray | None) -> None:
        self._prev_pose, self._last_pose = self._last_pose, pose
        if odom is not None:
            self._last_odom = odom

    def _add_keyframe(self, scan: Scan, points: FloatArray, pose: FloatArray) -> None:
        k = self._graph.add_node(tuple(float(v) for v in pose))
        if k > 0:
            meas = _between(self._kf_poses[-1], pose)
            self._graph.add_edge(k - 1, k, tuple(float(v) for v in meas), _ODOMETRY_INFORMATION, kind="odometry")
        self._kf_points.append(points)
        self._kf_scans.append(scan)
        self._kf_poses.append(pose.copy())
        self._scan_ref.append(k)
        self._scan_rel.append(np.zeros(3))
        self._rebuild_local_map()
        if self._grid is not None and not self._grid_dirty:
            self._grid.insert_scan(scan, pose)

    def _rebuild_local_map(self) -> None:
        first = max(0, len(self._kf_poses) - self.local_map_keyframes)
        clouds = [transform_points(self._kf_poses[k], self._kf_points[k]) for k in range(first, len(self._kf_poses))]
        pts = _voxel_mean(np.concatenate(clouds), self.local_map_voxel) if clouds else np.zeros((0, 2))
        self._local = IcpTarget(pts) if pts.shape[0] else None

    def _close_loops(self, points: FloatArray, pose: FloatArray) -> None:
        k = len(self._kf_poses) - 1
        if self.loop_closure_max_attempts == 0 or points.shape[0] < 20 or k % self.loop_closure_interval:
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
        steps = np.diff(np.array(self._kf_poses)[:, :2], axis=0)
        return np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])

    def _submap_points(self, ref: int) -> FloatArray:
        lo, hi = max(0, ref - 5), min(len(self._kf_poses), ref + 6)
        return np.concatenate([transform_points(self._kf_poses[j], self._kf_points[j]) for j in range(lo, hi)])

    def _try_closure(self, ref: int, k: int, points: FloatArray, pose: FloatArray) -> None:
        sub_pts = self._submap_points(ref)
        submap = CorrelativeMatcher(sub_pts, resolution=10.0)
        # The correlative search needs the shape, not every beam: at most 150 points.
        sparse = points[:: max(1, points.shape[0] // 150)]
        found = match_scan(
            submap,
            sparse,
            pose,
            linear_window=self.loop_closure_search_radius,
            angular_window=self.loop_closure_angular_window,
            min_score=self.loop_closure_threshold,
        )
        if found is None:
            return
        # Verify the candidate with a fine ICP against the submap's points.
        a = IcpTarget(sub_pts).align(points, found.pose, max_correspondence_distance=0.3, kernel_width=0.05)
        if not a.converged or a.inliers < 0.5 * points.shape[0] or a.rmse > 0.1:
            return
        # A corridor matches anywhere along itself: refuse closures the geometry cannot pin.
        if np.linalg.eigvalsh(a.covariance[:2, :2])[-1] > 1e-3:
            return
        if np.linalg.norm(a.pose[:2] - found.pose[:2]) > 0.3:
            return
        meas = _between(self._kf_poses[ref], a.pose)
        e = self._graph.add_edge(ref, k, tuple(float(v) for v in meas), _LOOP_INFORMATION, kind="loop")
        self._closures.append(LoopClosure(ref, k, meas, found.score, a.rmse))
        self._closure_edges.append(e)
        self._pending_closures += 1

    def _optimize(self) -> None:
        self._graph.optimize(max_iterations=20, robust_kernel="cauchy", kernel_width=1.0)
        recent = list(range(len(self._closures) - self._pending_closures, len(self._closures)))
        if self.loop_closure_auto_rollback:
            # Roll back closures that the optimised graph cannot agree with, then re-solve.
            poses = np.asarray(self._graph.poses())
            bad = [i for i in recent if self._closure_chi2(poses, self._closures[i]) > self.rollback_chi2]
            for i in reversed(bad):
                self._graph.remove_edge(self._closure_edges[i])
                del self._closure_edges[i]
                del self._closures[i]
            if bad:
                self._graph.optimize(max_iterations=20, robust_kernel="cauchy", kernel_width=1.0)
        self._pending_closures = 0
        self._kf_poses = [p.copy() for p in np.asarray(self._graph.poses())]
        # The last pose follows its keyframe; the local map and the grid follow the graph.
        self._last_pose = compose(self._kf_poses[self._scan_ref[-1]], self._scan_rel[-1])
        self._prev_pose = None
        self._rebuild_local_map()
        self._grid_dirty = True

    @staticmethod
    def _closure_chi2(poses: np.ndarray, c: LoopClosure) -> float:
        e = _between(c.measurement, _between(poses[c.reference], poses[c.current]))
        e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
        return float(e @ _LOOP_INFORMATION @ e)

    # -- results -----------------------------------------------------------------------------

    def poses(self) -> FloatArray:
        """``(K, 3)`` keyframe poses (world frame, m, rad), optimised."""
        return np.array(self._kf_poses).reshape(-1, 3)

    def trajectory(self) -> FloatArray:
        """``(N, 3)`` a world-frame pose for every scan added, each following its keyframe."""
        if not self._scan_ref:
            return np.zeros((0, 3))
        kf = np.array(self._kf_poses)[np.array(self._scan_ref)]
        return compose(kf, np.array(self._scan_rel))

    def pose_graph(self) -> PoseGraph:
        """The pose graph (nodes are keyframes, edges odometry and loop closures)."""
        return self._graph

    def loop_closures(self) -> list[LoopClosure]:
        """The accepted loop closures, oldest first."""
        return list(self._closures)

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


def _voxel_mean(points: FloatArray, size: float) -> FloatArray:
    """One point per ``size`` m square cell, the mean of those in it: overlapping keyframes
    would otherwise stack points so densely that neighbourhoods lose their line shape."""
    cells = np.floor(points / size).astype(np.int64)
    key = (cells[:, 0] << 32) + cells[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return np.column_stack(
        [np.bincount(inverse, points[:, 0]) / counts, np.bincount(inverse, points[:, 1]) / counts]
    )


# Information of the edges: sigma 2 cm and 0.3 deg between keyframes, 3 cm and 0.5 deg for
# closures (ICP's own covariance is optimistic: it ignores correlated range errors).
_ODOMETRY_INFORMATION = np.diag([1 / 0.02**2, 1 / 0.02**2, 1 / math.radians(0.3) ** 2])
_LOOP_INFORMATION = np.diag([1 / 0.03**2, 1 / 0.03**2, 1 / math.radians(0.5) ** 2])
