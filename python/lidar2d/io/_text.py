"""Opening text logs, plain or gzip-compressed, and naming a bad line."""

from __future__ import annotations

import gzip
import os
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from ..errors import InvalidInputError


def open_text(path: str | os.PathLike[str]) -> IO[str]:
    """Open ``path`` for reading text; gzip is detected by its magic bytes, not the name."""
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"log file not found: {p}")
    with p.open("rb") as fh:
        magic = fh.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(p, "rt", encoding="ascii", errors="replace")
    return p.open("r", encoding="ascii", errors="replace")


def numbered_lines(path: str | os.PathLike[str]) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line_number, tokens)`` of each non-empty, non-comment (``#``) line, 1-based.

    A truncated or corrupt gzip stream raises :class:`InvalidInputError` naming the file and
    the last line read.
    """
    lineno = 0
    with open_text(path) as fh:
        try:
            for lineno, line in enumerate(fh, start=1):
                tokens = line.split()
                if tokens and not tokens[0].startswith("#"):
                    yield lineno, tokens
        except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
            raise InvalidInputError(
                f"{Path(path).name}: truncated or corrupt gzip data after line {lineno}: {exc}"
            ) from None


class LineError(Exception):
    """A malformed line; the reader turns it into an error naming the file and line."""


def line_error(path: str | os.PathLike[str], lineno: int, msg: str) -> InvalidInputError:
    """The :class:`InvalidInputError` for a malformed line ``lineno`` of ``path``."""
    return InvalidInputError(f"{Path(path).name}: line {lineno}: {msg}")
