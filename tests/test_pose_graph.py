"""PoseGraph against closed forms, scipy.optimize.least_squares and g2o files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

import lidar2d
from lidar2d import PoseGraph
from lidar2d.eval import ate, relative_poses
from lidar2d.se2 import compose


def _edge_error(xi, xj, z):
    """g2o's SE(2) edge error, written independently of the Rust code."""
    rel = relative_poses(xi[None], xj[None])[0]
    c, s = np.cos(z[2]), np.sin(z[2])
    dt = rel[:2] - z[:2]
    return np.array([c * dt[0] + s * dt[1], -s * dt[0] + c * dt[1], np.angle(np.exp(1j * (rel[2] - z[2])))])


def _scipy_optimum(g: PoseGraph) -> tuple[np.ndarray, float]:
    _, ends, meas, info, _ = g.edges()
    chol = [np.linalg.cholesky(m) for m in info]
    x0 = g.poses()
    free = ~g.fixed()

    def residuals(v):
        p = x0.copy()
        p[free] = v.reshape(-1, 3)
        return np.concatenate([L.T @ _edge_error(p[i], p[j], z) for (i, j), z, L in zip(ends, meas, chol)])

    sol = least_squares(residuals, x0[free].ravel(), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    p = x0.copy()
    p[free] = sol.x.reshape(-1, 3)
    return p, float(np.sum(sol.fun**2))


def _square_ring(rng, sigma=(0.05, 0.05, 0.02), laps=1):
    """A robot driving a 10 m square: true poses, noisy odometry edges, loop edges at corners."""
    steps = ([(1.0, 0.0, 0.0)] * 9 + [(1.0, 0.0, np.pi / 2)]) * 4 * laps
    truth = [np.zeros(3)]
    for s in steps:
        truth.append(compose(truth[-1], np.array(s)))
    truth = np.array(truth)
    g = PoseGraph()
    odo = [np.zeros(3)]
    info = np.diag(1.0 / np.square(sigma))
    for s in steps:
        z = np.array(s) + rng.normal(0, sigma)
        odo.append(compose(odo[-1], z))
    for p in odo:
        g.add_node(p)
    for k in range(len(steps)):
        z = relative_poses(odo[k][None], odo[k + 1][None])[0]
        g.add_edge(k, k + 1, z, info, "odometry")
    loops = [(0, 40 * lap) for lap in range(1, laps + 1)] + [(10, 50), (20, 60), (30, 70)][: 3 * (laps - 1)]
    for i, j in loops:
        z = relative_poses(truth[i][None], truth[j][None])[0] + rng.normal(0, sigma)
        g.add_edge(i, j, z, info, "loop")
    return g, truth, np.array(odo)


def test_chain_matches_composed_measurements(rng):
    g = PoseGraph()
    g.add_node((1.0, 2.0, 0.5))
    expect = [np.array([1.0, 2.0, 0.5])]
    for k in range(20):
        g.add_node(rng.normal(size=3))
        z = rng.normal(size=3) * [1, 1, 0.5]
        info = np.diag(rng.uniform(1, 100, 3))
        g.add_edge(k, k + 1, z, info)
        expect.append(compose(expect[-1], z))
    res = g.optimize()
    assert res.converged and res.final_error < 1e-16 < res.initial_error
    p = g.poses()
    np.testing.assert_allclose(p[:, :2], np.array(expect)[:, :2], atol=1e-8)
    np.testing.assert_allclose(np.angle(np.exp(1j * (p[:, 2] - np.array(expect)[:, 2]))), 0, atol=1e-8)


def test_two_measurements_information_weighted_mean(rng):
    g = PoseGraph()
    g.add_node((0, 0, 0))
    g.add_node((3, -2, 1))
    theta = 0.7
    t = [np.array([1.0, 0.5]), np.array([1.4, 0.1])]
    blocks = []
    for tk in t:
        a = rng.normal(size=(2, 2))
        blocks.append(a @ a.T + np.eye(2))
        info = np.zeros((3, 3))
        info[:2, :2] = blocks[-1]
        info[2, 2] = 5.0
        g.add_edge(0, 1, (*tk, theta), info, "loop")
    g.optimize()
    # e_t = R_z^T (t - t_k): chi2_k = (t - t_k)^T M_k (t - t_k) with M_k = R_z W_k R_z^T.
    c, s = np.cos(theta), np.sin(theta)
    r = np.array([[c, -s], [s, c]])
    m = [r @ w @ r.T for w in blocks]
    expect = np.linalg.solve(m[0] + m[1], m[0] @ t[0] + m[1] @ t[1])
    np.testing.assert_allclose(g.poses()[1], [*expect, theta], atol=1e-9)


def test_noisy_ring_matches_scipy_and_beats_odometry(rng):
    g, truth, odo = _square_ring(rng, laps=2)
    res = g.optimize()
    assert res.converged and res.final_error < 0.1 * res.initial_error
    ref, ref_error = _scipy_optimum(g)
    assert res.final_error == pytest.approx(ref_error, rel=1e-6)
    np.testing.assert_allclose(g.poses()[:, :2], ref[:, :2], atol=1e-5)
    assert ate(g.poses(), truth).rmse < 0.5 * ate(odo, truth).rmse
    assert np.nansum(g.edge_errors()) == pytest.approx(res.final_error)


def test_bad_loop_edge_robust_kernel(rng):
    g, truth, odo = _square_ring(rng)
    good = ate(odo, truth).rmse
    # A false closure: node 20 (a far corner) claimed to sit 1 m from node 5.
    bad = g.add_edge(5, 20, (1.0, 0.0, 0.0), np.diag([400.0, 400.0, 2500.0]), "loop")
    g2 = g.copy()
    g.optimize()
    assert ate(g.poses(), truth).rmse > 2 * good  # the least-squares estimate is dragged away
    res = g2.optimize(robust_kernel="cauchy", kernel_width=1.0)
    assert res.final_cost < res.final_error
    assert ate(g2.poses(), truth).rmse < good
    errs = g2.edge_errors()
    assert errs[bad] > 100 * np.median(np.delete(errs, bad))
    g2.remove_edge(bad)
    assert g2.num_edges == g.num_edges - 1 and np.isnan(g2.edge_errors()[bad])


def test_copy_is_independent(rng):
    import copy

    g, _, _ = _square_ring(rng)
    h = copy.deepcopy(g)
    before = g.poses()
    h.optimize()
    h.add_edge(0, 5, (1.0, 0.0, 0.0), np.eye(3), "loop")
    np.testing.assert_array_equal(g.poses(), before)
    assert h.num_edges == g.num_edges + 1
    np.testing.assert_array_equal(g.copy().poses(), before)


def test_huber_kernel_also_resists(rng):
    g, truth, odo = _square_ring(rng)
    g.add_edge(5, 20, (1.0, 0.0, 0.0), np.diag([400.0, 400.0, 2500.0]), "loop")
    g.optimize(robust_kernel="huber", kernel_width=1.0)
    assert ate(g.poses(), truth).rmse < 1.5 * ate(odo, truth).rmse


def test_g2o_round_trip(rng, tmp_path):
    g, _, _ = _square_ring(rng)
    g.fix(7)
    g.write_g2o(tmp_path / "g.g2o")
    h = PoseGraph.read_g2o(tmp_path / "g.g2o")
    assert len(h) == len(g) and h.num_edges == g.num_edges
    np.testing.assert_array_equal(h.poses(), g.poses())
    np.testing.assert_array_equal(h.fixed(), g.fixed())
    for a, b in zip(g.edges(), h.edges()):
        np.testing.assert_array_equal(a, b)
    text = (tmp_path / "g.g2o").read_text().splitlines()
    assert text[0].startswith("VERTEX_SE2 0 ") and "FIX 7" in text
    edge = text[len(g)].split()
    assert edge[0] == "EDGE_SE2" and len(edge) == 12


def test_read_g2o_by_hand(tmp_path):
    (tmp_path / "h.g2o").write_text(
        "VERTEX_SE2 10 0 0 0\nVERTEX_SE2 11 1 0 0\nVERTEX_SE2 12 2 0 0\n"
        "EDGE_SE2 10 11 1 0 0 4 1 0 5 0 6\nEDGE_SE2 10 12 2 0 0 1 0 0 1 0 1\n"
    )
    g = PoseGraph.read_g2o(tmp_path / "h.g2o")
    _, ends, _, info, loop = g.edges()
    np.testing.assert_array_equal(ends, [[0, 1], [0, 2]])
    np.testing.assert_array_equal(info[0], [[4, 1, 0], [1, 5, 0], [0, 0, 6]])
    np.testing.assert_array_equal(loop, [False, True])
    (tmp_path / "bad.g2o").write_text("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 5 1 0 0 1 0 0 1 0 1\n")
    with pytest.raises(lidar2d.InvalidInputError, match="line 2"):
        PoseGraph.read_g2o(tmp_path / "bad.g2o")


def test_fix_and_set_pose(rng):
    g, _truth, _ = _square_ring(rng)
    g.set_pose(25, (100.0, 100.0, 0.0))
    g.fix(25)
    g.optimize()
    np.testing.assert_array_equal(g.poses()[25], [100.0, 100.0, 0.0])
    np.testing.assert_array_equal(g.poses()[0], [0.0, 0.0, 0.0])


def test_disconnected_node_stays_put():
    g = PoseGraph()
    g.add_node((0, 0, 0))
    g.add_node((1.5, 0, 0))
    g.add_node((7.0, 7.0, 1.0))
    g.add_edge(0, 1, (1.0, 0, 0), np.eye(3))
    res = g.optimize()
    assert res.converged
    np.testing.assert_allclose(g.poses()[2], [7.0, 7.0, 1.0])
    np.testing.assert_allclose(g.poses()[1], [1.0, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize(
    "call",
    [
        lambda g: g.add_edge(0, 5, (0, 0, 0), np.eye(3)),
        lambda g: g.add_edge(0, 0, (0, 0, 0), np.eye(3)),
        lambda g: g.add_edge(0, 1, (0, 0, np.nan), np.eye(3)),
        lambda g: g.add_edge(0, 1, (0, 0, 0), -np.eye(3)),
        lambda g: g.add_edge(0, 1, (0, 0, 0), [[1, 2, 0], [0, 1, 0], [0, 0, 1]]),
        lambda g: g.add_edge(0, 1, (0, 0, 0), np.eye(2)),
        lambda g: g.add_edge(0, 1, (0, 0, 0), np.eye(3), kind="gps"),
        lambda g: g.add_node((0, np.inf, 0)),
        lambda g: g.optimize(robust_kernel="tukey"),
        lambda g: g.optimize(kernel_width=0),
        lambda g: g.remove_edge(3),
        lambda g: g.fix(9),
    ],
)
def test_bad_input(call):
    g = PoseGraph()
    g.add_node((0, 0, 0))
    g.add_node((1, 0, 0))
    with pytest.raises(lidar2d.InvalidInputError):
        call(g)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 15))
def test_random_graphs_reach_the_scipy_optimum(seed, n, tmp_path_factory):
    rng = np.random.default_rng(seed)
    truth = np.column_stack([rng.normal(0, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    noise = np.array([0.1, 0.1, 0.05])

    def measured(i, j):
        return relative_poses(truth[i][None], truth[j][None])[0] + rng.normal(0, noise)

    g = PoseGraph()
    for p in truth:
        g.add_node(p + rng.normal(0, [0.3, 0.3, 0.2]))
    g.set_pose(0, truth[0])
    for k in range(1, n):
        g.add_edge(k - 1, k, measured(k - 1, k), np.diag(rng.uniform(1, 50, 3)))
    for _ in range(n // 2):
        i, j = (int(v) for v in rng.choice(n, 2, replace=False))
        a = rng.normal(size=(3, 3))
        g.add_edge(i, j, measured(i, j), a @ a.T + np.eye(3), "loop")
    path = tmp_path_factory.mktemp("g2o") / "r.g2o"
    g.write_g2o(path)
    h = PoseGraph.read_g2o(path)
    for a, b in zip(g.edges()[:4], h.edges()[:4]):  # the kind is not stored in g2o
        np.testing.assert_array_equal(a, b)
    res = g.optimize(max_iterations=200)
    assert res.final_error <= res.initial_error
    # Random measurements give several local minima, so scipy starts from our result: it must
    # find no lower cost there (first-order optimality, checked by an independent solver).
    _, ref_error = _scipy_optimum(g)
    assert ref_error >= res.final_error * (1 - 1e-6) - 1e-9
