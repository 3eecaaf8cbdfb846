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

HAVE_NUMBA = ck.HAVE_NUMBA

#: A proven extension shorter than this (rad) adds no node (the tree is trapped there).
MIN_EXTENSION_RAD = 1e-3


def _seed(s):  # type: ignore[no-untyped-def]  # pragma: no cover
    np.random.seed(s)  # noqa: NPY002 - numba supports only the legacy generator


#: Intervals the bisection edge check keeps open at once (a FIFO ring; an edge with more
#: open gaps than this is reported unproven rather than overflowing).
QUEUE = 1024


def _edge(qa, qb, fb, ib, ft, min_step, max_evals, res):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Prove the straight joint segment ``qa -> qb`` free by conservative advancement in
    bisection order: every evaluation at ``t`` (fraction of the segment) with clearance
    ``c >= 0`` proves ``[t - s, t + s]`` free, ``s`` the fraction the motion bound allows
    (the bound of :func:`urctl.collision._kernels._evaluate` is symmetric in the step's
    direction); the gaps left are bisected breadth first, so a collision anywhere on the
    segment shows in a few evaluations (VAMP's ordering idea, here with a proof for what is
    kept) instead of after the advancement has crept up to it from both ends.

    Each evaluation asks only what the proof needs (the kernel's target query): the ends
    whether they cover the segment, a midpoint whether it covers its gap (``target`` = half
    the gap), so pairs that cannot limit that much, and their exact stage, are skipped.

    Returns 1 (proven free), 0 (an evaluated configuration is below the margin) or -1 (a
    step would be shorter than ``min_step``: grazing the margin; or ``max_evals`` spent).
    ``res`` receives ``[a clearance (m): negative when an evaluated configuration is below
    the margin, else >= 0 (not the smallest: target queries keep only the sign), fraction
    proven free from qa (the union of the proven intervals that starts at 0), evaluations]``."""
    dq = np.empty(6)
    dqa = np.empty(6)
    q = np.empty(6)
    for i in range(6):
        dq[i] = qb[i] - qa[i]
        dqa[i] = abs(dq[i])
    info = np.empty(3, dtype=np.int64)
    cov_lo = np.empty(max_evals + 2)
    cov_hi = np.empty(max_evals + 2)
    qlo = np.empty(QUEUE)
    qhi = np.empty(QUEUE)
    c0, s0 = ck.evaluate_tp(qa, dqa, 1.0, fb, ib, ft, info)
    c1, s1 = ck.evaluate_tp(qb, dqa, 1.0, fb, ib, ft, info)
    n = 2
    cmin = min(c0, c1)
    res[0] = cmin
    res[1] = 0.0
    res[2] = n
    if c0 < 0.0:
        return 0
    if c1 < 0.0:
        # the far end collides: advance from qa alone for how much is proven free (a tree
        # grows that far toward a target in collision)
        lo = s0
        while lo < 1.0 and n < max_evals:
            for i in range(6):
                q[i] = qa[i] + lo * dq[i]
            c, s = ck.evaluate_tp(q, dqa, 1.0 - lo, fb, ib, ft, info)
            n += 1
            cmin = min(cmin, c)
            if c < 0.0 or (s < min_step and s < 1.0 - lo):
                break
            lo += s
        res[0] = cmin
        res[1] = min(lo, 1.0)
        res[2] = n
        return 0
    cov_lo[0] = 0.0
    cov_hi[0] = s0
    cov_lo[1] = 1.0 - s1
    cov_hi[1] = 1.0
    m = 2
    head = 0
    tail = 0
    if s0 < 1.0 - s1:
        qlo[0] = s0
        qhi[0] = 1.0 - s1
        tail = 1
    status = 1
    while head < tail:
        if n >= max_evals:
            status = -1
            break
        a = qlo[head % QUEUE]
        b = qhi[head % QUEUE]
        head += 1
        t = 0.5 * (a + b)
        half = 0.5 * (b - a)
        for i in range(6):
            q[i] = qa[i] + t * dq[i]
        c, s = ck.evaluate_tp(q, dqa, half, fb, ib, ft, info)
        n += 1
        cmin = min(cmin, c)
        if c < 0.0:
            status = 0
            break
        if s >= half:  # the gap is closed (s is at most half: the target)
            cov_lo[m] = a
            cov_hi[m] = b
            m += 1
            continue
        if s < min_step:
            status = -1
            break
        cov_lo[m] = t - s
        cov_hi[m] = t + s
        m += 1
        if tail - head + 2 > QUEUE:
            status = -1
            break
        if t - s > a:
            qlo[tail % QUEUE] = a
            qhi[tail % QUEUE] = t - s
            tail += 1
        if t + s < b:
            qlo[tail % QUEUE] = t + s
            qhi[tail % QUEUE] = b
            tail += 1
    res[0] = cmin
    res[2] = n
    if status == 1:
        res[1] = 1.0
        return 1
    # the proven prefix: sweep the proven intervals in order of their lower ends
    order = np.argsort(cov_lo[:m])
    reach = 0.0
    for k in range(m):
        if cov_lo[order[k]] > reach:
            break
        reach = max(reach, cov_hi[order[k]])
    res[1] = min(reach, 1.0)
    return status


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
    st = _edge(qn.copy(), qb, fb, ib, ft, 1e-3, 600, res)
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
    return _edge(a, b, fb, ib, ft, 1e-3, max_evals, res) == 1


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
    _edge = _jit(_edge)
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

edge = _edge
