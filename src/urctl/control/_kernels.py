"""Compiled per-step kernels for the control loop (numba, optional).

One configuration at a time: DH frames, TCP pose, body Jacobian at the TCP, manipulability,
singularity measure, lowest robot point above the table, and the SE(3) log of the error.
They compute the same quantities as :mod:`urctl.kinematics` and :mod:`urctl.se3`
(tests compare them); numpy code in :mod:`urctl.control.fastkin` runs when numba is absent.
"""

from __future__ import annotations

import math

import numpy as np

from urctl.kinematics._frames import frames as _frames_jit
from urctl.kinematics._frames import frames_py as _frames
from urctl.kinematics._jit import HAVE_NUMBA

if HAVE_NUMBA:  # pragma: no cover
    import numba


def _state(q, dh, Ttcp, wz, scale, T, J):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Fill T (T_base_tcp) and J (body Jacobian at the TCP); return (manip, sing, height)."""
    F = np.empty((7, 4, 4))
    _frames(q, dh, F)
    for i in range(3):
        for j in range(4):
            s = F[6, i, 3] if j == 3 else 0.0
            for m in range(3):
                s += F[6, i, m] * Ttcp[m, j]
            T[i, j] = s
    T[3, 0] = 0.0
    T[3, 1] = 0.0
    T[3, 2] = 0.0
    T[3, 3] = 1.0
    px, py, pz = T[0, 3], T[1, 3], T[2, 3]
    for k in range(6):
        zx, zy, zz = F[k, 0, 2], F[k, 1, 2], F[k, 2, 2]
        rx, ry, rz = F[k, 0, 3] - px, F[k, 1, 3] - py, F[k, 2, 3] - pz
        cx = ry * zz - rz * zy
        cy = rz * zx - rx * zz
        cz = rx * zy - ry * zx
        for i in range(3):
            J[i, k] = T[0, i] * cx + T[1, i] * cy + T[2, i] * cz
            J[i + 3, k] = T[0, i] * zx + T[1, i] * zy + T[2, i] * zz
    q2 = q[1] + dh[4, 1]
    q3 = q[2] + dh[4, 2]
    q4 = q[3] + dh[4, 3]
    q5 = q[4] + dh[4, 4]
    a2 = dh[1, 1]
    a3 = dh[1, 2]
    d5 = dh[0, 4]
    shoulder = abs(a2 * math.cos(q2) + a3 * math.cos(q2 + q3) + d5 * math.sin(q2 + q3 + q4))
    e = abs(math.sin(q3))
    w = abs(math.sin(q5))
    manip = abs(a2 * a3) * shoulder * e * w
    sing = min(shoulder / scale, min(e, w))
    h = 1e300
    for k in range(2, 7):
        z = wz[0] * F[k, 0, 3] + wz[1] * F[k, 1, 3] + wz[2] * F[k, 2, 3] + wz[3]
        h = min(h, z)
    h = min(h, wz[0] * px + wz[1] * py + wz[2] * pz + wz[3])
    return manip, sing, h


def _clearance(q, dh, Ttcp, wz, margin, tcp_margin):  # type: ignore[no-untyped-def]  # pragma: no cover
    F = np.empty((7, 4, 4))
    _frames(q, dh, F)
    c = 1e300
    for k in range(2, 7):
        z = wz[0] * F[k, 0, 3] + wz[1] * F[k, 1, 3] + wz[2] * F[k, 2, 3] + wz[3]
        c = min(c, z - margin)
    tz = 0.0
    for m in range(3):
        tz += F[6, 2, m] * Ttcp[m, 3]
    # TCP position in base: F6 (R p_tcp + p6); its world z:
    tx = F[6, 0, 3] + F[6, 0, 0] * Ttcp[0, 3] + F[6, 0, 1] * Ttcp[1, 3] + F[6, 0, 2] * Ttcp[2, 3]
    ty = F[6, 1, 3] + F[6, 1, 0] * Ttcp[0, 3] + F[6, 1, 1] * Ttcp[1, 3] + F[6, 1, 2] * Ttcp[2, 3]
    tzz = F[6, 2, 3] + tz
    c = min(c, wz[0] * tx + wz[1] * ty + wz[2] * tzz + wz[3] - tcp_margin)
    return c


def _log_error(T, G, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """out = log(T^-1 G) as [v; w] (body error twist in T's frame)."""
    # E = T^-1 G: R = T_R^T G_R, p = T_R^T (G_p - T_p)
    R = np.empty((3, 3))
    p = np.empty(3)
    for i in range(3):
        for j in range(3):
            R[i, j] = T[0, i] * G[0, j] + T[1, i] * G[1, j] + T[2, i] * G[2, j]
        p[i] = (
            T[0, i] * (G[0, 3] - T[0, 3])
            + T[1, i] * (G[1, 3] - T[1, 3])
            + T[2, i] * (G[2, 3] - T[2, 3])
        )
    vx = 0.5 * (R[2, 1] - R[1, 2])
    vy = 0.5 * (R[0, 2] - R[2, 0])
    vz = 0.5 * (R[1, 0] - R[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    th = math.atan2(s, c)
    if th < 1e-4:
        f = 1.0 + th * th / 6.0
        wx, wy, wz = f * vx, f * vy, f * vz
    elif th > math.pi - 1e-3:
        # axis from the symmetric part
        cc = math.cos(th)
        best = 0
        bd = -1.0
        for k in range(3):
            dk = (R[k, k] - cc) / (1.0 - cc)
            if dk > bd:
                bd = dk
                best = k
        ax = np.empty(3)
        for i in range(3):
            sym = 0.5 * (R[i, best] + R[best, i])
            if i == best:
                sym -= cc
            ax[i] = sym / (1.0 - cc)
        n = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        sg = 1.0 if (ax[0] * vx + ax[1] * vy + ax[2] * vz) >= 0.0 else -1.0
        wx, wy, wz = sg * th * ax[0] / n, sg * th * ax[1] / n, sg * th * ax[2] / n
    else:
        f = th / math.sin(th)
        wx, wy, wz = f * vx, f * vy, f * vz
    if th < 1e-4:
        b = 1.0 / 12.0 + th * th / 720.0
    else:
        b = (1.0 - th * math.sin(th) / (2.0 * (1.0 - math.cos(th)))) / (th * th)
    # V^-1 p = p - 0.5 w x p + b w x (w x p)
    cx = wy * p[2] - wz * p[1]
    cy = wz * p[0] - wx * p[2]
    cz = wx * p[1] - wy * p[0]
    ccx = wy * cz - wz * cy
    ccy = wz * cx - wx * cz
    ccz = wx * cy - wy * cx
    out[0] = p[0] - 0.5 * cx + b * ccx
    out[1] = p[1] - 0.5 * cy + b * ccy
    out[2] = p[2] - 0.5 * cz + b * ccz
    out[3] = wx
    out[4] = wy
    out[5] = wz


def _solve6(A, b):  # type: ignore[no-untyped-def]  # pragma: no cover
    """x with A x = b for a 6x6 A (Gaussian elimination, partial pivoting); NaN if singular."""
    M = A.copy()
    x = b.copy()
    n = 6
    for k in range(n):
        piv = k
        best = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > best:
                best = abs(M[i, k])
                piv = i
        if best < 1e-300:
            for i in range(n):
                x[i] = np.nan
            return x
        if piv != k:
            for j in range(n):
                tmp = M[k, j]
                M[k, j] = M[piv, j]
                M[piv, j] = tmp
            tmp = x[k]
            x[k] = x[piv]
            x[piv] = tmp
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            if f != 0.0:
                for j in range(k, n):
                    M[i, j] -= f * M[k, j]
                x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]
    return x


def _dls6(J, v, lam2):  # type: ignore[no-untyped-def]  # pragma: no cover
    """J^T (J J^T + lam2 I)^-1 v."""
    A = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += J[i, k] * J[j, k]
            A[i, j] = s + (lam2 if i == j else 0.0)
    y = solve6(A, v)
    out = np.empty(6)
    for k in range(6):
        s = 0.0
        for i in range(6):
            s += J[i, k] * y[i]
        out[k] = s
    return out


def _pose_errors(T, G):  # type: ignore[no-untyped-def]  # pragma: no cover
    """docs/design.md position (m) and rotation (Frobenius) errors of T against G."""
    pe = 0.0
    for i in range(3):
        d = T[i, 3] - G[i, 3]
        pe += d * d
    re = 0.0
    for i in range(3):
        for j in range(3):
            d = T[i, j] - G[i, j]
            re += d * d
    return math.sqrt(pe), math.sqrt(re)


def _clip_scale(q_prev, q_cmd, qmin, qmax, step_lim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Clip q_cmd into the limits and scale the step so |step_i| <= step_lim_i.

    Returns (q, clipped, scale); scale < 0 marks a non-finite command (hold position)."""
    out = np.empty(6)
    clipped = False
    for i in range(6):
        if not math.isfinite(q_cmd[i]):
            for j in range(6):
                out[j] = q_prev[j]
            return out, False, -1.0
        v = q_cmd[i]
        if v < qmin[i]:
            v = qmin[i]
            clipped = True
        elif v > qmax[i]:
            v = qmax[i]
            clipped = True
        out[i] = v
    ratio = 0.0
    for i in range(6):
        r = abs(out[i] - q_prev[i]) / step_lim[i]
        if r > ratio:
            ratio = r
    scale = 1.0
    if ratio > 1.0:
        scale = 1.0 / ratio
        f = scale * (1.0 - 1e-12)
        for i in range(6):
            out[i] = q_prev[i] + (out[i] - q_prev[i]) * f
    return out, clipped, scale


if HAVE_NUMBA:  # pragma: no cover
    solve6 = numba.njit(cache=True, nogil=True)(_solve6)
    dls6 = numba.njit(cache=True, nogil=True)(_dls6)
    pose_errors = numba.njit(cache=True, nogil=True)(_pose_errors)
    clip_scale = numba.njit(cache=True, nogil=True)(_clip_scale)
    frames = _frames_jit
    _frames = _frames_jit
    state = numba.njit(cache=True, nogil=True)(_state)
    clearance = numba.njit(cache=True, nogil=True)(_clearance)
    log_error = numba.njit(cache=True, nogil=True)(_log_error)
