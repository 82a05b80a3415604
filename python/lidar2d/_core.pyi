"""Type stubs of the private extension ``lidar2d._core`` (Rust, pyo3).

All functions copy their inputs and release the GIL while they compute. Arrays are
float64 C-contiguous; points are ``(N, 2)`` in meters. Use the public wrappers in
``lidar2d``: they validate inputs and document frames and units.
"""

from typing import Protocol, final

import numpy as np
from numpy.typing import NDArray

__version__: str
__all__ = [
    "DistanceFieldCore",
    "FrontEnd",
    "IcpConfig",
    "IcpTarget",
    "LocalMapCore",
    "OccupancyGridCore",
    "PoseGraph",
    "RegionCore",
    "SubmapCore",
    "TrackerCore",
    "World",
    "__version__",
    "classify_clusters",
    "euclidean_clusters",
    "free_ends",
    "jump_segments",
    "knn",
    "knn_clusters",
    "label_with_map",
    "linear_assignment",
    "link_along_scan",
    "perceive_frames",
    "voxel_mean",
]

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

def link_along_scan(
    points_: NDArray[np.float64],
    beams: NDArray[np.int64],
    n_beams: int,
    labels: NDArray[np.int64],
    links: tuple[int, float, float, bool, float],
    min_size: int = 1,
    max_size: int | None = None,
) -> NDArray[np.int64]:
    """Clusters of an ordered scan's returns joined along the scan: ``(N,)`` labels."""

def free_ends(ranges: NDArray[np.float64], labels: NDArray[np.int64], margin: float) -> NDArray[np.int64]:
    """Free ends (0, 1 or 2) of each cluster of an ordered scan: ``(C,)``."""

class _ClassifierSettings(Protocol):
    """What the extension reads of ``lidar2d.ClassifierConfig``."""

    @property
    def range_noise(self) -> float: ...
    @property
    def max_box_side(self) -> float: ...
    @property
    def max_radius(self) -> float: ...
    @property
    def min_box_side(self) -> float: ...
    @property
    def square(self) -> bool | None: ...
    @property
    def measured_end_gap(self) -> float: ...
    @property
    def dropout_beams(self) -> int: ...
    @property
    def spacing_ratio(self) -> float: ...
    @property
    def split_occluders(self) -> bool: ...
    @property
    def split_corners(self) -> bool: ...
    @property
    def free_end_margin(self) -> float: ...

_DetectionArrays = tuple[
    NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64],
    NDArray[np.bool_],
]

def classify_clusters(
    points_: NDArray[np.float64],
    labels: NDArray[np.int64],
    origin: tuple[float, float],
    beam_step: float,
    config: _ClassifierSettings | None,
    free_ends: NDArray[np.int64] | None = None,
) -> _DetectionArrays:
    """Every cluster classified (``config=None``: the paper's Algorithm 1): ``(kind (C,),
    rows (C, 7) of centre x, y, three size values, residual, angle; extra (C,), n_size (C,),
    n_points (C,), occluded (C,))``."""

def perceive_frames(
    ranges: NDArray[np.float64],
    sensor: tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], tuple[float, float],
        tuple[float, float, float, float], float,
    ],
    clustering_: tuple[str, float, int, float, float, bool],
    min_size: int,
    classifier_: _ClassifierSettings | None,
    threads: int,
    velocities: NDArray[np.float64] | None = None,
    beam_times: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64], _DetectionArrays, NDArray[np.float64]]:
    """Frames ``ranges (F, B)`` through the per-frame chain: ``(labels (F, B), offsets
    (F + 1,), detection arrays of all frames, seconds (F, 2))``; ``sensor`` is ``(angles,
    cos, sin, (min_range, max_range), (x, y, cos, sin) of the mount, beam_step)``,
    ``clustering_`` is ``(method, tolerance, k, lambda, sigma, wrap)``; with
    ``velocities (F, 3)`` (robot frame, m/s and rad/s) and ``beam_times (B,)`` (s), each
    frame's returns are deskewed first."""

