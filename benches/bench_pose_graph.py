"""Pose-graph optimization: lidar2d.PoseGraph against GTSAM on the same synthetic graph.

The graph is a Manhattan-like world of CSAIL size: a robot walks a 1 m grid for 2000 poses
(turning by +-90 deg at random), odometry edges carry noise (sigma 0.05 m, 0.05 m, 0.01 rad),
and a loop edge joins a pose to the earliest pose on the same grid point when at least 20 steps
lie between them. Both optimizers start from the composed odometry, run Levenberg-Marquardt
to convergence, and are scored on both cost functions (g2o's chi2 sum and GTSAM's error).

    python benches/bench_pose_graph.py [--nodes 2000] [--repeats 5]

GTSAM (``pip install gtsam``) is a bench-only dependency; without it only lidar2d runs.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from lidar2d import PoseGraph
from lidar2d.eval import ate, relative_poses
from lidar2d.se2 import compose

SIGMA = np.array([0.05, 0.05, 0.01])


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
        z = relative_poses(truth[k - 1][None], cand[None])[0] + rng.normal(0, SIGMA)
        edges.append((k - 1, k, z, "odometry"))
        earlier = [i for i in cells.get(cell, []) if k - i >= min_gap]
        if earlier and loops < max_loops:
            i = earlier[int(rng.integers(len(earlier)))]
            zl = relative_poses(truth[i][None], cand[None])[0] + rng.normal(0, SIGMA)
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
    edges = [(k, k + 1, relative_poses(odo[k][None], odo[k + 1][None])[0], "odometry") for k in range(len(odo) - 1)]
    rel = np.loadtxt(root / "mit-csail" / "mit-csail.relations")
    i1 = np.abs(log.times[None, :] - rel[:, 0:1]).argmin(axis=1)
    i2 = np.abs(log.times[None, :] - rel[:, 1:2]).argmin(axis=1)
    for a, b, r in zip(i1, i2, rel):
        if a != b:
            edges.append((int(a), int(b), r[[2, 3, 7]], "loop" if b != a + 1 else "odometry"))
    return None, odo - odo[0], edges


def run_lidar2d(init, edges, info):
    t0 = time.perf_counter()
    g = PoseGraph()
    for p in init:
        g.add_node(p)
    for i, j, z, kind in edges:
        g.add_edge(i, j, z, info, kind)
    t1 = time.perf_counter()
    res = g.optimize(max_iterations=100)
    t2 = time.perf_counter()
    return g, res, t1 - t0, t2 - t1


def gtsam_graph(edges, info):
    import gtsam

    graph = gtsam.NonlinearFactorGraph()
    noise = gtsam.noiseModel.Gaussian.Information(info)
    # Node 0 held (almost) fixed, as in lidar2d; its prior contributes ~0 at the optimum.
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(0, 0, 0), gtsam.noiseModel.Isotropic.Sigma(3, 1e-9)))
    for i, j, z, _ in edges:
        graph.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), noise))
    return graph


def gtsam_values(poses):
    import gtsam

    v = gtsam.Values()
    for k, p in enumerate(poses):
        v.insert(k, gtsam.Pose2(*p))
    return v


def run_gtsam(init, edges, info):
    import gtsam

    t0 = time.perf_counter()
    graph = gtsam_graph(edges, info)
    values = gtsam_values(init)
    t1 = time.perf_counter()
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    params.setRelativeErrorTol(1e-9)
    params.setAbsoluteErrorTol(1e-12)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    t2 = time.perf_counter()
    poses = np.array([[result.atPose2(k).x(), result.atPose2(k).y(), result.atPose2(k).theta()] for k in range(len(init))])
    return graph, poses, t1 - t0, t2 - t1


def run_incremental(init, edges, info, every):
    """SLAM-like use: add the nodes one by one with their edges, optimize every ``every``
    (at most 5 iterations), each new node starting from the current estimate + odometry."""
    by_last: dict[int, list] = {}
    for e in edges:
        by_last.setdefault(max(e[0], e[1]), []).append(e)
    g = PoseGraph()
    g.add_node(init[0])
    calls, spent = 0, 0.0
    last = np.asarray(init[0], dtype=float)
    for k in range(1, len(init)):
        # A new node starts at the latest estimate of its predecessor plus odometry.
        step = relative_poses(np.asarray(init[k - 1])[None], np.asarray(init[k])[None])[0]
        g.add_node(compose(last, step))
        for i, j, z, kind in by_last.get(k, []):
            g.add_edge(i, j, z, info, kind)
        if k % every == 0:
            t0 = time.perf_counter()
            g.optimize(max_iterations=5)
            spent += time.perf_counter() - t0
            calls += 1
        last = g.poses()[k]
    return g, calls, spent


def chi2_of(poses, edges, info):
    g = PoseGraph()
    for p in poses:
        g.add_node(p)
    for i, j, z, kind in edges:
        g.add_edge(i, j, z, info, kind)
    return float(np.nansum(g.edge_errors()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--write-g2o", help="also write the initial graph to this g2o file")
    ap.add_argument(
        "--csail",
        metavar="DATA_ROOT",
        help="instead: the raw CSAIL odometry plus its relations as loop edges (e.g. ../shared/data)",
    )
    ap.add_argument("--incremental", type=int, metavar="K", help="instead: grow the graph, optimize every K nodes")
    args = ap.parse_args()
    info = np.diag(1.0 / SIGMA**2)
    if args.csail:
        truth, init, edges = csail_relations(Path(args.csail))
    else:
        truth, init, edges = manhattan(args.nodes)
    n_loops = sum(kind == "loop" for *_, kind in edges)
    print(f"graph: {len(init)} nodes, {len(edges)} edges ({n_loops} loop closures)")
    if args.write_g2o:
        g0 = PoseGraph()
        for p in init:
            g0.add_node(p)
        for i, j, z, kind in edges:
            g0.add_edge(i, j, z, info, kind)
        g0.write_g2o(args.write_g2o)

    if args.incremental:
        g, calls, spent = run_incremental(init, edges, info, args.incremental)
        res = g.optimize()
        print(
            f"lidar2d incremental: {calls} optimize calls (<= 5 iterations each) took {1e3 * spent:.0f} ms, "
            f"{1e3 * spent / calls:.2f} ms per call; final chi2 {res.final_error:.9g}"
        )
        return
    try:
        import gtsam  # noqa: F401

        have_gtsam = True
    except ImportError:
        have_gtsam = False
    # The two libraries alternate, so that both see the same load on a shared machine.
    lt, lb, gt, gb, ratios = [], [], [], [], []
    for _ in range(args.repeats):
        g, res, build, opt = run_lidar2d(init, edges, info)
        lb.append(build)
        lt.append(opt)
        if have_gtsam:
            graph, theirs, build, opt_g = run_gtsam(init, edges, info)
            gb.append(build)
            gt.append(opt_g)
            ratios.append(opt_g / opt)
    ours = g.poses()
    print(
        f"lidar2d  optimize median {1e3 * statistics.median(lt):8.2f} ms (build {1e3 * statistics.median(lb):.1f} ms), "
        f"{res.iterations} iterations, converged={res.converged}, chi2 {res.initial_error:.6g} -> {res.final_error:.9g}, "
        + (f"ATE {ate(ours, truth).rmse:.4f} m" if truth is not None else "")
    )
    if not have_gtsam:
        print("gtsam: not installed (pip install gtsam); no comparison")
        return
    gtsam_err_ours = graph.error(gtsam_values(ours))
    gtsam_err_theirs = graph.error(gtsam_values(theirs))
    print(
        f"gtsam    optimize median {1e3 * statistics.median(gt):8.2f} ms (build {1e3 * statistics.median(gb):.1f} ms), "
        f"chi2 of its result {chi2_of(theirs, edges, info):.9g}, "
        + (f"ATE {ate(theirs, truth).rmse:.4f} m" if truth is not None else "")
    )
    print(
        f"GTSAM error (0.5 sum |Log|^2): lidar2d's result {gtsam_err_ours:.9g}, GTSAM's result {gtsam_err_theirs:.9g}"
    )
    print(f"max pose difference: {np.abs(ours[:, :2] - theirs[:, :2]).max():.2e} m")
    print(
        f"speed ratio gtsam/lidar2d (optimize): median of medians {statistics.median(gt) / statistics.median(lt):.2f}x, "
        f"per-pair median {statistics.median(ratios):.2f}x (min {min(ratios):.2f}x, max {max(ratios):.2f}x)"
    )


if __name__ == "__main__":
    main()
