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


def test_a_signal_after_the_command_ends_it_without_a_traceback() -> None:
    # A signal landing in the interpreter's teardown (here from an atexit hook, as a slow
    # sender's Ctrl-C would) ends the finished command by the signal's default action.
    code = (
        "import atexit, os, signal, time\n"
        "import lidar2d.cli as cli\n"
        "cli.main = lambda argv=None: 0\n"
        "atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(5)))\n"
        "cli.script()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == -2, out
    assert "Traceback" not in out.stderr, out.stderr
