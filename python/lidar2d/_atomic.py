"""Writing outputs so that an interrupted run leaves no half-written file.

A command writes into a staging directory beside its output directory and renames it into
place when everything is written; single files go through a temporary file and
:func:`os.replace`. Both renames are atomic on POSIX file systems.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from .errors import InvalidInputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then rename it to ``path``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.tmp-", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def check_output_dir(out: str | os.PathLike[str], force: bool) -> Path:
    """Refuse a non-empty existing output directory unless ``force``; return it as a Path."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output path {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InvalidInputError(f"output directory {out} is not empty; pass --force to replace it")
    return out


@contextlib.contextmanager
def staged_directory(out: str | os.PathLike[str], force: bool = False, create: bool = True) -> Iterator[Path]:
    """Yield a fresh staging directory that replaces ``out`` when the block succeeds.

    With ``create=False`` the yielded path, named like ``out``, does not exist yet, for
    writers that make their own directory and name files after it (a rosbag2 writer); the
    block must create it. On any exception (or Ctrl-C) the staging directory is removed and
    ``out`` is untouched.
    """
    out = check_output_dir(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    root = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    os.chmod(root, 0o777 & ~_umask())
    stage = root if create else root / out.name
    try:
        yield stage
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
            os.replace(stage, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(stage, out)
    finally:
        if root.exists():
            shutil.rmtree(root, ignore_errors=True)
