"""Suites of runs on a Dask cluster, with resumable output.

Every run is a task on a ``dask.distributed`` cluster: by default a ``LocalCluster`` that the
suite starts and stops itself, one single-threaded worker process per core (the pipeline is
single-threaded Python with Rust calls, so processes, not threads, use the cores); or an
existing cluster given by its scheduler's address. Results do not depend on the number of
workers: a run's seeds come from its identity (:class:`~lidar2d.benchmark.runs.RunSpec`).

Output directory::

    DIR/suite.json        what was asked, the lidar2d version
    DIR/runs/<id>.json    one file per finished run, written as it finishes (resume reads them)
    DIR/runs.csv          one row per run
    DIR/summary.md, summary.json, *.png

Every file is written atomically (temp + rename); bad arguments and an unreachable scheduler
are refused before anything is created.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from .._atomic import staged_directory, write_text
from .._validate import integer
from ..errors import InvalidInputError, Lidar2dError
from ..sim.generate import MAX_PEDESTRIANS, ODOMETRY
from ..sim.layouts import KINDS
from ..sim.sensors import SENSORS
from .runs import PAPER_RUN, RunSpec, execute
from .summary import markdown, summarize

#: The standard suite: every kind, the paper's ideal sensor and a cheap sweeping one
#: (RPLIDAR A2: 2 % dropout, 2 cm noise, a 100 ms sweep), four seeds each: 40 runs of 1500
#: frames, plus the paper scene.
STANDARD_KINDS: tuple[str, ...] = tuple(KINDS)
STANDARD_SENSORS: tuple[str, ...] = ("paper", "rplidar-a2")
STANDARD_SEEDS = 4

#: Columns of runs.csv that come first, in this order; the metrics follow sorted, then timings.
_FIRST = ("run_id", "kind", "sensor", "seed", "frames", "pedestrians", "odometry", "status", "error", "lidar2d",
          "warnings", "first_warning")
_LAST = ("wall_s", "cpu_s", "worker_pid")
_IDENTITY = ("kind", "sensor", "seed", "frames", "pedestrians", "odometry")


def suite_runs(
    kinds: Sequence[str] | None = None,
    sensors: Sequence[str] | None = None,
    seeds: int = STANDARD_SEEDS,
    frames: int | None = None,
    *,
    pedestrians: int | None = None,
    odometry: str = "default",
    paper: bool = True,
    first_seed: int = 0,
) -> list[RunSpec]:
    """The runs of a suite: every ``(kind, sensor, seed)`` with the ``seeds`` seeds from
    ``first_seed`` on, then the paper scene (``paper=True``). ``first_seed=4`` gives scenes
    the standard suite (seeds 0-3) never showed: a check that figures tuned on it hold.
    Arguments are validated, naming the bad value."""
    kinds = list(STANDARD_KINDS if kinds is None else kinds)
    sensors = list(STANDARD_SENSORS if sensors is None else sensors)
    for k in kinds:
        if k not in KINDS:
            raise InvalidInputError(f"unknown kind {k!r}; kinds are {', '.join(KINDS)}")
    for s in sensors:
        if s not in SENSORS:
            raise InvalidInputError(f"unknown sensor {s!r}; sensors are {', '.join(SENSORS)}")
    if not kinds or not sensors:
        raise InvalidInputError("a suite needs at least one kind and one sensor")
    n = integer(seeds, "seeds", minimum=1)
    first = integer(first_seed, "first_seed", minimum=0)
    if frames is not None:
        frames = integer(frames, "frames", minimum=1)
    if pedestrians is not None:
        pedestrians = integer(pedestrians, "pedestrians", minimum=0)
        if pedestrians > MAX_PEDESTRIANS:
            raise InvalidInputError(f"pedestrians must be in 0..{MAX_PEDESTRIANS}, got {pedestrians}")
    if odometry not in ODOMETRY:
        raise InvalidInputError(f"unknown odometry preset {odometry!r}; presets are {', '.join(ODOMETRY)}")
    runs = [RunSpec(k, s, i, frames, pedestrians, odometry) for k in dict.fromkeys(kinds)
            for s in dict.fromkeys(sensors) for i in range(first, first + n)]
    return runs + [PAPER_RUN] if paper else runs


def run_suite(
    kinds: Sequence[str] | None = None,
    sensors: Sequence[str] | None = None,
    seeds: int = STANDARD_SEEDS,
    frames: int | None = None,
    *,
    pedestrians: int | None = None,
    odometry: str = "default",
    paper: bool = True,
    first_seed: int = 0,
    runs: Sequence[RunSpec] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | os.PathLike[str] | None = None,
    force: bool = False,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the mission pipeline on every ``(kind, sensor, seed)`` on a Dask cluster.

    Args:
        kinds, sensors, seeds, frames, pedestrians, odometry, paper, first_seed: the suite, see
            :func:`suite_runs` (default: the standard suite, 5 kinds x 2 sensors x 4 seeds
            and the paper scene).
        runs: an explicit list of runs instead (the arguments above are then unused).
        workers: worker processes of the local cluster (default: one per core).
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``) instead of
            a local cluster; its workers need lidar2d installed.
        out: output directory (see the module doc); an existing suite directory is resumed:
            runs already finished with this lidar2d version are not run again (failed ones
            are). ``None``: nothing is written.
        force: start afresh in ``out``, replacing it once the new suite is complete.
        progress: show a progress bar over runs.

    Returns:
        The rows of ``runs.csv`` (dicts; metrics as numbers, ``None`` where a run has no
        value), one per run in suite order. A run that raised has ``status = "error"`` and its
        ``error``; it does not stop the suite.
    """
    specs = list(runs) if runs is not None else suite_runs(
        kinds, sensors, seeds, frames, pedestrians=pedestrians, odometry=odometry, paper=paper, first_seed=first_seed
    )
    if not specs:
        raise InvalidInputError("the suite has no runs")
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise InvalidInputError("the suite has duplicate runs")
    if workers is not None:
        workers = integer(workers, "workers", minimum=1)
        if scheduler is not None:
            raise InvalidInputError("give workers or scheduler, not both (an existing cluster has its own workers)")
    target = None if out is None else _check_out(Path(out), force)
    with _client(workers, scheduler) as client:
        if target is None:
            return _run(client, specs, None, {}, progress)
        if force:
            with staged_directory(target, force=True) as stage:
                return _run(client, specs, stage, {}, progress)
        target.mkdir(parents=True, exist_ok=True)
        return _run(client, specs, target, _finished(target, specs), progress)


