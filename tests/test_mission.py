from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import lidar2d
from lidar2d.mission import run_mission
from lidar2d.mission.result import STAGES


@pytest.fixture(scope="module")
def short_paper() -> lidar2d.Scenario:
    """The paper scenario cut to 240 frames: it still holds the paper's frame 230."""
    return dataclasses.replace(lidar2d.Scenario.paper(), frames=240)


@pytest.fixture(scope="module")
def mission_dir(tmp_path_factory: pytest.TempPathFactory, short_paper: lidar2d.Scenario) -> Path:
    out = tmp_path_factory.mktemp("mission") / "run"
    result = run_mission(short_paper, out=out, progress=False, animation=True)
    assert result.out == out
    return out


def test_mission_writes_every_output(mission_dir: Path) -> None:
    names = {p.name for p in mission_dir.iterdir()}
    expected = {
        "fig4_pose_graph.png",
        "fig5_map.png",
        "fig6_frame230.png",
        "fig8_clustering.png",
        "mission.gif",
        "map.png",
        "map.pgm",
        "map.yaml",
        "graph.g2o",
        "trajectory_slam.tum",
        "trajectory_true.tum",
        "trajectory_odometry.tum",
        "detections.jsonl",
        "tracks.jsonl",
        "metrics.json",
        "report.md",
    }
    assert expected <= names
    assert not [n for n in names if ".tmp" in n or n.endswith(".partial")]
    for png in (n for n in names if n.endswith(".png")):
        assert (mission_dir / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (mission_dir / "mission.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_mission_records_are_consistent(mission_dir: Path) -> None:
    metrics = json.loads((mission_dir / "metrics.json").read_text())
    assert metrics["frames"] == 240
    assert set(STAGES) <= set(metrics["timings_s"])
    lines = (mission_dir / "detections.jsonl").read_text().splitlines()
    assert [json.loads(line)["frame"] for line in lines] == list(range(240))
    tum = np.loadtxt(mission_dir / "trajectory_slam.tum")
    assert tum.shape == (240, 8)
    graph = lidar2d.PoseGraph.read_g2o(mission_dir / "graph.g2o")
    assert len(graph) == metrics["slam"]["keyframes"]
    assert "Table 2" not in (mission_dir / "report.md").read_text()


def test_slam_beats_odometry_on_the_short_mission(mission_dir: Path) -> None:
    s = json.loads((mission_dir / "metrics.json").read_text())["slam"]
    assert s["ate_rmse_m"] < s["odometry_ate_rmse_m"]


def test_existing_output_is_kept_without_force(mission_dir: Path, short_paper: lidar2d.Scenario) -> None:
    before = (mission_dir / "metrics.json").read_bytes()
    with pytest.raises(lidar2d.InvalidInputError, match="--force"):
        run_mission(short_paper, out=mission_dir, progress=False)
    assert (mission_dir / "metrics.json").read_bytes() == before


def test_bad_arguments() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="clustering"):
        run_mission("paper", clustering="dbscan")  # type: ignore[arg-type]
    with pytest.raises(lidar2d.InvalidInputError, match="scenario"):
        run_mission(42)  # type: ignore[arg-type]


def test_cli_mission_on_a_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from importlib import resources

    from lidar2d.cli import main

    text = resources.files("lidar2d.sim").joinpath("scenarios/paper.toml").read_text("utf-8")
    toml = tmp_path / "short.toml"
    toml.write_text(text.replace("frames = 1485", "frames = 60"), encoding="utf-8")
    out = tmp_path / "out"
    argv = ["mission", "--scenario", str(toml), "--out", str(out), "--no-table2", "--no-animation", "--quiet"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["out"] == str(out)
    assert json.loads((out / "metrics.json").read_text())["frames"] == 60
    assert main(argv) == 1  # the output exists: refused without --force
    assert "--force" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0


def test_report_describes_the_scenario_it_ran(tmp_path: Path, mission_dir: Path) -> None:
    paper_report = (mission_dir / "report.md").read_text()
    assert "the paper's experiment: robot 0.10 m/s, 2 pedestrians at 0.30 m/s" in paper_report
    assert "The paper's frames 230 and 700" in paper_report
    d = lidar2d.Scenario.paper().to_dict()
    walker = d["pedestrians"][0]
    d["pedestrians"] = [{**walker, "pose": [1.0 + 0.5 * i, -2.0, 0.0], "speed": 0.5 + 0.1 * i, "behavior": "wander"} for i in range(5)]
    d["frames"], d["name"] = 40, "five walkers"
    result = run_mission(lidar2d.Scenario.from_dict(d), out=tmp_path / "out", progress=False, animation=False)
    report = (result.out / "report.md").read_text()  # type: ignore[operator]
    assert "40 frames of scenario 'five walkers': robot 0.10 m/s, 5 pedestrians at 0.50-0.90 m/s (wander)" in report
    assert "the paper's experiment" not in report and "frames 230 and 700" not in report


def test_table2_runs_beside_the_mission_and_in_process() -> None:
    from lidar2d.mission.run import Table2Runs

    tiny = dataclasses.replace(lidar2d.Scenario.paper(), frames=30)
    rows = {"euclidean", "knn_100", "knn_200"}
    side_by_side = run_mission(tiny, table2=True, workers=2, progress=False, animation=False).table2
    assert side_by_side is not None and side_by_side["processes"] == 2
    in_process = Table2Runs(tiny, tiny.seed, workers=1).table()
    assert in_process["processes"] == 0
    for table in (side_by_side, in_process):
        assert set(table["seconds"]) == set(table["clustering_seconds"]) == rows
        assert all(v > 0 for v in table["seconds"].values())
        assert table["ratio_to_euclidean"]["euclidean"] == 1.0
    with pytest.raises(lidar2d.InvalidInputError, match="euclidean"):
        Table2Runs(tiny, tiny.seed, workers=1, own_euclidean=True).table()
