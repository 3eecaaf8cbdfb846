"""Conservative advancement along a straight joint segment (Schwarzer, Saha and Latombe,
IEEE T-RO 2005): the clearance at a configuration, with the motion bound of
:func:`urctl.collision._kernels._evaluate_t`, proves a whole stretch of the segment free; the
stretches left open are bisected until the segment is proven free or a configuration on it is
found below the margin. The checker's :meth:`~urctl.collision.CollisionChecker.edge` and the
planner's tree extensions both prove their edges here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from urctl.collision._borrow import borrow
from urctl.collision._kernels import HAVE_NUMBA
from urctl.collision._packed import _at, _unpack, _workspace_of

if HAVE_NUMBA:  # pragma: no cover
    import numba

#: Intervals the bisection edge check keeps open at once (a FIFO ring; an edge with more
#: open gaps than this is reported unproven rather than overflowing).
QUEUE = 1024


def _edge(qa, qb, fb, ib, ft, min_step, max_evals, creep, res):  # type: ignore[no-untyped-def]  # pragma: no cover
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

    When ``qb`` is below the margin and ``creep`` is 1, the proof advances from ``qa`` toward
    it for as far as it can prove (how far a tree may grow toward a blocked target); with
    ``creep`` 0 the fraction proven is what ``qa``'s own evaluation proves (the planner's
    trees: creeping up to an obstacle cost ~45 % of their evaluations and shortened no path).

    Returns 1 (proven free), 0 (an evaluated configuration is below the margin) or -1 (a
    step would be shorter than ``min_step``: grazing the margin; or ``max_evals`` spent).
    ``res`` receives ``[a clearance (m): negative when an evaluated configuration is below
    the margin, else >= 0 (not the smallest: target queries keep only the sign), fraction
    proven free from qa (the union of the proven intervals that starts at 0), evaluations]``.

    This unpacks the buffers' views (borrowed: they count no references; once per edge, as
    they cost ~0.5 us, an eighth of an evaluation), allocates the work arrays, once per edge,
    and hands them to :func:`_edge_in`."""
    arrays = _unpack(borrow(fb), borrow(ib))
    ws, iw = _workspace_of(arrays)
    work = np.empty(18 + 2 * (max_evals + 2) + 2 * QUEUE)
    info = np.empty(3, dtype=np.int64)
    return _edge_in(
        borrow(qa), borrow(qb), arrays, borrow(ft), min_step, max_evals, creep, borrow(res), ws,
        iw, work, info,
    )  # fmt: skip


def _edge_in(qa, qb, arrays, ft, min_step, max_evals, creep, res, ws, iw, work, info):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`_edge` on the unpacked buffers ``arrays``, in the caller's work arrays, each of
    them borrowed (the caller holds them for the call): the evaluations then count no
    references (:mod:`urctl.collision._borrow`)."""
    ws = borrow(ws)
    iw = borrow(iw)
    work = borrow(work)
    info = borrow(info)
    dq = work[0:6]
    dqa = work[6:12]
    q = work[12:18]
    o = 18
    cov_lo = work[o : o + max_evals + 2]
    cov_hi = work[o + max_evals + 2 : o + 2 * (max_evals + 2)]
    o += 2 * (max_evals + 2)
    qlo = work[o : o + QUEUE]
    qhi = work[o + QUEUE : o + 2 * QUEUE]
    for i in range(6):
        dq[i] = qb[i] - qa[i]
        dqa[i] = abs(dq[i])
    c0, s0 = _at(qa, dqa, 1.0, arrays, ft, info, ws, iw)
    c1, s1 = _at(qb, dqa, 1.0, arrays, ft, info, ws, iw)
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
        while creep != 0 and lo < 1.0 and n < max_evals:
            for i in range(6):
                q[i] = qa[i] + lo * dq[i]
            c, s = _at(q, dqa, 1.0 - lo, arrays, ft, info, ws, iw)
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
        c, s = _at(q, dqa, half, arrays, ft, info, ws, iw)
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


if HAVE_NUMBA:  # pragma: no cover
    _edge_in = numba.njit(cache=True, nogil=True)(_edge_in)
    _edge = numba.njit(cache=True, nogil=True)(_edge)

edge: Any = _edge
