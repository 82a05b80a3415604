"""Shared fixtures of the benchmark suites (pytest-benchmark), kept out of the test run.

    pip install -e ".[bench]"
    pytest benches/ --benchmark-only                      # timings, peers in the same groups
    pytest benches/ --benchmark-only --benchmark-autosave # saved under .benchmarks/
    pytest benches/ --benchmark-only --benchmark-compare  # against the last saved run
    pytest benches/ -m accuracy                           # the accuracy tables (no timing)

A peer that is not installed skips its rows (the reason is in the summary). Benchmarks that
need the real logs find them through ``LIDAR2D_DATA`` or ``../shared/data`` and skip without
them. Accuracy benches print their tables at the end of the run.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _common import TABLES, Table, data_root

import lidar2d


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "accuracy: an accuracy table (run with -m accuracy), not a timing")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # Timings and accuracy tables are separate runs: without -m only the timings run.
    if config.getoption("-m"):
        return
    skip = pytest.mark.skip(reason="an accuracy table: run with -m accuracy")
    for item in items:
        if item.get_closest_marker("accuracy"):
            item.add_marker(skip)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    for title, lines in TABLES:
        terminalreporter.write_sep("-", title)
        for line in lines:
            terminalreporter.write_line(line)


@pytest.fixture
def table(request: pytest.FixtureRequest) -> Iterator[Table]:
    """An accuracy table named after the test."""
    yield Table(request.node.name)


@pytest.fixture(scope="session")
def data() -> Path:
    """The real logs' folder; skips without it."""
    root = data_root()
    if not (root / "mit-csail").is_dir():
        pytest.skip("real logs not found: set LIDAR2D_DATA or place them in ../shared/data")
    return root


@pytest.fixture(scope="session")
def paper_log() -> lidar2d.SimulationLog:
    """The paper's mission (seed 0), simulated once per run."""
    return lidar2d.Simulation(lidar2d.Scenario.paper(), seed=0).run(progress=False)
