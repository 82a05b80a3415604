"""One meaning per flag: --out, --force and --quiet behave alike in every command."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import pytest

from lidar2d import Scenario
from lidar2d.cli import build_parser, main

OUTPUT_COMMANDS = ("simulate", "slam", "mission")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _flag(parser: argparse.ArgumentParser, name: str) -> argparse.Action | None:
    return next((a for a in parser._actions if name in a.option_strings), None)


def test_every_command_has_quiet_and_output_commands_share_out_and_force() -> None:
    subs = _subparsers()
    assert set(OUTPUT_COMMANDS) <= set(subs)
    for name, sub in subs.items():
        assert _flag(sub, "--quiet") is not None, name
    helps = {(_flag(subs[n], "--force").help, _flag(subs[n], "--quiet").help) for n in OUTPUT_COMMANDS}  # type: ignore[union-attr]
    assert len(helps) == 1, helps  # the same words, hence the same meaning
    assert all(_flag(subs[n], "--out") is not None for n in OUTPUT_COMMANDS)


def test_map_resolution_help_names_both_conventions() -> None:
    help_text = _flag(_subparsers()["slam"], "--map-resolution").help  # type: ignore[union-attr]
    assert "cells per metre" in help_text and "MATLAB" in help_text
    assert "metres per cell" in help_text and "ROS" in help_text


def test_unknown_scenario_lists_the_builtins(capsys) -> None:  # type: ignore[no-untyped-def]
    assert "paper" in Scenario.builtins()
    assert main(["simulate", "--scenario", "nosuch", "--out", "unused", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "unknown scenario 'nosuch'" in err and "paper" in err
    assert not Path("unused").exists()
    with pytest.raises(ValueError, match="built-in scenarios are paper"):
        Scenario.load("missing/dir/scene.toml")
    with pytest.raises(ValueError, match="unknown scenario"):
        Scenario.builtin("nosuch")


def test_simulate_force_replaces_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    out.mkdir()
    (out / "stray.txt").write_text("old")
    argv = ["simulate", "--out", str(out), "--frames", "3", "--quiet"]
    assert main(argv) == 1
    assert (out / "stray.txt").read_text() == "old"  # refused: nothing changed
    assert main([*argv, "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "simulation.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim"]  # no staging left beside


def test_out_dot_in_an_empty_folder_and_with_force(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--out", ".", "--frames", "2", "--quiet"]) == 0
    assert sorted(os.listdir(".")) == ["log.npz", "simulation.png"]
    assert main(["simulate", "--out", ".", "--frames", "3", "--quiet", "--force"]) == 0
    assert sorted(os.listdir(".")) == ["log.npz", "simulation.png"]
    assert Path.cwd() == tmp_path and os.path.samefile(".", tmp_path)  # the shell's folder survives


def _flaser_log(path: Path, scans: int = 12) -> Path:
    """A tiny CARMEN log: a 180-beam sensor in a 3 m x 4 m room, standing still."""
    angles = np.deg2rad(-90.0 + np.arange(180))
    ranges = np.minimum(np.abs(1.5 / np.cos(angles + 1e-9)), np.abs(2.0 / np.sin(angles + 1e-9)))
    body = " ".join(f"{r:.3f}" for r in ranges)
    lines = [f"FLASER 180 {body} 0 0 0 0 0 0 {t * 0.1:.1f} host {t * 0.1:.1f}" for t in range(scans)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_slam_out_dot_writes_into_the_current_folder(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    log = _flaser_log(tmp_path / "room.clf")
    run = tmp_path / "run"
    run.mkdir()
    monkeypatch.chdir(run)
    assert main(["slam", str(log), "--out", ".", "--quiet"]) == 0  # was: ValueError, empty name
    assert {"map.png", "map.pgm", "map.yaml", "trajectory.tum", "graph.g2o", "slam.png"} == set(os.listdir("."))


def test_force_never_deletes_an_input(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    log = _flaser_log(tmp_path / "room.clf")
    assert main(["slam", str(log), "--out", str(tmp_path), "--quiet", "--force"]) == 1
    assert "input" in capsys.readouterr().err
    assert log.exists()


def test_slam_keeps_the_old_quiet_name(tmp_path: Path) -> None:
    log = _flaser_log(tmp_path / "room.clf")
    assert main(["slam", str(log), "--out", str(tmp_path / "o"), "--no-progress"]) == 0


def test_impossible_output_paths_fail_before_the_work(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["simulate", "--out", str(blocker), "--frames", "2", "--quiet"]) == 1
    assert "not a directory" in capsys.readouterr().err
    assert main(["simulate", "--out", str(blocker / "sub"), "--frames", "2", "--quiet"]) == 1
    assert "not a directory" in capsys.readouterr().err
    assert blocker.read_text() == "x"
