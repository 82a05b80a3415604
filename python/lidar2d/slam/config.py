"""Settings of :class:`~lidar2d.Slam`, one frozen section per step of the pipeline.

``SlamConfig()`` holds the defaults; ``SlamConfig.paper()`` the paper's parameters under the
names of MATLAB's ``lidarSLAM``. Every threshold the pipeline tests is a named field here with
the reason for its value; what follows from another setting is derived, not set.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._validate import FloatArray, finite, integer
from ..errors import InvalidInputError
from .icp import IcpConfig


def _pair(value: Any, name: str, *, positive: bool = False) -> tuple[float, float]:
    """A ``(meters, radians)`` pair of finite numbers, >= 0 (or > 0)."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be (meters, radians), got {value!r}") from None
    kind = {"positive": True} if positive else {"nonnegative": True}
    return finite(a, f"{name}[0]", **kind), finite(b, f"{name}[1]", **kind)


def _fraction(value: Any, name: str) -> float:
    x = finite(value, name, nonnegative=True)
    if x > 1.0:
        raise InvalidInputError(f"{name} must be in [0, 1], got {x}")
    return x


def _store(obj: Any, **values: Any) -> None:
    for k, v in values.items():
        object.__setattr__(obj, k, v)  # frozen: store the validated values


#: The ICP of each scan against the local map: a gate a little wider than what odometry
#: misses between two scans, a kernel that keeps clutter from pulling.
SCAN_ICP = IcpConfig(kernel_width=0.2, max_correspondence_distance=0.3, max_iterations=20, tolerance=1e-5)
#: The ICP that verifies a loop closure candidate: a tight kernel, converged finely.
VERIFY_ICP = IcpConfig(kernel_width=0.1, max_correspondence_distance=0.3, tolerance=1e-5)
#: The coarse pass widens the fine gate this many times: a fast turn moves far points by
#: more than the fine gate, and a wider gate brings them back in.
COARSE_GATE_FACTOR = 3.0
#: The coarse pass's kernel (m): wide, since its residuals are large by design.
COARSE_KERNEL_WIDTH = 0.5
#: The coarse pass only brings the pose close: few iterations, a loose tolerance.
COARSE_MAX_ITERATIONS = 10
COARSE_TOLERANCE = 1e-4


