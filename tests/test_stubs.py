"""The hand-written stubs of the extension match it (mypy's stubtest, as pydantic-core does)."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_core_stubs_match_the_extension() -> None:
    pytest.importorskip("mypy")
    out = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "lidar2d._core", "--ignore-disjoint-bases"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stdout + out.stderr
