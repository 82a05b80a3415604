"""Writing outputs so that an interrupted run leaves no half-written file.

A command writes into a staging directory and swaps it into its output directory when
everything is written: a new directory is renamed into place; an existing one keeps its
identity (a shell's working directory, a symlink, its permissions) and has its entries
swapped. SIGINT and SIGTERM are held during the swap, so an interrupted command leaves either
the old content or the complete new one. Single files go through a temporary file and
:func:`os.replace`, atomic on POSIX file systems.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from .errors import InvalidInputError

_STAGE_PREFIX = ".lidar2d-partial-"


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


def _is_within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_output_dir(
    out: str | os.PathLike[str], force: bool, inputs: Iterable[str | os.PathLike[str]] = ()
) -> Path:
    """Check before the work that ``out`` can receive a command's outputs; return it as a Path.

    ``out`` may be missing (it is created), an empty directory, or with ``force`` a
    non-empty one whose content is replaced; it must be writable. ``force`` is refused when
    one of ``inputs`` (the files the command reads) lies inside ``out``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output path {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise InvalidInputError(f"output directory {out} is not empty; pass --force to replace its content")
        here = out.resolve()
        for item in inputs:
            if _is_within(Path(item).resolve(), here):
                raise InvalidInputError(f"--force would delete the input {item}, which is inside the output directory {out}")
    existing = out
    while not existing.exists():  # the nearest ancestor that exists will hold the new folders
        existing = existing.parent
    if not existing.is_dir():
        raise InvalidInputError(f"cannot create output directory {out}: {existing} is not a directory")
    try:  # a real probe: permission bits do not stop root, a read-only mount does
        os.rmdir(tempfile.mkdtemp(prefix=".lidar2d-probe-", dir=existing))
    except OSError as exc:
        raise InvalidInputError(f"output directory {out} cannot be written in {existing}: {exc.strerror}") from None
    return out


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the block and deliver them after it.

    Only the main thread can change signal handlers; elsewhere the block runs unprotected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, _frame: pending.append(signum)) for s in held}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for signum in dict.fromkeys(pending):
            signal.raise_signal(signum)


def _swap_in(stage: Path, out: Path, keep: Path) -> None:
    """Replace the content of ``out`` by that of ``stage``; ``keep`` (inside ``out``, holding
    the stage) is left for the caller to remove."""
    trash = Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, suffix=".old", dir=out))
    for entry in list(out.iterdir()):
        if entry not in (keep, trash):
            os.replace(entry, trash / entry.name)
    for entry in list(stage.iterdir()):
        os.replace(entry, out / entry.name)
    shutil.rmtree(trash, ignore_errors=True)  # the new content is complete; a leftover is hidden


@contextlib.contextmanager
def staged_directory(
    out: str | os.PathLike[str],
    force: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    create: bool = True,
) -> Iterator[Path]:
    """Yield a fresh staging directory whose content becomes that of ``out`` when the block succeeds.

    ``out`` is checked by :func:`check_output_dir`. With ``create=False`` the yielded path,
    named like ``out``, does not exist yet, for writers that make their own directory and
    name files after it (a rosbag2 writer); the block must create it. On any exception
    (Ctrl-C and SIGTERM in the CLI included) the staging directory is removed and ``out`` is
    untouched.
    """
    out = check_output_dir(out, force, inputs)
    existed = out.is_dir()
    if not existed:
        out.parent.mkdir(parents=True, exist_ok=True)
    root = Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, dir=out if existed else out.parent))
    os.chmod(root, 0o777 & ~_umask())  # mkdtemp creates 0700; give the usual folder mode
    stage = root if create else root / out.resolve().name
    try:
        yield stage
        # The cleanup shares the swap's hold: a signal landing between two held blocks
        # would abort the cleanup and leave the staging folder behind in ``out``.
        with signals_held():
            if existed:
                _swap_in(stage, out, keep=root)
            else:
                os.replace(stage, out)
            shutil.rmtree(root, ignore_errors=True)
    finally:
        if root.exists():
            with signals_held():
                shutil.rmtree(root, ignore_errors=True)
