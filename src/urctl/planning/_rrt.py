"""Compiled RRT-Connect in joint space (Kuffner and LaValle, ICRA 2000), every edge proven
free by the collision kernels' conservative advancement.

Two trees: ``tree 0`` grows from the start, ``tree 1`` from every goal candidate (several
roots). Each iteration samples a configuration in the box ``[lo, hi]``, *extends* the current
tree toward it by at most ``step`` rad (as far as the edge is proven free), then *connects*
the other tree to the new node greedily: one straight edge, kept up to the fraction proven
free. The trees swap roles every iteration.

State lives in arrays so the search runs in chunks of iterations and the caller checks the
wall clock between chunks (numba code has no clock). Random numbers come from numba's
generator, seeded by :func:`seed`: the same call sequence gives the same path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from urctl.collision import _kernels as ck
from urctl.collision._advance import edge as _edge
from urctl.collision.checker import MAX_EVALS, MIN_STEP

HAVE_NUMBA = ck.HAVE_NUMBA

#: A proven extension shorter than this (rad) adds no node (the tree is trapped there).
MIN_EXTENSION_RAD = 1e-3


def _seed(s):  # type: ignore[no-untyped-def]  # pragma: no cover
    np.random.seed(s)  # noqa: NPY002 - numba supports only the legacy generator


def _nearest(T, n, q):  # type: ignore[no-untyped-def]  # pragma: no cover
    best = 1e300
    k = -1
    for i in range(n):
        d = 0.0
        for j in range(6):
            e = T[i, j] - q[j]
            d += e * e
        if d < best:
            best = d
            k = i
    return k


def _grow(T, P, cnt, t, target, max_len, args, res):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Grow tree t from its node nearest ``target`` toward it (at most ``max_len`` rad).
    Returns (index of the new node or -1, 1 when it reached the target)."""
    n = cnt[t]
    k = _nearest(T[t], n, target)
    qn = T[t, k]
    d = 0.0
    for j in range(6):
        e = target[j] - qn[j]
        d += e * e
    d = math.sqrt(d)
    if d < 1e-12:
        return k, 1
    f = 1.0 if d <= max_len else max_len / d
    qb = np.empty(6)
    for j in range(6):
        qb[j] = qn[j] + f * (target[j] - qn[j])
    fb, ib, ft = args
    # toward a blocked target, as far as the near end's own evaluation proves (no creeping)
    st = _edge(qn.copy(), qb, fb, ib, ft, MIN_STEP, MAX_EVALS, 0, res)
    if st == 1:
        frac = 1.0
    else:
        # keep the part proven free, backed off a little from where the proof stopped
        frac = max(0.0, res[1] * 0.95)
    if frac * f * d < MIN_EXTENSION_RAD:
        return -1, 0
    if n >= T.shape[1]:
        return -1, 0
    for j in range(6):
        T[t, n, j] = qn[j] + frac * (qb[j] - qn[j])
    P[t, n] = k
    cnt[t] = n + 1
    reached = 1 if (st == 1 and f == 1.0) else 0
    return n, reached


def _iterate(T, P, cnt, lo, hi, step, n_iter, args, link):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Run up to n_iter iterations. Returns 1 when the trees met (``link`` = [node in tree 0,
    node in tree 1]), 0 when the iterations ran out, -1 when a tree is full."""
    res = np.zeros(3)
    target = np.empty(6)
    for it in range(n_iter):
        a = it % 2
        b = 1 - a
        for j in range(6):
            target[j] = lo[j] + (hi[j] - lo[j]) * np.random.random()  # noqa: NPY002
        na, _ = _grow(T, P, cnt, a, target, step, args, res)
        if link.shape[0] >= 6:
            link[2] += 1
            link[3] += int(res[2])
        if na < 0:
            if cnt[a] >= T.shape[1]:
                return -1
            continue
        qa = T[a, na].copy()
        nb, reached = _grow(T, P, cnt, b, qa, 1e300, args, res)
        if link.shape[0] >= 6:
            link[4] += 1
            link[5] += int(res[2])
        if reached == 1:
            link[a] = na
            link[b] = nb
            return 1
        if cnt[b] >= T.shape[1]:
            return -1
    return 0


def _edge_free(a, b, args, max_evals, res):  # type: ignore[no-untyped-def]  # pragma: no cover
    fb, ib, ft = args
    return _edge(a, b, fb, ib, ft, MIN_STEP, max_evals, 0, res) == 1


def _seglen(P, a, b):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Joint-space length of the polyline P[a..b]."""
    L = 0.0
    for k in range(a, b):
        d = 0.0
        for j in range(6):
            e = P[k + 1, j] - P[k, j]
            d += e * e
        L += math.sqrt(d)
    return L


