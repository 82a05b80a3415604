"""lidar2d: 2D LIDAR localization and multi-object detection for differential-drive robots.

A Python library with a Rust core. Units are SI (m, s, rad); poses are ``(x, y, theta)``;
point arrays are ``(N, 2)`` float64 with their frame named in each docstring.
"""

from __future__ import annotations

from ._core import __version__
from .errors import DegenerateError, InvalidInputError, Lidar2dError
from .perception.classify import Detection, classify
from .perception.clustering import euclidean_clusters, jump_segments, knn_clusters
from .perception.neighbors import knn
from .perception.tracking import Track, Tracker
from .scan import Scan

__all__ = [
    "__version__",
    "DegenerateError",
    "Detection",
    "InvalidInputError",
    "Lidar2dError",
    "Scan",
    "Track",
    "Tracker",
    "classify",
    "euclidean_clusters",
    "jump_segments",
    "knn",
    "knn_clusters",
]
