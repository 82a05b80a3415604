"""Pairing two trajectories by timestamp, as evo and the TUM benchmark tools do.

Each pose of the shorter trajectory takes the pose of the other nearest in time, when one lies
within ``max_difference`` seconds; a pose of the other is used at most once (the nearer
claim wins), so that a sparse estimate is not scored against one ground-truth pose twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float_array, finite
from ..errors import InvalidInputError

IndexArray = NDArray[np.int64]


@dataclass(frozen=True)
class Association:
    """Matched poses of an estimate and a reference trajectory.

    Attributes:
        estimate: ``(K,)`` indices into the estimate, increasing.
        reference: ``(K,)`` indices into the reference, the pose paired with each.
        max_difference: the tolerance used (s).
        largest_difference: the largest time gap of a matched pair (s).
    """

    estimate: IndexArray
    reference: IndexArray
    max_difference: float
    largest_difference: float

    def __len__(self) -> int:
        return int(self.estimate.shape[0])


def _times(value: Any, name: str) -> np.ndarray:
    t = as_float_array(value, name, 1)
    if t.shape[0] == 0:
        raise InvalidInputError(f"{name} is empty")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise InvalidInputError(f"{name} must increase; entry {k} ({t[k]:.6f} s) follows {t[k - 1]:.6f} s")
    return t


def associate(
    estimate_times: Any, reference_times: Any, *, max_difference: float = 0.01, offset: float = 0.0
) -> Association:
    """Pair poses by time: see the module docstring.

    Args:
        estimate_times, reference_times: ``(N,)`` and ``(M,)`` increasing stamps (s).
        max_difference: the largest time gap of a pair (s; evo's ``t_max_diff``).
        offset: added to the estimate's stamps first (s; evo's ``t_offset``).

    Raises:
        InvalidInputError: stamps that do not increase, or no pair within ``max_difference``.
    """
    te = _times(estimate_times, "estimate times") + finite(offset, "offset")
    tr = _times(reference_times, "reference times")
    tol = finite(max_difference, "max_difference", nonnegative=True)
    swap = tr.shape[0] < te.shape[0]
    short, long_ = (tr, te) if swap else (te, tr)
    k = np.searchsorted(long_, short).clip(1, max(1, long_.shape[0] - 1))
    if long_.shape[0] == 1:
        nearest = np.zeros(short.shape[0], dtype=np.int64)
    else:
        left = np.abs(short - long_[k - 1]) <= np.abs(long_[k] - short)
        nearest = np.where(left, k - 1, k).astype(np.int64)
    gap = np.abs(long_[nearest] - short)
    ok = gap <= tol
    # One claim per pose of the longer trajectory: the nearest (ties: the earlier).
    order = np.lexsort((np.arange(short.shape[0]), gap))
    order = order[ok[order]]
    _, first = np.unique(nearest[order], return_index=True)
    keep = np.sort(order[first])
    if keep.size == 0:
        raise InvalidInputError(
            f"no pose pairs within {tol} s: the estimate spans {te[0]:.3f}-{te[-1]:.3f} s, the reference "
            f"{tr[0]:.3f}-{tr[-1]:.3f} s (another clock? pass an offset, or a larger tolerance)"
        )
    i_short, i_long = keep, nearest[keep]
    est, ref = (i_long, i_short) if swap else (i_short, i_long)
    return Association(est.astype(np.int64), ref.astype(np.int64), tol, float(gap[keep].max()))