@dataclass(frozen=True)
class ScanMatchingConfig:
    """Registration of each scan against the local map of recent keyframes.

    Attributes:
        icp: the fine ICP. Its gate (``max_correspondence_distance``, 0.3 m) is a little
            more than what odometry misses between two scans; its kernel (0.2 m) keeps
            clutter from pulling.
        coarse_turn: a predicted turn (rad) above which a coarse pass (:attr:`coarse_icp`)
            runs before the fine one: a turn moves far points beyond the fine gate.
        max_correction: ``(m, rad)``: a match farther than this from its guess is distrusted
            (a false match in a corridor or in clutter); guesses that disagree by more than
            this compete (odometry that stalled or jumped).
        min_inlier_fraction: a match needs at least this fraction of the scan's points
            within the gate (and at least ``min_points``).
        clean_inlier_fraction: a match with this fraction of inliers ends the search at the
            first guess; a weaker one competes with the other guesses.
        outmatch_ratio: a later (less trusted) guess takes the lead only with this many
            times more inliers than the best so far.
        degeneracy_ratio: a translational covariance whose big eigenvalue is this many times
            the small one pins one direction only (a corridor, one wall): the prediction is
            kept along it.
        min_points: fewer valid returns than this cannot be matched reliably (nor mapped:
            such scans never become keyframes).
        max_deskew_speed: ``(m/s, rad/s)``: a faster motion prediction is an odometry
            glitch, not motion to undo during a sweep.
        polish_kernel_width: the kernel (m) of a last ICP pass from the match's pose
            (:attr:`polish_icp`): the wide kernel of :attr:`icp` gives the basin a guess
            needs, this tighter one the precision (clutter, walkers and grazing returns a
            few cm off a surface pull less). The match stands where the pass loses it (too
            few inliers, a jump, a degenerate geometry). ``None`` turns it off.
    """

    icp: IcpConfig = SCAN_ICP
    coarse_turn: float = math.radians(5.0)
    max_correction: tuple[float, float] = (0.3, math.radians(15.0))
    min_inlier_fraction: float = 0.5
    clean_inlier_fraction: float = 0.9
    outmatch_ratio: float = 1.05
    degeneracy_ratio: float = 100.0
    min_points: int = 20
    max_deskew_speed: tuple[float, float] = (3.0, 3.0)
    polish_kernel_width: float | None = 0.1
    coarse_icp: IcpConfig = field(init=False, repr=False, compare=False)
    """Derived from :attr:`icp`: the same method and kernel with a gate
    :data:`COARSE_GATE_FACTOR` times wider, a :data:`COARSE_KERNEL_WIDTH` kernel,
    :data:`COARSE_MAX_ITERATIONS` iterations to :data:`COARSE_TOLERANCE`."""
    polish_icp: IcpConfig | None = field(init=False, repr=False, compare=False)
    """Derived from :attr:`icp`: the same ICP with the :attr:`polish_kernel_width` kernel
    (None when that is)."""

    def __post_init__(self) -> None:
        if not isinstance(self.icp, IcpConfig):
            raise InvalidInputError(f"icp must be a lidar2d.IcpConfig, got {type(self.icp).__name__}")
        polish = None if self.polish_kernel_width is None else finite(self.polish_kernel_width, "polish_kernel_width", positive=True)
        _store(
            self,
            coarse_turn=finite(self.coarse_turn, "coarse_turn", nonnegative=True),
            max_correction=_pair(self.max_correction, "max_correction", positive=True),
            min_inlier_fraction=_fraction(self.min_inlier_fraction, "min_inlier_fraction"),
            clean_inlier_fraction=_fraction(self.clean_inlier_fraction, "clean_inlier_fraction"),
            outmatch_ratio=finite(self.outmatch_ratio, "outmatch_ratio", positive=True),
            degeneracy_ratio=finite(self.degeneracy_ratio, "degeneracy_ratio", positive=True),
            min_points=integer(self.min_points, "min_points", minimum=3),
            max_deskew_speed=_pair(self.max_deskew_speed, "max_deskew_speed", positive=True),
            polish_kernel_width=polish,
            polish_icp=None if polish is None else self.icp.replace(kernel_width=polish),
            coarse_icp=self.icp.replace(
                kernel_width=COARSE_KERNEL_WIDTH,
                max_correspondence_distance=COARSE_GATE_FACTOR * self.icp.max_correspondence_distance,
                max_iterations=COARSE_MAX_ITERATIONS,
                tolerance=COARSE_TOLERANCE,
            ),
        )


@dataclass(frozen=True)
class KeyframeConfig:
    """Which scans become keyframes (pose-graph nodes) and what the local map holds.

    Attributes:
        movement_threshold: ``(m, rad)``: a scan becomes a keyframe once the robot has moved
            this far or turned this much since the last one (MATLAB ``MovementThreshold``).
        local_map_keyframes: the recent keyframes whose points form the local map each scan
            is matched against (scan-to-map ICP drifts less than scan-to-scan).
        local_map_voxel: the local map keeps one point (the mean) per square of this size
            (m): overlapping keyframes would otherwise stack points so densely that
            neighbourhoods lose their line shape.
    """

    movement_threshold: tuple[float, float] = (0.2, math.radians(10.0))
    local_map_keyframes: int = 10
    local_map_voxel: float = 0.05

    def __post_init__(self) -> None:
        _store(
            self,
            movement_threshold=_pair(self.movement_threshold, "movement_threshold"),
            local_map_keyframes=integer(self.local_map_keyframes, "local_map_keyframes", minimum=1),
            local_map_voxel=finite(self.local_map_voxel, "local_map_voxel", positive=True),
        )


