"""The ``lidar2d`` command line.

Each area of the library registers its subcommands from a ``commands`` module of its own:
``register(subparsers)`` adds a parser whose ``func(args) -> int`` runs the command.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from typing import Any, NoReturn

from . import __version__
from .errors import InputWarning, Lidar2dError

_COMMAND_MODULES: tuple[str, ...] = (
    "lidar2d.sim.commands",
    "lidar2d.slam.commands",
    "lidar2d.localization.commands",
    "lidar2d.eval.commands",
    "lidar2d.mission.commands",
    "lidar2d.benchmark.commands",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="lidar2d",
        description="2D LIDAR SLAM and multi-object detection for differential-drive robots.",
    )
    parser.add_argument("--version", action="version", version=f"lidar2d {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM as an exception, so that a terminated command cleans up as Ctrl-C does."""


def _raise_terminated(signum: int, _frame: object) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def _swallowed_signals_redelivered() -> Iterator[None]:
    """Send again a Ctrl-C or SIGTERM whose exception Python swallowed.

    Python runs signal handlers between bytecodes of the main thread, also inside weakref
    callbacks and ``__del__`` methods (an import lock's, say), where an exception cannot
    propagate: it goes to :data:`sys.unraisablehook` ("Exception ignored in ...") and the
    command would carry on as if never signalled. A timer thread sends the signal again,
    so that it lands once the callback has returned.
    """
    default = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, KeyboardInterrupt):
            signum = signal.SIGINT
        elif isinstance(exc, Terminated):
            signum = exc.args[0]
        else:
            default(unraisable)
            return
        # 50 ms later: sent at once, it would land inside this hook and be swallowed again.
        timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = default


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``lidar2d`` command line on ``argv`` (default ``sys.argv[1:]``); returns the
    exit code. The console script is :func:`script`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    in_main_thread = threading.current_thread() is threading.main_thread()  # signals need it
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main_thread else None
    with warnings.catch_warnings():
        # Suspect input is the user's business: each warning on one line, no source location.
        warnings.simplefilter("always", InputWarning)
        show = warnings.showwarning

        def show_input_warning(message: Any, category: Any, *rest: Any, **kw: Any) -> None:
            if issubclass(category, InputWarning):
                print(f"lidar2d {args.command}: warning: {message}", file=sys.stderr)
            else:
                show(message, category, *rest, **kw)

        warnings.showwarning = show_input_warning
        try:
            with _swallowed_signals_redelivered():
                return int(args.func(args) or 0)
        except (Lidar2dError, OSError) as exc:
            print(f"lidar2d {args.command}: error: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print(f"lidar2d {args.command}: interrupted", file=sys.stderr)
            return 128 + signal.SIGINT
        except Terminated:
            print(f"lidar2d {args.command}: terminated", file=sys.stderr)
            return 128 + signal.SIGTERM
        finally:
            if in_main_thread:
                signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def script() -> NoReturn:
    """The ``lidar2d`` console script: :func:`main`, then exit with its code.

    Once :func:`main` has returned, its work is done: every output is complete or untouched.
    A Ctrl-C or SIGTERM landing during the interpreter's teardown then ends the process by
    the signal's default action, as in any finished program, rather than as a
    KeyboardInterrupt traceback out of a teardown hook (threading's join, atexit).
    """
    code = main()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    sys.exit(code)


if __name__ == "__main__":
    script()
