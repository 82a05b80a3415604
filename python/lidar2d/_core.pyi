"""Type stubs of the private extension ``lidar2d._core`` (Rust, pyo3).

All functions copy their inputs and release the GIL while they compute. Arrays are
float64 C-contiguous; points are ``(N, 2)`` in meters. Use the public wrappers in
``lidar2d``: they validate inputs and document frames and units.
"""

import numpy as np
from numpy.typing import NDArray

__version__: str

def knn(
    points_: NDArray[np.float64], queries: NDArray[np.float64], k: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Exact k nearest neighbours of each query: ``(distances (Q, k), indices (Q, k))``."""

def euclidean_clusters(
    points_: NDArray[np.float64], tolerance: float, min_size: int = 1, max_size: int | None = None
) -> NDArray[np.int64]:
    """Grid Euclidean clustering: ``(N,)`` labels, -1 for unclustered points."""

def knn_clusters(
    points_: NDArray[np.float64],
    k: int,
    tolerance: float,
    min_size: int = 1,
    max_size: int | None = None,
) -> NDArray[np.int64]:
    """The paper's K-NN clustering: ``(N,)`` labels."""

def jump_segments(
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    lambda_: float,
    sigma: float,
    wrap: bool,
    min_size: int = 1,
    max_size: int | None = None,
) -> NDArray[np.int64]:
    """Adaptive-breakpoint segmentation of an ordered scan: ``(N,)`` labels per beam."""

def fit_shapes(
    points_: NDArray[np.float64],
    labels: NDArray[np.int64],
    origin: tuple[float, float],
    beam_step: float,
    max_box_side: float,
    max_radius: float,
    square: bool,
) -> NDArray[np.float64]:
    """Line, rectangle and circle fits per cluster: ``(C, len(shape_columns()))``."""

def shape_columns() -> list[str]:
    """Column names of :func:`fit_shapes`."""

def linear_assignment(cost: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Minimum-cost assignment ``(rows, cols)`` sorted by row; ``inf`` entries forbidden."""
