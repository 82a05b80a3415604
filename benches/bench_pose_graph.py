"""Pose-graph optimisation: lidar2d.PoseGraph against GTSAM on the same graphs, one group each.

    pip install -e ".[bench]"          # gtsam
    pytest benches/bench_pose_graph.py --benchmark-only
    pytest benches/bench_pose_graph.py -m accuracy

Graphs: a Manhattan-like world of CSAIL size (a robot walks a 1 m grid for 2000 poses, turning
by +-90 deg at random; odometry edges carry noise sigma 0.05 m, 0.05 m, 0.01 rad; a loop edge
joins a pose to an earlier one on the same grid point at least 20 steps before), and, with the
real logs, the raw CSAIL odometry chain plus one loop edge per benchmark relation. Both
optimisers start from the composed odometry and run Levenberg-Marquardt to convergence
(relative tolerance 1e-9); the timed call is the optimisation alone, each round from a fresh
graph. ``incremental``: the graph grown node by node with an optimisation (at most 5
iterations) every 10 nodes, as SLAM uses it. The accuracy table scores both results on both
cost functions (g2o's chi2 sum and GTSAM's error) and by ATE against the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _common import peer

from lidar2d import PoseGraph
from lidar2d.eval import ate
from lidar2d.se2 import between, compose

SIGMA = np.array([0.05, 0.05, 0.01])
INFO = np.diag(1.0 / SIGMA**2)


def manhattan(nodes: int, seed: int = 0, grid: int = 10, min_gap: int = 20, max_loops: int = 1000):
    """True poses, odometry-composed initial poses and edges ``(i, j, z, kind)``."""
    rng = np.random.default_rng(seed)
    truth = [np.zeros(3)]
    cells = {(0, 0): [0]}
    edges = []
    loops = 0
    for k in range(1, nodes):
        prev = truth[-1]
        # Turn on the spot by 0 or +-90 deg (probabilities 0.6, 0.2, 0.2), then step 1 m;
        # moves leaving the grid are dropped, and a dead end turns the robot around.
        moves = []
        for turn, prob in ((0.0, 0.6), (np.pi / 2, 0.2), (-np.pi / 2, 0.2)):
            c = compose(compose(prev, np.array([0.0, 0.0, turn])), np.array([1.0, 0.0, 0.0]))
            if abs(c[0]) <= grid + 0.5 and abs(c[1]) <= grid + 0.5:
                moves.append((c, prob))
        if moves:
            probs = np.array([m[1] for m in moves])
            cand = moves[int(rng.choice(len(moves), p=probs / probs.sum()))][0]
        else:
            cand = compose(compose(prev, np.array([0.0, 0.0, np.pi])), np.array([1.0, 0.0, 0.0]))
        truth.append(cand)
        cell = (round(cand[0]), round(cand[1]))
        z = between(truth[k - 1], cand) + rng.normal(0, SIGMA)
        edges.append((k - 1, k, z, "odometry"))
        earlier = [i for i in cells.get(cell, []) if k - i >= min_gap]
        if earlier and loops < max_loops:
            i = earlier[int(rng.integers(len(earlier)))]
            zl = between(truth[i], cand) + rng.normal(0, SIGMA)
            edges.append((i, k, zl, "loop"))
            loops += 1
        cells.setdefault(cell, []).append(k)
    init = [np.zeros(3)]
    for _i, _j, z, kind in edges:
        if kind == "odometry":
            init.append(compose(init[-1], z))
    return np.array(truth), np.array(init), edges


def csail_relations(root: Path):
    """A real CSAIL-sized graph: the raw CSAIL odometry chain (1988 poses) plus one loop
    edge per benchmark relation (1172), all with the same information as the synthetic world.
    Returns ``(None, init, edges)`` (no ground truth poses)."""
    from lidar2d.io import read_carmen

    log = read_carmen(root / "mit-csail" / "mit-csail.clf")
    odo = log.odometry
    edges = [(k, k + 1, between(odo[k], odo[k + 1]), "odometry") for k in range(len(odo) - 1)]
    rel = np.loadtxt(root / "mit-csail" / "mit-csail.relations")
    i1 = np.abs(log.times[None, :] - rel[:, 0:1]).argmin(axis=1)
    i2 = np.abs(log.times[None, :] - rel[:, 1:2]).argmin(axis=1)
    for a, b, r in zip(i1, i2, rel):
        if a != b:
            edges.append((int(a), int(b), r[[2, 3, 7]], "loop" if b != a + 1 else "odometry"))
    return None, odo - odo[0], edges


def lidar2d_graph(init, edges) -> PoseGraph:
    g = PoseGraph()
    for p in init:
        g.add_node(p)
    for i, j, z, kind in edges:
        g.add_edge(i, j, z, INFO, kind)
    return g


def gtsam_graph(edges, info):
    gtsam = peer("gtsam")

    graph = gtsam.NonlinearFactorGraph()
    noise = gtsam.noiseModel.Gaussian.Information(info)
    # Node 0 held (almost) fixed, as in lidar2d; its prior contributes ~0 at the optimum.
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(0, 0, 0), gtsam.noiseModel.Isotropic.Sigma(3, 1e-9)))
    for i, j, z, _ in edges:
        graph.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), noise))
    return graph


def gtsam_values(poses):
    gtsam = peer("gtsam")

    v = gtsam.Values()
    for k, p in enumerate(poses):
        v.insert(k, gtsam.Pose2(*p))
    return v


def gtsam_optimize(graph, values):
    gtsam = peer("gtsam")
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    params.setRelativeErrorTol(1e-9)
    params.setAbsoluteErrorTol(1e-12)
    return gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()


def _graph(name: str):
    if name == "manhattan-2000":
        return manhattan(2000)
    from _common import data_root

    root = data_root()
    if not (root / "mit-csail").is_dir():
        pytest.skip("real logs not found: set LIDAR2D_DATA or place them in ../shared/data")
    return csail_relations(root)


GRAPHS = ["manhattan-2000", "csail-relations"]


@pytest.mark.parametrize("graph", GRAPHS)
def test_lidar2d(benchmark, graph: str) -> None:
    benchmark.group = f"pose graph: {graph}"
    _, init, edges = _graph(graph)
    res = benchmark.pedantic(
        lambda g: g.optimize(max_iterations=100),
        setup=lambda: ((lidar2d_graph(init, edges),), {}),
        rounds=7,
    )
    benchmark.extra_info.update(iterations=res.iterations, final_chi2=res.final_error)
    assert res.converged


@pytest.mark.parametrize("graph", GRAPHS)
def test_gtsam(benchmark, graph: str) -> None:
    benchmark.group = f"pose graph: {graph}"
    _, init, edges = _graph(graph)
    graph_g = gtsam_graph(edges, INFO)
    benchmark.pedantic(lambda v: gtsam_optimize(graph_g, v), setup=lambda: ((gtsam_values(init),), {}), rounds=7)


def incremental(init, edges, every: int = 10) -> PoseGraph:
    """SLAM-like use: add the nodes one by one with their edges, optimise every ``every``
    (at most 5 iterations), each new node starting from the current estimate + odometry."""
    by_last: dict[int, list] = {}
    for e in edges:
        by_last.setdefault(max(e[0], e[1]), []).append(e)
    g = PoseGraph()
    g.add_node(init[0])
    last = np.asarray(init[0], dtype=float)
    for k in range(1, len(init)):
        g.add_node(compose(last, between(init[k - 1], init[k])))
        for i, j, z, kind in by_last.get(k, []):
            g.add_edge(i, j, z, INFO, kind)
        if k % every == 0:
            g.optimize(max_iterations=5)
        last = g.poses()[k]
    return g


@pytest.mark.benchmark(group="pose graph: incremental, optimise every 10 nodes")
def test_lidar2d_incremental(benchmark) -> None:
    _, init, edges = manhattan(2000)
    benchmark.pedantic(incremental, args=(init, edges), rounds=3)


@pytest.mark.accuracy
@pytest.mark.parametrize("graph", GRAPHS)
def test_both_costs(table, graph: str) -> None:
    truth, init, edges = _graph(graph)
    g = lidar2d_graph(init, edges)
    res = g.optimize(max_iterations=100)
    ours = g.poses()
    table.row(f"graph {graph}: {len(init)} nodes, {len(edges)} edges ({sum(k == 'loop' for *_, k in edges)} loops)")
    table.row(f"lidar2d: {res.iterations} iterations, chi2 {res.initial_error:.6g} -> {res.final_error:.9g}"
              + (f", ATE {ate(ours, truth).rmse:.4f} m" if truth is not None else ""))
    graph_g = gtsam_graph(edges, INFO)
    result = gtsam_optimize(graph_g, gtsam_values(init))
    theirs = np.array([[result.atPose2(k).x(), result.atPose2(k).y(), result.atPose2(k).theta()] for k in range(len(init))])
    theirs_chi2 = float(np.nansum(lidar2d_graph(theirs, edges).edge_errors()))
    table.row(f"gtsam: chi2 of its result {theirs_chi2:.9g}" + (f", ATE {ate(theirs, truth).rmse:.4f} m" if truth is not None else ""))
    table.row(f"GTSAM error (0.5 sum |Log|^2): lidar2d's result {graph_g.error(gtsam_values(ours)):.9g}, "
              f"GTSAM's result {graph_g.error(gtsam_values(theirs)):.9g}")
    table.row(f"max pose difference: {np.abs(ours[:, :2] - theirs[:, :2]).max():.2e} m")
