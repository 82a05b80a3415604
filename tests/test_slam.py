from __future__ import annotations

import dataclasses
import itertools
import math
import warnings

import numpy as np
import pytest

import lidar2d
from lidar2d import Scan, Slam
from lidar2d.se2 import compose
from lidar2d.slam import SlamWarning

ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)


def _segments() -> np.ndarray:
    """A 12 x 8 m room with an inner block and a few pillars: (S, 4) x0 y0 x1 y1."""
    def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
        return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]

    segs = rect(-6, -4, 6, 4) + rect(-2, -1, 2, 1) + rect(3.5, 2.0, 4.0, 2.5) + rect(-4.5, -3, -4.0, -2.5)
    segs += [(-6, 0.5, -4.5, 0.5), (4.0, -4, 4.0, -2.5)]
    return np.array(segs, dtype=float)


def _cast(pose: np.ndarray, segs: np.ndarray, max_range: float = 18.0) -> np.ndarray:
    """Exact ray-segment intersection ranges (closed form), +inf where nothing is hit."""
    th = pose[2] + ANGLES
    d = np.c_[np.cos(th), np.sin(th)]
    a, b = segs[:, :2], segs[:, 2:]
    e = b - a
    w = a - pose[:2]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    r = t.min(axis=1)
    return np.where(r <= max_range, r, np.inf)


def _path(n: int = 200) -> np.ndarray:
    """A loop around the inner block, 0.1 m per step."""
    s = np.linspace(0, 2 * math.pi, n, endpoint=False)
    x, y = 4.0 * np.cos(s), 2.6 * np.sin(s)
    th = np.arctan2(2.6 * np.cos(s), -4.0 * np.sin(s))
    return np.c_[x, y, th]


def _run(truth: np.ndarray, odometry: np.ndarray | None, rng: np.random.Generator, **kw) -> Slam:
    segs = _segments()
    slam = Slam(**kw)
    for i, p in enumerate(truth):
        r = _cast(p, segs) + rng.normal(0, 0.005, ANGLES.shape)
        slam.add_scan(Scan(r, ANGLES, time=0.1 * i), None if odometry is None else odometry[i])
    return slam


def _in_first_frame(truth: np.ndarray) -> np.ndarray:
    c, s = math.cos(truth[0, 2]), math.sin(truth[0, 2])
    d = truth[:, :2] - truth[0, :2]
    return np.c_[c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], np.angle(np.exp(1j * (truth[:, 2] - truth[0, 2])))]


def _noisy_odometry(truth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    odo = [truth[0]]
    for a, b in itertools.pairwise(truth):
        c, s = math.cos(a[2]), math.sin(a[2])
        d = b[:2] - a[:2]
        inc = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], np.angle(np.exp(1j * (b[2] - a[2])))])
        inc *= [1.05, 1.0, 1.08]  # biased wheels: the odometry drifts
        odo.append(compose(odo[-1], inc + rng.normal(0, [0.005, 0.005, 0.005])))
    return np.array(odo)


def test_scan_matching_alone_tracks_the_truth(rng: np.random.Generator) -> None:
    truth = _path()
    slam = _run(truth, None, rng)
    traj = slam.trajectory()
    assert traj.shape == truth.shape
    err = traj - _in_first_frame(truth)
    assert np.max(np.hypot(err[:, 0], err[:, 1])) < 0.05
    assert np.max(np.abs(np.angle(np.exp(1j * err[:, 2])))) < math.radians(1.0)
    assert slam.fallbacks == 0
    assert len(slam.poses()) < len(truth)


def test_odometry_initial_guess_beats_drifting_odometry(rng: np.random.Generator) -> None:
    truth = _path()
    odo = _noisy_odometry(truth, rng)
    slam = _run(truth, odo, rng)
    ref = _in_first_frame(truth)
    slam_err = np.hypot(*(slam.trajectory()[:, :2] - ref[:, :2]).T)
    odo_err = np.hypot(*(_in_first_frame(odo)[:, :2] - ref[:, :2]).T)
    assert slam_err.max() < 0.05 < odo_err.max()


def test_results_and_graph_are_consistent(rng: np.random.Generator, tmp_path) -> None:
    truth = _path(120)
    slam = _run(truth, None, rng, movement_threshold=(0.3, 0.3))
    graph = slam.pose_graph()
    np.testing.assert_allclose(graph.poses(), slam.poses(), atol=1e-9)
    kf = slam.keyframe_scans()
    assert len(kf) == len(slam.poses())
    grid = slam.occupancy_grid()
    assert grid.resolution == 20.0
    assert (grid.probabilities > 0.65).sum() > 100
    graph.write_g2o(tmp_path / "g.g2o")
    assert lidar2d.PoseGraph.read_g2o(tmp_path / "g.g2o").poses().shape == slam.poses().shape


