"""ICP scan matching in SE(2) (Rust core): point-to-line by default, point-to-point as an option.

Both point sets are ``(N, 2)`` float64 in meters. ``source`` is in its own frame (e.g. the
robot frame of a new scan), ``target`` in the reference frame (e.g. the world frame of a
local map); the result is the pose of the source frame in the target frame, i.e. the
transform that maps source points onto the target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import _core
from .._validate import FloatArray, as_points, as_pose, finite, integer
from ..errors import InvalidInputError

Method = Literal["point_to_line", "point_to_point"]
KernelName = Literal["cauchy", "huber"]

#: Default ``coarse_stride``: the coarse start iterates on every 6th source point.
COARSE_STRIDE = 6


@dataclass(frozen=True)
class Alignment:
    """The result of :func:`icp`.

    Attributes:
        pose: ``(3,)`` pose ``(x, y, theta)`` (m, m, rad) of the source frame in the target
            frame; theta in [-pi, pi).
        covariance: ``(3, 3)`` covariance of ``pose`` (m^2, m rad, rad^2): the inverse
            Gauss-Newton Hessian scaled by the residual variance. A direction the geometry
            does not constrain (a corridor, one wall) shows up as a large variance.
        rmse: root mean square of the inlier residuals at ``pose`` (m); ``inf`` without any.
        inliers: source points matched within ``max_correspondence_distance``.
        iterations: Gauss-Newton iterations taken.
        converged: the last step fell below ``tolerance`` within ``max_iterations``.
    """

    pose: FloatArray
    covariance: FloatArray
    rmse: float
    inliers: int
    iterations: int
    converged: bool


def _kernel(kernel: str | None) -> str:
    if kernel is None:
        return "none"
    if kernel not in ("cauchy", "huber"):
        raise InvalidInputError(f"kernel must be 'cauchy', 'huber' or None, got {kernel!r}")
    return kernel


class IcpTarget:
    """A target cloud prepared once for many alignments (its bucket grid, normals and the
    neighbour lists of the nearest-point search).

    Args:
        points: ``(N, 2)`` float64 target points (m), reference frame; finite.
    """

    __slots__ = ("_inner", "points")

    def __init__(self, points: Any) -> None:
        self.points: FloatArray = as_points(points, "target")
        self.points.setflags(write=False)
        self._inner = _core.IcpTarget(self.points)

    def __len__(self) -> int:
        return len(self._inner)

    @property
    def normals(self) -> FloatArray:
        """``(N, 2)`` unit normals from each point's 5 nearest neighbours; zero rows where the
        neighbourhood is not line-like (point-to-line leaves out source points matched to them)."""
        return self._inner.normals()

    def align(
        self,
        source: Any,
        initial: Any = (0.0, 0.0, 0.0),
        *,
        method: Method = "point_to_line",
        kernel: KernelName | None = "cauchy",
        kernel_width: float = 0.1,
        max_correspondence_distance: float = 0.5,
        max_iterations: int = 30,
        tolerance: float = 1e-6,
        coarse_stride: int = COARSE_STRIDE,
    ) -> Alignment:
        """Align ``source`` to this target; see :func:`icp` for the arguments."""
        # A float64 (N, 2) array goes to the core as is: it copies it and rejects non-finite
        # points itself (naming `source`), which saves the checked copy here.
        if type(source) is np.ndarray and source.dtype == np.float64 and source.ndim == 2 and source.shape[1] == 2:
            src = source
        else:
            src = as_points(source, "source")
        if type(initial) is tuple and len(initial) == 3 and all(type(v) is float for v in initial):
            init: tuple[float, float, float] = initial  # finiteness: checked by the core
        else:
            x, y, th = as_pose(initial, "initial").tolist()
            init = (x, y, th)
        if method not in ("point_to_line", "point_to_point"):
            raise InvalidInputError(f"method must be 'point_to_line' or 'point_to_point', got {method!r}")
        return self._align(
            src,
            init,
            method,
            _kernel(kernel),
            finite(kernel_width, "kernel_width", positive=True),
            finite(max_correspondence_distance, "max_correspondence_distance", positive=True),
            integer(max_iterations, "max_iterations", minimum=1),
            finite(tolerance, "tolerance", nonnegative=True),
            integer(coarse_stride, "coarse_stride", minimum=1),
        )

    def _align(
        self,
        source: FloatArray,
        initial: FloatArray | tuple[float, float, float],
        method: str,
        kernel: str,
        kernel_width: float,
        max_correspondence_distance: float,
        max_iterations: int,
        tolerance: float,
        coarse_stride: int = COARSE_STRIDE,
    ) -> Alignment:
        """:meth:`align` without the Python-side checks, for callers whose ``(N, 2)`` float64
        source and ``(3,)`` pose (array or float tuple) are already valid (SLAM); the core
        still rejects bad input."""
        x, y, th = initial if isinstance(initial, tuple) else initial.tolist()
        pose, cov, rmse, inliers, iterations, converged = self._inner.align(
            source, (x, y, th), method, kernel, kernel_width, max_correspondence_distance, max_iterations, tolerance, coarse_stride
        )
        return Alignment(np.array(pose), cov, float(rmse), int(inliers), int(iterations), bool(converged))


def icp(
    source: Any,
    target: Any,
    initial: Any = (0.0, 0.0, 0.0),
    *,
    method: Method = "point_to_line",
    kernel: KernelName | None = "cauchy",
    kernel_width: float = 0.1,
    max_correspondence_distance: float = 0.5,
    max_iterations: int = 30,
    tolerance: float = 1e-6,
    coarse_stride: int = COARSE_STRIDE,
) -> Alignment:
    """Align ``source`` points to ``target`` points by iterative closest point.

    Args:
        source: ``(N, 2)`` float64 points (m) in the source frame; finite.
        target: ``(M, 2)`` float64 points (m) in the target frame; finite. Pass an
            :class:`IcpTarget` to reuse its grid and normals across calls.
        initial: the guessed pose ``(x, y, theta)`` of the source frame in the target frame.
        method: ``"point_to_line"`` (residual along the target's normal, estimated from its 5
            nearest neighbours; source points whose nearest target point has no line-like
            neighbourhood are left out) or ``"point_to_point"``.
        kernel: robust kernel ``"cauchy"``, ``"huber"`` or ``None`` (least squares).
        kernel_width: the kernel's scale (m).
        max_correspondence_distance: pairs farther apart (m) are outliers and ignored.
        max_iterations: Gauss-Newton iteration limit (nearest neighbours are re-associated
            every iteration).
        tolerance: converged once a step moves less than this in m and in rad.
        coarse_stride: coarse start. With at least ``64 * coarse_stride`` source points and a
            first step of 1 cm or 0.01 rad or more (a far start), the first iterations use
            every ``coarse_stride``-th source point only, until a step is below 5 mm and
            5 mrad; the full set then converges (those iterations count in ``iterations``).
            A start closer than that takes the plain full-resolution path. ``1`` turns it off.

    Returns:
        An :class:`Alignment`. With no pair within the gate it stays at ``initial`` with
        ``inliers == 0``, ``rmse == inf`` and ``converged == False``: a failure, not an error.
    """
    tgt = target if isinstance(target, IcpTarget) else IcpTarget(target)
    return tgt.align(
        source,
        initial,
        method=method,
        kernel=kernel,
        kernel_width=kernel_width,
        max_correspondence_distance=max_correspondence_distance,
        max_iterations=max_iterations,
        tolerance=tolerance,
        coarse_stride=coarse_stride,
    )