def _check_out(out: Path, force: bool) -> Path:
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output path {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force and not (out / "suite.json").is_file():
        raise InvalidInputError(
            f"output directory {out} is not empty and holds no benchmark suite (no suite.json); "
            "choose another, or pass --force to replace it"
        )
    return out


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """A Dask client of an existing scheduler, or of a local cluster started here."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise Lidar2dError(
            "suites run on Dask: install it with pip install 'lidar2d[distributed]'"
        ) from None
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler:
            raise InvalidInputError(f"scheduler must be an address like tcp://host:8786, got {scheduler!r}")
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise InvalidInputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            yield client
        return
    import dask

    _check_main_importable()
    n = workers or os.cpu_count() or 1
    # One task at a time per single-threaded worker (Dask's default queues a second one on
    # it): a worker that is done takes the next run instead of idling at the suite's end
    # while another still holds two.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}), LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
    ) as cluster, Client(cluster) as client:
        yield client


def _check_main_importable() -> None:
    """Local workers are spawned processes, and a spawned process first runs the calling
    script again (Python's multiprocessing), which a script read from stdin (``python -``)
    cannot do: Dask would fail with "Nanny failed to start". Said plainly instead."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if getattr(main, "__spec__", None) is None and path is not None and not Path(path).is_file():
        raise Lidar2dError(
            f"a local Dask cluster cannot start from a script read from {path}: its worker "
            "processes run the calling script again. Save the script to a file and run that, "
            "or pass scheduler= an existing cluster's address"
        )


def _finished(out: Path, specs: Sequence[RunSpec]) -> dict[str, dict[str, Any]]:
    """Rows of the runs in ``out/runs`` that finished with this lidar2d version and match
    the suite's runs."""
    wanted = {s.run_id: s.identity() for s in specs}
    done = {}
    for path in sorted((out / "runs").glob("*.json")):
        try:
            row = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue  # not ours or unreadable: the run is simply done again
        rid = row.get("run_id")
        if (
            rid in wanted
            and row.get("status") == "ok"
            and row.get("lidar2d") == __version__
            and all(row.get(k) == wanted[rid][k] for k in _IDENTITY)
        ):
            done[rid] = row
    return done


def _run(
    client: Any, specs: list[RunSpec], out: Path | None, done: dict[str, dict[str, Any]], progress: bool
) -> list[dict[str, Any]]:
    from dask.distributed import as_completed
    from tqdm.auto import tqdm

    if out is not None:
        asked = {"lidar2d": __version__, "runs": [s.identity() for s in specs]}
        write_text(out / "suite.json", json.dumps(asked, indent=1) + "\n")
    rows = dict(done)
    todo = [s for s in specs if s.run_id not in done]
    bar = tqdm(total=len(specs), initial=len(done), desc="benchmark", unit="run", disable=not progress)
    failed = 0
    try:
        futures = {client.submit(execute, s, key=f"lidar2d-run-{s.run_id}-{os.getpid()}", pure=False): s for s in todo}
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the worker itself died (memory, signal): record it
                row = {**spec.identity(), "status": "error", "error": f"{type(exc).__name__}: {exc}", "lidar2d": __version__}
            rows[spec.run_id] = row
            failed += row["status"] != "ok"
            if out is not None:
                write_text(out / "runs" / f"{spec.run_id}.json", json.dumps(row, indent=1, default=_json) + "\n")
            bar.update()
            bar.set_postfix(failed=failed, last=spec.run_id)
    finally:
        bar.close()
    ordered = [rows[s.run_id] for s in specs]
    table = _table(ordered)
    if out is not None:
        _write_outputs(table, out)
    return table


def _json(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else str(value)


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    keys = dict.fromkeys(k for r in rows for k in r if k != "traceback")
    middle = sorted(k for k in keys if k not in _FIRST and k not in _LAST)
    timing = [k for k in middle if k.startswith("timings_s.")]
    rest = [k for k in middle if k not in timing]
    return [*(k for k in _FIRST if k in keys), *rest, *timing, *(k for k in _LAST if k in keys)]


def _table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows with the same columns in runs.csv order; missing or non-finite values are None."""
    cols = _columns(rows)

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return [{c: clean(r.get(c)) for c in cols} for r in rows]


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """runs.csv: a header and one line per row (``None`` as an empty cell)."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    return buf.getvalue()


def _write_outputs(rows: list[dict[str, Any]], out: Path) -> None:
    from .plots import write_plots

    summary = summarize(rows)
    write_text(out / "runs.csv", csv_text(rows))
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    write_text(out / "summary.md", markdown(summary))
    write_plots(rows, out)


__all__ = ["STANDARD_KINDS", "STANDARD_SEEDS", "STANDARD_SENSORS", "csv_text", "run_suite", "suite_runs"]
