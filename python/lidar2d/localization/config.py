"""The settings of :class:`~lidar2d.Localizer`, by step: the map, the global search, tracking,
and the checks that tell a scan that fits the map from one that does not."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .._validate import finite, integer
from ..errors import InvalidInputError


@dataclass(frozen=True)
class LocalizerConfig:
    """Settings of :class:`~lidar2d.Localizer`. Lengths in m, angles in rad.

    The map:
        occupied_threshold: cells with a larger occupancy probability are walls (map_server's
            ``occupied_thresh``).
        free_threshold: cells with a smaller one are free: the robot may stand there
            (map_server's ``free_thresh``).
        max_range: returns beyond this range are ignored (the paper's and SLAM's 18 m).

    Global localization (a branch-and-bound correlative search over the map's free space and
    every heading, Olson 2009 / Hess et al. 2016, then refined by tracking):
        search_resolution: cells per m of the search table (5: 20 cm blocks; tracking
            refines the rest).
        search_range: only points within this range search (the angular step is the one
            that moves the farthest point by a cell).
        search_points: at most this many points search, evenly spread over the scan.
        search_min_score: a candidate needs a mean table value above this, in [0, 1].
        search_peaks: each scan's search returns at most this many places: its best, and
            the best outside ``peak_radius`` of those already found that score above
            ``peak_ratio`` of the best (a room's twin, the other end of a corridor).
        peak_ratio, peak_radius: see ``search_peaks``.

    Hypotheses (the places found are followed until the motion tells them apart, as AMCL's
    particle clusters are):
        confirm_scans: a place is trusted once it has fitted the map on this many scans
            and no other place is left.
        contradiction_weight: a place's quality on a scan is its agreement less this times
            its contradiction (a beam through a wall is stronger evidence against a place
            than a point off every wall, which people and map gaps also cause).
        rival_margin, rival_scans: a place is dropped when another beats it on average over
            the last ``rival_scans`` scans: a higher agreement, a lower contradiction, and a
            quality higher by more than ``rival_margin`` (one found beaten by twice that is
            not followed at all). A map's flaws bias one measure at the true place (walls
            carved away by grazing beams lower its agreement, glass and doors raise its
            contradiction), so neither alone may drop a place. Places not beaten stay
            rivals, and while there is a rival the localizer keeps searching.
        max_hypotheses: at most this many places are followed (the best by recent quality).
        merge_distance, merge_angle: two places this close are one.

    Tracking (motion prediction, then robust Gauss-Newton on the map's distance field):
        kernel_width: scale of the Cauchy kernel on a point's distance to the nearest wall.
        max_iterations: Gauss-Newton iteration limit.
        field_max_distance: the distance field's cap: a point farther from every wall (a
            person, an unmapped object) does not pull the pose.
        local_window, local_angular_window: when the scan does not fit at the prediction
            (odometry that slipped or jumped), a correlative search this wide around it.
        max_speed, max_turn_rate: m/s and rad/s no robot exceeds: a fit farther from the
            previous estimate than this motion since the previous scan (plus
            ``inlier_distance`` / ``merge_angle``) is another place that looks alike, not
            motion.

    Checks (see :mod:`lidar2d.localization.known_map`):
        inlier_distance: a point this close to a wall agrees with the map.
        ray_tolerance: a beam crossing a wall less than this before its end is no
            contradiction.
        min_agreement: a scan fits if at least this fraction of its points agree...
        max_contradiction: ...and at most this fraction of its beams cross walls.
        loss_scans: after this many consecutive scans that do not fit, the robot is lost and
            the global search starts again.
        min_points: a scan needs this many valid returns to be matched at all.
    """

    occupied_threshold: float = 0.65
    free_threshold: float = 0.196
    max_range: float = 18.0
    search_resolution: float = 5.0
    search_range: float = 12.0
    search_points: int = 150
    search_min_score: float = 0.5
    search_peaks: int = 4
    peak_ratio: float = 0.9
    peak_radius: float = 1.0
    confirm_scans: int = 3
    contradiction_weight: float = 5.0
    rival_margin: float = 0.05
    rival_scans: int = 5
    max_hypotheses: int = 8
    merge_distance: float = 0.5
    merge_angle: float = math.radians(15.0)
    kernel_width: float = 0.05
    max_iterations: int = 30
    field_max_distance: float = 0.5
    local_window: float = 1.0
    local_angular_window: float = math.radians(30.0)
    max_speed: float = 2.0
    max_turn_rate: float = math.radians(180.0)
    inlier_distance: float = 0.1
    ray_tolerance: float = 0.3
    min_agreement: float = 0.5
    max_contradiction: float = 0.2
    loss_scans: int = 3
    min_points: int = 20

    def __post_init__(self) -> None:
        ints = {
            "search_points", "search_peaks", "confirm_scans", "rival_scans", "max_hypotheses", "max_iterations", "loss_scans",
            "min_points",
        }
        fractions = {
            "occupied_threshold", "free_threshold", "search_min_score", "peak_ratio", "rival_margin",
            "min_agreement", "max_contradiction",
        }
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ints:
                integer(value, f.name, minimum=1)
            elif f.name in fractions:
                x = finite(value, f.name, nonnegative=True)
                if x > 1.0:
                    raise InvalidInputError(f"{f.name} must be in [0, 1], got {x}")
            else:
                finite(value, f.name, positive=f.name != "ray_tolerance", nonnegative=True)
        if self.free_threshold >= self.occupied_threshold:
            raise InvalidInputError("free_threshold must be below occupied_threshold")
        if self.local_angular_window > math.pi:
            raise InvalidInputError("local_angular_window must be <= pi")