@dataclass(frozen=True)
class MovingPointsConfig:
    """Points of moving objects (walkers), kept out of registration, the local map, loop
    closure and the occupancy grid (:mod:`lidar2d.slam.moving`).

    A scan's returns say that the space in front of them was empty when it was taken: a
    point another scan saw there belongs to something that moved. Without this, walkers
    pull the scan matching through their trails in the local map (the suite's warehouse,
    hall and clutter runs drifted 14-70 cm; with the walkers' returns removed by their true
    ids, 0.2-0.5 cm).

    Attributes:
        enabled: find and drop moving points.
        margin: a point is in free space when it lies this far (m) in front of another
            scan's returns: more than the pose and range errors between the local map's
            keyframes (with the true poses no static point of the suite's scenes lies
            there), less than a walker's usual distance from the wall behind it. Each scan is
            checked against the free space of every keyframe of the local map (a slow
            walker leaves a place seen free only seconds later), and each new keyframe's
            free space clears the moving points out of the local map's other keyframes.
        window: beams on either side whose returns must all lie beyond the point: a point
            beside a depth edge is not taken for free space because one beam slipped past.
        max_fraction: more than this fraction of a scan in free space means the prediction
            is off (odometry that jumped), not a crowd: the scan is registered whole, and
            its moving points are found again at the registered pose.
    """

    enabled: bool = True
    margin: float = 0.3
    window: int = 2
    max_fraction: float = 0.5

    def __post_init__(self) -> None:
        _store(
            self,
            enabled=bool(self.enabled),
            margin=finite(self.margin, "margin", positive=True),
            window=integer(self.window, "window", minimum=0),
            max_fraction=_fraction(self.max_fraction, "max_fraction"),
        )


