"""lidar2d benchmark on a real Dask LocalCluster: a few short runs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from lidar2d import InvalidInputError
from lidar2d.benchmark import RunSpec, run_suite, suite_runs
from lidar2d.cli import main

SMALL = {"kinds": ["room", "office"], "sensors": ["rplidar-a2"], "seeds": 1, "frames": 50, "paper": False}


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """An existing two-worker cluster, reached by its address as --scheduler does."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as c:
        yield c.scheduler_address


def metric_columns(row: dict) -> dict:
    # Everything but what measures time or names the worker process.
    return {k: v for k, v in row.items() if not k.startswith("timings_s.") and k not in ("wall_s", "cpu_s", "worker_pid")}


def test_one_and_two_workers_give_identical_metrics(cluster: str) -> None:
    one = run_suite(**SMALL, workers=1, progress=False)  # a LocalCluster of its own
    two = run_suite(**SMALL, scheduler=cluster, progress=False)
    assert [r["status"] for r in one] == ["ok", "ok"]
    assert [metric_columns(r) for r in one] == [metric_columns(r) for r in two]
    assert "slam.ate_rmse_m" in one[0] and "perception.fit.mota" in one[0] and "scene.pedestrians" in one[0]


def test_failed_run_is_recorded_the_suite_finishes_and_resume_skips_finished_runs(tmp_path: Path, cluster: str) -> None:
    out = tmp_path / "suite"
    runs = [RunSpec("room", "paper", 0, frames=40), RunSpec("hall", "no-such-sensor", 0, frames=40)]
    rows = run_suite(runs=runs, scheduler=cluster, out=out, progress=False)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "sensor must be one of" in rows[1]["error"]
    for name in ("runs.csv", "summary.md", "summary.json", "slam_ate.png", "precision_recall.png", "mota.png"):
        assert (out / name).stat().st_size > 0, name
    with (out / "runs.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [r["run_id"] for r in table] == ["room-paper-000", "hall-no-such-sensor-000"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failures"][0]["run_id"] == "hall-no-such-sensor-000"
    # Mark the finished run: a resumed suite must keep it, not run it again.
    done = out / "runs" / "room-paper-000.json"
    row = json.loads(done.read_text())
    done.write_text(json.dumps({**row, "wall_s": -1.0}))
    again = run_suite(runs=runs, scheduler=cluster, out=out, progress=False)
    assert again[0]["wall_s"] == -1.0  # kept
    assert again[1]["status"] == "error" and again[1]["wall_s"] >= 0  # failed runs are retried


def test_cli_small_suite_and_bad_input_leave_nothing_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cluster: str
) -> None:
    base = ["benchmark", "--kinds", "clutter", "--sensors", "paper", "--seeds", "1", "--frames", "30", "--no-paper",
            "--quiet"]
    out = tmp_path / "cli"
    assert main([*base, "--scheduler", cluster, "--out", str(out)]) == 0
    assert "1 runs (0 failed)" in capsys.readouterr().out
    assert "| clutter | 1 | 0 |" in (out / "summary.md").read_text()
    for i, (bad, match) in enumerate((
        (["--kinds", "castle"], "unknown kind 'castle'"),
        (["--sensors", "kinect"], "unknown sensor 'kinect'"),
        (["--seeds", "-2"], "seeds must be >= 1, got -2"),
        (["--first-seed", "-1"], "first_seed must be >= 0, got -1"),
        (["--frames", "-5"], "frames must be >= 1, got -5"),
        (["--workers", "0"], "workers must be >= 1, got 0"),
        (["--pedestrians", "13"], "pedestrians must be in 0..12, got 13"),
        (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler at tcp://127.0.0.1:9"),
    )):
        target = tmp_path / f"bad{i}"
        assert main([*base, *bad, "--out", str(target)]) == 1
        err = capsys.readouterr().err
        assert match in err, err
        assert not target.exists()


def test_suite_arguments_are_checked_before_anything_runs(tmp_path: Path) -> None:
    assert len(suite_runs()) == 41  # the standard suite: 5 kinds x 2 sensors x 4 seeds + the paper scene
    held_out = suite_runs(seeds=4, first_seed=4, paper=False)  # scenes the standard suite never showed
    assert sorted({r.seed for r in held_out}) == [4, 5, 6, 7] and len(held_out) == 40
    assert not {r.run_id for r in held_out} & {r.run_id for r in suite_runs()}
    (tmp_path / "x").write_text("not a suite")
    with pytest.raises(InvalidInputError, match="holds no benchmark suite"):
        run_suite(**SMALL, out=tmp_path, workers=1)
    with pytest.raises(InvalidInputError, match="not both"):
        run_suite(**SMALL, workers=1, scheduler="tcp://127.0.0.1:9")


def test_a_script_from_stdin_gets_a_clear_error(tmp_path: Path) -> None:
    """Spawned local workers run the calling script again, which stdin cannot give: the
    error says so (instead of Dask's "Nanny failed to start")."""
    script = f"from lidar2d.benchmark import run_suite\nrun_suite(kinds=['room'], sensors=['paper'], seeds=1, frames=20, paper=False, out={str(tmp_path / 'suite')!r}, progress=False)\n"
    done = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "cannot start from a script read from <stdin>" in done.stderr
    assert not (tmp_path / "suite").exists()
