"""Joint motions the emulated controller runs: URScript ``movej``, ``stopj`` and the servo
stream, each advancing the commanded joints one control period at a time.

Units: radians, rad/s, rad/s^2, seconds. ``movej(q, a, v)`` moves on a straight joint line,
all joints starting and ending together, the leading joint at speed ``v`` and acceleration
``a`` (UR's URScript manual); the speed slider scales the speed by its fraction ``s`` and
the acceleration by ``s**2`` (the same path, slower in time), as UR's trajectory scaling
does. A new motion starts from rest at the current commanded joints.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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
