"""Time-optimal synchronised joint motion between two moving states: every joint goes from
``(q0, v0)`` to ``(q1, v1)`` (rad, rad/s) in the same time ``T``, each with at most three
phases (full acceleration, cruise, full acceleration; infinite jerk, like the trapezoids of
:mod:`urctl.trajectory.profile`), under ``|v| <= v_max`` and ``|a| <= a_max``. ``T`` is the
shortest time in which every joint can do its own motion (found by a scan, then bisection).

It joins the end of one path (leaving at speed) to the start of another (arriving at speed)
without following a fixed geometric path in between: the joints' motion is not a straight
line, so a caller that needs it collision-free checks its samples (as a blend's).

For a joint and a duration ``T`` the reachable distances form an interval: with cruise speed
``c`` the distance ``D(c) = (v0+c)/2 t1 + c t2 + (c+v1)/2 t3`` (``t1 = |c - v0|/a``,
``t3 = |v1 - c|/a``, ``t2 = T - t1 - t3 >= 0``) grows monotonically in ``c`` (its slope is
``t2``, or ``T - |v0 - v1|/a``), so ``c`` is found by bisection.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError

Array = NDArray[np.float64]

__all__ = ["SyncedMotion"]

#: Longest synchronised motion searched (s).
_MAX_T = 60.0
#: Scan step of the duration (relative), refined by bisection afterwards.
_SCAN = 1.01


def _distance(c: Array, T: float, v0: Array, v1: Array, a: Array) -> Array:
    t1 = np.abs(c - v0) / a
    t3 = np.abs(v1 - c) / a
    t2 = T - t1 - t3
    return 0.5 * (v0 + c) * t1 + c * t2 + 0.5 * (c + v1) * t3


def _c_range(T: float, v0: Array, v1: Array, a: Array, vm: Array) -> tuple[Array, Array, Any]:
    lo = np.maximum(0.5 * (v0 + v1 - a * T), -vm)
    hi = np.minimum(0.5 * (v0 + v1 + a * T), vm)
    ok = (np.abs(v0 - v1) <= a * T * (1 + 1e-12)) & (lo <= hi)
    return lo, hi, ok


class SyncedMotion:
    """The synchronised motion (see the module docstring).

    Attributes:
        duration: s. q_start, q_goal: rad. v_start, v_goal: rad/s.
        qd_max, qdd_max: the limits (rad/s, rad/s^2).
    """

    def __init__(
        self,
        q0: ArrayLike,
        v0: ArrayLike,
        q1: ArrayLike,
        v1: ArrayLike,
        v_max: ArrayLike,
        a_max: ArrayLike,
    ) -> None:
        self.q_start = np.asarray(q0, dtype=np.float64).copy()
        self.q_goal = np.asarray(q1, dtype=np.float64).copy()
        self.v_start = np.asarray(v0, dtype=np.float64).copy()
        self.v_goal = np.asarray(v1, dtype=np.float64).copy()
        D = self.q_start.shape[0]
        vm = np.broadcast_to(np.asarray(v_max, dtype=np.float64), (D,)).copy()
        am = np.broadcast_to(np.asarray(a_max, dtype=np.float64), (D,)).copy()
        if not (np.all(vm > 0) and np.all(am > 0)):
            raise InvalidInputError("joint speed and acceleration limits must be positive")
        if np.any(np.abs(self.v_start) > vm * (1 + 1e-9)) or np.any(
            np.abs(self.v_goal) > vm * (1 + 1e-9)
        ):
            raise InvalidInputError("start and goal speeds must be within the speed limits")
        self.qd_max, self.qdd_max = vm, am
        d = self.q_goal - self.q_start
        T0 = float(np.max(np.abs(self.v_start - self.v_goal) / am))
        T = max(T0, 1e-6)
        prev = 0.0
        while not self._feasible(T, d):
            prev = T
            T *= _SCAN
            if T > _MAX_T:
                raise InvalidInputError(
                    "no synchronised motion between these states within 60 s; check the limits"
                )
        lo, hi = prev, T
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if self._feasible(mid, d):
                hi = mid
            else:
                lo = mid
        self.duration = float(hi)
        self._c = self._cruise(self.duration, d)

    def _feasible(self, T: float, d: Array) -> bool:
        v0, v1, a, vm = self.v_start, self.v_goal, self.qdd_max, self.qd_max
        lo, hi, ok = _c_range(T, v0, v1, a, vm)
        if not np.all(ok):
            return False
        tol = 1e-12 + 1e-9 * np.abs(d)
        return bool(
            np.all(_distance(lo, T, v0, v1, a) <= d + tol)
            and np.all(_distance(hi, T, v0, v1, a) >= d - tol)
        )

    def _cruise(self, T: float, d: Array) -> Array:
        v0, v1, a = self.v_start, self.v_goal, self.qdd_max
        lo, hi, _ = _c_range(T, v0, v1, a, self.qd_max)
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            below = _distance(mid, T, v0, v1, a) < d
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)

    def sample(self, t: float) -> tuple[Array, Array, Array]:
        """Joint positions (rad), velocities (rad/s), accelerations (rad/s^2) at ``t`` (s),
        clamped to ``[0, duration]`` (the end states exactly outside)."""
        if t <= 0.0:
            return self.q_start.copy(), self.v_start.copy(), np.zeros_like(self.q_start)
        T = self.duration
        if t >= T:
            return self.q_goal.copy(), self.v_goal.copy(), np.zeros_like(self.q_start)
        v0, v1, a, c = self.v_start, self.v_goal, self.qdd_max, self._c
        t1 = np.abs(c - v0) / a
        t3 = np.abs(v1 - c) / a
        a1 = np.sign(c - v0) * a
        a3 = np.sign(v1 - c) * a
        t2 = T - t1 - t3
        # phase 1
        tau1 = np.minimum(t, t1)
        q = self.q_start + v0 * tau1 + 0.5 * a1 * tau1 * tau1
        v = v0 + a1 * tau1
        acc = np.where(t < t1, a1, 0.0)
        # phase 2
        tau2 = np.clip(t - t1, 0.0, t2)
        q = q + c * tau2
        # phase 3
        tau3 = np.clip(t - t1 - t2, 0.0, t3)
        q = q + c * tau3 + 0.5 * a3 * tau3 * tau3
        v = np.where(t > t1, c + a3 * tau3, v)
        acc = np.where(t > t1 + t2, a3, acc)
        return q, v, acc
