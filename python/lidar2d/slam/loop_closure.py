"""Loop closure for :class:`~lidar2d.Slam`: which old keyframes to try, the correlative search,
the verifying ICP, the confirmation by a second view, and the loop edges in the pose graph.

A closure is searched at every ``interval``-th keyframe (and again ``confirm_gap`` keyframes
after a candidate that awaits confirmation): the keyframes near the current estimate that the
robot left at least ``min_travel`` ago are searched, nearest first, with the correlative
branch-and-bound matcher in the submap around each; a match is verified by ICP and accepted
once two successive candidates ask for the same correction of the trajectory. Every
threshold is a field of :class:`~lidar2d.slam.config.LoopClosureConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core
from .._validate import FloatArray
from ..se2 import compose, inverse, wrap
from .config import LoopClosureConfig
from .icp import Alignment, IcpTarget
from .matcher import CorrelativeMatcher, Match, match_scan
from .pose_graph import PoseGraph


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


class LoopCloser:
    """The loop closures of one SLAM run and the state that finds them.

    Args:
        config: the loop closure settings.
        graph: the pose graph that receives the loop edges.
        keyframes: the keyframes' points (the local map's store), for the submaps.
        voxel: the submaps' ICP targets keep one point per square of this size (m).
        degeneracy_ratio: a verifying ICP whose translational covariance is this elongated
            is refused (a corridor matches anywhere along itself).
    """

    def __init__(
        self,
        config: LoopClosureConfig,
        graph: PoseGraph,
        keyframes: _core.LocalMapCore,
        voxel: float,
        degeneracy_ratio: float,
    ) -> None:
        self.config = config
        self._graph = graph
        self._keyframes = keyframes
        self._voxel = voxel
        self._degeneracy_ratio = degeneracy_ratio
        self.closures: list[LoopClosure] = []
        """The accepted closures, oldest first."""
        self.pending = 0
        """Closures accepted since the last :meth:`optimised`."""
        self._edges: list[int] = []  # the graph edge of each closure
        self._candidate: tuple[LoopClosure, FloatArray] | None = None  # awaiting confirmation
        # Per searched keyframe until the next optimisation: its submap's points and matcher,
        # and its ICP target, built only for a match to verify (a fifth of the searches
        # find none).
        self._submaps: dict[int, tuple[FloatArray, CorrelativeMatcher]] = {}
        self._targets: dict[int, IcpTarget] = {}
        self._path: FloatArray | None = None  # see _path_length
        self._xy: FloatArray | None = None  # see _positions

    # -- the steps of a keyframe -----------------------------------------------------------

    def close(self, poses: list[FloatArray], points: FloatArray, returns: int | None = None) -> None:
        """Look for loops from the keyframe just added (the last of ``poses``, world frame)
        whose robot-frame static points are ``points``, out of ``returns`` valid returns
        (default: as many as ``points``; the others were moving objects); add the
        confirmed ones to the graph."""
        k = len(poses) - 1
        if not self._due(k):
            return
        n = points.shape[0] if returns is None else returns
        for ref in self._candidates(poses):
            self._try(ref, poses, points, n)

    def _due(self, k: int) -> bool:
        """Loops are searched at every ``interval``-th keyframe, and ``confirm_gap``
        keyframes after a candidate that awaits its confirming successor, while the
        revisited place is still in view."""
        cfg = self.config
        gap = k - cfg.confirm_gap
        awaiting = (
            self._candidate is not None
            and self._candidate[0].current == gap
            and not (self.closures and self.closures[-1].current == gap)
        )
        return cfg.enabled and not (k % cfg.interval and not awaiting)

    def _candidates(self, poses: list[FloatArray]) -> list[int]:
        """Keyframes near the current estimate that the robot left long ago (by path
        length), nearest first: a match is then a revisit, not the ordinary overlap of
        consecutive keyframes."""
        cfg = self.config
        k, pose = len(poses) - 1, poses[-1]
        centers = self._positions(poses)
        path = self._path_length(poses)
        recent = path[k] - path < cfg.min_travel
        dist = np.hypot(centers[:, 0] - pose[0], centers[:, 1] - pose[1])
        dist[recent] = np.inf
        order = np.argsort(dist)
        return [int(r) for r in order[dist[order] <= cfg.search_radius][: cfg.max_attempts]]

    def _try(self, ref: int, poses: list[FloatArray], points: FloatArray, returns: int) -> None:
        """Search keyframe ``ref``'s submap, verify, and confirm."""
        k, pose = len(poses) - 1, poses[-1]
        path = self._path_length(poses)
        since = path[k] - (path[self.closures[-1].current] if self.closures else 0.0)
        reach = self.config.drift_reach(since)
        found = self._search(ref, poses, points, reach)
        if found is None:
            return
        a = self._verify(ref, poses, points, returns, found, reach)
        if a is None:
            return
        closure = LoopClosure(ref, k, compose(inverse(poses[ref]), a.pose), found.score, a.rmse)
        self._confirm(closure, compose(a.pose, inverse(pose)))

    def _search(self, ref: int, poses: list[FloatArray], points: FloatArray, reach: float) -> Match | None:
        """The correlative search for the scan in ``ref``'s submap, around ``pose``.

        Only corrections the drift since the last closure can explain (``reach``) are
        accepted, so the search stops there too (plus the verifying ICP's gate): faster, and
        a look-alike farther away can no longer outscore the true place."""
        cfg = self.config
        _, matcher = self._submap(ref, poses)
        near = points[np.einsum("ij,ij->i", points, points) <= cfg.reach**2]
        sparse = near[:: max(1, near.shape[0] // cfg.matcher_points)]
        return match_scan(
            matcher,
            sparse,
            poses[-1],
            linear_window=min(cfg.search_radius, reach + cfg.verify_icp.max_correspondence_distance),
            angular_window=cfg.angular_window,
            min_score=cfg.threshold,
        )

    def _verify(
        self, ref: int, poses: list[FloatArray], points: FloatArray, returns: int, found: Match, reach: float
    ) -> Alignment | None:
        """The fine ICP of the scan against ``ref``'s submap from the matcher's pose; None
        unless it passes every gate."""
        cfg = self.config
        target = self._target(ref, poses)
        a = target.align(points, found.pose, cfg.verify_icp)
        # Out of every return: a place seen mostly through moving people is not matched on
        # the few static points left.
        if a.inliers < cfg.min_inlier_fraction * returns or a.rmse > cfg.max_rmse:
            return None  # the scan does not fit the place
        small, big, _ = a.translation_axes()
        if big > self._degeneracy_ratio * max(small, 1e-12):
            return None  # a corridor matches anywhere along itself
        if np.linalg.norm(a.pose[:2] - found.pose[:2]) > cfg.verify_icp.max_correspondence_distance:
            return None  # ICP left the matcher's pose: it found another fit
        fix = compose(inverse(poses[-1]), a.pose)
        if math.hypot(fix[0], fix[1]) > reach:
            return None  # more than the drift since the last closure can explain
        if cfg.view_margin is not None and not self._in_view(ref, poses, a.pose, points):
            return None  # the submap was seen from behind a wall: two faces of one shelf matched
        return a

    def _in_view(self, ref: int, poses: list[FloatArray], pose: FloatArray, points: FloatArray) -> bool:
        """Whether the scan ``points`` at ``pose`` sees the position of any keyframe of
        ``ref``'s submap (a revisit sees where the old views were taken from)."""
        cfg, view = self.config, _View(pose, points)
        margin = 0.0 if cfg.view_margin is None else cfg.view_margin
        lo, hi = max(0, ref - cfg.submap_keyframes), min(len(poses), ref + cfg.submap_keyframes + 1)
        return any(view.sees(poses[i], margin) for i in range(lo, hi))

    def _confirm(self, closure: LoopClosure, correction: FloatArray) -> None:
        """A single match can be a look-alike place; two successive candidates that ask for
        the same correction of the trajectory (a world-frame transform) are accepted
        together."""
        cfg = self.config
        previous, self._candidate = self._candidate, (closure, correction)
        if previous is None or closure.current - previous[0].current > 3 * cfg.interval:
            return
        diff = compose(inverse(previous[1]), correction)
        if math.hypot(diff[0], diff[1]) > cfg.confirm_tolerance[0] or abs(diff[2]) > cfg.confirm_tolerance[1]:
            return
        for c in (previous[0], closure):
            if c.current in {x.current for x in self.closures}:
                continue
            measurement = tuple(float(v) for v in c.measurement)
            self._edges.append(self._graph.add_edge(c.reference, c.current, measurement, cfg.information, kind="loop"))
            self.closures.append(c)
            self.pending += 1

    # -- after an optimisation ----------------------------------------------------------------

    def roll_back(self, poses: FloatArray, max_chi2: float, everything: bool) -> bool:
        """Remove the pending closures whose residual chi-square at the optimised ``poses``
        exceeds ``max_chi2`` (all of them when ``everything``); True if any was removed."""
        recent = range(len(self.closures) - self.pending, len(self.closures))
        bad = [i for i in recent if everything or self._chi2(poses, self.closures[i]) > max_chi2]
        for i in reversed(bad):
            self._graph.remove_edge(self._edges[i])
            del self._edges[i]
            del self.closures[i]
        return bool(bad)

    def optimised(self, poses: FloatArray) -> None:
        """The graph was optimised to the keyframe ``poses`` ``(K, 3)``: the keyframes moved,
        the pending closures are settled."""
        self.pending = 0
        # Both from the optimised array at once: restacking the list of poses at the next
        # search cost more.
        self._xy, self._path = poses[:, :2], None
        self._path_length(poses)
        self._submaps.clear()
        self._targets.clear()

    def _chi2(self, poses: FloatArray, c: LoopClosure) -> float:
        e = compose(inverse(c.measurement), compose(inverse(poses[c.reference]), poses[c.current]))
        e[2] = wrap(float(e[2]))
        return float(e @ self.config.information @ e)

    # -- cached state ----------------------------------------------------------------------------

    def _path_length(self, poses: list[FloatArray] | FloatArray) -> FloatArray:
        """Path length (m) along the keyframes up to each one; extended for new keyframes,
        recomputed after an optimisation moves them (the same sums either way)."""
        n, path = len(poses), self._path
        start = 0 if path is None else path.shape[0] - 1
        if start < n - 1:
            steps = np.diff(np.array(poses[start:])[:, :2], axis=0)
            head = [0.0] if path is None else path[-1:]
            tail = np.cumsum(np.concatenate([head, np.hypot(steps[:, 0], steps[:, 1])]))
            path = tail if path is None else np.concatenate([path, tail[1:]])
        elif path is None:
            path = np.zeros(n)
        self._path = path
        return path

    def _positions(self, poses: list[FloatArray]) -> FloatArray:
        """``(K, 2)`` the keyframes' positions (world frame, m); extended for new keyframes,
        rebuilt after an optimisation moves them (stacking every pose at every search cost
        more than the search's Python)."""
        have = 0 if self._xy is None else self._xy.shape[0]
        if have < len(poses):
            new = np.array(poses[have:]).reshape(-1, 3)[:, :2]
            self._xy = new if self._xy is None else np.concatenate([self._xy, new])
        return self._xy if self._xy is not None else np.zeros((0, 2))

    def _submap(self, ref: int, poses: list[FloatArray]) -> tuple[FloatArray, CorrelativeMatcher]:
        """Keyframe ``ref``'s submap for the correlative search: the points of the keyframes
        around it within ``reach`` and their matcher; cached until the next optimisation
        moves the keyframes."""
        if ref not in self._submaps:
            cfg = self.config
            lo = max(0, ref - cfg.submap_keyframes)
            hi = min(len(poses), ref + cfg.submap_keyframes + 1)
            pts = self._keyframes.points(lo, hi)
            d = pts - poses[ref][:2]
            pts = pts[np.einsum("ij,ij->i", d, d) <= cfg.reach**2]
            self._submaps[ref] = (pts, CorrelativeMatcher(pts, resolution=cfg.matcher_resolution, depth=cfg.matcher_depth))
        return self._submaps[ref]

    def _target(self, ref: int, poses: list[FloatArray]) -> IcpTarget:
        """Keyframe ``ref``'s submap as the verifying ICP's target (its points' voxel
        means); cached like the submap."""
        if ref not in self._targets:
            self._targets[ref] = IcpTarget(_core.voxel_mean(self._submap(ref, poses)[0], self._voxel))
        return self._targets[ref]



class _View:
    """What a scan sees, for telling whether a place is in view: its returns (robot frame)
    sorted by bearing."""

    def __init__(self, pose: FloatArray, points: FloatArray) -> None:
        self._pose = pose
        angles = np.arctan2(points[:, 1], points[:, 0])
        order = np.argsort(angles)
        self._angles = angles[order]
        self._ranges = np.hypot(points[order, 0], points[order, 1])

    def sees(self, place: FloatArray, margin: float) -> bool:
        """No wall in front of ``place`` (world frame, m): the returns within
        :data:`VIEW_HALF_ANGLE` of its bearing lie (median) no nearer than its distance
        less ``margin`` (m); a bearing without returns is open."""
        x, y, t = self._pose
        dx, dy = place[0] - x, place[1] - y
        c, s = math.cos(t), math.sin(t)
        qx, qy = c * dx + s * dy, -s * dx + c * dy
        bearing = math.atan2(qy, qx)
        lo, hi = bearing - VIEW_HALF_ANGLE, bearing + VIEW_HALF_ANGLE
        window = [self._slice(lo, hi)]
        if lo < -math.pi:
            window.append(self._slice(lo + 2 * math.pi, math.pi))
        if hi > math.pi:
            window.append(self._slice(-math.pi, hi - 2 * math.pi))
        near = np.concatenate(window)
        return near.size == 0 or float(np.median(near)) >= math.hypot(qx, qy) - margin

    def _slice(self, lo: float, hi: float) -> FloatArray:
        i, j = np.searchsorted(self._angles, (lo, hi))
        return self._ranges[i:j]


#: Half-width (rad) of the bearing window :meth:`_View.sees` looks along: a few beams, so
#: that one thin post in the line of sight does not hide a place.
VIEW_HALF_ANGLE = math.radians(2.0)
