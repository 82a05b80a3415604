"""Benchmark suites: the whole mission pipeline over generated scenes and sensors, on Dask.

:func:`run_suite` runs every ``(kind, sensor, seed)`` of a suite as a task on a
``dask.distributed`` cluster and returns the rows of ``runs.csv``; ``lidar2d benchmark`` is
the same from the command line. Needs the ``distributed`` extra
(``pip install 'lidar2d[distributed]'``).
"""

from .runs import PAPER_RUN, RunSpec, execute
from .suite import STANDARD_KINDS, STANDARD_SEEDS, STANDARD_SENSORS, run_suite, suite_runs
from .summary import METRICS, Metric, summarize

__all__ = [
    "METRICS",
    "PAPER_RUN",
    "STANDARD_KINDS",
    "STANDARD_SEEDS",
    "STANDARD_SENSORS",
    "Metric",
    "RunSpec",
    "execute",
    "run_suite",
    "suite_runs",
    "summarize",
]
