"""Run a :class:`~lidar2d.Localizer` over a whole log and summarise what happened."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..scan import Scan
from .localizer import Localization, Localizer


@dataclass(frozen=True)
class LocalizationRun:
    """Every scan's :class:`Localization` and the time its update took.

    Attributes:
        results: one :class:`Localization` per scan.
        latencies: ``(N,)`` wall-clock seconds of each :meth:`Localizer.update`.
        cpu_times: ``(N,)`` CPU seconds of each (robust to a loaded machine).
    """

    results: list[Localization]
    latencies: FloatArray
    cpu_times: FloatArray

    @property
    def statuses(self) -> list[str]:
        """The status of every scan."""
        return [r.status for r in self.results]

    def poses(self) -> FloatArray:
        """``(N, 3)`` poses (world frame), NaN where there was none."""
        return np.array([np.full(3, np.nan) if r.pose is None else r.pose for r in self.results]).reshape(-1, 3)

    def tracking(self) -> np.ndarray:
        """``(N,)`` bool: the scans whose status is ``"tracking"``."""
        return np.array([r.status == "tracking" for r in self.results], dtype=bool)

    def localized_at(self) -> list[int]:
        """The scans at which the localizer (re)gained a trusted pose: the first
        ``"tracking"`` after ``"searching"`` (global (re)localization)."""
        st = self.statuses
        return [i for i in range(len(st)) if st[i] == "tracking" and i > 0 and st[i - 1] == "searching"]

    def lost_at(self) -> list[int]:
        """The scans at which tracking failed: the first ``"lost"`` after ``"tracking"``."""
        st = self.statuses
        return [i for i in range(1, len(st)) if st[i] == "lost" and st[i - 1] == "tracking"]


def run_localizer(
    localizer: Localizer,
    scans: Sequence[Scan],
    odometry: Any = None,
    *,
    progress: bool = False,
    desc: str = "localize",
) -> LocalizationRun:
    """Feed every scan (with its odometry pose, if ``odometry`` ``(N, 3)`` is given) to
    ``localizer`` in order and time each update."""
    from tqdm import tqdm

    odo = None if odometry is None else np.asarray(odometry, dtype=np.float64)
    n = len(scans)
    results: list[Localization] = []
    wall, cpu = np.empty(n), np.empty(n)
    for i in tqdm(range(n), desc=desc, unit="scan", disable=not progress):
        scan = scans[i]
        t0, c0 = time.perf_counter(), time.process_time()
        results.append(localizer.update(scan, None if odo is None else odo[i]))
        wall[i], cpu[i] = time.perf_counter() - t0, time.process_time() - c0
    return LocalizationRun(results, wall, cpu)