@dataclass(frozen=True)
class LoopClosureConfig:
    """Loop closure: candidates, the correlative search, the verifying ICP, confirmation.

    Attributes:
        threshold: minimum correlative match score, on the 0-720 scale of
            :mod:`lidar2d.slam.matcher`; higher is stricter (``LoopClosureThreshold``).
        search_radius: keyframes within this distance (m) of the current estimate are
            candidates, and the search window is at most this half-width
            (``LoopClosureSearchRadius``).
        max_attempts: candidates tried per keyframe (``LoopClosureMaxAttempts``); 0 turns
            loop closure off.
        interval: loops are searched at every this many keyframes.
        min_travel: a keyframe is a candidate only once the robot has travelled this far
            (m, along its path) since it, so that a match is a revisit and not the ordinary
            overlap of consecutive keyframes.
        max_drift: a closure may move the current pose by at most ``drift_floor`` plus this
            fraction of the path travelled since the last accepted closure (m per m), and
            the search looks no farther. Scan matching alone drifts about 1 %, but up to
            8 % where it leans on biased wheel odometry (a corridor).
        drift_floor: the correction (m) a closure may always make: the two views' own
            registration errors and a keyframe's spacing, before any drift.
        angular_window: half-width (rad) of the matcher's rotation window.
        reach: closures match the points within this range (m) of the two keyframes: the
            far returns are few and sparse, and they would make the submap's lookup table
            four times larger.
        submap_keyframes: the submap of a keyframe holds the points of this many keyframes
            on either side of it.
        matcher_resolution: cells per m of the correlative search.
        matcher_depth: levels of its branch-and-bound pyramid (5: 32-cell blocks find the
            same best pose as deeper ones, with a much smaller table).
        matcher_points: the search needs the shape, not every beam: at most this many
            points of the scan.
        verify_icp: the fine ICP that verifies a candidate against the submap's points. The
            matcher's pose may be off by its gate (``max_correspondence_distance``), so the
            search window is widened by it and the ICP may move the pose no farther.
        min_inlier_fraction: the verifying ICP must match this fraction of the scan.
        max_rmse: and leave at most this residual (m).
        confirm_gap: an unconfirmed candidate is looked for again this many keyframes later:
            soon enough that the place is still in view, far enough (about 0.4 m) for a
            second view rather than the same one (neighbouring keyframes agree on a
            look-alike as readily as on the truth).
        confirm_tolerance: ``(m, rad)``: a single match can be a look-alike place; two
            successive candidates whose corrections of the trajectory (world-frame
            transforms) agree within this are accepted together. A candidate older than
            three ``interval`` s confirms nothing.
        sigma: ``(m, rad)`` standard deviation of a loop edge: 3 cm and 0.5 deg (ICP's own
            covariance is optimistic: it ignores correlated range errors).
        view_margin: a closure is accepted only if, at the matched pose, the scan sees the
            old keyframe's position: its returns along that bearing (median over 4 degrees)
            are no nearer than the keyframe's distance less this margin (m). A keyframe
            behind a shelf saw the shelf's other face, and the two faces match each other
            shifted by the shelf's depth (warehouse aisles: false closures of 0.8 m). None
            turns the test off.
    """

    threshold: float = 320.0
    search_radius: float = 8.0
    max_attempts: int = 1
    interval: int = 5
    min_travel: float = 16.0
    max_drift: float = 0.1
    drift_floor: float = 0.5
    angular_window: float = math.radians(30.0)
    reach: float = 10.0
    submap_keyframes: int = 5
    matcher_resolution: float = 10.0
    matcher_depth: int = 5
    matcher_points: int = 150
    verify_icp: IcpConfig = VERIFY_ICP
    min_inlier_fraction: float = 0.5
    max_rmse: float = 0.05
    confirm_gap: int = 2
    confirm_tolerance: tuple[float, float] = (0.3, math.radians(3.0))
    sigma: tuple[float, float] = (0.03, math.radians(0.5))
    view_margin: float | None = 0.5
    information: FloatArray = field(init=False, repr=False, compare=False)
    """Derived: the 3x3 information of a loop edge, from :attr:`sigma`."""

    def __post_init__(self) -> None:
        if not isinstance(self.verify_icp, IcpConfig):
            raise InvalidInputError(f"verify_icp must be a lidar2d.IcpConfig, got {type(self.verify_icp).__name__}")
        sigma = _pair(self.sigma, "sigma", positive=True)
        info = np.diag([1 / sigma[0] ** 2, 1 / sigma[0] ** 2, 1 / sigma[1] ** 2])
        info.setflags(write=False)
        _store(
            self,
            threshold=finite(self.threshold, "threshold", nonnegative=True),
            search_radius=finite(self.search_radius, "search_radius", nonnegative=True),
            max_attempts=integer(self.max_attempts, "max_attempts", minimum=0),
            interval=integer(self.interval, "interval", minimum=1),
            min_travel=finite(self.min_travel, "min_travel", nonnegative=True),
            max_drift=finite(self.max_drift, "max_drift", nonnegative=True),
            drift_floor=finite(self.drift_floor, "drift_floor", nonnegative=True),
            angular_window=finite(self.angular_window, "angular_window", nonnegative=True),
            reach=finite(self.reach, "reach", positive=True),
            submap_keyframes=integer(self.submap_keyframes, "submap_keyframes", minimum=0),
            matcher_resolution=finite(self.matcher_resolution, "matcher_resolution", positive=True),
            matcher_depth=integer(self.matcher_depth, "matcher_depth", minimum=1),
            matcher_points=integer(self.matcher_points, "matcher_points", minimum=3),
            min_inlier_fraction=_fraction(self.min_inlier_fraction, "min_inlier_fraction"),
            max_rmse=finite(self.max_rmse, "max_rmse", positive=True),
            confirm_gap=integer(self.confirm_gap, "confirm_gap", minimum=1),
            confirm_tolerance=_pair(self.confirm_tolerance, "confirm_tolerance", positive=True),
            sigma=sigma,
            view_margin=None if self.view_margin is None else finite(self.view_margin, "view_margin", nonnegative=True),
            information=info,
        )

    @property
    def enabled(self) -> bool:
        """Loop closure is on (``max_attempts > 0``)."""
        return self.max_attempts > 0

    def drift_reach(self, travelled: float) -> float:
        """The largest correction (m) of the current pose that drift over ``travelled`` m can
        explain: ``drift_floor`` plus ``max_drift`` per m travelled."""
        return self.drift_floor + self.max_drift * travelled


