"""Graph SLAM for a 2D LIDAR: scan-to-local-map ICP, correlative loop closure, a robust pose
graph, and an occupancy grid rebuilt from the optimised poses.

Frames: scans are in the sensor frame and turned into the robot frame with their mount;
poses are robot poses ``(x, y, theta)`` in the world frame, which is the pose of the first
scan (odometry poses are in the odom frame; only their increments are used). A pose ``b``
in the frame of pose ``a`` is ``compose(inverse(a), b)`` here (see :mod:`lidar2d.se2`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_pose
from ..errors import InvalidInputError
from ..scan import Scan
from ..se2 import compose, inverse
from .config import SlamConfig
from .grid import OccupancyGrid
from .loop_closure import LoopCloser, LoopClosure
from .moving import MovingPoints
from .pose_graph import PoseGraph


class SlamWarning(UserWarning):
    """SLAM fell back on its prediction (odometry or constant velocity) for a scan."""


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
    """Online 2D graph SLAM. Settings are a :class:`~lidar2d.slam.config.SlamConfig`; option
    names follow MATLAB's ``lidarSLAM``.

    Args:
        config: the settings (default ``SlamConfig()``; ``SlamConfig.paper()`` is the paper's).
        initial_pose: world-frame pose ``(x, y, theta)`` given to the first scan, which
            anchors the map frame (e.g. the first odometry pose, so that map and odom frames
            coincide at the start).
        **options: settings by their flat names, applied over ``config``:
            ``max_lidar_range``, ``map_resolution``, ``loop_closure_threshold``,
            ``loop_closure_search_radius``, ``loop_closure_max_attempts``,
            ``movement_threshold``, ``optimization_interval``, ``loop_closure_auto_rollback``,
            ``local_map_keyframes``, ``local_map_voxel``, ``icp_max_correspondence_distance``,
            ``loop_closure_angular_window``, ``loop_closure_min_travel``, ``max_correction``,
            ``loop_closure_interval``, ``loop_closure_max_drift``, ``loop_closure_view_margin``,
            ``rollback_chi2``, ``deskew``, ``drop_moving_points``, ``polish_kernel_width`` (see :meth:`SlamConfig.replace <lidar2d.slam.config.SlamConfig.replace>`).

    Each scan is matched (point-to-line ICP) against the voxelised points of the last
    ``local_map_keyframes`` keyframes, starting from the odometry increment, and from constant
    velocity and from standing still when that fails or disagrees (real odometry stalls and
    jumps); the match is then polished from its pose with a tighter kernel. Keyframes are pose-graph nodes; consecutive ones are joined by edges whose
    uncertainty grows with the step. Loop closures are searched with the correlative
    branch-and-bound matcher in old keyframes nearby, verified by ICP and confirmed by a
    second view (:mod:`lidar2d.slam.loop_closure`). The graph is optimised with a Cauchy kernel.

    The estimate never becomes NaN: when matching fails (too few valid returns, too few
    inliers, a match too far from every guess) the pose falls back on the first guess, and in
    degenerate geometry (a corridor, one wall) the guess is kept along the unconstrained
    direction; :attr:`status` says so and a :class:`SlamWarning` is issued. Scans with fewer
    than ``scan_matching.min_points`` valid returns never become keyframes.
    """

    def __init__(self, config: SlamConfig | None = None, *, initial_pose: Any = (0.0, 0.0, 0.0), **options: Any) -> None:
        if config is not None and not isinstance(config, SlamConfig):
            raise InvalidInputError(f"config must be a lidar2d.SlamConfig, got {type(config).__name__}")
        self.config: SlamConfig = (config or SlamConfig()).replace(**options)
        """The settings (frozen)."""
        self.initial_pose = as_pose(initial_pose, "initial_pose")
        cfg = self.config

        self._graph = PoseGraph()
        self._kf_scans: list[Scan] = []
        self._kf_poses: list[FloatArray] = []  # world frame, kept equal to the graph's
        self._scan_ref: list[int] = []  # per scan: its keyframe
        self._scan_rel: list[FloatArray] = []  # per scan: pose in its keyframe's frame
        self._online: list[FloatArray] = []  # per scan: its pose as estimated then
        self._optimizations: list[Optimization] = []
        # The keyframes' points and poses in Rust too: a local map is built there in one call.
        self._localmap = _core.LocalMapCore(cfg.keyframes.local_map_voxel)
        self._loops = LoopCloser(
            cfg.loop_closure,
            self._graph,
            self._localmap,
            cfg.keyframes.local_map_voxel,
            cfg.scan_matching.degeneracy_ratio,
        )
        self._moving = MovingPoints(cfg.moving_points, self._localmap, cfg.keyframes.local_map_keyframes)
        sm, mp = cfg.scan_matching, cfg.moving_points
        self._front = _core.FrontEnd(
            sm.icp._native,
            sm.coarse_icp._native,
            sm.coarse_turn,
            sm.max_correction,
            sm.min_inlier_fraction,
            sm.clean_inlier_fraction,
            sm.outmatch_ratio,
            sm.degeneracy_ratio,
            sm.min_points,
            (mp.margin, mp.max_fraction) if mp.enabled else None,
            cfg.keyframes.local_map_keyframes,
            cfg.keyframes.movement_threshold,
            None if sm.polish_icp is None else sm.polish_icp._native,
        )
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
        points, beams = self._robot_points(scan, self._velocity(scan, guesses[0]))
        # 3. First scan: it anchors the world frame and the graph.
        if self._last_pose is None:
            return self._start(scan, points, beams, odom)
        # 4-7. In the core, in one call: register (ICP of the scan against the local map of
        #    recent keyframes from each guess); find the moving points, where the local map's
        #    keyframes saw free space, at the pose just found, and when there are any register
        #    again without them from there; polish the match with a tighter kernel; decide a keyframe (enough motion since the last
        #    one, enough still points to map) and give its still points at the final pose.
        xyt, reason, relative, keyframe, still = self._front.register(
            self._localmap, points, guesses, self._last_pose.tolist()
        )
        pose = np.array(xyt)
        # Fall back on the prediction when registration failed, and say so.
        self._record_status(reason)
        self._advance(pose, odom, scan.time)
        if not keyframe:
            self._scan_ref.append(len(self._kf_poses) - 1)
            self._scan_rel.append(np.array(relative))
            return False
        # 8. Add the keyframe (graph node, odometry edge, local map, grid) with its still
        #    points at the registered pose; its free space clears the local map's movers.
        self._add_keyframe(scan, points[still], beams[still], pose, relative)
        # 9. Loop closure: correlative search in old keyframes, verified by ICP (moving
        #    points count among the scan's returns, never among its matches).
        self._loops.close(self._kf_poses, points[still], points.shape[0])
        # 10. Optimise the graph after enough closures; roll back closures that blow up.
        if self._loops.pending >= self.config.optimization.interval:
            self._optimize()
        return True

    # -- steps -----------------------------------------------------------------------------

    def _robot_points(
        self, scan: Scan, velocity: tuple[float, float, float] | None
    ) -> tuple[FloatArray, NDArray[np.int64]]:
        """The valid returns in the robot frame at the scan's time, and their beams: beam i
        was measured at time + tau_i, and the motion since is undone at ``velocity``."""
        # Scans of one sensor share their beam angles: their cosines and sines are cached.
        # (A log's scans share one angles array: the identity settles it without comparing.)
        if self._beams is None or not (self._beams[0] is scan.angles or np.array_equal(self._beams[0], scan.angles)):
            self._beams = (scan.angles, np.cos(scan.angles), np.sin(scan.angles))
        deskew = velocity is not None and scan.beam_times is not None
        return _core.FrontEnd.robot_points(
            scan.ranges,
            self._beams[1],
            self._beams[2],
            scan.min_range,
            min(scan.max_range, self.config.max_lidar_range),
            scan.mount.tolist(),
            velocity if deskew else None,
            scan.beam_times if deskew else None,
        )

    def _velocity(self, scan: Scan, predicted: list[float]) -> tuple[float, float, float] | None:
        """Robot-frame velocity ``(vx, vy, w)`` (m/s, rad/s) from the last pose to the motion
        prediction, for undoing the motion during a sweep; ``None`` when unknown or implausible
        (odometry that stalled and jumps)."""
        if not self.config.deskew or scan.beam_times is None or self._last_pose is None or self._last_time is None:
            return None
        dt = scan.time - self._last_time
        if not dt > 0.0:
            return None
        step = compose(inverse(self._last_pose), predicted)
        vx, vy, w = step[0] / dt, step[1] / dt, step[2] / dt
        top_speed, top_turn = self.config.scan_matching.max_deskew_speed
        if math.hypot(vx, vy) > top_speed or abs(w) > top_turn:
            return None
        return vx, vy, w

    def _predict(self, odom: FloatArray | None) -> list[list[float]]:
        """Motion predictions, the most trusted first: the odometry increment, constant
        velocity, standing still. Real odometry stalls and then jumps (MIT CSAIL repeats a
        reading and then catches up by up to 85 deg), so a later guess can rescue a match."""
        if self._last_pose is None:
            return [[0.0, 0.0, 0.0]]
        odometry = None if odom is None or self._last_odom is None else (self._last_odom.tolist(), odom.tolist())
        prev = None if self._prev_pose is None else self._prev_pose.tolist()
        return _core.FrontEnd.predict(self._last_pose.tolist(), prev, odometry)

    def _start(self, scan: Scan, points: FloatArray, beams: NDArray[np.int64], odom: FloatArray | None) -> bool:
        pose = self.initial_pose.copy()
        self.status = "first"
        self._advance(pose, odom, scan.time)
        self._add_keyframe(scan, points, beams, pose)
        return True

    def _record_status(self, reason: str | None) -> None:
        if reason is None:
            self.status = "matched"
            return
        self.status = f"fallback: {reason}"
        self.fallbacks += 1
        warnings.warn(f"scan {len(self._scan_ref)}: {reason}", SlamWarning, stacklevel=3)

    def _advance(self, pose: FloatArray, odom: FloatArray | None, time: float) -> None:
        self._prev_pose, self._last_pose = self._last_pose, pose
        self._online.append(pose.copy())
        self._last_time = time
        if odom is not None:
            self._last_odom = odom

    def _add_keyframe(
        self,
        scan: Scan,
        points: FloatArray,
        beams: NDArray[np.int64],
        pose: FloatArray,
        step: list[float] | None = None,
    ) -> None:
        """Keyframe ``pose`` (world frame) with its robot-frame ``points`` of ``scan``'s
        ``beams``; ``step`` is the pose in the last keyframe's frame (none for the first)."""
        k = self._graph.add_node(pose)
        if step is not None:
            info = self.config.optimization._odometry_information_rows(step)
            self._graph._add_trusted_edge(k - 1, k, step, info)
        self._localmap.push(points, (float(pose[0]), float(pose[1]), float(pose[2])))
        self._kf_scans.append(scan)
        self._kf_poses.append(pose.copy())
        self._scan_ref.append(k)
        self._scan_rel.append(np.zeros(3))
        if self._moving.add_keyframe(scan, beams):
            self._grid_dirty = True  # an older keyframe's movers leave the grid too
        if self._grid is not None and not self._grid_dirty:
            self._grid.insert_scan(self._moving.mapped(k, scan), pose)

    def _optimize(self) -> None:
        """Optimise the graph; with auto rollback, drop the new closures it cannot agree
        with; then move everything that follows the keyframes."""
        opt = self.config.optimization
        before = np.asarray(self._graph.poses())
        self._graph.optimize(opt.max_iterations, robust_kernel=opt.kernel, kernel_width=opt.kernel_width)
        if opt.auto_rollback:
            # Roll back the new closures when the optimised graph cannot agree with them:
            # their own residual stays large, or they bend the odometry chain beyond what
            # scan matching allows (a false closure the robust kernel could not absorb).
            ids, _, _, _, is_loop = self._graph.edges()
            chi2 = np.asarray(self._graph.edge_errors())[ids]
            bent = chi2[~is_loop].max(initial=0.0) > opt.rollback_chi2
            removed = self._loops.roll_back(np.asarray(self._graph.poses()), opt.rollback_chi2, everything=bent)
            if bent:
                for n, p in enumerate(before):
                    self._graph.set_pose(n, p)
            elif removed:
                self._graph.optimize(opt.max_iterations, robust_kernel=opt.kernel, kernel_width=opt.kernel_width)
        self._follow_graph()

    def _follow_graph(self) -> None:
        """The keyframes moved: their poses, the last pose (which follows its keyframe,
        keeping its velocity), the local map and the grid follow the graph."""
        optimised = np.asarray(self._graph.poses())
        self._optimizations.append(Optimization(float(self._last_time or 0.0), optimised.copy()))
        # Rows of the fresh array poses() returns (never written in place): no copy each.
        self._kf_poses = list(optimised)
        self._localmap.set_poses(optimised)
        self._loops.optimised(optimised)
        last = self._last_pose if self._last_pose is not None else np.zeros(3)
        step = None if self._prev_pose is None else compose(inverse(self._prev_pose), last)
        self._last_pose = compose(self._kf_poses[self._scan_ref[-1]], self._scan_rel[-1])
        self._prev_pose = None if step is None else compose(self._last_pose, inverse(step))
        self._grid_dirty = True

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
        return list(self._loops.closures)

    def optimizations(self) -> list[Optimization]:
        """Every pose-graph optimisation so far, oldest first (the map at each one is the
        keyframes' scans up to then at these poses)."""
        return list(self._optimizations)

    def keyframe_scans(self) -> list[Scan]:
        """The scans of the keyframes, in keyframe order."""
        return list(self._kf_scans)

    def occupancy_grid(self) -> OccupancyGrid:
        """The occupancy grid of the keyframes at their optimised poses, without the points
        found moving."""
        if self._grid is None or self._grid_dirty:
            self._grid = OccupancyGrid(self.config.map_resolution, self.config.max_lidar_range)
            for k, (scan, pose) in enumerate(zip(self._kf_scans, self._kf_poses)):
                self._grid.insert_scan(self._moving.mapped(k, scan), pose)
            self._grid_dirty = False
        return self._grid

