"""Behaviour fingerprint: hashes of what the pipelines compute, to prove a refactoring changed nothing.

A refactoring step must leave every entry identical (bit for bit: hashes are taken of the
float64 bytes). Run it before the step with ``--save``, after it with ``--check``:

    python tools/fingerprint.py --save /tmp/before.json
    ... refactor ...
    python tools/fingerprint.py --check /tmp/before.json     # exit 1 and a diff on any change

Entries: the paper mission (SLAM trajectory and online poses, every frame's cluster labels,
detections and tracks, the metrics without timings) and, when the real logs are found
(``LIDAR2D_DATA`` or ``../shared/data``), SLAM with default settings on MIT CSAIL, BreezySLAM
exp1 and DP-SLAM loop5 (trajectory hash, loop closures, CSAIL relations score).
``--only mission`` or ``--only logs`` runs one half.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

_TIMING_KEYS = ("timings_s", "table2")


def _digest(*parts: Any) -> str:
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(str(part.dtype).encode())
            h.update(str(part.shape).encode())
            h.update(np.ascontiguousarray(part).tobytes())
        else:
            h.update(repr(part).encode())
    return h.hexdigest()[:16]


def _without_timings(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in _TIMING_KEYS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def _object_state(obj: Any) -> list[Any]:
    """Every public field of a detection or track, arrays as bytes-exact lists."""
    fields = getattr(obj, "__dataclass_fields__", None) or vars(obj)
    out = []
    for name in sorted(fields):
        v = getattr(obj, name)
        out.append((name, np.asarray(v).tolist() if isinstance(v, np.ndarray) else v))
    return out


def mission() -> dict[str, Any]:
    from lidar2d.mission import run_mission

    r = run_mission("paper", progress=False)
    labels = [np.asarray(f.labels) for f in r.perception]
    return {
        "mission.trajectory": _digest(np.asarray(r.trajectory)),
        "mission.online_poses": _digest(np.asarray(r.online_poses)),
        "mission.labels": _digest(*labels),
        "mission.detections": _digest(*[[_object_state(d) for d in f.detections] for f in r.perception]),
        "mission.tracks": _digest(*[[_object_state(t) for t in f.tracks] for f in r.perception]),
        "mission.metrics": _without_timings(r.metrics),
    }


def _data_root() -> Path | None:
    for root in (os.environ.get("LIDAR2D_DATA"), Path(__file__).resolve().parents[2] / "shared" / "data"):
        if root and Path(root).is_dir():
            return Path(root)
    return None


def logs() -> dict[str, Any]:
    from lidar2d import Slam
    from lidar2d.eval import relations_error
    from lidar2d.io import read_breezyslam, read_carmen, read_dpslam
    from lidar2d.slam.commands import run_log

    root = _data_root()
    if root is None:
        print("real logs not found (LIDAR2D_DATA or ../shared/data): skipped", file=sys.stderr)
        return {}
    out: dict[str, Any] = {}
    runs = (
        ("csail", read_carmen, "mit-csail/mit-csail.clf"),
        ("exp1", read_breezyslam, "breezyslam-mines/exp1.dat"),
        ("loop5", read_dpslam, "dpslam-loop5/loop5.log"),
    )
    for name, reader, rel in runs:
        log = reader(root / rel)
        slam = Slam(max_lidar_range=min(18.0, log.max_range))
        run_log(log, slam, progress=False)
        traj = np.asarray(slam.trajectory())
        out[f"{name}.trajectory"] = _digest(traj)
        out[f"{name}.loop_closures"] = len(slam.loop_closures())
        if name == "csail":
            rel_err = relations_error(log.times, traj, root / "mit-csail" / "mit-csail.relations")
            out["csail.relations"] = [rel_err.translation.mean, rel_err.rotation.mean]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--save", type=Path, help="write the fingerprint to this JSON file")
    group.add_argument("--check", type=Path, help="compare with a saved fingerprint; exit 1 on a difference")
    ap.add_argument("--only", choices=("mission", "logs"), help="run one half")
    args = ap.parse_args()

    current: dict[str, Any] = {}
    if args.only in (None, "mission"):
        current.update(mission())
    if args.only in (None, "logs"):
        current.update(logs())
    current = json.loads(json.dumps(current))  # the same normal form as a saved file

    if args.check:
        saved = json.loads(args.check.read_text())
        keys = sorted(k for k in saved.keys() | current.keys() if k in current or args.only is None)
        changed = [k for k in keys if saved.get(k) != current.get(k)]
        for k in changed:
            print(f"CHANGED {k}:\n  before {saved.get(k)!r:.300}\n  after  {current.get(k)!r:.300}")
        print("identical" if not changed else f"{len(changed)} of {len(keys)} entries changed")
        return 1 if changed else 0
    text = json.dumps(current, indent=1, sort_keys=True)
    if args.save:
        args.save.write_text(text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