def test_invalid_scans_fall_back_with_a_warning(rng: np.random.Generator) -> None:
    truth = _path(40)
    odo = truth.copy()
    slam = Slam()
    segs = _segments()
    for i, p in enumerate(truth):
        r = _cast(p, segs)
        if 10 <= i < 15:
            r = np.full_like(r, np.inf)  # a blinded sensor
        if i == 20:
            r = np.where(np.arange(r.size) % 2 == 0, np.inf, r)
        if 10 <= i < 15:
            with pytest.warns(SlamWarning, match="valid returns"):
                slam.add_scan(Scan(r, ANGLES), odo[i])
            assert slam.status.startswith("fallback")
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                slam.add_scan(Scan(r, ANGLES), odo[i])
    traj = slam.trajectory()
    assert np.all(np.isfinite(traj))
    err = traj - _in_first_frame(truth)
    err[:, 2] = np.angle(np.exp(1j * err[:, 2]))
    np.testing.assert_allclose(err, 0.0, atol=0.02)
    assert slam.fallbacks == 5


def test_corridor_keeps_prediction_along_it() -> None:
    # Two parallel walls, no ends in range: scan matching cannot see motion along x.
    segs = np.array([(-100.0, 1.0, 100.0, 1.0), (-100.0, -1.0, 100.0, -1.0)])
    slam = Slam(max_lidar_range=10.0)
    truth = np.c_[np.arange(30) * 0.1, np.zeros(30), np.zeros(30)]
    odo = truth * [0.9, 1.0, 1.0]  # the odometry under-reports the motion
    with pytest.warns(SlamWarning, match="degenerate"):
        for i, p in enumerate(truth):
            slam.add_scan(Scan(_cast(p, segs, 10.0), ANGLES), odo[i])
    traj = slam.trajectory()
    assert np.all(np.isfinite(traj))
    # Across the corridor and in heading the walls fix the pose; along it odometry rules.
    np.testing.assert_allclose(traj[:, 1:], 0.0, atol=1e-3)
    np.testing.assert_allclose(traj[:, 0], odo[:, 0], atol=0.05)


def test_bad_arguments() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="map_resolution"):
        Slam(map_resolution=0)
    with pytest.raises(lidar2d.InvalidInputError, match="scan"):
        Slam().add_scan(np.zeros(10))
    with pytest.raises(lidar2d.InvalidInputError, match="odometry"):
        Slam().add_scan(Scan([1.0], [0.0]), odometry=(0, np.nan, 0))
    with pytest.raises(lidar2d.InvalidInputError, match="loop_closure_max_drift"):
        Slam(loop_closure_max_drift=-0.01)
    with pytest.raises(lidar2d.InvalidInputError, match="polish_kernel_width"):
        Slam(polish_kernel_width=0.0)


def test_the_polish_is_the_scan_icp_with_its_kernel() -> None:
    sm = Slam().config.scan_matching
    assert sm.polish_icp == sm.icp.replace(kernel_width=sm.polish_kernel_width)
    assert sm.polish_kernel_width < sm.icp.kernel_width
    assert Slam(polish_kernel_width=None).config.scan_matching.polish_icp is None


def test_loop_closure_reach_grows_with_the_drift_since_the_last_one() -> None:
    from lidar2d.slam import LoopClosureConfig

    # 0.5 m of slack plus 10 % of the path: 20 m of travel explain up to 2.5 m, while just
    # after a closure a look-alike 3 m along a corridor is out of reach.
    cfg = LoopClosureConfig(max_drift=0.1)
    assert cfg.drift_reach(20.0) == pytest.approx(2.5)
    assert cfg.drift_reach(5.0) < 3.0
    assert LoopClosureConfig(max_drift=0.0).drift_reach(0.0) == 0.5


def test_paper_mission_ate_within_two_centimetres() -> None:
    from lidar2d.eval.trajectory import ate
    from lidar2d.sim.scenario import Scenario

    log = lidar2d.Simulation(Scenario.paper(), seed=0).run(progress=False)
    slam = Slam()
    for scan, odom in zip(log.scans, log.odometry_poses):
        slam.add_scan(scan, odom)
    ours = ate(slam.trajectory(), log.true_poses)
    wheels = ate(log.odometry_poses, log.true_poses)
    assert ours.rmse <= 0.02
    assert ours.rmse < 0.2 * wheels.rmse


def test_initial_pose_anchors_the_map_frame() -> None:
    sc = dataclasses.replace(lidar2d.Scenario.paper(), frames=80)
    log = lidar2d.Simulation(sc, seed=0).run(progress=False)
    slam = lidar2d.Slam(initial_pose=log.odometry_poses[0])
    assert slam.pose is None
    for scan, odom in zip(log.scans, log.odometry_poses):
        slam.add_scan(scan, odometry=odom)
    traj = slam.trajectory()
    np.testing.assert_allclose(traj[0], log.odometry_poses[0])
    np.testing.assert_allclose(slam.pose, traj[-1])
    # Odometry starts at the true pose, so the SLAM estimate is close to the truth without
    # any alignment.
    assert np.max(np.hypot(*(traj[:, :2] - log.true_poses[:, :2]).T)) < 0.05


