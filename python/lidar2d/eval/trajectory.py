"""Trajectory errors against ground truth: ATE after an SE(2) alignment, and RPE.

Poses are ``(N, 3)`` ``(x, y, theta)`` (m, m, rad). The estimate and the ground truth are
paired by timestamp when both times are given (:func:`~lidar2d.eval.associate`, as evo does),
else by index (same times).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_points, as_poses, integer
from ..errors import InvalidInputError
from ..se2 import between, compose, wrap
from .associate import Association, associate


@dataclass(frozen=True)
class TrajectoryError:
    """A translational and a rotational error sequence with their summaries.

    Attributes:
        rmse, mean, median, max: of the translational errors (m).
        rotation_rmse: RMSE of the rotational errors (deg).
        translational_errors: ``(K,)`` m; rotational_errors: ``(K,)`` deg.
        alignment: the SE(2) pose ``(x, y, theta)`` applied to the estimate (ATE), or
            ``(0, 0, 0)`` (RPE, or ATE with ``align=False``).
        association: the pose pairs when paired by timestamp, ``None`` when by index.
    """

    rmse: float
    mean: float
    median: float
    max: float
    rotation_rmse: float
    translational_errors: FloatArray
    rotational_errors: FloatArray
    alignment: FloatArray
    association: Association | None = None


def _pair(
    estimate: Any, ground_truth: Any, estimate_times: Any = None, ground_truth_times: Any = None,
    max_time_difference: float = 0.01,
) -> tuple[FloatArray, FloatArray, Association | None]:
    est = as_poses(estimate, "estimate")
    gt = as_poses(ground_truth, "ground_truth")
    if (estimate_times is None) != (ground_truth_times is None):
        raise InvalidInputError("give both estimate_times and ground_truth_times (pair by time) or neither (by index)")
    if estimate_times is not None:
        te = as_float_array(estimate_times, "estimate_times", 1)
        tg = as_float_array(ground_truth_times, "ground_truth_times", 1)
        if te.shape[0] != est.shape[0] or tg.shape[0] != gt.shape[0]:
            raise InvalidInputError(
                f"{te.shape[0]} estimate times for {est.shape[0]} poses, {tg.shape[0]} ground-truth times for {gt.shape[0]}"
            )
        a = associate(te, tg, max_difference=max_time_difference)
        return est[a.estimate], gt[a.reference], a
    if est.shape != gt.shape or est.shape[0] == 0:
        raise InvalidInputError(
            f"estimate and ground_truth must both have shape (N, 3), got {est.shape} and {gt.shape}"
            " (pass estimate_times and ground_truth_times to pair them by time)"
        )
    return est, gt, None


def _result(
    trans: np.ndarray, rot_rad: np.ndarray, alignment: np.ndarray, association: Association | None
) -> TrajectoryError:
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
        association=association,
    )


def _positions(value: Any, name: str) -> FloatArray:
    """``(N, 2)`` positions of ``(N, 2)`` points or ``(N, 3)`` poses."""
    arr = as_float_array(value, name, 2)
    if arr.shape[1] not in (2, 3):
        raise InvalidInputError(f"{name} must have shape (N, 2) or (N, 3), got {arr.shape}")
    return as_points(arr[:, :2], name)


def align_se2(estimate: Any, ground_truth: Any) -> FloatArray:
    """The SE(2) pose ``A`` minimising ``sum |A · p_i - q_i|²`` over positions (Umeyama, no scale).

    ``estimate`` and ``ground_truth`` are ``(N, 2)`` or ``(N, 3)`` (only x, y are used).
    """
    p, q = (_positions(v, name) for v, name in ((estimate, "estimate"), (ground_truth, "ground_truth")))
    if p.shape != q.shape or p.shape[0] == 0:
        raise InvalidInputError(f"estimate and ground_truth must have the same N >= 1 rows, got {p.shape} and {q.shape}")
    mp, mq = p.mean(axis=0), q.mean(axis=0)
    cov = (q - mq).T @ (p - mp)
    # The rotation angle maximising trace(R^T cov) has a closed form in 2-D.
    theta = np.arctan2(cov[1, 0] - cov[0, 1], cov[0, 0] + cov[1, 1])
    c, s = np.cos(theta), np.sin(theta)
    t = mq - np.array([[c, -s], [s, c]]) @ mp
    return np.array([t[0], t[1], theta])


def ate(
    estimate: Any,
    ground_truth: Any,
    *,
    align: bool = True,
    estimate_times: Any = None,
    ground_truth_times: Any = None,
    max_time_difference: float = 0.01,
) -> TrajectoryError:
    """Absolute trajectory error: position error after the best SE(2) alignment (RMSE in m).

    With ``align=False`` the estimate is compared as it is (both in the same world frame).
    With ``estimate_times`` and ``ground_truth_times`` (s) the poses are paired by time within
    ``max_time_difference`` s (see :func:`~lidar2d.eval.associate`), else by index.
    """
    est, gt, pairs = _pair(estimate, ground_truth, estimate_times, ground_truth_times, max_time_difference)
    a = align_se2(est, gt) if align else np.zeros(3)
    moved = compose(a, est)
    trans = np.hypot(*(moved[:, :2] - gt[:, :2]).T)
    return _result(trans, moved[:, 2] - gt[:, 2], a, pairs)


def rpe(
    estimate: Any,
    ground_truth: Any,
    *,
    delta: int = 1,
    estimate_times: Any = None,
    ground_truth_times: Any = None,
    max_time_difference: float = 0.01,
) -> TrajectoryError:
    """Relative pose error over ``delta`` steps: ``(Q_i^-1 Q_{i+d})^-1 (P_i^-1 P_{i+d})``.

    The translational errors (m) are the norms of that error's translation, the rotational
    errors its angle (deg); there are ``N - delta`` of them, ``N`` the number of pose pairs.
    Pairs are made as in :func:`ate`; ``delta`` counts pairs.
    """
    est, gt, pairs = _pair(estimate, ground_truth, estimate_times, ground_truth_times, max_time_difference)
    d = integer(delta, "delta", minimum=1)
    if d >= est.shape[0]:
        raise InvalidInputError(f"delta must be < the number of poses {est.shape[0]}, got {d}")
    e_rel = between(est[:-d], est[d:])
    g_rel = between(gt[:-d], gt[d:])
    err = between(g_rel, e_rel)
    return _result(np.hypot(err[:, 0], err[:, 1]), err[:, 2], np.zeros(3), pairs)
