"""The paper's non-holonomic differential-drive robot (eq. 2-7, Table 1), a path follower
and wheel odometry.

Frames and symbols (paper's names):

* ``q = (x_c, y_c, theta)``: pose of the reference point C in the world frame. C lies at the
  distance ``a`` ahead of the midpoint of the wheel axle, on the robot's x axis; the mass
  centre is at the axle midpoint. This is the layout the paper's ``M(q)`` and ``V(q, q')``
  describe (their ``+m a sin(theta)`` entries put the mass centre ``a`` behind C).
* ``v = (v, omega)``: speed of the axle midpoint along the heading (m/s) and yaw rate
  (rad/s). Eq. 7: ``q' = S(q) v + (dx, dy, 0)``.
* ``tau = (tau_R, tau_L)``: wheel torques (N m).

The paper prints ``M[2, 2] = I_c + 2 m a^2``; with the mass centre on the axle, Lagrange's
equations give ``I + m a^2`` (``I`` about the mass centre), which we use: it makes the
reduced inertia ``S^T M S = diag(m, I)`` physical (a robot spinning in place about its axle
has inertia ``I``). The paper's ``lambda`` (``-m (x_c' cos + y_c' sin) theta'``, i.e.
``-m v omega``) is what :meth:`DiffDriveRobot.constraint_force` returns for this model.

Dynamics (eq. 2): ``M(q) q'' + V(q, q') = B(q) tau - A(q)^T lambda`` with the non-holonomic
constraint ``A(q) q' = 0`` (no lateral velocity at the axle). Reduced with ``q' = S v``
(eq. 3-5): ``M' v' + V' v = B' tau`` where ``M' = S^T M S``, ``V' = S^T (M S' + V_m S)``,
``B' = S^T B``.
"""

from __future__ import annotations

import bisect
import math
from typing import Any, Literal

import numpy as np

from .._validate import FloatArray, as_float_array, as_points, as_pose, finite
from ..errors import InvalidInputError
from ..se2 import between, wrap

Model = Literal["dynamic", "kinematic"]


def _pair(value: Any, name: str) -> FloatArray:
    """A finite ``(2,)`` float64 array: a command ``(v, omega)`` or wheel torques."""
    arr = as_float_array(value, name, 1)
    if arr.shape != (2,):
        raise InvalidInputError(f"{name} must be a pair of numbers, got shape {arr.shape}")
    return arr