def test_voxel_mean_matches_a_numpy_oracle(rng: np.random.Generator) -> None:
    from lidar2d._core import voxel_mean

    pts = np.concatenate([rng.normal(0, 0.3, (2000, 2)), rng.uniform(-30, 30, (2000, 2))])
    cells = np.floor(pts / 0.05).astype(np.int64)
    key = (cells[:, 0] << 32) + cells[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    want = np.column_stack([np.bincount(inverse, pts[:, 0]) / counts, np.bincount(inverse, pts[:, 1]) / counts])
    np.testing.assert_array_equal(voxel_mean(pts, 0.05), want)
    assert voxel_mean(np.zeros((0, 2)), 0.05).shape == (0, 2)


def test_translation_axes_match_lapack() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        # The closed-form 2x2 eigen decomposition against LAPACK.
        q = rng.normal(size=(2, 2))
        cov = np.eye(3)
        cov[:2, :2] = q @ q.T * 10.0 ** rng.uniform(-6, 0)
        a = lidar2d.Alignment(np.zeros(3), cov, 0.0, 100, 1, True)
        small, big, vec = a.translation_axes()
        evals, evecs = np.linalg.eigh(cov[:2, :2])
        np.testing.assert_allclose([small, big], evals, rtol=1e-9, atol=1e-15 * evals[-1])
        assert abs(abs(float(np.dot(vec, evecs[:, -1]))) - 1.0) < 1e-9


def _moving_scan_points(velocity: tuple[float, float, float], tau: np.ndarray) -> tuple[np.ndarray, Scan]:
    """Points fixed in the robot frame at the scan's time, each beam observed at ``tau_i``
    from the constant-velocity pose ``(vx tau, vy tau, w tau)``: the truth and the scan."""
    rng = np.random.default_rng(3)
    truth = rng.uniform(-6, 6, (tau.shape[0], 2))
    vx, vy, w = velocity
    seen = []
    for p, t in zip(truth, tau):
        # The point in the frame of the pose at time t: inverse(pose) applied to it.
        c, s = math.cos(w * t), math.sin(w * t)
        d = p - np.array([vx * t, vy * t])
        seen.append([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    seen = np.array(seen)
    scan = Scan(np.hypot(seen[:, 0], seen[:, 1]), np.arctan2(seen[:, 1], seen[:, 0]), time=1.0, beam_times=tau)
    return truth, scan


def test_deskew_undoes_constant_velocity_motion() -> None:
    tau = ((np.arange(361) % 2) - 0.5) * 0.05  # interlaced halves 50 ms apart
    truth, scan = _moving_scan_points((0.8, 0.1, 1.5), tau)
    slam = Slam()
    np.testing.assert_allclose(slam._robot_points(scan, (0.8, 0.1, 1.5))[0], truth, atol=1e-9)
    # Without a velocity (or with deskew=False) the points stay as measured: off by up to
    # w tau r (here 0.0375 rad at up to 8.5 m) plus v tau.
    raw, _ = slam._robot_points(scan, None)
    assert np.hypot(*(raw - truth).T).max() > 0.05


def test_deskew_velocity_comes_from_the_motion_prediction() -> None:
    tau = ((np.arange(20) % 2) - 0.5) * 0.02
    _, scan = _moving_scan_points((0.0, 0.0, 0.0), tau)
    slam = Slam()
    assert slam._velocity(scan, np.zeros(3)) is None  # no previous scan
    slam._last_pose, slam._last_time = np.array([1.0, 2.0, math.pi / 2]), 0.9
    v = slam._velocity(scan, np.array([1.0, 2.05, math.pi / 2 + 0.02]))  # 0.1 s later
    assert v == pytest.approx((0.5, 0.0, 0.2))
    # An odometry jump is not a motion to undo; neither is a scan without beam times.
    assert slam._velocity(scan, np.array([1.0, 2.0, math.pi / 2 + 1.0])) is None
    assert slam._velocity(Scan(scan.ranges, scan.angles, time=1.0), np.zeros(3)) is None
    assert Slam(deskew=False)._velocity(scan, np.zeros(3)) is None


def test_beam_times_are_checked() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="beam_times"):
        Scan(np.ones(4), np.zeros(4), beam_times=np.zeros(3))
    with pytest.raises(lidar2d.InvalidInputError, match="beam_times"):
        Scan(np.ones(4), np.zeros(4), beam_times=[0.0, np.nan, 0.0, 0.0])
    assert Scan(np.ones(4), np.zeros(4)).beam_times is None
    from lidar2d.io import LaserLog

    with pytest.raises(lidar2d.InvalidInputError, match="beam_times"):
        LaserLog("x", [0.0], np.ones((1, 4)), np.zeros(4), 10.0, beam_times=np.zeros(5))
