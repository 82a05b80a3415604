"""Exceptions raised by lidar2d.

Every error of the library derives from :class:`Lidar2dError`. Bad input raises
:class:`InvalidInputError`, which is also a :class:`ValueError`, so ``except ValueError``
keeps working for callers who do not know this module.
"""

from __future__ import annotations


class Lidar2dError(Exception):
    """Root of every lidar2d exception."""


class InvalidInputError(Lidar2dError, ValueError):
    """An argument, array, file or configuration value is invalid; the message names it."""


class CollisionError(InvalidInputError):
    """A simulated robot drove into a static shape: its scenario's route is not drivable.

    The message names the frame, the time, the robot's pose and the shape (e.g.
    ``world.boxes[1]``)."""


class DegenerateError(Lidar2dError, RuntimeError):
    """A search found nothing for valid input where a result is needed to go on: raised by
    :func:`~lidar2d.sim.generate_scenario` when no drivable route exists.

    Degenerate geometry is not an error: :func:`~lidar2d.icp` reports a failed alignment
    (``converged=False``, ``inliers == 0``), :func:`~lidar2d.match_scan` returns ``None``,
    and an unconstrained direction shows as a large covariance."""


class MissingDependencyError(Lidar2dError, ImportError):
    """An optional dependency is not installed; the message says which extra to install."""


class InputWarning(UserWarning):
    """Input was read, but part of it is suspect; the message says what and what was done."""


__all__ = ["CollisionError", "DegenerateError", "InputWarning", "InvalidInputError", "Lidar2dError", "MissingDependencyError"]