@dataclass(frozen=True)
class OptimizationConfig:
    """The pose graph: when it is optimised, how, and when new closures are rolled back.

    Attributes:
        interval: accepted loop closures between optimisations (``OptimizationInterval``).
        auto_rollback: after an optimisation, remove new loop edges whose residual exceeds
            ``rollback_chi2`` and optimise again; when the new closures bend an odometry edge
            beyond it, drop them all and restore the poses (``LoopClosureAutoRollback``).
        rollback_chi2: the residual chi-square of an edge counted as blown up.
        max_iterations: Levenberg-Marquardt iterations per optimisation.
        kernel, kernel_width: the robust kernel on every edge (``kernel_width`` in units of
            the Mahalanobis distance): a false closure the gates let through pulls less.
        odometry_sigma: ``(m, rad)``: the standard deviation of a keyframe-to-keyframe edge
            at zero motion ...
        odometry_sigma_growth: ... growing by this fraction of the step's distance and turn.
            Scan matching fails most on fast turns, so those edges give way first when a loop
            closure pulls.
    """

    interval: int = 1
    auto_rollback: bool = True
    rollback_chi2: float = 50.0
    max_iterations: int = 20
    kernel: Literal["cauchy", "huber"] | None = "cauchy"
    kernel_width: float = 1.0
    odometry_sigma: tuple[float, float] = (0.02, math.radians(0.3))
    odometry_sigma_growth: float = 0.05

    def __post_init__(self) -> None:
        if self.kernel not in ("cauchy", "huber", None):
            raise InvalidInputError(f"kernel must be 'cauchy', 'huber' or None, got {self.kernel!r}")
        _store(
            self,
            interval=integer(self.interval, "interval", minimum=1),
            auto_rollback=bool(self.auto_rollback),
            rollback_chi2=finite(self.rollback_chi2, "rollback_chi2", positive=True),
            max_iterations=integer(self.max_iterations, "max_iterations", minimum=1),
            kernel_width=finite(self.kernel_width, "kernel_width", positive=True),
            odometry_sigma=_pair(self.odometry_sigma, "odometry_sigma", positive=True),
            odometry_sigma_growth=finite(self.odometry_sigma_growth, "odometry_sigma_growth", nonnegative=True),
        )

    def odometry_information(self, step: FloatArray | Sequence[float]) -> FloatArray:
        """The 3x3 information of a keyframe-to-keyframe edge measuring ``step`` (m, rad)."""
        return np.array(self._odometry_information_rows(step))

    def _odometry_information_rows(self, step: FloatArray | Sequence[float]) -> list[list[float]]:
        """:meth:`odometry_information` as the rows the core takes: SLAM adds one edge per
        keyframe, and building the array to list it again cost more than the formula."""
        dist, turn = math.hypot(step[0], step[1]), abs(step[2])
        st = self.odometry_sigma[0] + self.odometry_sigma_growth * dist
        sr = self.odometry_sigma[1] + self.odometry_sigma_growth * turn
        t, r = 1 / st**2, 1 / sr**2
        return [[t, 0.0, 0.0], [0.0, t, 0.0], [0.0, 0.0, r]]


#: ``Slam(**options)`` names (MATLAB ``lidarSLAM``'s, in snake case, and this project's) and
#: where each lives in a :class:`SlamConfig`.
OPTIONS: dict[str, tuple[str, str]] = {
    "max_lidar_range": ("", "max_lidar_range"),
    "map_resolution": ("", "map_resolution"),
    "deskew": ("", "deskew"),
    "loop_closure_threshold": ("loop_closure", "threshold"),
    "loop_closure_search_radius": ("loop_closure", "search_radius"),
    "loop_closure_max_attempts": ("loop_closure", "max_attempts"),
    "loop_closure_interval": ("loop_closure", "interval"),
    "loop_closure_min_travel": ("loop_closure", "min_travel"),
    "loop_closure_max_drift": ("loop_closure", "max_drift"),
    "loop_closure_angular_window": ("loop_closure", "angular_window"),
    "loop_closure_view_margin": ("loop_closure", "view_margin"),
    "movement_threshold": ("keyframes", "movement_threshold"),
    "local_map_keyframes": ("keyframes", "local_map_keyframes"),
    "local_map_voxel": ("keyframes", "local_map_voxel"),
    "max_correction": ("scan_matching", "max_correction"),
    "polish_kernel_width": ("scan_matching", "polish_kernel_width"),
    "drop_moving_points": ("moving_points", "enabled"),
    "optimization_interval": ("optimization", "interval"),
    "loop_closure_auto_rollback": ("optimization", "auto_rollback"),
    "rollback_chi2": ("optimization", "rollback_chi2"),
}