def _shortcut(P, n, args, tries, max_evals, out, stats):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Shorten the free path P[:n] into out (capacity >= n + 2; one more point per
    shortcut it may keep); returns the shortened path's length. ``stats`` (int64, 2) gains
    the clearance evaluations of the greedy pass and of the random shortcuts.

    A greedy pass jumps from each waypoint to the farthest later one in proven straight
    reach; then ``tries`` random shortcuts join two points on two segments when the
    straight segment between them is proven free and shorter than the path it replaces."""
    res = np.zeros(3)
    out[0] = P[0]
    m = 1
    i = 0
    while i < n - 1:
        j = n - 1
        while j > i + 1:
            free = _edge_free(P[i].copy(), P[j].copy(), args, max_evals, res)
            stats[0] += int(res[2])
            if free:
                break
            j -= 1
        out[m] = P[j]
        m += 1
        i = j
    tmp = np.empty_like(out)
    qa = np.empty(6)
    qb = np.empty(6)
    for _ in range(tries):
        # a shortcut between two neighbouring segments adds a point: keep within capacity
        if m < 3 or m + 1 >= out.shape[0]:
            break
        a = int(np.random.random() * (m - 1))  # noqa: NPY002
        b = int(np.random.random() * (m - 1))  # noqa: NPY002
        if a == b:
            continue
        if a > b:
            a, b = b, a
        ta = np.random.random()  # noqa: NPY002
        tb = np.random.random()  # noqa: NPY002
        for j in range(6):
            qa[j] = out[a, j] + ta * (out[a + 1, j] - out[a, j])
            qb[j] = out[b, j] + tb * (out[b + 1, j] - out[b, j])
        d = 0.0
        for j in range(6):
            e = qb[j] - qa[j]
            d += e * e
        d = math.sqrt(d)
        # length of qa -> out[a+1] .. out[b] -> qb
        old = _seglen(out, a + 1, b)
        e1 = 0.0
        e2 = 0.0
        for j in range(6):
            e1 += (out[a + 1, j] - qa[j]) ** 2
            e2 += (qb[j] - out[b, j]) ** 2
        old += math.sqrt(e1) + math.sqrt(e2)
        if d >= old - 1e-9:
            continue
        free = _edge_free(qa.copy(), qb.copy(), args, max_evals, res)
        stats[1] += int(res[2])
        if not free:
            continue
        k = 0
        for r in range(a + 1):
            tmp[k] = out[r]
            k += 1
        tmp[k] = qa
        k += 1
        tmp[k] = qb
        k += 1
        for r in range(b + 1, m):
            tmp[k] = out[r]
            k += 1
        # drop points that coincide with the previous one (the last point stays)
        m = 0
        for r in range(k):
            if m > 0 and r < k - 1:
                d2 = 0.0
                for j in range(6):
                    d2 += (tmp[r, j] - out[m - 1, j]) ** 2
                if d2 <= 1e-18:
                    continue
            out[m] = tmp[r]
            m += 1
    return m


seed: Any
iterate: Any
shortcut: Any
edge: Any
if HAVE_NUMBA:  # pragma: no cover
    import numba

    _jit = numba.njit(cache=True, nogil=True)
    seed = _jit(_seed)
    _nearest = _jit(_nearest)
    _grow = _jit(_grow)
    iterate = _jit(_iterate)
    _edge_free = _jit(_edge_free)
    _seglen = _jit(_seglen)
    shortcut = _jit(_shortcut)
else:  # pragma: no cover
    shortcut = _shortcut

    def seed(s):  # type: ignore[no-untyped-def]
        np.random.seed(s)  # noqa: NPY002 - numba supports only the legacy generator

    iterate = _iterate
