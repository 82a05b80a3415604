"""One run of a suite: its identity, the scenario it names, and the row it produces.

A run is a pure function of its :class:`RunSpec`: the scenario is generated from
``(kind, seed)`` and simulated with the scenario's seed, so a run gives the same metrics on
whichever worker, in whichever order. :func:`execute` never raises: a run that fails is a row
with ``status = "error"`` and the error, and the suite goes on.
"""

from __future__ import annotations

import math
import os
import time
import traceback
import warnings
from dataclasses import asdict, dataclass
from typing import Any

from .. import __version__
from ..sim.generate import generate_scenario
from ..sim.planning import path_length
from ..sim.scenario import Scenario

#: The kind of the built-in paper scene in a suite's rows.
PAPER_KIND = "paper"


@dataclass(frozen=True)
class RunSpec:
    """What one run simulates: a generated scenario of ``kind`` seen by ``sensor``, from
    ``seed``, or the paper's own scene (``kind = "paper"``).

    ``frames``, ``pedestrians`` and ``odometry`` are passed to
    :func:`~lidar2d.sim.generate_scenario` (``None``: its defaults).
    """

    kind: str
    sensor: str
    seed: int
    frames: int | None = None
    pedestrians: int | None = None
    odometry: str = "default"

    @property
    def run_id(self) -> str:
        """``"<kind>-<sensor>-<seed>"``, e.g. ``"office-paper-003"``: unique in a suite."""
        return f"{self.kind}-{self.sensor}-{self.seed:03d}"

    def scenario(self) -> Scenario:
        """The scenario this run simulates."""
        if self.kind == PAPER_KIND:
            return Scenario.paper()
        return generate_scenario(
            self.kind,
            self.seed,
            sensor=self.sensor,
            pedestrians=self.pedestrians,
            odometry=self.odometry,
            frames=self.frames,
        )

    def identity(self) -> dict[str, Any]:
        """The columns that identify the run (``None`` written as empty)."""
        return {"run_id": self.run_id, **asdict(self)}


#: The paper's scene as one run of a suite, shown beside the generated scenes.
PAPER_RUN = RunSpec(PAPER_KIND, "paper", 0)

#: Metric keys of ``metrics.json`` that are settings, per-frame details or nested tables,
#: not one number per run.
_SKIP = {"parameters", "paper_frames", "table2", "confusion", "confusion_labels", "scenario"}


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, float | int]:
    """The numbers of a nested metrics dict, keys joined by dots
    (``{"slam": {"ate_rmse_m": x}}`` -> ``{"slam.ate_rmse_m": x}``)."""
    out: dict[str, float | int] = {}
    for key, value in metrics.items():
        if key in _SKIP:
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, bool):
            out[name] = int(value)
        elif isinstance(value, (int, float)):
            out[name] = value
    return out


def scene_columns(sc: Scenario) -> dict[str, Any]:
    """What the scene is: its name, size of the world, robot, sensor and walkers."""
    route = [sc.robot.pose[:2], *sc.robot.waypoints]
    ls = sc.lidar
    return {
        "scene": sc.name,
        "scene.frames": sc.frames,
        "scene.walls": len(sc.world.walls) + sum(len(p) - 1 for p in sc.world.polylines),
        "scene.boxes": len(sc.world.boxes),
        "scene.circles": len(sc.world.circles),
        "scene.pedestrians": len(sc.pedestrians),
        "scene.robot_speed_mps": sc.robot.speed,
        "scene.route_m": round(min(path_length(route), sc.robot.speed * sc.frames * sc.dt), 3),
        "sensor.beams": ls.beams,
        "sensor.fov_deg": round(math.degrees(ls.fov), 3),
        "sensor.max_range_m": ls.max_range,
        "sensor.range_noise_m": ls.range_noise,
        "sensor.dropout": ls.dropout,
        "sensor.sweep_s": round(ls.time_increment * (ls.beams - 1), 6),
    }


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run the mission pipeline (simulation, SLAM, clustering, classification, tracking,
    scoring; no figures) on the run's scenario and return its row. Never raises."""
    from ..mission.run import run_mission

    row: dict[str, Any] = {**spec.identity(), "status": "ok", "error": "", "lidar2d": __version__}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        # The pipeline's warnings (e.g. SLAM falling back on odometry) are counted in the
        # row, not printed by the workers over the suite's progress bar.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sc = spec.scenario()
            row.update(scene_columns(sc))
            result = run_mission(sc, progress=False, animation=False)
            row.update(flatten(result.metrics))
        row["warnings"] = len(caught)
        row["first_warning"] = str(caught[0].message) if caught else ""
    except Exception as exc:  # a failed run is a result: recorded, never raised
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = "".join(traceback.format_exception(exc)[-3:])[-2000:]
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    # CPU time of the worker process: what the run costs on an idle core, whatever the load.
    row["cpu_s"] = round(time.process_time() - c0, 3)
    row["worker_pid"] = os.getpid()
    return row


__all__ = ["PAPER_RUN", "RunSpec", "execute", "flatten", "scene_columns"]