#: The paper's SLAM parameters (its section 3) by their option names.
_PAPER = {
    "max_lidar_range": 18.0,
    "map_resolution": 20.0,
    "loop_closure_threshold": 320.0,
    "loop_closure_search_radius": 8.0,
}
#: The option names of the paper's parameters (:meth:`SlamConfig.paper`).
PAPER_OPTIONS = tuple(_PAPER)


@dataclass(frozen=True)
class SlamConfig:
    """Every setting of :class:`~lidar2d.Slam`: frozen, validated when built.

    Attributes:
        max_lidar_range: returns beyond this range (m) are ignored for matching and clear
            cells up to it in the map (MATLAB ``MaxLidarRange``; paper: 18).
        map_resolution: cells per m of the occupancy grid (``MapResolution``; paper: 20).
        deskew: undo the robot's motion during each scan for scans that carry
            :attr:`~lidar2d.Scan.beam_times`, at the velocity of the motion prediction.
        scan_matching, moving_points, keyframes, loop_closure, optimization: the sections,
            one per step.

    Build one with the sections' fields, or with :meth:`replace` and the flat option names
    that :class:`~lidar2d.Slam` takes (``SlamConfig().replace(loop_closure_threshold=400)``).
    """

    max_lidar_range: float = 18.0
    map_resolution: float = 20.0
    deskew: bool = True
    scan_matching: ScanMatchingConfig = ScanMatchingConfig()
    moving_points: MovingPointsConfig = MovingPointsConfig()
    keyframes: KeyframeConfig = KeyframeConfig()
    loop_closure: LoopClosureConfig = LoopClosureConfig()
    optimization: OptimizationConfig = OptimizationConfig()

    def __post_init__(self) -> None:
        for name, kind in (
            ("scan_matching", ScanMatchingConfig),
            ("moving_points", MovingPointsConfig),
            ("keyframes", KeyframeConfig),
            ("loop_closure", LoopClosureConfig),
            ("optimization", OptimizationConfig),
        ):
            if not isinstance(getattr(self, name), kind):
                raise InvalidInputError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        _store(
            self,
            max_lidar_range=finite(self.max_lidar_range, "max_lidar_range", positive=True),
            map_resolution=finite(self.map_resolution, "map_resolution", positive=True),
            deskew=bool(self.deskew),
        )

    @classmethod
    def paper(cls) -> SlamConfig:
        """The paper's SLAM parameters (its section 3), under MATLAB ``lidarSLAM``'s names:
        ``MaxLidarRange`` 18 m, ``MapResolution`` 20 cells/m, ``LoopClosureThreshold`` 320,
        ``LoopClosureSearchRadius`` 8 m; the rest at their defaults."""
        return cls().replace(**_PAPER)

    def option(self, name: str) -> Any:
        """The value of a setting by its flat option name (``"loop_closure_threshold"``)."""
        if name == "icp_max_correspondence_distance":
            return self.scan_matching.icp.max_correspondence_distance
        if name not in OPTIONS:
            raise InvalidInputError(f"unknown SLAM option {name!r}")
        section, field_ = OPTIONS[name]
        return getattr(getattr(self, section) if section else self, field_)

    def replace(self, **changes: Any) -> SlamConfig:
        """A copy with ``changes`` applied, validated again: whole sections or fields by
        name (``scan_matching=...``, ``deskew=False``), or the flat option names of
        :class:`~lidar2d.Slam` (``loop_closure_threshold=400``,
        ``icp_max_correspondence_distance=0.5``)."""
        top = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - top - set(OPTIONS) - {"icp_max_correspondence_distance"})
        if unknown:
            raise InvalidInputError(f"unknown SLAM settings {unknown}")
        direct = {k: v for k, v in changes.items() if k in top}
        for k, v in changes.items():
            if k in top:
                continue
            # One option at a time, so that an error names the option given.
            section, name = OPTIONS.get(k, ("scan_matching", "icp"))
            current = direct.get(section, getattr(self, section))
            try:
                if k == "icp_max_correspondence_distance":
                    v = current.icp.replace(max_correspondence_distance=v)
                direct[section] = dataclasses.replace(current, **{name: v})
            except InvalidInputError as exc:
                raise InvalidInputError(f"{k}: {exc}") from None
        return dataclasses.replace(self, **direct) if direct else self
