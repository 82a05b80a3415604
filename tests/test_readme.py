"""The README's Python examples run as written (in order, sharing one namespace)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_examples() -> None:
    assert len(_blocks()) >= 3


def test_readme_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, request: pytest.FixtureRequest) -> None:
    monkeypatch.chdir(tmp_path)  # examples write files (paper.npz, map.pgm) into the cwd
    namespace: dict[str, object] = {}
    for block in _blocks():
        if "../shared/data" in block:
            root = request.getfixturevalue("data_root")  # skips when the logs are absent
            block = block.replace("../shared/data", str(root))
        exec(compile(block, str(README), "exec"), namespace)
    assert (tmp_path / "paper.npz").is_file()
