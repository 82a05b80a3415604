"""SLAM: scan matching, loop closure, pose-graph optimization and occupancy grids."""

from __future__ import annotations

from .config import (
    KeyframeConfig,
    LoopClosureConfig,
    MovingPointsConfig,
    OptimizationConfig,
    ScanMatchingConfig,
    SlamConfig,
)
from .grid import OccupancyGrid
from .icp import Alignment, IcpConfig, IcpTarget, icp
from .loop_closure import LoopClosure
from .matcher import CorrelativeMatcher, Match, SearchRegion, match_scan
from .slam import Optimization, Slam, SlamWarning

__all__ = [
    "Alignment",
    "CorrelativeMatcher",
    "IcpConfig",
    "IcpTarget",
    "KeyframeConfig",
    "LoopClosure",
    "LoopClosureConfig",
    "Match",
    "MovingPointsConfig",
    "OccupancyGrid",
    "Optimization",
    "OptimizationConfig",
    "ScanMatchingConfig",
    "SearchRegion",
    "Slam",
    "SlamConfig",
    "SlamWarning",
    "icp",
    "match_scan",
]
