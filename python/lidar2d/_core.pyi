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
