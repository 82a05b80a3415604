"""Median wall-clock timing shared by the perception benches."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def timings(fn: Callable[[], Any], repeat: int = 7, min_time: float = 0.05) -> tuple[float, float]:
    """(median, best) seconds per call over ``repeat`` rounds of enough calls to last
    ``min_time``; on a shared machine the best round is the uncontended cost."""
    fn()
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-7)
    number = max(1, int(min_time / one))
    rounds = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        rounds.append((time.perf_counter() - t0) / number)
    rounds.sort()
    return rounds[len(rounds) // 2], rounds[0]


def median_time(fn: Callable[[], Any], repeat: int = 7, min_time: float = 0.05) -> float:
    """Median seconds per call (see :func:`timings`)."""
    return timings(fn, repeat, min_time)[0]


def fmt(seconds: float) -> str:
    """Seconds in a readable unit."""
    if seconds < 1e-3:
        return f"{seconds * 1e6:8.1f} us"
    if seconds < 1:
        return f"{seconds * 1e3:8.2f} ms"
    return f"{seconds:8.3f} s "
