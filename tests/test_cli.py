from __future__ import annotations

import signal
import subprocess
import sys

import pytest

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


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_swallowed_by_a_del_method_still_stops_the_command(sig: int) -> None:
    # Python runs the handler inside __del__, where its exception is only reported as
    # "Exception ignored"; the command must stop all the same.
    code = (
        "import argparse, os, time\n"
        "import lidar2d.cli as cli\n"
        "class Dropped:\n"
        "    def __del__(self):\n"
        f"        os.kill(os.getpid(), {int(sig)})\n"
        "        for _ in range(10000): pass\n"
        "def work(args):\n"
        "    Dropped()\n"
        "    time.sleep(20)\n"
        "    return 0\n"
        "class Parser:\n"
        "    def parse_args(self, argv):\n"
        "        return argparse.Namespace(func=work, command='work')\n"
        "cli.build_parser = Parser\n"
        "cli.script()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 128 + sig, out
    assert "Traceback" not in out.stderr and "Exception ignored" not in out.stderr, out.stderr