class DiffDriveRobot:
    """Differential-drive robot with the paper's dynamic and kinematic models, RK4 integration.

    Args:
        pose: initial pose of point C ``(x_c, y_c, theta)`` (m, m, rad), world frame.
        model: ``"dynamic"`` (eq. 2-5, torques from a computed-torque controller when driven
            by ``(v, omega)`` commands) or ``"kinematic"`` (eq. 7, commands applied directly).
        mass: ``m`` (kg), Table 1: 4.
        offset: ``a``, distance from the axle midpoint to C (m), Table 1: 0.25.
        inertia: ``I``, yaw inertia about the mass centre (kg m^2), Table 1: 2.
        wheel_radius: ``R_a`` (m), Table 1: 0.15.
        half_width: ``L``, half the distance between the wheels (m), Table 1: 2.
        gain: bandwidth of the velocity controller (1/s): the closed loop makes
            ``v' = gain * (v_cmd - v)``.
        disturbance: ``(dx, dy)`` of eq. 7 (m/s, world frame), added to C's velocity.
        substeps: RK4 steps per call of :meth:`step`.
    """

    def __init__(
        self,
        pose: Any = (0.0, 0.0, 0.0),
        model: Model = "dynamic",
        mass: float = 4.0,
        offset: float = 0.25,
        inertia: float = 2.0,
        wheel_radius: float = 0.15,
        half_width: float = 2.0,
        gain: float = 5.0,
        disturbance: Any = (0.0, 0.0),
        substeps: int = 1,
    ) -> None:
        if model not in ("dynamic", "kinematic"):
            raise InvalidInputError(f"model must be 'dynamic' or 'kinematic', got {model!r}")
        self.model: Model = model
        self.mass = finite(mass, "mass", positive=True)
        self.offset = finite(offset, "offset", nonnegative=True)
        self.inertia = finite(inertia, "inertia", positive=True)
        self.wheel_radius = finite(wheel_radius, "wheel_radius", positive=True)
        self.half_width = finite(half_width, "half_width", positive=True)
        self.gain = finite(gain, "gain", positive=True)
        d = as_float_array(disturbance, "disturbance", 1)
        if d.shape != (2,):
            raise InvalidInputError(f"disturbance must be (dx, dy), got shape {d.shape}")
        self.disturbance = (float(d[0]), float(d[1]))
        if not isinstance(substeps, int) or substeps < 1:
            raise InvalidInputError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.substeps = substeps
        p = as_pose(pose)
        self.pose: FloatArray = p
        self.velocity: FloatArray = np.zeros(2)
        # Reduced-model constants: M' and B' do not depend on q (see reduced_matrices).
        mbar, _, bbar = self.reduced_matrices(p, np.zeros(2))
        self._mbar = mbar
        self._mbar_inv = np.linalg.inv(mbar)
        self._bbar = bbar
        self._bbar_inv = np.linalg.inv(bbar)

    # -- the model's matrices (eq. 2, 4-6) -------------------------------------------------
    def M(self, q: Any) -> FloatArray:
        """Inertia matrix ``M(q)`` (3, 3) of eq. 2."""
        m, a = self.mass, self.offset
        s, c = math.sin(q[2]), math.cos(q[2])
        return np.array(
            [[m, 0.0, m * a * s], [0.0, m, -m * a * c], [m * a * s, -m * a * c, self.inertia + m * a * a]]
        )

    def V(self, q: Any, qdot: Any) -> FloatArray:
        """Centripetal vector ``V(q, q')`` (3,) of eq. 2."""
        m, a, w = self.mass, self.offset, qdot[2]
        return np.array([m * a * w * w * math.cos(q[2]), m * a * w * w * math.sin(q[2]), 0.0])

    def V_m(self, q: Any, qdot: Any) -> FloatArray:
        """Matrix ``V_m(q, q')`` (3, 3) with ``V = V_m q'``, used by eq. 4."""
        m, a, w = self.mass, self.offset, qdot[2]
        out = np.zeros((3, 3))
        out[0, 2] = m * a * w * math.cos(q[2])
        out[1, 2] = m * a * w * math.sin(q[2])
        return out

    def B(self, q: Any) -> FloatArray:
        """Input matrix ``B(q)`` (3, 2) of eq. 2, mapping ``(tau_R, tau_L)`` to forces."""
        s, c, L = math.sin(q[2]), math.cos(q[2]), self.half_width
        return np.array([[c, c], [s, s], [L, -L]]) / self.wheel_radius

    def A(self, q: Any) -> FloatArray:
        """Constraint row ``A(q)`` (3,): ``A q' = 0`` means no lateral velocity at the axle."""
        return np.array([-math.sin(q[2]), math.cos(q[2]), -self.offset])

    def S(self, q: Any) -> FloatArray:
        """Null-space basis ``S(q)`` (3, 2) of ``A`` (eq. 6): ``q' = S v``."""
        s, c, a = math.sin(q[2]), math.cos(q[2]), self.offset
        return np.array([[c, -a * s], [s, a * c], [0.0, 1.0]])

    def S_dot(self, q: Any, qdot: Any) -> FloatArray:
        """Time derivative of ``S`` along the motion."""
        s, c, a, w = math.sin(q[2]), math.cos(q[2]), self.offset, qdot[2]
        return w * np.array([[-s, -a * c], [c, -a * s], [0.0, 0.0]])

    def reduced_matrices(self, q: Any, v: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(M', V', B')`` of eq. 5 at pose ``q`` and velocity ``v = (v, omega)``.

        With the mass centre on the axle, ``M' = diag(m, I)``, ``V' = 0`` and
        ``B' = [[1, 1], [L, -L]] / R_a`` for every ``q``: the reduced model is linear.
        """
        S = self.S(q)
        qdot = S @ np.asarray(v, dtype=np.float64)
        M = self.M(q)
        mbar = S.T @ M @ S
        vbar = S.T @ (M @ self.S_dot(q, qdot) + self.V_m(q, qdot) @ S)
        return mbar, vbar, S.T @ self.B(q)

    def constraint_force(self, q: Any, qdot: Any, tau: Any) -> float:
        """The Lagrange multiplier ``lambda`` of eq. 2 that keeps ``A q' = 0`` (N).

        From ``A q'' + A' q' = 0``: ``lambda = (A M^-1 A^T)^-1 (A M^-1 (B tau - V) + A' q')``.
        """
        q = np.asarray(q, dtype=np.float64)
        qdot = np.asarray(qdot, dtype=np.float64)
        A = self.A(q)
        Adot = qdot[2] * np.array([-math.cos(q[2]), -math.sin(q[2]), 0.0])
        Minv = np.linalg.inv(self.M(q))
        rhs = self.B(q) @ np.asarray(tau, dtype=np.float64) - self.V(q, qdot)
        return float((A @ Minv @ rhs + Adot @ qdot) / (A @ Minv @ A))

    def full_acceleration(self, q: Any, qdot: Any, tau: Any) -> FloatArray:
        """``q''`` (3,) of the constrained model eq. 2, with ``lambda`` from :meth:`constraint_force`."""
        lam = self.constraint_force(q, qdot, tau)
        rhs = self.B(q) @ np.asarray(tau, dtype=np.float64) - self.V(q, qdot) - self.A(q) * lam
        return np.asarray(np.linalg.solve(self.M(q), rhs), dtype=np.float64)

    # -- control and integration -----------------------------------------------------------
    def torques(self, command: Any, velocity: Any | None = None) -> FloatArray:
        """Computed-torque control on the reduced model: ``(tau_R, tau_L)`` (N m) that make
        ``v' = gain * (command - v)`` (``command = (v, omega)``, ``velocity`` default current)."""
        v = self.velocity if velocity is None else _pair(velocity, "velocity")
        acc = self.gain * (_pair(command, "command") - v)
        # V' = 0 for this model (reduced_matrices), so tau = B'^-1 M' v'_desired.
        return self._bbar_inv @ (self._mbar @ acc)

    def step(self, command: Any, dt: float) -> None:
        """Advance by ``dt`` (s) under the command ``(v, omega)`` (m/s, rad/s).

        Kinematic model: eq. 7 with the command as ``v``. Dynamic model: the controller's
        torques drive the reduced dynamics, integrated together with eq. 7.
        """
        v_cmd, w_cmd = _pair(command, "command").tolist()
        h = finite(dt, "dt", positive=True) / self.substeps
        for _ in range(self.substeps):
            if self.model == "kinematic":
                self._rk4_kinematic(v_cmd, w_cmd, h)
            else:
                self._rk4_dynamic(v_cmd, w_cmd, None, h)

    def step_torques(self, tau: Any, dt: float) -> None:
        """Advance the dynamic model by ``dt`` (s) under constant wheel torques ``(tau_R, tau_L)``."""
        if self.model != "dynamic":
            raise InvalidInputError("step_torques needs model='dynamic'")
        tr, tl = _pair(tau, "tau").tolist()
        t = (tr, tl)
        h = finite(dt, "dt", positive=True) / self.substeps
        for _ in range(self.substeps):
            self._rk4_dynamic(0.0, 0.0, t, h)

    def _rk4_kinematic(self, v: float, w: float, h: float) -> None:
        x, y, th = (float(c) for c in self.pose)
        a, (dx, dy) = self.offset, self.disturbance

        def f(th: float) -> tuple[float, float, float]:
            s, c = math.sin(th), math.cos(th)
            return c * v - a * s * w + dx, s * v + a * c * w + dy, w

        k1 = f(th)
        k2 = f(th + 0.5 * h * k1[2])
        k3 = f(th + 0.5 * h * k2[2])
        k4 = f(th + h * k3[2])
        x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        y += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        th += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        self.pose = np.array([x, y, wrap(th)])
        self.velocity = np.array([v, w])

    def _rk4_dynamic(self, v_cmd: float, w_cmd: float, tau: tuple[float, float] | None, h: float) -> None:
        x, y, th = (float(c) for c in self.pose)
        v0, w0 = (float(c) for c in self.velocity)
        a, (dx, dy), k = self.offset, self.disturbance, self.gain
        (m00, m01), (m10, m11) = self._mbar_inv
        (b00, b01), (b10, b11) = self._bbar

        def f(th: float, v: float, w: float) -> tuple[float, float, float, float, float]:
            if tau is None:
                # Computed torque through the reduced model gives exactly this closed loop.
                dv, dw = k * (v_cmd - v), k * (w_cmd - w)
            else:
                fr, fl = b00 * tau[0] + b01 * tau[1], b10 * tau[0] + b11 * tau[1]
                dv, dw = m00 * fr + m01 * fl, m10 * fr + m11 * fl
            s, c = math.sin(th), math.cos(th)
            return c * v - a * s * w + dx, s * v + a * c * w + dy, w, dv, dw

        k1 = f(th, v0, w0)
        k2 = f(th + 0.5 * h * k1[2], v0 + 0.5 * h * k1[3], w0 + 0.5 * h * k1[4])
        k3 = f(th + 0.5 * h * k2[2], v0 + 0.5 * h * k2[3], w0 + 0.5 * h * k2[4])
        k4 = f(th + h * k3[2], v0 + h * k3[3], w0 + h * k3[4])
        inc = [h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(5)]
        self.pose = np.array([x + inc[0], y + inc[1], wrap(th + inc[2])])
        self.velocity = np.array([v0 + inc[3], w0 + inc[4]])


class PathFollower:
    """Drives point C along a polyline of waypoints at a constant speed.

    Feedback linearisation through the offset ``a``: C's velocity is steered towards a carrot
    ``lookahead`` metres ahead on the path, ``u = speed * unit(carrot - C)``, and
    ``(v, omega) = S_xy(theta)^-1 u`` (the top two rows of eq. 7 are invertible for a > 0).
    So C moves at exactly ``speed``; the robot slows down over the last ``lookahead`` metres
    and stops at the last waypoint. Every vertex is visited in order (within the corner
    rounding of the lookahead): C's progress along the path only looks ``2 * lookahead``
    metres ahead.

    Args:
        waypoints: ``(P, 2)`` vertices (m, world frame), P >= 2; the path starts at the first.
        speed: speed of C (m/s), > 0; the paper: 0.10.
        offset: the robot's ``a`` (m), > 0.
        lookahead: carrot distance along the path (m), > 0.
    """

    def __init__(self, waypoints: Any, speed: float, offset: float, lookahead: float = 0.4) -> None:
        pts = as_points(waypoints, "waypoints")
        if pts.shape[0] < 2:
            raise InvalidInputError("waypoints needs at least 2 points")
        self.waypoints: FloatArray = pts
        self.speed = finite(speed, "speed", positive=True)
        self.offset = finite(offset, "offset", positive=True)
        self.lookahead = finite(lookahead, "lookahead", positive=True)
        seg = np.diff(pts, axis=0)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        self.length = float(cum[-1])
        self._pts = [(float(x), float(y)) for x, y in pts]
        self._cum_list = [float(c) for c in cum]
        self._seg = 0
        self.progress = 0.0  # arc length (m) of C's projection on the path

    def _point_at(self, s: float) -> tuple[float, float]:
        s = min(max(s, 0.0), self.length)
        i = min(bisect.bisect_right(self._cum_list, s) - 1, len(self._pts) - 2)
        L = self._cum_list[i + 1] - self._cum_list[i]
        t = (s - self._cum_list[i]) / L if L > 0 else 0.0
        (px, py), (qx, qy) = self._pts[i], self._pts[i + 1]
        return px + t * (qx - px), py + t * (qy - py)

    def _project(self, x: float, y: float) -> None:
        """Advance the progress to C's nearest point on the path within the next ``2 *
        lookahead`` metres of arc (never backwards). The window keeps the follower from
        skipping ahead to a later part of the route that passes close by (a waypoint away
        from the start, a route that comes back along itself)."""
        hi = self.progress + 2.0 * self.lookahead
        best = (math.inf, self._seg, self.progress)
        for i in range(self._seg, len(self._pts) - 1):
            if self._cum_list[i] > hi:
                break
            (px, py), (qx, qy) = self._pts[i], self._pts[i + 1]
            dx, dy = qx - px, qy - py
            L2 = dx * dx + dy * dy
            t = 0.0 if L2 == 0 else min(max(((x - px) * dx + (y - py) * dy) / L2, 0.0), 1.0)
            s = self._cum_list[i] + t * math.sqrt(L2)
            if s > hi:  # the nearest point lies past the window: take the window's end
                t = (hi - self._cum_list[i]) / math.sqrt(L2)
                s = hi
            dist = math.hypot(px + t * dx - x, py + t * dy - y)
            if dist < best[0] - 1e-12:
                best = (dist, i, s)
        self._seg, self.progress = best[1], max(self.progress, best[2])

    @property
    def done(self) -> bool:
        """True once C is within 1 cm of the end of the path."""
        return self.length - self.progress < 0.01

    def command(self, pose: Any) -> tuple[float, float]:
        """``(v, omega)`` (m/s, rad/s) for the robot at ``pose`` (point C, world frame)."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        self._project(x, y)
        remaining = self.length - self.progress
        if remaining < 0.01:
            return 0.0, 0.0
        cx, cy = self._point_at(self.progress + self.lookahead)
        ex, ey = cx - x, cy - y
        dist = math.hypot(ex, ey)
        if dist < 1e-9:
            return 0.0, 0.0
        speed = self.speed * min(1.0, remaining / self.lookahead)
        ux, uy = speed * ex / dist, speed * ey / dist
        s, c = math.sin(th), math.cos(th)
        return c * ux + s * uy, (-s * ux + c * uy) / self.offset


class WheelOdometry:
    """Dead reckoning from noisy wheel increments (the SLAM input ``u_k``), odom frame.

    The true motion between two frames, expressed in the robot frame at the first of them,
    ``(dx, dy, dtheta)`` with length ``d = hypot(dx, dy)``, is corrupted as

    * ``dx * (1 + scale_bias) + N(0, (translation * d)^2)`` and ``dy + N(0, (translation * d)^2)``
      (wheel radius error and slip),
    * ``dtheta + heading_bias * d + N(0, (rotation * |dtheta| + heading * d)^2)`` (wheel base
      error and slip),

    and then composed from the true initial pose, so the odometry drifts without bound.

    Args:
        translation: std of the translation error per metre driven (m/m), >= 0.
        rotation: std of the heading error per radian turned (rad/rad), >= 0.
        heading: std of the heading error per metre driven (rad/m), >= 0.
        scale_bias: systematic relative error of the driven distance.
        heading_bias: systematic heading drift per metre driven (rad/m).
        seed: seed of the noise generator.
    """

    def __init__(
        self,
        translation: float = 0.0,
        rotation: float = 0.0,
        heading: float = 0.0,
        scale_bias: float = 0.0,
        heading_bias: float = 0.0,
        seed: int | None = None,
    ) -> None:
        self.translation = finite(translation, "translation", nonnegative=True)
        self.rotation = finite(rotation, "rotation", nonnegative=True)
        self.heading = finite(heading, "heading", nonnegative=True)
        self.scale_bias = finite(scale_bias, "scale_bias")
        self.heading_bias = finite(heading_bias, "heading_bias")
        self._rng = np.random.default_rng(seed)

    def integrate(self, true_poses: Any) -> FloatArray:
        """Odometry poses ``(F, 3)`` (odom frame = world frame at the first pose) of the true
        poses ``(F, 3)`` (world frame); vectorised over all frames."""
        p = as_float_array(true_poses, "true_poses", 2)
        if p.ndim != 2 or p.shape[1] != 3:
            raise InvalidInputError(f"true_poses must have shape (F, 3), got {p.shape}")
        if p.shape[0] < 2:
            return p.copy()
        dx, dy, dth = between(p[:-1], p[1:]).T
        dist = np.hypot(dx, dy)
        n = len(dx)
        rng = self._rng
        dx = dx * (1 + self.scale_bias) + rng.normal(0.0, 1.0, n) * self.translation * dist
        dy = dy + rng.normal(0.0, 1.0, n) * self.translation * dist
        sig_th = self.rotation * np.abs(dth) + self.heading * dist
        dth = dth + self.heading_bias * dist + rng.normal(0.0, 1.0, n) * sig_th
        th = p[0, 2] + np.concatenate([[0.0], np.cumsum(dth)])
        cth, sth = np.cos(th[:-1]), np.sin(th[:-1])
        x = p[0, 0] + np.concatenate([[0.0], np.cumsum(cth * dx - sth * dy)])
        y = p[0, 1] + np.concatenate([[0.0], np.cumsum(sth * dx + cth * dy)])
        return np.column_stack([x, y, wrap(th)])


__all__ = ["DiffDriveRobot", "PathFollower", "WheelOdometry"]
