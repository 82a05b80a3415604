"""Trajectories paired by timestamp (evo's association) for ATE, RPE and the relations metric."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lidar2d.cli import main
from lidar2d.errors import InvalidInputError
from lidar2d.eval import associate, ate, relations_error, relative_poses, rpe
from lidar2d.io import tum_has_clock, write_tum
from lidar2d.se2 import compose


def _brute_force(te, tr, tol):
    """The association by its definition: every pose of the shorter trajectory claims the
    nearest of the other within tol; of several claims on one pose the nearest (then earlier) wins."""
    swap = len(tr) < len(te)
    short, other = (tr, te) if swap else (te, tr)
    claims = {}
    for i, t in enumerate(short):
        j = int(np.argmin(np.abs(other - t)))
        gap = abs(other[j] - t)
        if gap <= tol and (j not in claims or gap < claims[j][1]):
            claims[j] = (i, gap)
    pairs = sorted((i, j) for j, (i, _) in claims.items())
    return [(j, i) if swap else (i, j) for i, j in pairs]


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 40), m=st.integers(1, 40), tol=st.floats(0.0, 0.3), seed=st.integers(0, 2**31 - 1)
)
def test_associate_matches_its_definition(n, m, tol, seed) -> None:
    rng = np.random.default_rng(seed)
    te = np.cumsum(rng.uniform(0.05, 0.5, n))
    tr = np.cumsum(rng.uniform(0.05, 0.5, m))
    expect = _brute_force(te, tr, tol)
    if not expect:
        with pytest.raises(InvalidInputError, match="no pose pairs"):
            associate(te, tr, max_difference=tol)
        return
    a = associate(te, tr, max_difference=tol)
    assert list(zip(a.estimate.tolist(), a.reference.tolist())) == expect
    assert a.largest_difference <= tol


def _truth(n=1485, dt=0.1):
    t = 1000.0 + dt * np.arange(n)
    poses = np.column_stack([np.cos(0.01 * np.arange(n)) * 5, np.sin(0.01 * np.arange(n)) * 5, 0.01 * np.arange(n)])
    return t, poses


def test_a_sparse_estimate_scores_like_its_poses_by_index(rng) -> None:
    t, gt = _truth()
    keep = np.sort(rng.choice(len(t), 499, replace=False))
    est = compose(gt[keep], rng.normal(0, [0.05, 0.05, 0.01], (499, 3)))
    te = t[keep] + rng.uniform(-0.004, 0.004, 499)  # stamps a few ms off
    by_time = ate(est, gt, estimate_times=te, ground_truth_times=t)
    by_index = ate(est, gt[keep])
    assert by_time.rmse == pytest.approx(by_index.rmse, rel=1e-12)
    assert len(by_time.association) == 499 and by_index.association is None
    r = rpe(est, gt, estimate_times=te, ground_truth_times=t, delta=2)
    assert r.rmse == pytest.approx(rpe(est, gt[keep], delta=2).rmse, rel=1e-12)
    with pytest.raises(InvalidInputError, match="pair them by time"):
        ate(est, gt)
    with pytest.raises(InvalidInputError, match="give both"):
        ate(est, gt, estimate_times=te)


def test_relations_with_a_time_tolerance(rng) -> None:
    t, q = _truth(200)
    pairs = np.column_stack([np.arange(0, 190, 2), np.arange(5, 195, 2)])
    rel = np.column_stack([t[pairs[:, 0]], t[pairs[:, 1]], relative_poses(q[pairs[:, 0]], q[pairs[:, 1]])])
    rel[:10, 0] += 0.05  # ten relations stamped between poses, 0.05 s from the nearest
    full = relations_error(t, q, rel)
    assert full.n == 95 and full.skipped == 0
    tight = relations_error(t, q, rel, max_time_difference=0.01)
    assert tight.n == 85 and tight.skipped == 10 and tight.translation.max < 1e-9
    assert "10 left out" in tight.summary()


def test_cli_pairs_by_timestamp_and_saves_json(rng, tmp_path, capsys) -> None:
    t, gt = _truth()
    keep = np.round(np.linspace(0, len(t) - 1, 499)).astype(int)
    est = compose(gt[keep], np.array([0.1, 0.0, 0.0]))
    write_tum(tmp_path / "est.tum", t[keep], est)
    write_tum(tmp_path / "gt.tum", t, gt)
    out = tmp_path / "res.json"
    assert main(["evaluate", "--trajectory", str(tmp_path / "est.tum"), "--ground-truth", str(tmp_path / "gt.tum"),
                 "--save", str(out)]) == 0
    text = capsys.readouterr().out
    assert "paired by timestamp: 499 of 499 estimated and 1485 ground-truth poses within 0.01 s" in text
    res = json.loads(out.read_text())
    g = res["ground_truth"]
    assert g["paired_by"] == "timestamp" and g["ate"]["pairs"] == 499 and g["poses"] == 1485
    assert g["ate"]["rmse_m"] == pytest.approx(ate(est, gt[keep]).rmse, rel=1e-6)
    # Another clock: nothing pairs, and the error says what the two spans are.
    write_tum(tmp_path / "late.tum", t[keep] + 1e6, est)
    assert main(["evaluate", "--trajectory", str(tmp_path / "late.tum"), "--ground-truth", str(tmp_path / "gt.tum")]) == 1
    assert "no pose pairs within 0.01 s" in capsys.readouterr().err


def test_logs_without_a_clock_say_so(tmp_path, capsys) -> None:
    _, gt = _truth(50)
    idx = np.arange(50, dtype=float)
    write_tum(tmp_path / "est.tum", idx, gt, clock=False)
    write_tum(tmp_path / "gt.tum", idx, gt)
    assert not tum_has_clock(tmp_path / "est.tum") and tum_has_clock(tmp_path / "gt.tum")
    assert main(["evaluate", "--trajectory", str(tmp_path / "est.tum"), "--ground-truth", str(tmp_path / "gt.tum"),
                 "--save", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out
    assert "no clock in its log (t counts scans)" in out and "paired by index: 50 poses" in out
    assert json.loads((tmp_path / "r.json").read_text())["ground_truth"]["paired_by"] == "index"
    write_tum(tmp_path / "short.tum", idx[:40], gt[:40])
    assert main(["evaluate", "--trajectory", str(tmp_path / "est.tum"), "--ground-truth", str(tmp_path / "short.tum")]) == 1
    assert "without a clock poses pair by index" in capsys.readouterr().err
    rel = tmp_path / "r.relations"
    rel.write_text("0 1 0 0 0 0 0 0\n")
    assert main(["evaluate", "--trajectory", str(tmp_path / "est.tum"), "--relations", str(rel)]) == 1
    assert "has no clock" in capsys.readouterr().err


def test_slam_on_a_log_without_a_clock_marks_its_trajectory(data_root, tmp_path, capsys) -> None:
    log = data_root / "dpslam-loop5" / "loop5.log"
    assert main(["slam", str(log), "--out", str(tmp_path / "o"), "--no-progress", "--no-loop-closure"]) == 0
    assert "no clock in the log: trajectory.tum counts scans" in capsys.readouterr().out
    assert not tum_has_clock(tmp_path / "o" / "trajectory.tum")
