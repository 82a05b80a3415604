from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lidar2d
from lidar2d import DiffDriveRobot, PathFollower, WheelOdometry


def _drive(robot: DiffDriveRobot, command: tuple[float, float], steps: int, dt: float) -> np.ndarray:
    out = []
    for _ in range(steps):
        robot.step(command, dt)
        out.append(robot.pose.copy())
    return np.array(out)


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
def test_straight_line(model: str) -> None:
    r = DiffDriveRobot((1.0, 2.0, 0.4), model=model)
    r.velocity = np.array([0.3, 0.0])
    p = _drive(r, (0.3, 0.0), 50, 0.1)
    t = 0.1 * np.arange(1, 51)
    np.testing.assert_allclose(p[:, 0], 1.0 + 0.3 * t * np.cos(0.4), atol=1e-12)
    np.testing.assert_allclose(p[:, 1], 2.0 + 0.3 * t * np.sin(0.4), atol=1e-12)
    np.testing.assert_allclose(p[:, 2], 0.4, atol=1e-15)


def test_pure_rotation_turns_point_c_around_the_axle() -> None:
    a, w = 0.25, 0.5
    r = DiffDriveRobot((a, 0.0, 0.0), model="kinematic", offset=a)
    p = _drive(r, (0.0, w), 40, 0.1)
    th = w * 0.1 * np.arange(1, 41)
    # The axle midpoint stays at the origin; C = axle + a (cos th, sin th).
    np.testing.assert_allclose(p[:, 0], a * np.cos(th), atol=1e-9)
    np.testing.assert_allclose(p[:, 1], a * np.sin(th), atol=1e-9)
    np.testing.assert_allclose(np.unwrap(p[:, 2]), th, atol=1e-12)


def test_constant_v_omega_arc() -> None:
    a, v, w = 0.25, 0.2, 0.3
    r = DiffDriveRobot((a, 0.0, 0.0), model="kinematic", offset=a)
    p = _drive(r, (v, w), 100, 0.1)
    th = w * 0.1 * np.arange(1, 101)
    R = v / w
    axle = np.column_stack([R * np.sin(th), R * (1 - np.cos(th))])
    c = axle + a * np.column_stack([np.cos(th), np.sin(th)])
    np.testing.assert_allclose(p[:, :2], c, atol=1e-8)


def test_disturbance_adds_to_the_velocity_of_c() -> None:
    r = DiffDriveRobot((0.0, 0.0, 0.0), model="kinematic", disturbance=(0.01, -0.02))
    p = _drive(r, (0.1, 0.0), 10, 0.1)
    np.testing.assert_allclose(p[-1], [0.11, -0.02, 0.0], atol=1e-12)


def test_reduced_matrices_are_the_projection_of_the_full_model(rng: np.random.Generator) -> None:
    r = DiffDriveRobot()
    for _ in range(5):
        q = rng.uniform(-3, 3, 3)
        v = rng.uniform(-1, 1, 2)
        mbar, vbar, bbar = r.reduced_matrices(q, v)
        S = r.S(q)
        np.testing.assert_allclose(mbar, S.T @ r.M(q) @ S, atol=1e-12)
        np.testing.assert_allclose(mbar, np.diag([4.0, 2.0]), atol=1e-12)
        np.testing.assert_allclose(vbar, 0.0, atol=1e-12)
        np.testing.assert_allclose(bbar, np.array([[1, 1], [2, -2]]) / 0.15, atol=1e-12)
        np.testing.assert_allclose(r.A(q) @ S, 0.0, atol=1e-15)


def test_constraint_force_closed_form_and_acceleration_consistency(rng: np.random.Generator) -> None:
    r = DiffDriveRobot()
    for _ in range(5):
        q = rng.uniform(-3, 3, 3)
        nu = rng.uniform(-1, 1, 2)
        tau = rng.uniform(-2, 2, 2)
        qdot = r.S(q) @ nu
        # Mass centre on the axle: the wheels' lateral force is the centripetal m v omega.
        assert r.constraint_force(q, qdot, tau) == pytest.approx(-4.0 * nu[0] * nu[1], abs=1e-12)
        qdd = r.full_acceleration(q, qdot, tau)
        # Reduced model: q'' = S v' + S' v with M' v' = B' tau.
        mbar, vbar, bbar = r.reduced_matrices(q, nu)
        nudot = np.linalg.solve(mbar, bbar @ tau - vbar @ nu)
        np.testing.assert_allclose(qdd, r.S(q) @ nudot + r.S_dot(q, qdot) @ nu, atol=1e-12)


