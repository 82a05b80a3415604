"""Shape classification of clusters: the paper's Algorithm 1 and a fitted classifier.

Both take the points and the cluster labels of one frame and return one :class:`Detection`
per cluster, in label order. Detections are in the frame of the points (``frame`` names
it); the fitted classifier needs the sensor origin in that frame, because a LIDAR sees only
the faces of a box that face it and at most half of a circle. Both run in the Rust core
(``lidar2d-core`` ``perceive::classify``), the same code as the per-frame pipeline's.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import FloatArray, as_float_array, as_points, finite
from ..errors import InvalidInputError
from .config import ClassifierConfig
from .detections import KINDS, Detection, Detections, Kind

__all__ = ["KINDS", "Detection", "Kind", "classify", "paper_features"]

#: The name of each classifier's own figure in :attr:`Detection.extra`, and the kind that
#: carries it (``None``: every detection).
EXTRA: dict[str, tuple[str, Kind | None]] = {"fit": ("faces", "square"), "paper": ("total_angle", None)}
#: The frames a detection can be in (see :attr:`Detection.frame`).
FRAMES: tuple[str, ...] = ("sensor", "robot", "world")


def _check(points: Any, labels: Any) -> tuple[FloatArray, NDArray[np.int64]]:
    pts = as_points(points, "points", allow_nonfinite=True)
    lab_arr = np.asarray(labels)
    if lab_arr.size == 0:
        lab_arr = lab_arr.reshape(0)
    if lab_arr.dtype.kind not in "iu" or lab_arr.ndim != 1:
        raise InvalidInputError(
            f"labels must be a 1-d integer array, got dtype {lab_arr.dtype} shape {lab_arr.shape}"
        )
    lab = lab_arr.astype(np.int64)
    if lab.shape[0] != pts.shape[0]:
        raise InvalidInputError(
            f"points and labels must have the same length, got {pts.shape[0]} and {lab.shape[0]}"
        )
    bad = (lab >= 0) & ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise InvalidInputError(f"points[{int(np.flatnonzero(bad)[0])}] is not finite but is clustered")
    return pts, lab


def paper_features(points: Any, labels: Any) -> tuple[FloatArray, NDArray[np.int64]]:
    """The quantities of the paper's Algorithm 1 per cluster: ``(total_angle, count)``.

    ``total_angle`` is eq. 21, the sum over a cluster of the angles (eq. 20) between
    consecutive normalised gradients (eq. 18-19) of its points, taken in input order;
    ``count`` is eq. 22. Zero-length gradients (repeated points) are dropped before eq. 19,
    since they have no direction.
    """
    pts, lab = _check(points, labels)
    _, _, total, _, count, _ = _core.classify_clusters(pts, lab, (0.0, 0.0), 0.0, None)
    return total, count


def classify(
    points: Any,
    labels: Any,
    method: Literal["fit", "paper"] = "fit",
    *,
    frame: str = "sensor",
    sensor_origin: Any = (0.0, 0.0),
    beam_step: float = 0.0,
    free_ends: Any = None,
    config: ClassifierConfig | None = None,
    range_noise: float | None = None,
    max_box_side: float | None = None,
    max_radius: float | None = None,
    min_box_side: float | None = None,
    square: bool | None = None,
) -> list[Detection]:
    """Classify every cluster of one frame as a wall, a square (box), a circle or empty.

    ``method="paper"`` is the paper's Algorithm 1 (section 2.3, eq. 18-22), faithfully:
    for a cluster of ``n > 1`` points taken in their input (beam) order, the gradients of
    consecutive points (eq. 18) are normalised (eq. 19), the angles between consecutive
    normalised gradients (eq. 20) summed into ``total_angle`` (eq. 21); with the point count
    ``PC = n`` (eq. 22), ``abs(total_angle - pi/2) < 0.1 or PC >= 10`` gives a wall and
    anything else a square; a one-point cluster is a circle and a cluster without points is
    empty. The paper leaves open, and this implementation chooses:

    - zero-length gradients (repeated points) are dropped before eq. 19 (no direction);
    - "wall dimensions" are the extents of the axis-aligned bounding box of the points; a
      wall's ``size`` is ``(length,)`` with the length the box diagonal (exact for a straight
      wall at any direction) and its ``angle`` the diagonal's direction; a square's ``size``
      is ``(width, height, 0.0)``, the bounding box extents along x and y of ``frame``;
    - "mean circle radius" is the mean distance of the points to their centroid, which is 0
      for the one-point clusters that the rule classifies as circles;
    - centres are the cluster centroids (the algorithm's ``centroids`` input);
    - ``residual`` is 0 (nothing is fitted) and ``extra["total_angle"]`` holds eq. 21.

    ``method="fit"`` (the default) fits, in one Rust call for all clusters, a
    total-least-squares line, a search-based L-shape rectangle (closeness criterion of Zhang
    et al. 2017, refined by a joint fit of two orthogonal lines, face offsets as means of the
    points so that range noise does not inflate the sides) and a circle (Kasa's algebraic
    fit refined by Gauss-Newton on the geometric distance, with the centre required to lie
    beyond the points as seen from ``sensor_origin``). With ``tol = 2 * range_noise + 5 mm``
    and the other settings of ``config`` (:class:`~lidar2d.ClassifierConfig`) it chooses,
    per cluster:

    - 1-2 points, or shorter than ``min_box_side`` without a box fit: a circle (the fitted
      one if any, else one through the segment's ends, behind it), unless ``free_ends``
      says the cluster has no free end (then it is a piece of wall between occluders);
    - a box when the rectangle has RMS <= tol, sides in ``[min_box_side, 1.15 *
      max_box_side]`` and (with ``free_ends``) a free end; a circle when the circle has RMS
      <= tol and radius <= ``max_radius``; the smaller RMS when both qualify;
    - anything else is a wall: long straight runs, room corners, polylines.

    A box's sides follow ``config.square``: by default (``None``) a box seen by two faces,
    each to a measured end, reports its measured length and width; a box seen by one face,
    or whose second face is too sparse at its end to measure, is taken as square (both
    sides the longer side seen, the centre half a side behind the face), counts one face
    and is :attr:`~lidar2d.Detection.partial`: its size is a lower bound. ``square=True``
    always takes squares (the paper's obstacles), ``square=False`` always reports the
    measured sides of a two-face view.

    Args:
        points: ``(N, 2)`` float64 points (m) in ``frame``, in beam order within clusters.
        labels: ``(N,)`` integer cluster labels (``-1``: not clustered), e.g. from
            :func:`~lidar2d.euclidean_clusters`.
        method: ``"fit"`` or ``"paper"``.
        frame: the frame of ``points`` (``"sensor"``, ``"robot"`` or ``"world"``), copied
            into each detection.
        sensor_origin: ``(x, y)`` of the sensor (m) in ``frame`` (``"fit"`` only).
        beam_step: angular step between beams (rad); when > 0, lengths and sides are
            extended by half a beam at each free end (the true end lies between the last
            return and the next beam).
        free_ends: ``(C,)`` free ends per cluster from :func:`~lidar2d.perception.clustering.free_ends`
            (``"fit"`` only): a box needs a free end (a straight piece between occluders is
            a wall), and a cluster with fewer than 2 is marked ``occluded``.
        config: the fitted classifier's settings (``ClassifierConfig()`` by default).
        range_noise, max_box_side, max_radius, min_box_side, square: when given (not
            ``None``), replace the setting of that name of ``config`` (see
            :class:`~lidar2d.ClassifierConfig`; the automatic box model is
            ``config=ClassifierConfig(square=None)``, the default).

    Returns:
        One :class:`Detection` per label ``0..max(labels)``, in label order.
    """
    pts, lab = _check(points, labels)
    if frame not in FRAMES:
        raise InvalidInputError(f"frame must be one of {', '.join(map(repr, FRAMES))}, got {frame!r}")
    if method not in EXTRA:
        raise InvalidInputError(f"method must be 'fit' or 'paper', got {method!r}")
    origin = as_float_array(sensor_origin, "sensor_origin", 1)
    if origin.shape != (2,):
        raise InvalidInputError(f"sensor_origin must be (x, y), got shape {origin.shape}")
    settings = None
    if method == "fit":
        settings = (ClassifierConfig() if config is None else config).replace(
            range_noise=range_noise, max_box_side=max_box_side, max_radius=max_radius, min_box_side=min_box_side,
            square=square,
        )
    n_clusters = int(lab.max()) + 1 if lab.size and lab.max() >= 0 else 0
    ends = None if free_ends is None or method == "paper" else _free_ends(free_ends, n_clusters)
    arrays = _core.classify_clusters(
        pts, lab, (float(origin[0]), float(origin[1])), finite(beam_step, "beam_step", nonnegative=True), settings,
        ends,
    )
    return list(Detections.from_arrays(arrays, frame, *EXTRA[method]))



def _free_ends(value: Any, n_clusters: int) -> NDArray[np.int64]:
    """``free_ends`` as ``(C,)`` int64 counts in 0..2, one per cluster."""
    arr = np.asarray(value)
    if arr.size == 0:
        arr = arr.reshape(0).astype(np.int64)
    if arr.ndim != 1 or arr.dtype.kind not in "iu":
        raise InvalidInputError(f"free_ends must be a 1-d integer array, got dtype {arr.dtype} shape {arr.shape}")
    if arr.shape[0] != n_clusters:
        raise InvalidInputError(f"free_ends must have one entry per cluster ({n_clusters}), got {arr.shape[0]}")
    if arr.size and (arr.min() < 0 or arr.max() > 2):
        raise InvalidInputError(f"free_ends must count 0, 1 or 2 free ends, got values from {arr.min()} to {arr.max()}")
    return arr.astype(np.int64)
