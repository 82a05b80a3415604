"""SE(2) pose graph with sparse Levenberg-Marquardt optimization (Rust core).

Nodes are robot poses ``(x, y, theta)`` in the world frame (m, m, rad). An edge ``i -> j``
holds a measured relative pose ``z = T_i^-1 T_j`` ``(dx, dy, dtheta)`` in the frame of node
``i`` and a 3x3 symmetric positive-definite information matrix (inverse covariance, in the
same order). The edge error is g2o's: ``e = (R_z^T (R_i^T (t_j - t_i) - t_z),
wrap(theta_j - theta_i - theta_z))``, its cost ``chi2 = e^T Omega e``. Optimization steps
move each pose on SE(2) (``X <- X Exp(delta)``, ``delta`` in the node's frame). Files in the
g2o text format (``VERTEX_SE2``, ``EDGE_SE2`` with the upper triangle of the information,
``FIX``) are read and written, so graphs compare with g2o and GTSAM.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from .._validate import FloatArray, as_float_array, as_pose, finite, integer
from ..errors import InvalidInputError
from ..io._text import line_error, numbered_lines

_KINDS = ("odometry", "loop")
_KERNELS = ("cauchy", "huber", None)


@dataclass(frozen=True)
class OptimizationResult:
    """What :meth:`PoseGraph.optimize` did.

    Attributes:
        initial_error, final_error: ``sum chi2`` over the edges before and after (no kernel;
            note GTSAM's ``error()`` is half of this).
        initial_cost, final_cost: the robustified ``sum rho(chi2)`` that was minimized
            (equal to the errors without a kernel).
        iterations: linearizations performed.
        converged: a stopping criterion was met before ``max_iterations``.
    """

    initial_error: float
    final_error: float
    initial_cost: float
    final_cost: float
    iterations: int
    converged: bool


def _information(value: Any) -> list[list[float]]:
    info = as_float_array(value, "information", 2)
    if info.shape != (3, 3):
        raise InvalidInputError(f"information must be 3x3, got shape {info.shape}")
    return info.tolist()


class PoseGraph:
    """An SE(2) pose graph; node 0 is fixed (it anchors the world frame).

    ``len(g)`` is the number of nodes, ``g.num_edges`` the number of edges not removed.
    Edge ids are stable: :meth:`remove_edge` leaves a hole, and :meth:`edge_errors` is
    indexed by edge id with NaN for removed edges.
    """

    def __init__(self) -> None:
        self._inner = _core.PoseGraph()

    def __len__(self) -> int:
        return len(self._inner)

    def copy(self) -> PoseGraph:
        """An independent copy, e.g. to try a loop closure and keep the old graph to go back to."""
        g = PoseGraph.__new__(PoseGraph)
        g._inner = self._inner.copy()
        return g

    __copy__ = copy

    def __deepcopy__(self, memo: dict[int, Any]) -> PoseGraph:
        return self.copy()

    def __repr__(self) -> str:
        return f"PoseGraph(nodes={len(self)}, edges={self.num_edges})"

    @property
    def num_edges(self) -> int:
        """Number of edges not removed."""
        return int(self._inner.num_edges)

    def _node(self, i: Any, name: str) -> int:
        k = integer(i, name, minimum=0)
        if k >= len(self):
            raise InvalidInputError(f"{name} = {k} is not a node id (the graph has {len(self)} nodes)")
        return k

    def add_node(self, pose: Any) -> int:
        """Add a node at ``pose`` ``(x, y, theta)`` (world frame) and return its id."""
        return int(self._inner.add_node(as_pose(pose).tolist()))

    def set_pose(self, i: int, pose: Any) -> None:
        """Move node ``i`` to ``pose`` (world frame), e.g. an initial guess."""
        self._inner.set_pose(self._node(i, "i"), as_pose(pose).tolist())

    def fix(self, i: int) -> None:
        """Hold node ``i`` fixed during optimization (node 0 always is)."""
        self._inner.fix(self._node(i, "i"))

    def add_edge(
        self, i: int, j: int, measurement: Any, information: Any, kind: str = "odometry"
    ) -> int:
        """Add the constraint ``T_i^-1 T_j = measurement`` and return the edge id.

        Args:
            i, j: node ids, different.
            measurement: ``(dx, dy, dtheta)`` (m, m, rad), node ``j`` in the frame of node ``i``.
            information: 3x3 symmetric positive-definite inverse covariance of the measurement.
            kind: ``"odometry"`` or ``"loop"`` (a loop closure); bookkeeping only.
        """
        if kind not in _KINDS:
            raise InvalidInputError(f"kind must be 'odometry' or 'loop', got {kind!r}")
        return int(
            self._inner.add_edge(
                self._node(i, "i"),
                self._node(j, "j"),
                as_pose(measurement, "measurement").tolist(),
                _information(information),
                kind,
            )
        )

    def _add_trusted_edge(self, i: int, j: int, measurement: list[float], information: list[list[float]]) -> int:
        """:meth:`add_edge` of an odometry edge whose ids and values SLAM computed itself
        (valid nodes, finite, 3x3), without checking them again; the core still refuses
        what it cannot take."""
        return int(self._inner.add_edge(i, j, measurement, information, "odometry"))

    def remove_edge(self, e: int) -> None:
        """Remove edge ``e`` (e.g. roll back a loop closure); its id is not reused."""
        self._inner.remove_edge(integer(e, "e", minimum=0))

    def optimize(
        self,
        max_iterations: int = 100,
        robust_kernel: str | None = None,
        kernel_width: float = 1.0,
        relative_tolerance: float = 1e-9,
    ) -> OptimizationResult:
        """Levenberg-Marquardt on ``sum rho(chi2)``; moves the free nodes in place.

        Args:
            max_iterations: upper bound on linearizations.
            robust_kernel: ``None``, ``"huber"`` or ``"cauchy"``, applied to every edge by
                iteratively reweighted least squares.
            kernel_width: the kernel's ``delta`` in units of the Mahalanobis distance
                ``sqrt(chi2)`` (Huber: quadratic up to ``delta``; Cauchy:
                ``rho = delta^2 ln(1 + chi2 / delta^2)``).
            relative_tolerance: stop when a step lowers the cost by less than this fraction.
        """
        if robust_kernel not in _KERNELS:
            raise InvalidInputError(
                f"robust_kernel must be 'cauchy', 'huber' or None, got {robust_kernel!r}"
            )
        out = self._inner.optimize(
            integer(max_iterations, "max_iterations", minimum=1),
            robust_kernel,
            finite(kernel_width, "kernel_width", positive=True),
            finite(relative_tolerance, "relative_tolerance", nonnegative=True),
        )
        return OptimizationResult(*out)

    def poses(self) -> FloatArray:
        """``(N, 3)`` node poses ``(x, y, theta)`` in the world frame (a fresh array)."""
        return self._inner.poses()

    def fixed(self) -> np.ndarray:
        """``(N,)`` bool: which nodes are held fixed."""
        return self._inner.fixed()

    def edge_errors(self) -> FloatArray:
        """``chi2 = e^T Omega e`` of each edge at the current poses, by edge id (NaN: removed)."""
        return self._inner.edge_errors()

    def edges(self) -> tuple[np.ndarray, np.ndarray, FloatArray, FloatArray, np.ndarray]:
        """The edges not removed: ``(ids (M,), ends (M, 2) [i, j], measurements (M, 3),
        information (M, 3, 3), is_loop (M,) bool)``."""
        return self._inner.edges()

    def write_g2o(self, path: str | os.PathLike[str]) -> None:
        """Write the graph in g2o text format (VERTEX_SE2, EDGE_SE2, FIX for fixed nodes).

        The edge kind is not part of the format; :meth:`read_g2o` infers it.
        """
        _, ends, meas, info, _ = self.edges()
        upper = info[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        with Path(path).open("w", encoding="ascii") as fh:
            for k, p in enumerate(self.poses()):
                fh.write(f"VERTEX_SE2 {k} {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")
            for (i, j), z, u in zip(ends, meas, upper):
                vals = " ".join(f"{v:.17g}" for v in (*z, *u))
                fh.write(f"EDGE_SE2 {i} {j} {vals}\n")
            for f in np.flatnonzero(self.fixed()):
                fh.write(f"FIX {f}\n")

    @classmethod
    def read_g2o(cls, path: str | os.PathLike[str]) -> PoseGraph:
        """Read a g2o file with VERTEX_SE2 / EDGE_SE2 (and optional FIX) lines.

        Vertex ids are mapped to node ids in order of appearance (the identity for files
        numbered 0, 1, 2, ...). An edge between consecutive node ids is of kind
        ``"odometry"``, any other ``"loop"``. The first vertex is fixed, as are FIX'ed ones.
        Other line types are ignored; a malformed line raises naming it.
        """
        g = cls()
        ids: dict[int, int] = {}
        edges: list[tuple[int, int, int, list[float]]] = []
        fixed: list[tuple[int, int]] = []
        for lineno, tok in numbered_lines(path):
            try:
                if tok[0] == "VERTEX_SE2":
                    if len(tok) != 5:
                        raise ValueError(f"VERTEX_SE2 needs 5 fields, got {len(tok)}")
                    vid = int(tok[1])
                    if vid in ids:
                        raise ValueError(f"vertex {vid} defined twice")
                    ids[vid] = g.add_node([float(v) for v in tok[2:5]])
                elif tok[0] == "EDGE_SE2":
                    if len(tok) != 12:
                        raise ValueError(f"EDGE_SE2 needs 12 fields, got {len(tok)}")
                    edges.append((lineno, int(tok[1]), int(tok[2]), [float(v) for v in tok[3:12]]))
                elif tok[0] == "FIX":
                    fixed.extend((lineno, int(v)) for v in tok[1:])
            except (ValueError, InvalidInputError) as exc:
                raise line_error(path, lineno, str(exc)) from None
        for lineno, a, b, v in edges:
            try:
                if a not in ids or b not in ids:
                    raise ValueError(f"edge between unknown vertices {a} and {b}")
                i, j = ids[a], ids[b]
                u = v[3:]
                info = [[u[0], u[1], u[2]], [u[1], u[3], u[4]], [u[2], u[4], u[5]]]
                g.add_edge(i, j, v[:3], info, "odometry" if j == i + 1 else "loop")
            except (ValueError, InvalidInputError) as exc:
                raise line_error(path, lineno, str(exc)) from None
        for lineno, vid in fixed:
            if vid not in ids:
                raise line_error(path, lineno, f"FIX of unknown vertex {vid}")
            g.fix(ids[vid])
        return g
