"""The collision kernels' clearance, batched with numpy (the path without numba, and an
independent implementation the tests compare the compiled kernels with).

Same results as :func:`urctl.collision._kernels.query_batch_p` (full query): for each
configuration the smallest pair distance minus its margin, and the closest pair
``[kind, a, b]`` (kind 0 self, 1 table, 2 obstacle).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from urctl.collision._kernels import GOLDEN_ITERATIONS

Array = NDArray[np.float64]

_GR = 0.6180339887498949


def dh_frames(Q: Array, dh: Array) -> Array:
    """``T_base_i`` for frames 0..6, ``(N, 7, 4, 4)``."""
    N = Q.shape[0]
    F = np.zeros((N, 7, 4, 4))
    F[:, 0] = np.eye(4)
    for k in range(6):
        th = Q[:, k] + dh[4, k]
        ct, st = np.cos(th), np.sin(th)
        ca, sa = dh[2, k], dh[3, k]
        A = np.zeros((N, 4, 4))
        A[:, 0, 0] = ct
        A[:, 0, 1] = -st * ca
        A[:, 0, 2] = st * sa
        A[:, 0, 3] = dh[1, k] * ct
        A[:, 1, 0] = st
        A[:, 1, 1] = ct * ca
        A[:, 1, 2] = -ct * sa
        A[:, 1, 3] = dh[1, k] * st
        A[:, 2, 1] = sa
        A[:, 2, 2] = ca
        A[:, 2, 3] = dh[0, k]
        A[:, 3, 3] = 1.0
        F[:, k + 1] = F[:, k] @ A
    return F


def world(Q: Array, dh: Array, cb: NDArray[np.int64], cp: Array) -> Array:
    """Capsule endpoints in base, ``(N, C, 2, 3)``."""
    F = dh_frames(Q, dh)[:, cb]  # (N, C, 4, 4)
    return np.einsum("ncij,cej->ncei", F[..., :3, :3], cp) + F[:, :, None, :3, 3]


def seg_seg(p1: Array, q1: Array, p2: Array, q2: Array) -> Array:
    """Distances between segments p1-q1 and p2-q2 (``(..., 3)`` each; Ericson 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    eps = 1e-18
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = a * e - b * b
        s = np.where(denom > eps * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(
            t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s)
        )
        t = np.clip(t, 0.0, 1.0)
        # degenerate segments
        s = np.where(a <= eps, 0.0, np.where(e <= eps, np.clip(-c / a, 0.0, 1.0), s))
        t = np.where(e <= eps, 0.0, np.where(a <= eps, np.clip(f / e, 0.0, 1.0), t))
    s = np.nan_to_num(s)
    t = np.nan_to_num(t)
    diff = p1 + d1 * s[..., None] - (p2 + d2 * t[..., None])
    return np.sqrt(np.sum(diff * diff, -1))


def pt_seg(p: Array, a: Array, b: Array) -> Array:
    """Distances from points p to segments a-b (Ericson 5.1.2)."""
    d = b - a
    L = np.sum(d * d, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(L > 1e-18, np.sum((p - a) * d, -1) / L, 0.0)
    t = np.clip(np.nan_to_num(t), 0.0, 1.0)
    c = a + t[..., None] * d - p
    return np.sqrt(np.sum(c * c, -1))


def sdf(p: Array, kind: int, c: Array, R: Array, dim: Array) -> Array:
    """Signed distance of points ``p (..., 3)`` to a box (kind 1) or cylinder (kind 2)."""
    loc = (p - c) @ R
    if kind == 1:
        qv = np.abs(loc) - dim
        out = np.linalg.norm(np.maximum(qv, 0.0), axis=-1)
        return out + np.minimum(np.max(qv, axis=-1), 0.0)
    dr = np.hypot(loc[..., 0], loc[..., 1]) - dim[0]
    dz = np.abs(loc[..., 2]) - dim[1]
    return np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0)) + np.minimum(np.maximum(dr, dz), 0.0)


def seg_solid(a: Array, b: Array, kind: int, c: Array, R: Array, dim: Array) -> Array:
    """Smallest signed distance of segments a-b to a box or cylinder (golden section)."""
    d = b - a
    lo = np.zeros(a.shape[:-1])
    hi = np.ones(a.shape[:-1])
    x1 = hi - _GR * (hi - lo)
    x2 = lo + _GR * (hi - lo)
    f1 = sdf(a + x1[..., None] * d, kind, c, R, dim)
    f2 = sdf(a + x2[..., None] * d, kind, c, R, dim)
    for _ in range(GOLDEN_ITERATIONS):
        left = f1 < f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1 = np.where(left, hi - _GR * (hi - lo), x2)
        nx2 = np.where(left, x1, lo + _GR * (hi - lo))
        nf1 = np.where(left, sdf(a + nx1[..., None] * d, kind, c, R, dim), f2)
        nf2 = np.where(left, f1, sdf(a + nx2[..., None] * d, kind, c, R, dim))
        x1, x2, f1, f2 = nx1, nx2, nf1, nf2
    return np.minimum.reduce([f1, f2, sdf(a, kind, c, R, dim), sdf(b, kind, c, R, dim)])


def clearance_batch(Q, args) -> tuple[Array, NDArray[np.int64]]:  # type: ignore[no-untyped-def]
    """Capsule clearances ``(N,)`` of configurations ``Q`` and each one's closest pair ``(N, 3)``
    (the kernels' ``[kind, a, b]``); ``args`` the checker's sixteen model and margin arrays."""
    dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, _obnd, emarg, _rad = args
    N = Q.shape[0]
    W = world(Q, dh, cb, cp)  # (N, C, 2, 3)
    cand: list[Array] = []
    tags: list[tuple[int, int, int]] = []
    for c_ in np.flatnonzero(ctab):
        c = int(c_)
        z = W[:, c] @ plane[:3] + plane[3]
        cand.append(np.min(z, axis=-1) - cr[c] - cmarg[c])
        tags.append((1, c, -1))
    for k in range(ok.shape[0]):
        for c in range(cb.shape[0]):
            a, b = W[:, c, 0], W[:, c, 1]
            if ok[k] == 0:
                d = pt_seg(np.broadcast_to(oc[k], a.shape), a, b) - odim[k, 0]
            else:
                d = seg_solid(a, b, int(ok[k]), oc[k], oR[k], odim[k])
            cand.append(d - cr[c] - emarg)
            tags.append((2, c, k))
    if pairs.shape[0]:
        A = W[:, pairs[:, 0]]
        B = W[:, pairs[:, 1]]
        d = (
            seg_seg(A[:, :, 0], A[:, :, 1], B[:, :, 0], B[:, :, 1])
            - cr[pairs[:, 0]]
            - cr[pairs[:, 1]]
            - smarg
        )
        for p in range(pairs.shape[0]):
            cand.append(d[:, p])
            tags.append((0, int(pairs[p, 0]), int(pairs[p, 1])))
    if not cand:
        return np.full(N, 1e300), np.full((N, 3), -1, dtype=np.int64)
    M = np.stack(cand, axis=-1)
    k = np.argmin(M, axis=-1)
    info = np.array(tags, dtype=np.int64)[k]
    return M[np.arange(N), k], info
