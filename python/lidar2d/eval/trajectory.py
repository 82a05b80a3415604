"""Trajectory errors against ground truth: ATE after an SE(2) alignment, and RPE.

Poses are ``(N, 3)`` ``(x, y, theta)`` (m, m, rad); the estimate and the ground truth are
paired by index (same times).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, integer
from ..errors import InvalidInputError
from ..se2 import between, compose, wrap


@dataclass(frozen=True)
class TrajectoryError:
    """A translational and a rotational error sequence with their summaries.

    Attributes:
        rmse, mean, median, max: of the translational errors (m).
        rotation_rmse: RMSE of the rotational errors (deg).
        translational_errors: ``(K,)`` m; rotational_errors: ``(K,)`` deg.
        alignment: the SE(2) pose ``(x, y, theta)`` applied to the estimate (ATE), or
            ``(0, 0, 0)`` (RPE, or ATE with ``align=False``).
    """

    rmse: float
    mean: float
    median: float
    max: float
    rotation_rmse: float
    translational_errors: FloatArray
    rotational_errors: FloatArray
    alignment: FloatArray


def _pair(estimate: Any, ground_truth: Any) -> tuple[FloatArray, FloatArray]:
    est = as_float_array(estimate, "estimate", 2)
    gt = as_float_array(ground_truth, "ground_truth", 2)
    if est.shape[1] != 3 or est.shape != gt.shape or est.shape[0] == 0:
        raise InvalidInputError(
            f"estimate and ground_truth must both have shape (N, 3), got {est.shape} and {gt.shape}"
        )
    return est, gt


def _result(trans: np.ndarray, rot_rad: np.ndarray, alignment: np.ndarray) -> TrajectoryError:
    rot = np.rad2deg(np.abs(wrap(rot_rad)))
    return TrajectoryError(
        rmse=float(np.sqrt(np.mean(trans**2))),
        mean=float(trans.mean()),
        median=float(np.median(trans)),
        max=float(trans.max()),
        rotation_rmse=float(np.sqrt(np.mean(rot**2))),
        translational_errors=trans,
        rotational_errors=rot,
        alignment=alignment,
    )


def align_se2(estimate: Any, ground_truth: Any) -> FloatArray:
    """The SE(2) pose ``A`` minimising ``sum |A · p_i - q_i|²`` over positions (Umeyama, no scale).

    ``estimate`` and ``ground_truth`` are ``(N, 2)`` or ``(N, 3)`` (only x, y are used).
    """
    p = as_float_array(estimate, "estimate", 2)[:, :2]
    q = as_float_array(ground_truth, "ground_truth", 2)[:, :2]
    mp, mq = p.mean(axis=0), q.mean(axis=0)
    cov = (q - mq).T @ (p - mp)
    # The rotation angle maximising trace(R^T cov) has a closed form in 2-D.
    theta = np.arctan2(cov[1, 0] - cov[0, 1], cov[0, 0] + cov[1, 1])
    c, s = np.cos(theta), np.sin(theta)
    t = mq - np.array([[c, -s], [s, c]]) @ mp
    return np.array([t[0], t[1], theta])


def ate(estimate: Any, ground_truth: Any, *, align: bool = True) -> TrajectoryError:
    """Absolute trajectory error: position error after the best SE(2) alignment (RMSE in m).

    With ``align=False`` the estimate is compared as it is (both in the same world frame).
    """
    est, gt = _pair(estimate, ground_truth)
    a = align_se2(est, gt) if align else np.zeros(3)
    moved = compose(a, est)
    trans = np.hypot(*(moved[:, :2] - gt[:, :2]).T)
    return _result(trans, moved[:, 2] - gt[:, 2], a)


def rpe(estimate: Any, ground_truth: Any, *, delta: int = 1) -> TrajectoryError:
    """Relative pose error over ``delta`` steps: ``(Q_i^-1 Q_{i+d})^-1 (P_i^-1 P_{i+d})``.

    The translational errors (m) are the norms of that error's translation, the rotational
    errors its angle (deg); there are ``N - delta`` of them.
    """
    est, gt = _pair(estimate, ground_truth)
    d = integer(delta, "delta", minimum=1)
    if d >= est.shape[0]:
        raise InvalidInputError(f"delta must be < the number of poses {est.shape[0]}, got {d}")
    e_rel = between(est[:-d], est[d:])
    g_rel = between(gt[:-d], gt[d:])
    err = between(g_rel, e_rel)
    return _result(np.hypot(err[:, 0], err[:, 1]), err[:, 2], np.zeros(3))
