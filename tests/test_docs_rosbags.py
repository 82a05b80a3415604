"""docs/rosbags.md's Python examples run as written (they read the real bags)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "rosbags.md"


def test_rosbags_doc_examples_run(data_root, tmp_path, monkeypatch) -> None:
    from lidar2d.errors import InputWarning

    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 2
    namespace: dict[str, object] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)  # the real bag's angle_max and timing
        for block in blocks:
            exec(compile(block.replace("../shared/data", str(data_root)), str(DOC), "exec"), namespace)
    assert namespace["real"].odometry_dropped == 65
