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

class PoseGraph:
    """SE(2) pose graph; see ``lidar2d.PoseGraph`` for the documented API."""

    def __init__(self) -> None: ...
    def __len__(self) -> int: ...
    @property
    def num_edges(self) -> int: ...
    def add_node(self, pose: list[float]) -> int: ...
    def set_pose(self, i: int, pose: list[float]) -> None: ...
    def fix(self, i: int) -> None: ...
    def add_edge(
        self, i: int, j: int, measurement: list[float], information: list[list[float]], kind: str
    ) -> int: ...
    def remove_edge(self, e: int) -> None: ...
    def optimize(
        self,
        max_iterations: int,
        robust_kernel: str | None,
        kernel_width: float,
        relative_tolerance: float,
    ) -> tuple[float, float, float, float, int, bool]:
        """``(initial_error, final_error, initial_cost, final_cost, iterations, converged)``."""
    def poses(self) -> NDArray[np.float64]: ...
    def fixed(self) -> NDArray[np.bool_]: ...
    def edge_errors(self) -> NDArray[np.float64]: ...
    def edges(
        self,
    ) -> tuple[
        NDArray[np.int64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.bool_],
    ]:
        """Active edges: ``(ids, ends (M, 2), measurements (M, 3), information (M, 3, 3), loop)``."""
