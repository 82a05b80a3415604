"""ICP scan matching in SE(2) (Rust core): point-to-line by default, point-to-point as an option.

Both point sets are ``(N, 2)`` float64 in meters. ``source`` is in its own frame (e.g. the
robot frame of a new scan), ``target`` in the reference frame (e.g. the world frame of a
local map); the result is the pose of the source frame in the target frame, i.e. the
transform that maps source points onto the target.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import _core
from .._validate import FloatArray, as_points, as_pose, finite, integer
from ..errors import InvalidInputError

Method = Literal["point_to_line", "point_to_point"]
KernelName = Literal["cauchy", "huber"]

_CORE_DEFAULTS = _core.IcpConfig.default()  # the defaults are written once, in icp::Config


@dataclass(frozen=True)
class IcpConfig:
    """Settings of one ICP alignment (the core's ``icp::Config``): validated when built,
    frozen, and carried whole to the core. ``IcpConfig()`` holds the core's defaults.

    Attributes:
        method: ``"point_to_line"`` (residual along the target's normal, estimated from its 5
            nearest neighbours; source points whose nearest target point has no line-like
            neighbourhood are left out) or ``"point_to_point"``.
        kernel: robust kernel on the residuals, ``"cauchy"``, ``"huber"`` or ``None`` (least
            squares).
        kernel_width: the kernel's scale (m), > 0.
        max_correspondence_distance: pairs farther apart (m) are outliers and ignored; > 0.
        max_iterations: Gauss-Newton iteration limit (nearest neighbours are re-associated
            every iteration), >= 1.
        tolerance: converged once a step moves less than this in m and in rad; >= 0.
        coarse_stride: coarse start. With at least ``64 * coarse_stride`` source points and a
            first step of 1 cm or 0.01 rad or more (a far start), the first iterations use
            every ``coarse_stride``-th source point only, until a step is below 5 mm and
            5 mrad; the full set then converges (those iterations count in ``iterations``).
            A start closer than that takes the plain full-resolution path. ``1`` turns it off.
    """

    method: Method = _CORE_DEFAULTS.method  # type: ignore[assignment]
    kernel: KernelName | None = _CORE_DEFAULTS.kernel  # type: ignore[assignment]
    kernel_width: float = _CORE_DEFAULTS.kernel_width
    max_correspondence_distance: float = _CORE_DEFAULTS.max_correspondence_distance
    max_iterations: int = _CORE_DEFAULTS.max_iterations
    tolerance: float = _CORE_DEFAULTS.tolerance
    coarse_stride: int = _CORE_DEFAULTS.coarse_stride
    _native: _core.IcpConfig = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: store the validated values
        if self.method not in ("point_to_line", "point_to_point"):
            raise InvalidInputError(f"method must be 'point_to_line' or 'point_to_point', got {self.method!r}")
        if self.kernel not in ("cauchy", "huber", None):
            raise InvalidInputError(f"kernel must be 'cauchy', 'huber' or None, got {self.kernel!r}")
        set_(self, "kernel_width", finite(self.kernel_width, "kernel_width", positive=True))
        set_(
            self,
            "max_correspondence_distance",
            finite(self.max_correspondence_distance, "max_correspondence_distance", positive=True),
        )
        set_(self, "max_iterations", integer(self.max_iterations, "max_iterations", minimum=1))
        set_(self, "tolerance", finite(self.tolerance, "tolerance", nonnegative=True))
        set_(self, "coarse_stride", integer(self.coarse_stride, "coarse_stride", minimum=1))
        set_(self, "_native", _core.IcpConfig(self))

    def replace(self, **changes: Any) -> IcpConfig:
        """A copy with ``changes`` (settings by name) applied, validated again."""
        return dataclasses.replace(self, **changes) if changes else self

    def __reduce__(self) -> tuple[Any, ...]:
        # The core object is rebuilt from the settings (it does not pickle itself).
        return (IcpConfig, tuple(getattr(self, f.name) for f in dataclasses.fields(self) if f.init))


def _config(config: IcpConfig | None, options: dict[str, Any]) -> IcpConfig:
    """``config`` (the defaults when None) with ``options`` applied."""
    if config is None:
        return IcpConfig(**options) if options else _DEFAULT
    if not isinstance(config, IcpConfig):
        raise InvalidInputError(f"config must be a lidar2d.IcpConfig, got {type(config).__name__}")
    return config.replace(**options)


_DEFAULT = IcpConfig()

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

    def translation_axes(self) -> tuple[float, float, tuple[float, float]]:
        """The principal axes of the translational covariance ``covariance[:2, :2]``: its
        eigenvalues ``(small, big)`` (m^2) and the unit eigenvector of the big one, the
        direction the match constrains least (along a corridor). A ratio ``big / small`` in
        the hundreds means the scan pins one direction only."""
        cov = self.covariance
        a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
        # Closed form: LAPACK costs more than the ICP's Python around it for a 2x2.
        half = 0.5 * (a - c)
        root = math.hypot(half, b)
        big = 0.5 * (a + c) + root
        # The small one from the determinant: no cancellation when the two differ a lot.
        small = (a * c - b * b) / big if big > 0.0 else 0.5 * (a + c) - root
        if b == 0.0:
            vec = (1.0, 0.0) if a >= c else (0.0, 1.0)
        else:
            # Of the two equivalent forms, the one whose components do not cancel.
            x, y = (big - c, b) if a >= c else (b, big - a)
            n = math.hypot(x, y)
            vec = (x / n, y / n)
        return small, big, vec


class IcpTarget:
    """A target cloud prepared once for many alignments (its bucket grid, normals and the
    neighbour lists of the nearest-point search).

    Args:
        points: ``(N, 2)`` float64 target points (m), reference frame; finite.
    """

    __slots__ = ("_inner", "points")

    def __init__(self, points: Any) -> None:
        self.points: FloatArray = as_points(points, "target points")
        self.points.setflags(write=False)
        self._inner = _core.IcpTarget(self.points)

    def __len__(self) -> int:
        return len(self._inner)

    @property
    def normals(self) -> FloatArray:
        """``(N, 2)`` unit normals from each point's 5 nearest neighbours; zero rows where the
        neighbourhood is not line-like (point-to-line leaves out source points matched to them)."""
        return self._inner.normals()

    def align(self, source: Any, initial: Any = (0.0, 0.0, 0.0), config: IcpConfig | None = None, **options: Any) -> Alignment:
        """Align ``source`` to this target; see :func:`icp` for the arguments."""
        cfg = _config(config, options)
        # A float64 (N, 2) array goes to the core as is: it copies it and rejects non-finite
        # points itself (naming `source`), which saves the checked copy here.
        if type(source) is np.ndarray and source.dtype == np.float64 and source.ndim == 2 and source.shape[1] == 2:
            src = source
        else:
            src = as_points(source, "source")
        # A float pose goes as is too (the core rejects a non-finite one, naming `initial`).
        if type(initial) is np.ndarray and initial.shape == (3,) and initial.dtype == np.float64:
            x, y, th = initial.tolist()
        elif type(initial) is tuple and len(initial) == 3 and all(type(v) is float for v in initial):
            x, y, th = initial
        else:
            x, y, th = as_pose(initial, "initial").tolist()
        pose, cov, rmse, inliers, iterations, converged = self._inner.align(src, (x, y, th), cfg._native)
        return Alignment(np.array(pose), cov, float(rmse), int(inliers), int(iterations), bool(converged))


def icp(source: Any, target: Any, initial: Any = (0.0, 0.0, 0.0), config: IcpConfig | None = None, **options: Any) -> Alignment:
    """Align ``source`` points to ``target`` points by iterative closest point.

    Args:
        source: ``(N, 2)`` float64 points (m) in the source frame; finite.
        target: ``(M, 2)`` float64 points (m) in the target frame; finite. Pass an
            :class:`IcpTarget` to reuse its grid and normals across calls.
        initial: the guessed pose ``(x, y, theta)`` of the source frame in the target frame.
        config: an :class:`IcpConfig` (default: ``IcpConfig()``).
        **options: settings of :class:`IcpConfig` by name, applied over ``config``
            (``method``, ``kernel``, ``kernel_width``, ``max_correspondence_distance``,
            ``max_iterations``, ``tolerance``, ``coarse_stride``).

    Returns:
        An :class:`Alignment`. With no pair within the gate it stays at ``initial`` with
        ``inliers == 0``, ``rmse == inf`` and ``converged == False``: a failure, not an error.
    """
    tgt = target if isinstance(target, IcpTarget) else IcpTarget(target)
    return tgt.align(source, initial, config, **options)
