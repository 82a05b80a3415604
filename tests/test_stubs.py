"""The hand-written stubs of the extension match it (mypy's stubtest, as pydantic-core does)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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


def test_package_type_checks() -> None:
    # py.typed promises typed code: the package must pass mypy with the stubs above.
    pytest.importorskip("mypy")
    package = Path(__file__).resolve().parents[1] / "python" / "lidar2d"
    if not package.is_dir():
        pytest.skip("the source tree is not beside the tests")
    out = subprocess.run(
        [sys.executable, "-m", "mypy", str(package)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stdout + out.stderr
