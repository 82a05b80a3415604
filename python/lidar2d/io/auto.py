"""``read_log``: pick the reader of a laser log from its content."""

from __future__ import annotations

import os

from ..errors import InvalidInputError
from ._text import numbered_lines
from .breezyslam import read_breezyslam
from .carmen import read_carmen
from .dpslam import read_dpslam
from .laserlog import LaserLog


def read_log(path: str | os.PathLike[str], *, on_error: str = "raise") -> LaserLog:
    """Read a CARMEN, BreezySLAM ``.dat`` or DP-SLAM log, recognised by its first line.

    A first (non-comment) line starting with ``Odometry`` or ``Laser`` is DP-SLAM; one of at
    least 706 integer-like fields is BreezySLAM; anything else is read as CARMEN. ``on_error``
    is passed to the reader (``"raise"`` or ``"skip"`` malformed lines).
    """
    first: list[str] | None = None
    for _, tok in numbered_lines(path):
        first = tok
        break
    if first is None:
        raise InvalidInputError(f"{os.fspath(path)}: empty log")
    if first[0] in ("Odometry", "Laser"):
        return read_dpslam(path, on_error=on_error)
    if len(first) >= 706 and all(t.replace(".", "", 1).lstrip("-").isdigit() for t in first[:24]):
        return read_breezyslam(path, on_error=on_error)
    return read_carmen(path, on_error=on_error)
