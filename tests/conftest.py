"""Shared fixtures. Tests import the installed ``lidar2d``, never the source tree."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

_REPO = Path(__file__).resolve().parents[1]


def _data_root() -> Path | None:
    env = os.environ.get("LIDAR2D_DATA")
    for cand in ([Path(env)] if env else []) + [_REPO.parent / "shared" / "data"]:
        if cand.is_dir():
            return cand
    return None


@pytest.fixture(scope="session")
def data_root() -> Path:
    """The real data sets (``LIDAR2D_DATA`` or ``../shared/data``); skips when absent."""
    root = _data_root()
    if root is None:
        pytest.skip("real logs not found: set LIDAR2D_DATA or place them in ../shared/data")
    return root


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
