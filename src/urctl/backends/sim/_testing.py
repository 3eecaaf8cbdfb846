"""Small helpers for the sim tests and benchmarks (not public API).

They stand in for the controller and IK layers (built elsewhere) so the backend can be
exercised on its own: a numerical IK by damped least squares on :func:`urctl.fk`, and a
quintic joint interpolation sampled at the control period.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import UnreachablePoseError
from urctl.kinematics.fk import fk
from urctl.models import URModel

Array = NDArray[np.float64]


def _err(T: Array, T_goal: Array) -> Array:
    dp = T_goal[:3, 3] - T[:3, 3]
    R = T_goal[:3, :3] @ T[:3, :3].T
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return np.concatenate([dp, w])


def ik_numeric(
    model: URModel,
    T_base_tcp: ArrayLike,
    q_seed: ArrayLike,
    T_tool0_tcp: ArrayLike | None = None,
    tol: float = 1e-10,
    iters: int = 200,
) -> Array:
    """Joint angles (rad) near ``q_seed`` with ``fk(q) @ T_tool0_tcp == T_base_tcp``."""
    Tg = np.asarray(T_base_tcp, dtype=float)
    Tt = np.eye(4) if T_tool0_tcp is None else np.asarray(T_tool0_tcp, dtype=float)
    q = np.array(q_seed, dtype=float)
    h = 1e-7
    for _ in range(iters):
        T = fk(model, q) @ Tt
        e = _err(T, Tg)
        if np.linalg.norm(e) < tol:
            return q
        J = np.empty((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            J[:, j] = -_err(fk(model, q + dq) @ Tt, Tg) / h + e / h
        lam = 1e-6
        q = q + J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), e)
    raise UnreachablePoseError("numerical IK did not converge")


def quintic_path(q_a: ArrayLike, q_b: ArrayLike, duration: float, period: float) -> Array:
    """Joint references from ``q_a`` to ``q_b`` (rad) with zero end velocity and
    acceleration, one row per control period, last row ``q_b``; ``(n, 6)``."""
    n = max(1, round(duration / period))
    s = np.arange(1, n + 1) / n
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    qa, qb = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    return qa + blend[:, None] * (qb - qa)


def move(robot, q_goal: ArrayLike, duration: float, settle: float = 0.0) -> None:
    """Stream a quintic path from the robot's last reference to ``q_goal``, then hold."""
    q_from = robot._q_ref
    for q in quintic_path(q_from, q_goal, duration, robot.control_period):
        robot.servo(q)
    for _ in range(round(settle / robot.control_period)):
        robot.servo(np.asarray(q_goal, dtype=float))
