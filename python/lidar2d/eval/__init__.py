"""Scoring trajectories: the Kümmerle et al. 2009 relations metric, ATE and RPE."""

from __future__ import annotations

from .associate import Association, associate
from .relations import ErrorStats, RelationsError, read_relations, relations_error, relative_poses
from .trajectory import TrajectoryError, align_se2, ate, rpe

__all__ = [
    "Association",
    "ErrorStats",
    "RelationsError",
    "TrajectoryError",
    "align_se2",
    "associate",
    "ate",
    "read_relations",
    "relations_error",
    "relative_poses",
    "rpe",
]
