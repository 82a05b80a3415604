"""Helpers of the benchmark suites: accuracy tables, peers that may be missing, the data folder."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

TABLES: list[tuple[str, list[str]]] = []


class Table:
    """Rows of an accuracy table, printed in the terminal summary of the run."""

    def __init__(self, title: str) -> None:
        self.lines: list[str] = []
        TABLES.append((title, self.lines))

    def row(self, line: str) -> None:
        self.lines.append(line)


def data_root() -> Path:
    """``LIDAR2D_DATA``, or ``../shared/data`` beside the repository."""
    env = os.environ.get("LIDAR2D_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def peer(module: str) -> Any:
    """Import a benchmark peer, or skip the row that needs it."""
    try:
        return __import__(module)
    except Exception as exc:  # open3d's import can fail on a missing system library
        pytest.skip(f"{module} unavailable: {type(exc).__name__}: {exc}")
