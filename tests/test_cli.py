from __future__ import annotations

import subprocess
import sys

import lidar2d
from lidar2d.cli import main


def test_version(capsys) -> None:  # type: ignore[no-untyped-def]
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert lidar2d.__version__ in capsys.readouterr().out


def test_no_command_prints_help_and_fails() -> None:
    out = subprocess.run([sys.executable, "-m", "lidar2d.cli"], capture_output=True, text=True)
    assert out.returncode == 2
    assert "usage: lidar2d" in out.stdout
