"""SLAM: ICP scan matching, correlative loop closure, the pose graph and the occupancy grid."""

from __future__ import annotations

from .grid import OccupancyGrid
from .icp import Alignment, IcpTarget, icp
from .matcher import Match, CorrelativeMatcher, match_scan
from .slam import LoopClosure, Slam, SlamWarning

__all__ = [
    "Alignment",
    "IcpTarget",
    "LoopClosure",
    "Match",
    "OccupancyGrid",
    "Slam",
    "SlamWarning",
    "CorrelativeMatcher",
    "icp",
    "match_scan",
]
