"""SLAM: scan matching, loop closure, pose-graph optimization and occupancy grids."""

from __future__ import annotations

from .grid import OccupancyGrid
from .icp import Alignment, IcpTarget, icp
from .matcher import CorrelativeMatcher, Match, SearchRegion, match_scan
from .slam import LoopClosure, Optimization, Slam, SlamWarning

__all__ = [
    "Alignment",
    "CorrelativeMatcher",
    "IcpTarget",
    "LoopClosure",
    "Match",
    "OccupancyGrid",
    "Optimization",
    "SearchRegion",
    "Slam",
    "SlamWarning",
    "icp",
    "match_scan",
]
