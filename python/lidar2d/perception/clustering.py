"""Clustering scan points: grid Euclidean clustering, the paper's K-NN baseline, and
jump-distance segmentation of ordered scans (all in the Rust core, GIL released).

Every function returns ``(N,)`` int64 labels: clusters are numbered ``0..C-1`` in the order of
their first point, and ``-1`` marks points in no kept cluster (non-finite points, clusters
outside ``[min_size, max_size]``). Points within a cluster keep their input (beam) order.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import as_float_array, as_points, finite, integer
from ..errors import InvalidInputError
from ..scan import Scan

IntArray = NDArray[np.int64]

#: Worst incidence angle (rad) of a surface still seen as continuous by
#: :func:`jump_segments`: 10 degrees, the value of Borges and Aldon (2004).
DEFAULT_JUMP_INCIDENCE = float(np.deg2rad(10.0))


def full_turn(angles: Any) -> bool:
    """Whether beam ``angles`` (rad) cover a full turn, so that the last and first beams are
    neighbours: the span plus one step reaches 2 pi."""
    a = np.asarray(angles, dtype=np.float64)
    span = float(a.max() - a.min()) if a.size > 1 else 0.0
    step = span / (a.size - 1) if a.size > 1 else 0.0
    return bool(a.size > 2 and span + step >= 2 * np.pi - 1e-9)


def _sizes(min_size: Any, max_size: Any) -> tuple[int, int | None]:
    lo = integer(min_size, "min_size", minimum=1)
    if max_size is None:
        return lo, None
    hi = integer(max_size, "max_size", minimum=lo)
    return lo, hi


#: Tolerances from the origin within which the core's grid is exact (its cell numbers).
_GRID_REACH = 2.0**21


def _near_origin(pts: NDArray[np.float64], tolerance: float) -> NDArray[np.float64]:
    """``pts`` (a private copy), moved by the centre of their bounding box when they lie
    beyond the grid's exact reach (points in UTM coordinates, say); the move changes their
    differences by at most the rounding of coordinates that large."""
    ok = np.isfinite(pts).all(axis=1)
    if ok.any() and np.abs(pts[ok]).max() >= _GRID_REACH * tolerance:
        pts -= (pts[ok].min(axis=0) + pts[ok].max(axis=0)) / 2
    return pts


def euclidean_clusters(
    points: Any, tolerance: float, min_size: int = 1, max_size: int | None = None
) -> IntArray:
    """Euclidean clustering (MATLAB ``pcsegdist``, PCL ``EuclideanClusterExtraction``).

    The partition is single linkage at ``tolerance``: two points are in one cluster when a
    chain of points joins them with every step at most ``tolerance`` long. A step is tested as
    ``dx*dx + dy*dy <= tolerance*tolerance``, the test of scikit-learn's tree-based
    ``DBSCAN(eps=tolerance, min_samples=1)``, so pairs at exactly the tolerance are linked.
    A uniform grid of cells of the tolerance makes it close to O(N).

    Args:
        points: ``(N, 2)`` float64 points (m), any frame. NaN/inf rows get label -1.
        tolerance: linking distance (m), at least 1.5e-154 m (its square must not
            underflow) and at least ``2**-21`` times the points' half spread (the grid of
            cells of the tolerance is exact within 2**21 tolerances of the points' centre).
        min_size, max_size: kept cluster sizes in points (``max_size=None``: no limit).

    Returns:
        ``(N,)`` int64 labels, clusters numbered in order of their first point, -1 for none.
    """
    pts = as_points(points, "points", allow_nonfinite=True)
    tol = finite(tolerance, "tolerance", positive=True)
    lo, hi = _sizes(min_size, max_size)
    return _core.euclidean_clusters(_near_origin(pts, tol), tol, lo, hi)


def knn_clusters(
    points: Any, k: int, tolerance: float, min_size: int = 1, max_size: int | None = None
) -> IntArray:
    """The paper's K-NN clustering baseline (Table 2, K = 100 and 200).

    Definition: each finite point is linked to those of its ``k`` nearest *other* points that
    lie within ``tolerance`` (same inclusive test as :func:`euclidean_clusters`); clusters are
    the connected components of these links, taken as undirected. With ``k >= N - 1`` every
    other point is a candidate and the result equals :func:`euclidean_clusters`; a small ``k``
    can split a dense cluster (a point whose k nearest neighbours all lie on one side).

    Args:
        points: ``(N, 2)`` float64 points (m), any frame. NaN/inf rows get label -1.
        k: neighbours per point, >= 1 (values above ``N - 1`` act as ``N - 1``).
        tolerance: linking distance (m), > 0.
        min_size, max_size: kept cluster sizes in points.

    Returns:
        ``(N,)`` int64 labels as :func:`euclidean_clusters`.
    """
    pts = as_points(points, "points", allow_nonfinite=True)
    kk = integer(k, "k", minimum=1)
    tol = finite(tolerance, "tolerance", positive=True)
    lo, hi = _sizes(min_size, max_size)
    return _core.knn_clusters(pts, kk, tol, lo, hi)


def jump_segments(
    ranges: Any,
    angles: Any = None,
    *,
    lam: float = DEFAULT_JUMP_INCIDENCE,
    sigma: float = 0.01,
    wrap: bool | None = None,
    min_size: int = 1,
    max_size: int | None = None,
) -> IntArray:
    """Jump-distance segmentation of an ordered scan with the adaptive breakpoint threshold
    of Borges and Aldon (2004), as in ROS ``laser_line_extraction`` and ``obstacle_detector``.

    Consecutive valid returns ``p[n-1]``, ``p[n]`` stay in one segment when
    ``|p[n] - p[n-1]| <= r * sin(dphi) / sin(lam - dphi) + 3 * sigma`` where ``dphi`` is their
    angular gap and ``r`` the smaller of their ranges: a surface seen at an incidence no worse
    than ``lam`` is continuous, whatever its range. Invalid beams are skipped, so a dropout
    does not split a surface; an angular gap ``>= lam`` always breaks.

    Args:
        ranges: a :class:`~lidar2d.Scan` (its invalid beams are skipped), or ``(N,)`` ranges
            (m) in beam order with ``inf``/``nan``/``<= 0`` for no return.
        angles: ``(N,)`` beam angles (rad, sensor frame) when ``ranges`` is an array.
        lam: worst incidence angle (rad) of a continuous surface, in ``(0, pi)``; 10 degrees
            by default, the value of Borges and Aldon.
        sigma: range noise standard deviation (m), >= 0.
        wrap: whether the last and first beams are neighbours; ``None`` decides from the
            angles (a full turn when the span plus one step reaches 2 pi).
        min_size, max_size: kept segment sizes in beams.

    Returns:
        ``(N,)`` int64 labels per beam, segments numbered in beam order, -1 for invalid beams.
    """
    if isinstance(ranges, Scan):
        if angles is not None:
            raise InvalidInputError("angles must not be given with a Scan")
        r = np.where(ranges.valid, ranges.ranges, np.inf)
        a = np.array(ranges.angles, dtype=np.float64)
    else:
        if angles is None:
            raise InvalidInputError("angles are required when ranges is an array")
        r = as_float_array(ranges, "ranges", 1, allow_nonfinite=True)
        a = as_float_array(angles, "angles", 1)
        if r.shape != a.shape:
            raise InvalidInputError(
                f"ranges and angles must have the same length, got {r.shape[0]} and {a.shape[0]}"
            )
    lam_ = finite(lam, "lam", positive=True)
    if lam_ >= np.pi:
        raise InvalidInputError(f"lam must be in (0, pi), got {lam_}")
    sig = finite(sigma, "sigma", nonnegative=True)
    lo, hi = _sizes(min_size, max_size)
    if wrap is None:
        wrap = full_turn(a)
    return _core.jump_segments(r, a, lam_, sig, bool(wrap), lo, hi)


def link_along_scan(
    scan: Scan,
    labels: Any,
    *,
    dropout_beams: int = 3,
    spacing_ratio: float = 1.5,
    sigma: float = 0.01,
    wrap: bool | None = None,
    min_size: int = 1,
    max_size: int | None = None,
    sparse_length: float | None = None,
) -> IntArray:
    """Joins the clusters of a scan's valid returns where consecutive returns continue one
    surface at the scan's own point spacing (what the fitted pipeline does after its point
    clustering; the settings are :class:`~lidar2d.ClassifierConfig`'s).

    A fixed clustering distance cuts a surface whose returns lie farther apart than it: far
    away, at grazing incidence, and across beams lost to dropout. Two consecutive returns
    ``k`` missing beams apart (``k <= dropout_beams``) are joined when their distance is at
    most ``(k + 1) * spacing_ratio * s + 3 * sigma``, with ``s`` the smaller spacing of the
    adjacent returns just before and just after them, and the three steps through them turn
    by less than 25 degrees. Links extend clusters: a joined cluster is kept when one of its
    parts has ``min_size`` points alone, or, with ``sparse_length``, when it is longer than
    that (a far wall at grazing incidence, where every return is its own part).

    Args:
        scan: the :class:`~lidar2d.Scan` the labels belong to.
        labels: ``(B,)`` integer cluster label per beam (``-1``: invalid or none), e.g.
            the beam-indexed labels of :func:`euclidean_clusters` with ``min_size=1``.
        dropout_beams: longest run of missing beams bridged, >= 0.
        spacing_ratio: allowed growth of the spacing, >= 0.
        sigma: range noise standard deviation (m), >= 0.
        wrap: whether the last and first beams are neighbours; ``None`` decides from the
            angles.
        min_size, max_size: kept cluster sizes in points.
        sparse_length: a joined cluster whose parts all have fewer than ``min_size`` points
            is kept when the diagonal of its points' bounding box is longer than this (m),
            >= 0; ``None`` (the default): never. The fitted pipeline takes the longest box,
            ``1.15 * ClassifierConfig.max_box_side``: no object is that long.

    Returns:
        ``(B,)`` int64 labels per beam, clusters numbered in beam order, -1 for none.
    """
    if not isinstance(scan, Scan):
        raise InvalidInputError(f"scan must be a Scan, got {type(scan).__name__}")
    lab = np.asarray(labels)
    if lab.dtype.kind not in "iu" or lab.shape != (len(scan),):
        raise InvalidInputError(f"labels must be integers, one per beam ({len(scan)}), got {lab.dtype} {lab.shape}")
    valid = scan.valid
    if (lab[~valid] >= 0).any():
        raise InvalidInputError("labels must be -1 on invalid beams")
    gap = integer(dropout_beams, "dropout_beams", minimum=0)
    ratio = finite(spacing_ratio, "spacing_ratio", nonnegative=True)
    sig = finite(sigma, "sigma", nonnegative=True)
    sparse = math.inf if sparse_length is None else finite(sparse_length, "sparse_length", nonnegative=True)
    lo, hi = _sizes(min_size, max_size)
    wraps = full_turn(scan.angles) if wrap is None else bool(wrap)
    out = np.full(len(scan), -1, dtype=np.int64)
    out[valid] = _core.link_along_scan(
        scan.points("sensor"), np.flatnonzero(valid).astype(np.int64), len(scan),
        np.ascontiguousarray(lab[valid], dtype=np.int64), (gap, ratio, sig, wraps, sparse), lo, hi,
    )
    return out


def free_ends(ranges: Any, labels: Any, margin: float = 0.1) -> IntArray:
    """How many ends (0, 1 or 2) of each cluster of an ordered scan are free, not occluded.

    A cluster's ends are its first and last beams around the circle (the largest angular
    gap between its beams is taken as the outside). An end is free when the beam next to it
    has no return or returns farther than ``margin`` beyond the end: the cluster's outline
    really ends there. An end whose neighbour returns closer is occluded, and one whose
    neighbour returns at about the same range continues into another surface. A wall piece
    seen between occluders has no free end; a box or a pedestrian has at least one.

    Args:
        ranges: ``(B,)`` ranges (m) in beam order, ``inf``/``nan`` for no return.
        labels: ``(B,)`` int cluster labels per beam (``-1`` none), as from
            :func:`jump_segments` or the beam-indexed labels of a cluster of valid returns.
        margin: range difference (m) that counts as a depth jump, > 0.

    Returns:
        ``(C,)`` int64 number of free ends per cluster ``0..max(labels)``.
    """
    r = as_float_array(ranges, "ranges", 1, allow_nonfinite=True)
    lab = np.asarray(labels)
    if lab.dtype.kind not in "iu" or lab.shape != r.shape:
        raise InvalidInputError(f"labels must be integers shaped like ranges {r.shape}, got {lab.dtype} {lab.shape}")
    m = finite(margin, "margin", positive=True)
    return _core.free_ends(r, lab.astype(np.int64, copy=False), m)
