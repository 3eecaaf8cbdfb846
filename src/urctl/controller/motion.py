"""Motions the emulated controller runs: URScript ``movej``, ``movel``, ``stopj``,
``speedj`` and the servo stream, each advancing the commanded joints one control period at
a time.

Units: radians, rad/s, rad/s^2, seconds. ``movej(q, a, v)`` moves on a straight joint line,
all joints starting and ending together, the leading joint at speed ``v`` and acceleration
``a`` (UR's URScript manual); the speed slider scales the speed by its fraction ``s`` and
the acceleration by ``s**2`` (the same path, slower in time), as UR's trajectory scaling
does. A new motion starts from rest at the current commanded joints.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from urctl.kinematics.fk import fk
from urctl.kinematics.ik import ik
from urctl.kinematics.select import nearest_equivalent
from urctl.models import URModel
from urctl.trajectory.cartesian import CartesianPath
from urctl.trajectory.profile import Trapezoid

Array = NDArray[np.float64]


class JointMove:
    """``movej``: the synchronised trapezoid from ``q_start`` to ``q_goal``."""

    def __init__(self, q_start: Array, q_goal: Array, speed: float, accel: float) -> None:
        self.q_start = np.asarray(q_start, dtype=np.float64).copy()
        self.q_goal = np.asarray(q_goal, dtype=np.float64).copy()
        self.delta = self.q_goal - self.q_start
        span = float(np.max(np.abs(self.delta)))
        self._span = span
        self.profile = Trapezoid(span, max(speed, 1e-6), max(accel, 1e-6))
        self.t = 0.0
        self.done = span == 0.0

    @property
    def duration(self) -> float:
        return self.profile.duration

    def step(self, dt: float) -> tuple[Array, Array]:
        """Advance ``dt`` seconds; the commanded joints and velocities then."""
        self.t += dt
        if self._span == 0.0 or self.t >= self.profile.duration:
            self.done = True
            return self.q_goal.copy(), np.zeros(6)
        s, sd = self.profile.at(self.t)
        return self.q_start + (s / self._span) * self.delta, (sd / self._span) * self.delta


class JointStop:
    """``stopj(a)``: every joint decelerates from its velocity at a common rate, the fastest
    at ``decel`` rad/s^2, so the arm stops on its current path."""

    def __init__(self, q: Array, qd: Array, decel: float) -> None:
        self.q = np.asarray(q, dtype=np.float64).copy()
        self.qd0 = np.asarray(qd, dtype=np.float64).copy()
        peak = float(np.max(np.abs(self.qd0)))
        self.duration = peak / max(decel, 1e-6)
        self.t = 0.0
        self.done = self.duration <= 0.0

    def step(self, dt: float) -> tuple[Array, Array]:
        if self.done:
            return self.q.copy(), np.zeros(6)
        t1 = min(self.t + dt, self.duration)
        # velocity falls linearly: qd(t) = qd0 (1 - t/T); integrate over [t, t1]
        T = self.duration
        frac = (t1 - self.t) - (t1 * t1 - self.t * self.t) / (2.0 * T)
        self.q = self.q + self.qd0 * frac
        self.t = t1
        if self.t >= T:
            self.done = True
            return self.q.copy(), np.zeros(6)
        return self.q.copy(), self.qd0 * (1.0 - self.t / T)


def servo_step(q_cmd: Array, target: Array, qd_max: Array, dt: float) -> tuple[Array, Array]:
    """One servo period toward ``target``: the step is cut to ``qd_max * dt`` per joint.

    UR's ``servoj(q, t, lookahead_time, gain)`` reaches a reachable target in ``t``; a
    target farther than the joints can go in one period is followed at the speed limit
    here (the real controller may instead protective-stop on such a jump; not emulated).
    """
    limit = np.asarray(qd_max, dtype=np.float64) * dt
    step = np.clip(np.asarray(target, dtype=np.float64) - q_cmd, -limit, limit)
    return q_cmd + step, step / dt


class MotionError(Exception):
    """A motion the script cannot carry on (no IK solution, a joint jump): the URScript
    program would stop with a runtime error."""


def nearest_ik(model: URModel, T_base_tool0: Array, q_ref: Array) -> Array:
    """URScript ``get_inverse_kin(pose, qnear)``: the IK solution nearest ``q_ref``
    (radians; equivalents 2 pi apart inside the limits considered). Raises
    :class:`MotionError` when the pose has none."""
    sols = ik(model, T_base_tool0, q_ref)
    cand = nearest_equivalent(sols, q_ref, model.q_min, model.q_max)
    ok = np.all(np.isfinite(cand), axis=-1)
    if not np.any(ok):
        raise MotionError("no inverse kinematics solution for the target pose")
    dist = np.where(ok, np.max(np.abs(np.where(ok[:, None], cand, 0.0) - q_ref), axis=-1), np.inf)
    return np.asarray(cand[int(np.argmin(dist))], dtype=np.float64)


class CartesianMove:
    """``movel``: the TCP on a straight line (rotation interpolated on the same path
    parameter) at tool speed ``speed`` m/s and acceleration ``accel`` m/s^2; the rotation is
    limited to :data:`ANGULAR_SPEED` rad/s and :data:`ANGULAR_ACCEL` rad/s^2 (urctl's
    Cartesian defaults; UR's own rotation limits are not modelled). Each period's joints are
    the IK solution nearest the previous ones; a step faster than 1.5 x the joint speed
    limits (a singularity on the way) raises :class:`MotionError`."""

    ANGULAR_SPEED = 1.0
    ANGULAR_ACCEL = 4.0

    def __init__(
        self,
        model: URModel,
        T_tool0_tcp: Array,
        q_start: Array,
        T_base_goal_tcp: Array,
        speed: float,
        accel: float,
    ) -> None:
        self.model = model
        self.T_tcp_tool0 = np.linalg.inv(T_tool0_tcp)
        self.q = np.asarray(q_start, dtype=np.float64).copy()
        T_start = fk(model, self.q) @ T_tool0_tcp
        self.path = CartesianPath(
            T_start,
            T_base_goal_tcp,
            speed=max(speed, 1e-6),
            accel=max(accel, 1e-6),
            angular_speed=self.ANGULAR_SPEED,
            angular_accel=self.ANGULAR_ACCEL,
        )
        self.q_goal = nearest_ik(model, T_base_goal_tcp @ self.T_tcp_tool0, self.q)
        self.t = 0.0
        self.done = self.path.duration == 0.0

    def step(self, dt: float) -> tuple[Array, Array]:
        self.t += dt
        T, _ = self.path.sample(self.t)
        q = nearest_ik(self.model, T @ self.T_tcp_tool0, self.q)
        qd = (q - self.q) / dt
        if np.any(np.abs(qd) > 1.5 * self.model.qd_max):
            raise MotionError(
                "movel: a joint would exceed its speed limit (singularity on the line)"
            )
        self.q = q
        if self.t >= self.path.duration:
            self.done = True
            return q.copy(), np.zeros(6)
        return q.copy(), qd


def ramp(v: Array, target: Array, limit: float) -> Array:
    """``v`` moved toward ``target`` by at most ``limit`` in its fastest-changing entry (the
    others in proportion, so the velocity keeps its direction of change)."""
    diff = target - v
    peak = float(np.max(np.abs(diff)))
    return target.copy() if peak <= limit else v + diff * (limit / peak)


class SpeedJ:
    """``speedj(qd, a)``: the joint velocities ramp to ``qd_target`` at ``accel`` (rad/s^2,
    the fastest-changing joint) and hold there until replaced or stopped."""

    def __init__(self, q: Array, qd: Array) -> None:
        self.q = np.asarray(q, dtype=np.float64).copy()
        self.qd = np.asarray(qd, dtype=np.float64).copy()
        self.target = self.qd.copy()
        self.accel = 1.0
        self.done = False

    def set(self, qd_target: Array, accel: float) -> None:
        self.target = np.asarray(qd_target, dtype=np.float64).copy()
        self.accel = max(accel, 1e-6)

    @property
    def reached(self) -> bool:
        """The joint velocities are at their target."""
        return bool(np.allclose(self.qd, self.target))

    def step(self, dt: float) -> tuple[Array, Array]:
        self.qd = ramp(self.qd, self.target, self.accel * dt)
        self.q = self.q + self.qd * dt
        return self.q.copy(), self.qd.copy()
