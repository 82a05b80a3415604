"""Wall seconds of each stage of a mission command, printed as each one ends."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager


class StageClock:
    """Times the stages of a command; with ``echo``, prints ``stage  seconds`` on stderr
    (beside the progress bars, not in the command's output) as each stage ends.

    Attributes:
        seconds: wall seconds per stage, in the order the stages ran.
        cpu_seconds: CPU seconds of this process (all its threads) per stage.
    """

    def __init__(self, echo: bool) -> None:
        self.echo = echo
        self.seconds: dict[str, float] = {}
        self.cpu_seconds: dict[str, float] = {}
        self._start = time.perf_counter()
        self._cpu = time.process_time()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Times the block as stage ``name`` (added up when it runs again)."""
        t0, c0 = time.perf_counter(), time.process_time()
        yield
        self.add(name, time.perf_counter() - t0, cpu=time.process_time() - c0)

    def add(self, name: str, seconds: float, detail: str = "", cpu: float | None = None) -> None:
        """Records ``seconds`` (and ``cpu`` seconds, when known) for stage ``name`` and
        prints them (with ``detail``)."""
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        if cpu is not None:
            self.cpu_seconds[name] = self.cpu_seconds.get(name, 0.0) + cpu
        if self.echo:
            from tqdm.auto import tqdm

            used = f" (CPU {cpu:6.2f} s)" if cpu is not None else " " * 16
            tqdm.write(f"{name:<15}{seconds:7.2f} s{used}{'  ' + detail if detail else ''}", file=sys.stderr)

    def elapsed(self) -> tuple[float, float]:
        """Wall seconds since the clock was made, and this process's CPU seconds."""
        return time.perf_counter() - self._start, time.process_time() - self._cpu