def label_with_map(
    frames: tuple[
        NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64],
        NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_],
    ],
    grid: tuple[NDArray[np.int64], NDArray[np.bool_], tuple[float, float], float],
    rules: tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.bool_], float, float, float],
) -> tuple[NDArray[np.int64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """What the map says of each cluster of a run: ``(structure (N,), to_box (N,), to_wall
    (N,), line (N, 5) = (mean x, mean y, axis, lo, hi), share (N,))``, share being the
    fraction of its points on a mapped structure for a tracked (square or circle) cluster,
    else 0. ``frames`` is ``(points (M, 2)
    robot frame, labels (M,) within each frame, point offsets (F + 1,), cluster offsets
    (F + 1,), poses (F, 3), kind codes (N,), partial (N,))``; ``grid`` is ``(structure (R,
    C), occupied (R, C), origin, resolution)``; ``rules`` is ``(objects (S,), lengths (S,),
    map_share, longest, largest_circle)``."""

def linear_assignment(cost: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Minimum-cost assignment ``(rows, cols)`` sorted by row; ``inf`` entries forbidden."""
@final
class World:
    """Static shapes ray cast with parry2d. ``kinds``: 0 segment ``[x0, y0, x1, y1, _]``,
    1 box ``[cx, cy, w, h, angle]``, 2 circle ``[cx, cy, r, _, _]`` (rows of ``params``)."""

    def __new__(
        cls, ids: NDArray[np.int64], kinds: NDArray[np.int64], params: NDArray[np.float64]
    ) -> World: ...
    def __len__(self) -> int: ...
    def raycast(
        self,
        origins: NDArray[np.float64],
        angles: NDArray[np.float64],
        max_range: float,
        dyn_ids: NDArray[np.int64],
        dyn_circles: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """One ray per origin (world frame): ``(ranges (N,), ids (N,))``, ``+inf`` / -1 on a miss."""
    def surface_distances(
        self, points_: NDArray[np.float64], dyn_circles: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Signed distances ``(P, K + D)`` to every shape then circle, outward normals ``(P, K + D, 2)``."""
    def scan_batch(
        self,
        poses: NDArray[np.float64],
        angles: NDArray[np.float64],
        max_range: float,
        dyn_ids: NDArray[np.int64],
        dyn_circles: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Scans from sensor poses ``(F, 3)`` with beam angles ``(B,)`` and circles ``(F, D, 3)``:
        ``(ranges (F, B), ids (F, B))``."""
    def scan_sweep(
        self,
        poses: NDArray[np.float64],
        fractions: NDArray[np.float64],
        angles: NDArray[np.float64],
        max_range: float,
        dyn_ids: NDArray[np.int64],
        dyn_circles: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Sweeping scans: sensor poses ``(F + 1, 3)`` at the frame instants, beam ``j`` cast at
        ``fractions[j]`` of the way to the next instant, circles ``(F + 1, D, 3)``:
        ``(ranges (F, B), ids (F, B))``."""
@final
class PoseGraph:
    """SE(2) pose graph; see ``lidar2d.PoseGraph`` for the documented API."""

    def __new__(cls) -> PoseGraph: ...
    def copy(self) -> PoseGraph:
        """An independent copy (poses, edges, fixed nodes and the cached structure)."""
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

@final
class TrackerCore:
    """The tracking engine of :class:`lidar2d.Tracker` (see ``lidar2d-core`` ``track``)."""

    def __new__(
        cls,
        gate: float,
        measurement_noise: float,
        acceleration_noise: float,
        initial_speed_std: float,
        confirm_hits: int,
        max_misses: int,
        moving_speed: float,
        static_speed: float,
        min_age_moving: int,
        kind_mismatch_cost: float,
        occluded_noise: float,
        static_share: float,
    ) -> TrackerCore: ...
    def update_frames(
        self,
        offsets: NDArray[np.int64],
        poses: NDArray[np.float64],
        times: NDArray[np.float64],
        kinds: NDArray[np.int64],
        centers: NDArray[np.float64],
        sizes: NDArray[np.float64],
        size_len: NDArray[np.int64],
        flags: NDArray[np.bool_],
        mapped: NDArray[np.float64],
        box_reference_side: float,
        class_hits: int,
    ) -> tuple[
        tuple[
            NDArray[np.int64],
            NDArray[np.int64],
            NDArray[np.float64],
            NDArray[np.float64],
            NDArray[np.int64],
            NDArray[np.bool_],
            NDArray[np.float64],
            NDArray[np.int64],
        ],
        tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]],
    ]:
        """Frames in order, GIL released (``lidar2d-core`` ``track_frames``): detection row
        ``offsets (F + 1,)``, robot ``poses (F, 3)``, ``times (F,)``; per detection its
        class (``KINDS``), ``centers (D, 2)`` (robot frame, or world), ``sizes (D, 3)``,
        ``size_len``, ``flags (D, 4)`` = (world, occluded, partial, map_sized), map shares
        ``mapped`` (NaN: none). Returns the track rows of every frame: ``(offsets (F + 1,),
        ids, states (T, 4), covariances (T, 16), (hits, misses, age, kind) (T, 4), (moving,
        confirmed, size partial) (T, 3), sizes (T, 3), matched detection (T,) in its frame)``;
        and the detections after the track classes: ``(kinds, sizes (D, 3), size_len,
        changed (F,))``."""
    def __len__(self) -> int: ...

def voxel_mean(points_: NDArray[np.float64], size: float) -> NDArray[np.float64]:
    """``(M, 2)`` one point per ``size`` m square cell, the mean of those in it (key order)."""

class _IcpSettings(Protocol):
    """What the extension reads of ``lidar2d.IcpConfig``."""

    @property
    def method(self) -> str: ...
    @property
    def kernel(self) -> str | None: ...
    @property
    def kernel_width(self) -> float: ...
    @property
    def max_correspondence_distance(self) -> float: ...
    @property
    def max_iterations(self) -> int: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def coarse_stride(self) -> int: ...

@final
class IcpConfig:
    """The core ``icp::Config``, read once from a ``lidar2d.IcpConfig``'s attributes."""

    def __new__(cls, config: _IcpSettings) -> IcpConfig: ...
    @staticmethod
    def default() -> IcpConfig:
        """The core's defaults (``icp::Config::default()``)."""
    @property
    def method(self) -> str: ...
    @property
    def kernel(self) -> str | None: ...
    @property
    def kernel_width(self) -> float: ...
    @property
    def max_correspondence_distance(self) -> float: ...
    @property
    def max_iterations(self) -> int: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def coarse_stride(self) -> int: ...

@final
class IcpTarget:
    """A target cloud prepared for repeated ICP: its bucket grid and normals."""

    def __new__(cls, points_: NDArray[np.float64]) -> IcpTarget: ...
    def __len__(self) -> int: ...
    def normals(self) -> NDArray[np.float64]:
        """``(N, 2)`` unit normals, zero where the neighbourhood is not line-like."""
    def align(
        self,
        source: NDArray[np.float64],
        initial: tuple[float, float, float],
        config: IcpConfig,
    ) -> tuple[tuple[float, float, float], NDArray[np.float64], float, int, int, bool]:
        """``(pose, covariance (3, 3), rmse, inliers, iterations, converged)``."""

@final
class OccupancyGridCore:
    """A growing log-odds occupancy grid (world frame)."""

    def __new__(
        cls, resolution: float, hit: float, miss: float, min: float, max: float
    ) -> OccupancyGridCore: ...
    def insert_scan(
        self, origin: tuple[float, float], ends: NDArray[np.float64], hits: NDArray[np.bool_]
    ) -> None: ...
    @staticmethod
    def from_logodds(
        resolution: float,
        params: tuple[float, float, float, float],
        lower: tuple[int, int],
        logodds: NDArray[np.float32],
    ) -> OccupancyGridCore:
        """A grid holding ``logodds`` ``(rows, cols)`` whose first cell has index ``lower``."""
    def clear(self) -> None: ...
    def logodds(self) -> NDArray[np.float32]:
        """``(rows, cols)`` log-odds, row 0 at the lowest y."""
    def surface(self) -> NDArray[np.float32]:
        """``(rows, cols)`` log-odds of the surface layer (grazing-robust), laid out as ``logodds``."""
    def origin(self) -> tuple[float, float]: ...
    def resolution(self) -> float: ...

@final
class FrontEnd:
    """SLAM's per-scan front end: registration from competing guesses, moving points
    dropped and registered again without them, the match polished with the ``polish`` ICP's
    tighter kernel, the keyframe decision."""

    def __new__(
        cls,
        icp: IcpConfig,
        coarse_icp: IcpConfig,
        coarse_turn: float,
        max_correction: tuple[float, float],
        min_inlier_fraction: float,
        clean_inlier_fraction: float,
        outmatch_ratio: float,
        degeneracy_ratio: float,
        min_points: int,
        moving: tuple[float, float] | None,
        local_map_keyframes: int,
        movement_threshold: tuple[float, float],
        polish: IcpConfig | None = None,
    ) -> FrontEnd: ...
    @staticmethod
    def predict(
        last: list[float],
        prev: list[float] | None = None,
        odometry: tuple[list[float], list[float]] | None = None,
    ) -> list[list[float]]:
        """The motion predictions after the scan at ``last``, most trusted first: the
        odometry increment ``(before, now)``, constant velocity from ``prev``, standing still."""
    @staticmethod
    def robot_points(
        ranges: NDArray[np.float64],
        cos: NDArray[np.float64],
        sin: NDArray[np.float64],
        min_range: float,
        max_range: float,
        mount: list[float],
        velocity: tuple[float, float, float] | None = None,
        beam_times: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """A scan's valid returns in the robot frame ``(N, 2)`` and their beams ``(N,)``,
        the motion during the sweep undone at ``velocity`` given the ``beam_times``."""
    def register(
        self,
        keyframes: LocalMapCore,
        points: NDArray[np.float64],
        guesses: list[list[float]],
        last: list[float],
    ) -> tuple[list[float], str | None, list[float], bool, NDArray[np.bool_] | None]:
        """``(pose, fallback reason or None, pose in the last keyframe's frame, keyframe,
        still flags (N,) of a keyframe)`` of a scan's robot-frame ``points`` registered
        against the local map of ``keyframes``."""

@final
class LocalMapCore:
    """SLAM keyframes (robot-frame points, world poses) and their local maps."""

    def __new__(cls, voxel: float) -> LocalMapCore: ...
    def __len__(self) -> int: ...
    def push(self, points_: NDArray[np.float64], pose: tuple[float, float, float]) -> None: ...
    def set_poses(self, poses: NDArray[np.float64]) -> None: ...
    def set_view(
        self,
        k: int,
        angles: NDArray[np.float64],
        ranges: NDArray[np.float64],
        window: int,
        mount: tuple[float, float, float],
    ) -> None:
        """Attaches to keyframe ``k`` the free space its scan saw (beams, returns, the
        sensor's robot-frame ``mount``)."""
    def seen_through(self, first: int, end: int, points_: NDArray[np.float64], margin: float) -> NDArray[np.bool_]:
        """Per world point: some keyframe of ``first..end`` saw through it by more than
        ``margin`` (m)."""
    def clear_seen_by(self, k: int, first: int, end: int, margin: float) -> list[tuple[int, NDArray[np.bool_]]]:
        """Removes from keyframes ``first..end`` (but ``k``) the points keyframe ``k`` saw
        through; per keyframe that lost points, its index and the removed flags."""
    def world(self, k: int) -> NDArray[np.float64]:
        """Keyframe ``k``'s points in the world frame, ``(N, 2)``."""
    def points(self, first: int, end: int) -> NDArray[np.float64]:
        """The world-frame points of keyframes ``first..end`` together, ``(N, 2)``."""
    def voxel_means(self, first: int, end: int) -> NDArray[np.float64]:
        """The voxel means ``(M, 2)`` of the world points of keyframes ``first..end``."""

@final
class SubmapCore:
    """A submap's lookup table with its max-pooled pyramid, for branch and bound."""

    def __new__(
        cls, points_: NDArray[np.float64], resolution: float, sigma: float, depth: int
    ) -> SubmapCore: ...
    def table(self) -> tuple[NDArray[np.float32], tuple[float, float]]: ...
    def match_scan(
        self,
        points_: NDArray[np.float64],
        initial: tuple[float, float, float],
        window: dict[str, float],
    ) -> tuple[tuple[float, float, float], float] | None:
        """``((x, y, theta), mean score in [0, 1])`` or None below ``min_score``; ``window``
        holds ``linear``, ``angular``, ``angular_step`` and ``min_score``."""
    def region(self, positions: NDArray[np.float64]) -> RegionCore:
        """The table cells holding any of ``positions`` ``(N, 2)`` (world frame)."""
    def match_scan_in(
        self,
        points_: NDArray[np.float64],
        initial: tuple[float, float, float],
        window: dict[str, float],
        region: RegionCore | None,
        exclude: list[tuple[float, float, float]],
    ) -> tuple[tuple[float, float, float], float] | None:
        """``match_scan`` over the positions in ``region`` and outside the discs ``exclude``
        ``[(x, y, radius)]``."""

@final
class RegionCore:
    """Robot positions a search of one submap may return."""

@final
class DistanceFieldCore:
    """A map's walls found from any point by one table read (nearest wall cell, its line),
    with the settings of the alignment and of the checks."""

    def __new__(
        cls,
        occupied: NDArray[np.bool_],
        resolution: float,
        origin: tuple[float, float],
        max_distance: float,
        fit: tuple[float, int, float],
        accept: tuple[float, float, float, float, float, float],
    ) -> DistanceFieldCore:
        """``fit = (kernel_width, max_iterations, tolerance)``, ``accept = (inlier_distance,
        ray_tolerance, min_agreement, max_contradiction, window, angular_window)``."""
    def distances(self) -> NDArray[np.float32]:
        """``(rows, cols)`` capped distances (m) of the cells' centres to the nearest wall cell."""
    def sample(self, points_: NDArray[np.float64]) -> NDArray[np.float64]:
        """Capped distances (m) of ``(N, 2)`` points to the nearest wall cell centre."""
    def fit(
        self,
        points_: NDArray[np.float64],
        origin: tuple[float, float],
        initial: tuple[float, float, float],
    ) -> tuple[tuple[float, float, float], NDArray[np.float64], float, float]:
        """``(pose, covariance (3, 3), agreement, contradiction)`` aligned from ``initial``."""
    def track(
        self,
        points_: NDArray[np.float64],
        origin: tuple[float, float],
        guesses: NDArray[np.float64],
    ) -> tuple[int, tuple[float, float, float], NDArray[np.float64], float, float]:
        """``(kept guess or -1, pose, covariance (3, 3), agreement, contradiction)``: the
        first fit from ``guesses`` ``(K, 3)`` that fits the map near its guess."""
    def check(
        self,
        points_: NDArray[np.float64],
        origin: tuple[float, float],
        pose: tuple[float, float, float],
    ) -> tuple[float, float]:
        """``(agreement, contradiction)`` of robot-frame points at ``pose``."""
