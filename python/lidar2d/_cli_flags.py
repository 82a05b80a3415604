"""The flags several commands share, registered by one helper so they mean one thing everywhere.

- ``--out DIR``: the output folder. A missing folder is created; an existing empty one
  (``.`` included) is used as it is.
- ``--force``: replace the content of a non-empty ``--out``; the old content stays until the
  new one is complete (see :func:`lidar2d._atomic.staged_directory`).
- ``--quiet``: no progress bars or progress lines; results and errors still print.
- ``--scenario``: a built-in scenario's name or a scenario TOML file.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_quiet_flag(parser: argparse.ArgumentParser) -> None:
    """Register ``--quiet``."""
    parser.add_argument("--quiet", action="store_true", help="no progress bars or progress lines")


def add_output_flags(parser: argparse.ArgumentParser, *, default: str | None = None) -> None:
    """Register ``--out`` (required unless ``default``), ``--force`` and ``--quiet``."""
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        required=default is None,
        default=None if default is None else Path(default),
        help="output folder, created if missing; an existing empty folder ('.' too) is used"
        + ("" if default is None else f" (default: {default})"),
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace the content of a non-empty DIR (the old content stays until the new one is complete)",
    )
    add_quiet_flag(parser)


def add_scenario_flag(parser: argparse.ArgumentParser) -> None:
    """Register ``--scenario`` (default: the paper's), naming the built-in scenarios."""
    from .sim.scenario import Scenario

    names = ", ".join(Scenario.builtins())
    parser.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|FILE",
        help=f"a built-in scenario ({names}) or a scenario TOML file (default: paper)",
    )
