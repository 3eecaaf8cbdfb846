"""The numerical core of calibrated IK (:mod:`urctl.kinematics._calibrated`): FK with the
geometric Jacobian of a general DH table, the pose error, and damped Newton
(Levenberg-Marquardt with step acceptance) on the exact FK, batched. numpy only.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from urctl.models import URModel

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: Newton stops when the largest of the position (m) and rotation (rad) residuals is below this.
NEWTON_TOL = 1e-15
NEWTON_ITERS = 25


def _wrap(x: Array) -> Array:
    return np.mod(x + math.pi, 2.0 * math.pi) - math.pi


def _dist(a: Array, b: Array) -> Array:
    """Largest wrapped joint difference (rad)."""
    return np.max(np.abs(_wrap(a - b)), axis=-1)


def _pose_and_jacobian(model: URModel, q: Array) -> tuple[Array, Array]:
    """Flange pose ``(n, 4, 4)`` and geometric Jacobian at the flange ``(n, 6, 6)``, ``q`` (n, 6)."""
    th = q + model.q_offset
    ct, st = np.cos(th), np.sin(th)
    ca, sa = np.cos(model.alpha), np.sin(model.alpha)
    a, d = model.a, model.d
    n = len(q)
    A = np.zeros((n, 6, 4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = d
    A[..., 3, 3] = 1.0
    z = np.empty((n, 6, 3))
    o = np.empty((n, 6, 3))
    z[:, 0] = (0.0, 0.0, 1.0)
    o[:, 0] = 0.0
    T = A[:, 0]
    for i in range(1, 6):
        z[:, i] = T[:, :3, 2]
        o[:, i] = T[:, :3, 3]
        T = T @ A[:, i]
    J = np.concatenate([np.cross(z, T[:, None, :3, 3] - o), z], axis=-1)
    return T, np.swapaxes(J, -1, -2)


def _error(T: Array, Tt: Array) -> tuple[Array, Array]:
    """Space-frame error ``[p_t - p; w]`` (``w`` the rotation vector of ``R_t R^T``) and the
    residual ``max(|p_t - p|_inf, angle)`` (m / rad), written out so that no branch of a
    rotation log runs on rows it does not apply to (se3.so3_log's near-pi branch over a
    whole batch overflowed on rows near identity: the RuntimeWarning this solver raised)."""
    M = Tt[..., :3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2)
    v = 0.5 * np.stack(
        [M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]],
        axis=-1,
    )
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (M[..., 0, 0] + M[..., 1, 1] + M[..., 2, 2] - 1.0)
    ang = np.arctan2(s, c)
    # angle / sin(angle) (atan2 keeps it exact down to tiny angles; 1 at the identity)
    f = np.where(s > 0.0, ang / np.where(s > 0.0, s, 1.0), 1.0)
    w = f[..., None] * v
    # Within 1e-6 of pi sin(angle) carries the axis badly: take it from the symmetric part
    # (M + M^T) / 2 - c I = (1 - c) u u^T, on those rows only, the sign from v.
    pi_rows = np.nonzero((c < 0.0) & (s < 1e-6))
    if len(pi_rows[0]):
        Mp = M[pi_rows]
        B = 0.5 * (Mp + np.swapaxes(Mp, -1, -2)) - c[pi_rows][..., None, None] * np.eye(3)
        k = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(B, k[:, None, None], axis=-1)[..., 0]
        u = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.where(np.einsum("ni,ni->n", u, v[pi_rows]) < 0.0, -1.0, 1.0)
        w[pi_rows] = (sign * ang[pi_rows])[:, None] * u
    e = np.empty((*T.shape[:-2], 6))
    e[..., :3] = Tt[..., :3, 3] - T[..., :3, 3]
    e[..., 3:] = w
    r = np.maximum(np.max(np.abs(e[..., :3]), axis=-1), ang)
    return e, r


def newton(
    model: URModel,
    T: Array,
    q0: Array,
    iters: int = NEWTON_ITERS,
    free: int = 6,
    hold: int | None = None,
) -> tuple[Array, Array]:
    """Damped Newton on the exact FK from ``q0`` ``(..., 6)`` to poses ``T`` ``(..., 4, 4)``,
    with a backtracking line search on the residual (a step is halved until it reduces it)
    and a 0.5 rad trust region.

    Returns the refined angles (wrapped) and their residual (largest of metres / radians;
    inf for rows whose seed is NaN). ``free=5`` keeps ``q6`` fixed; ``hold=j`` keeps joint
    ``j`` fixed (Gauss-Newton on the other five).
    """
    shape = q0.shape[:-1]
    q0f = q0.reshape(-1, 6)
    Tf = np.broadcast_to(T, (*shape, 4, 4)).reshape(-1, 4, 4)
    if hold is None and free < 6:
        hold = 5
    seeded = np.all(np.isfinite(q0f), axis=-1)
    q = np.where(seeded[:, None], q0f, 0.0)
    Tq, J = _pose_and_jacobian(model, q)
    e, r = _error(Tq, Tf)
    if hold is not None:
        J[:, :, hold] = 0.0
    reg = 1e-14 * np.eye(6)
    if hold is not None:
        reg[hold, hold] = 1.0
    stalled = ~seeded
    for _ in range(iters):
        act = np.nonzero(~stalled & (r > NEWTON_TOL))[0]
        if not len(act):
            break
        Ja, ea, qa, ra, Ta = J[act], e[act], q[act], r[act], Tf[act]
        JT = np.swapaxes(Ja, -1, -2)
        dq = np.linalg.solve(JT @ Ja + reg, (JT @ ea[..., None]))[..., 0]
        big = np.max(np.abs(dq), axis=-1)
        dq *= np.minimum(1.0, 0.5 / np.maximum(big, 1e-300))[:, None]
        done = np.zeros(len(act), dtype=bool)
        alpha = 1.0
        for _ls in range(8):
            todo = np.nonzero(~done)[0]
            if not len(todo):
                break
            qn = qa[todo] + alpha * dq[todo]
            Tn, Jn = _pose_and_jacobian(model, qn)
            en, rn = _error(Tn, Ta[todo])
            better = rn < ra[todo]
            w = todo[better]
            sel = act[w]
            q[sel] = qn[better]
            J[sel] = Jn[better]
            e[sel] = en[better]
            r[sel] = rn[better]
            done[w] = True
            alpha *= 0.5
        if hold is not None:
            J[act, :, hold] = 0.0
        stalled[act[~done]] = True
    r = np.where(seeded, r, np.inf)
    return _wrap(q).reshape(*shape, 6), r.reshape(shape)


def _inv(T: Array) -> Array:
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def _fk(model: URModel, q: Array) -> Array:
    shape = q.shape[:-1]
    T, _ = _pose_and_jacobian(model, q.reshape(-1, 6))
    return T.reshape(*shape, 4, 4)