def test_full_constrained_model_keeps_the_nonholonomic_constraint() -> None:
    r = DiffDriveRobot()
    tau = np.array([0.3, 0.1])

    def f(_: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[3:], r.full_acceleration(y[:3], y[3:], tau)])

    y0 = np.concatenate([[0.0, 0.0, 0.2], r.S([0, 0, 0.2]) @ [0.1, 0.05]])
    sol = solve_ivp(f, (0, 5), y0, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    residual = [abs(r.A(y[:3]) @ y[3:]) for y in sol.y.T]
    assert max(residual) < 1e-9
    # The fixed-step RK4 of the reduced model reaches the same pose.
    r.pose, r.velocity = np.array([0.0, 0.0, 0.2]), np.array([0.1, 0.05])
    for _ in range(500):
        r.step_torques(tau, 0.01)
    want = sol.y[:3, -1].copy()
    want[2] = (want[2] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(r.pose, want, atol=1e-8)


def test_constant_torques_accelerate_linearly() -> None:
    r = DiffDriveRobot((0.0, 0.0, 0.0))
    r.step_torques((0.1, 0.1), 2.0)
    # v' = (tau_R + tau_L) / (R m) = 0.2 / 0.6.
    assert r.velocity[0] == pytest.approx(0.2 / 0.6 * 2.0, rel=1e-12)
    assert r.pose[0] == pytest.approx(0.5 * 0.2 / 0.6 * 4.0, rel=1e-12)


def test_dynamic_model_tracks_a_v_omega_profile_like_the_kinematic_model() -> None:
    dyn = DiffDriveRobot((0.0, 0.0, 0.0), model="dynamic", gain=20.0)
    kin = DiffDriveRobot((0.0, 0.0, 0.0), model="kinematic")
    dt = 0.02
    for k in range(500):
        t = k * dt
        cmd = (0.1 + 0.05 * np.sin(0.5 * t), 0.3 * np.cos(0.3 * t))
        dyn.step(cmd, dt)
        kin.step(cmd, dt)
    # The first-order lag 1/gain = 0.05 s delays the path by ~0.05 s of travel (~5 mm).
    assert np.hypot(*(dyn.pose[:2] - kin.pose[:2])) < 0.01
    assert abs(dyn.pose[2] - kin.pose[2]) < 0.02
    # The computed torques give the closed loop v' = gain (command - v) through M' v' = B' tau.
    mbar, _vbar, bbar = dyn.reduced_matrices(dyn.pose, dyn.velocity)
    tau = dyn.torques((0.2, 0.1))
    np.testing.assert_allclose(np.linalg.solve(mbar, bbar @ tau), 20.0 * (np.array([0.2, 0.1]) - dyn.velocity))


def test_path_follower_drives_point_c_at_the_commanded_speed() -> None:
    r = DiffDriveRobot((0.0, 0.0, 0.0))
    f = PathFollower([[0, 0], [2, 0], [2, 1], [0, 1], [0, 0]], speed=0.1, offset=0.25)
    poses = [r.pose.copy()]
    for _ in range(700):
        r.step(f.command(r.pose), 0.1)
        poses.append(r.pose.copy())
    p = np.array(poses)
    speed = np.hypot(*np.diff(p[:, :2], axis=0).T) / 0.1
    assert np.median(speed[20:500]) == pytest.approx(0.1, rel=0.02)
    assert f.done and np.hypot(*p[-1, :2]) < 0.05


def test_odometry_without_noise_is_the_truth_and_with_noise_drifts_reproducibly() -> None:
    r = DiffDriveRobot((0.0, 0.0, 0.0))
    f = PathFollower([[0, 0], [2, 0], [2, 1], [0, 1], [0, 0]], speed=0.1, offset=0.25)
    true = [r.pose.copy()]
    for _ in range(600):
        r.step(f.command(r.pose), 0.1)
        true.append(r.pose.copy())
    true = np.array(true)
    np.testing.assert_allclose(WheelOdometry().integrate(true), true, atol=1e-9)
    noisy = WheelOdometry(0.02, 0.02, 0.005, 0.02, 0.02, seed=4).integrate(true)
    again = WheelOdometry(0.02, 0.02, 0.005, 0.02, 0.02, seed=4).integrate(true)
    np.testing.assert_array_equal(noisy, again)
    err = np.hypot(*(noisy[:, :2] - true[:, :2]).T)
    assert err[0] == 0 and err.max() > 0.05


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"model": "magic"}, "model must be"),
        ({"mass": 0.0}, "mass must be > 0"),
        ({"pose": (0.0, np.nan, 0.0)}, "pose must be finite"),
        ({"pose": (0.0, 0.0)}, "pose must be \\(x, y, theta\\)"),
        ({"wheel_radius": -1.0}, "wheel_radius must be > 0"),
        ({"disturbance": (0.0,)}, "disturbance must be"),
    ],
)
def test_bad_robots(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        DiffDriveRobot(**kwargs)


def test_bad_follower_and_odometry() -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="speed must be > 0"):
        PathFollower([[0, 0], [1, 0]], speed=0.0, offset=0.25)
    with pytest.raises(lidar2d.InvalidInputError, match="at least 2"):
        PathFollower([[0, 0]], speed=0.1, offset=0.25)
    with pytest.raises(lidar2d.InvalidInputError, match="translation must be >= 0"):
        WheelOdometry(translation=-1.0)
