"""Relations metric, ATE and RPE against closed forms, scipy and the real CSAIL odometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import lidar2d
from lidar2d.cli import main
from lidar2d.eval import align_se2, ate, read_relations, relations_error, relative_poses, rpe
from lidar2d.io import write_tum
from lidar2d.se2 import compose


def _trajectory(rng, n=200):
    steps = np.column_stack([rng.uniform(0.1, 0.3, n), rng.normal(0, 0.02, n), rng.normal(0, 0.1, n)])
    poses = [np.zeros(3)]
    for s in steps[1:]:
        poses.append(compose(poses[-1], s))
    return np.arange(n) * 0.25 + 1e9, np.array(poses)


def _relations(times, poses, pairs):
    rel = relative_poses(poses[pairs[:, 0]], poses[pairs[:, 1]])
    return np.column_stack([times[pairs[:, 0]], times[pairs[:, 1]], rel])


def test_identical_trajectory_scores_zero(rng):
    t, q = _trajectory(rng)
    pairs = rng.integers(0, len(t), (300, 2))
    r = relations_error(t, q, _relations(t, q, pairs))
    assert r.n == 300 and r.max_time_offset == 0
    assert r.translation.max < 1e-12 and r.rotation.max < 1e-10


def test_invariant_to_a_global_transform(rng):
    t, q = _trajectory(rng)
    pairs = rng.integers(0, len(t), (100, 2))
    moved = compose(np.array([5.0, -3.0, 2.0]), q)
    r = relations_error(t, moved, _relations(t, q, pairs))
    assert r.translation.max < 1e-9 and r.rotation.max < 1e-8


def test_known_perturbation_closed_form(rng):
    t, q = _trajectory(rng)
    pairs = np.column_stack([np.arange(0, 200, 2), np.arange(1, 200, 2)])
    offsets = np.column_stack([rng.normal(0, 0.1, 100), rng.normal(0, 0.1, 100), rng.normal(0, 0.05, 100)])
    est = q.copy()
    est[1::2] = compose(q[1::2], offsets)
    # Jitter the estimate's clock by less than half a step: nearest-in-time still pairs right.
    jitter = rng.uniform(-0.1, 0.1, len(t))
    r = relations_error(t + jitter, est, _relations(t, q, pairs))
    trans = np.hypot(offsets[:, 0], offsets[:, 1])
    rot = np.rad2deg(np.abs(offsets[:, 2]))
    np.testing.assert_allclose(r.translational_errors, trans, atol=1e-12)
    np.testing.assert_allclose(r.rotational_errors, rot, atol=1e-9)
    assert r.translation.mean == pytest.approx(trans.mean())
    assert r.translation.std == pytest.approx(np.std(trans, ddof=1))
    assert r.rotation_sq.mean == pytest.approx(np.mean(rot**2))
    assert r.rotation.max == pytest.approx(rot.max()) and r.translation.min == pytest.approx(trans.min())
    assert r.max_time_offset == pytest.approx(np.abs(jitter).max())


def test_relations_file_matches_array(rng, tmp_path):
    t, q = _trajectory(rng)
    rel = _relations(t, q, rng.integers(0, len(t), (50, 2)))
    path = tmp_path / "x.relations"
    with path.open("w") as fh:
        fh.write("# comment\n")
        for a, b, x, y, th in rel:
            fh.write(f"{a:.6f} {b:.6f} {x:.9f} {y:.9f} 0 0 0 {th:.9f}\n")
    np.testing.assert_allclose(read_relations(path), rel, atol=1e-6)
    noisy = q + rng.normal(0, 0.01, q.shape)
    a, b = relations_error(t, noisy, path), relations_error(t, noisy, rel)
    assert a.translation.mean == pytest.approx(b.translation.mean, abs=1e-8)
    path.write_text("1 2 3\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 1"):
        read_relations(path)


def test_real_csail_odometry(data_root):
    from lidar2d.io import read_carmen

    log = read_carmen(data_root / "mit-csail" / "mit-csail.clf")
    path = data_root / "mit-csail" / "mit-csail.relations"
    r = relations_error(log.times, log.odometry, path)
    rel = read_relations(path)
    assert r.n == len(rel) == 1172 and r.max_time_offset <= 5.3e-6
    short = rel[:, 1] - rel[:, 0] <= 1.0
    # FORMAT.md: over relations of at most 1 s the raw odometry reproduces x, y (median 0).
    assert np.median(r.translational_errors[short]) < 1e-3
    # Over long relations the raw odometry drifts: the benchmark is not trivial.
    assert r.translational_errors[~short].mean() > 10 * r.translational_errors[short].mean()


def test_align_se2_matches_scipy(rng):
    p = rng.normal(size=(60, 2)) * 5
    q = compose(np.array([1.0, 2.0, 0.7]), np.column_stack([p, np.zeros(60)]))[:, :2]
    q += rng.normal(0, 0.05, q.shape)
    a = align_se2(p, q)
    pc, qc = p - p.mean(0), q - q.mean(0)
    rot, _ = Rotation.align_vectors(np.column_stack([qc, np.zeros(60)]), np.column_stack([pc, np.zeros(60)]))
    assert a[2] == pytest.approx(rot.as_euler("xyz")[2], abs=1e-9)


def test_ate_closed_forms(rng):
    _, q = _trajectory(rng)
    a = np.array([3.0, -1.0, 1.2])
    moved = compose(a, q)
    res = ate(moved, q)
    assert res.rmse < 1e-9 and res.rotation_rmse < 1e-7
    np.testing.assert_allclose(compose(res.alignment, a), 0, atol=1e-9)
    noise = rng.normal(0, 0.02, (len(q), 2))
    noisy = q.copy()
    noisy[:, :2] += noise
    unaligned = ate(noisy, q, align=False)
    assert unaligned.rmse == pytest.approx(np.sqrt(np.mean(np.sum(noise**2, axis=1))))
    assert ate(noisy, q).rmse <= unaligned.rmse + 1e-12


def test_rpe_closed_form(rng):
    _, q = _trajectory(rng)
    b = np.array([0.03, -0.04, 0.01])
    est = [q[0]]
    for i in range(len(q) - 1):
        est.append(compose(est[-1], compose(relative_poses(q[i : i + 1], q[i + 1 : i + 2])[0], b)))
    res = rpe(np.array(est), q)
    np.testing.assert_allclose(res.translational_errors, 0.05, atol=1e-9)
    np.testing.assert_allclose(res.rotational_errors, np.rad2deg(0.01), atol=1e-7)
    assert rpe(compose(np.array([1, 2, 3.0]), q), q, delta=5).rmse < 1e-9
    with pytest.raises(lidar2d.InvalidInputError, match="delta"):
        rpe(q, q, delta=len(q))


def test_cli_evaluate(rng, tmp_path, capsys):
    t, q = _trajectory(rng)
    pairs = np.column_stack([np.arange(0, 200, 2), np.arange(1, 200, 2)])
    rel = _relations(t, q, pairs)
    rel_path = tmp_path / "r.relations"
    np.savetxt(rel_path, np.column_stack([rel[:, :4], np.zeros((100, 3)), rel[:, 4]]), fmt="%.9f")
    est = q.copy()
    est[1::2] = compose(q[1::2], np.array([0.3, 0.4, 0.0]))
    write_tum(tmp_path / "est.tum", t, est)
    write_tum(tmp_path / "gt.tum", t, q)
    code = main(["evaluate", "--trajectory", str(tmp_path / "est.tum"), "--relations", str(rel_path),
                 "--ground-truth", str(tmp_path / "gt.tum")])
    out = capsys.readouterr().out
    assert code == 0
    assert "translational (m)      0.500000" in out
    assert "ATE" in out and "RPE" in out


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-50, 50), y=st.floats(-50, 50), th=st.floats(-np.pi, np.pi),
    seed=st.integers(0, 2**31 - 1),
)
def test_relations_error_ignores_the_world_frame(x, y, th, seed):
    rng = np.random.default_rng(seed)
    t, q = _trajectory(rng, n=40)
    noisy = q + rng.normal(0, [0.05, 0.05, 0.01], q.shape)
    rel = _relations(t, q, rng.integers(0, 40, (30, 2)))
    a = relations_error(t, noisy, rel)
    b = relations_error(t, compose(np.array([x, y, th]), noisy), rel)
    np.testing.assert_allclose(b.translational_errors, a.translational_errors, atol=1e-9)
    np.testing.assert_allclose(b.rotational_errors, a.rotational_errors, atol=1e-7)


def test_keyframes_plus_odometry_score_like_the_full_trajectory(rng):
    t, q = _trajectory(rng)
    pairs = rng.integers(0, len(t), (200, 2))
    rel = _relations(t, q, pairs)
    # Odometry in its own frame, exact increments; the estimate keeps every 5th pose only.
    odo = compose(np.array([3.0, 1.0, -0.5]), q)
    full = relations_error(t, q, rel)
    keys = relations_error(t[::5], q[::5], rel, odometry=(t, odo))
    assert keys.translation.max < 1e-9 and full.translation.max < 1e-9
    noisy = q + rng.normal(0, 0.02, q.shape)
    a = relations_error(t, noisy, rel)
    b = relations_error(t[::5], noisy[::5], rel, odometry=(t, odo))
    c = relations_error(t[::5], noisy[::5], rel)
    assert b.translation.mean < c.translation.mean  # the correction helps
    assert a.n == b.n == 200
    with pytest.raises(lidar2d.InvalidInputError, match="odometry"):
        relations_error(t, q, rel, odometry=(t[:1], odo[:1]))
