from __future__ import annotations

from pathlib import Path

import pytest

from lidar2d._atomic import staged_directory, write_text
from lidar2d.errors import InvalidInputError


def test_staged_directory_appears_only_on_success(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with pytest.raises(RuntimeError), staged_directory(out) as stage:
        (stage / "half.txt").write_text("partial")
        raise RuntimeError("interrupted")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    with staged_directory(out) as stage:
        write_text(stage / "a.txt", "done")
    assert (out / "a.txt").read_text() == "done"


def test_existing_directory_needs_force(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "old.txt").write_text("keep me")
    with pytest.raises(InvalidInputError, match="--force"), staged_directory(out):
        pass
    assert (out / "old.txt").read_text() == "keep me"
    with staged_directory(out, force=True) as stage:
        write_text(stage / "new.txt", "x")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_write_text_leaves_no_temporary(tmp_path: Path) -> None:
    write_text(tmp_path / "f.txt", "hello")
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_signals_are_held_until_the_block_ends() -> None:
    import signal

    from lidar2d._atomic import signals_held

    done = []
    with pytest.raises(KeyboardInterrupt), signals_held():
        signal.raise_signal(signal.SIGINT)
        done.append("the block ran to its end")
    assert done == ["the block ran to its end"]


def test_replacing_keeps_the_folder_and_leaves_nothing_hidden(tmp_path: Path) -> None:
    out = tmp_path / "run"
    (out / "sub").mkdir(parents=True)
    (out / "sub" / "old.txt").write_text("old")
    (out / ".hidden").write_text("old")
    inode = out.stat().st_ino
    with pytest.raises(RuntimeError), staged_directory(out, force=True) as stage:
        write_text(stage / "new.txt", "new")
        raise RuntimeError("interrupted")
    assert sorted(p.name for p in out.iterdir()) == [".hidden", "sub"]  # the old content, untouched
    with staged_directory(out, force=True) as stage:
        write_text(stage / "new.txt", "new")
    assert [p.name for p in out.iterdir()] == ["new.txt"]
    assert out.stat().st_ino == inode


def test_force_refuses_to_delete_an_input(tmp_path: Path) -> None:
    (tmp_path / "scene.toml").write_text("x")
    with pytest.raises(InvalidInputError, match="delete the input"), staged_directory(
        tmp_path, force=True, inputs=[tmp_path / "scene.toml"]
    ):
        pass
    assert (tmp_path / "scene.toml").exists()


def test_a_signal_during_the_swap_lands_after_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the entries are being swapped: the swap finishes, then the command stops,
    leaving the complete new content (an interrupted command's exit status with new output)."""
    import signal

    from lidar2d import _atomic

    swap = _atomic._swap_in

    def interrupted_swap(stage: Path, out: Path, keep: Path) -> None:
        signal.raise_signal(signal.SIGINT)
        swap(stage, out, keep)

    monkeypatch.setattr(_atomic, "_swap_in", interrupted_swap)
    out = tmp_path / "run"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), staged_directory(out, force=True) as stage:
        write_text(stage / "a.txt", "a")
        write_text(stage / "b.txt", "b")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]
