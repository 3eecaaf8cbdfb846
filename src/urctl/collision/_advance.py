"""Conservative advancement along a straight joint segment (Schwarzer, Saha and Latombe,
IEEE T-RO 2005): the clearance at a configuration, with the motion bound of
:func:`urctl.collision._kernels._evaluate`, proves a whole stretch of the segment free; advancing
from both ends proves the segment free or finds a configuration below the margin.
"""

from __future__ import annotations

import numpy as np

from urctl.collision._kernels import HAVE_NUMBA, _evaluate

if HAVE_NUMBA:  # pragma: no cover
    import numba


def _at(qa, dq, t, q, dqa, arrays, info):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``_evaluate`` at ``q = qa + t dq`` (written into ``q``)."""
    for i in range(6):
        q[i] = qa[i] + t * dq[i]
    return _evaluate(q, dqa, *arrays, info)  # type: ignore[call-arg]


def _edge(
    qa,
    qb,
    dh,
    cb,
    cp,
    cr,
    ctab,
    cmarg,
    plane,
    pairs,
    smarg,
    ok,
    oc,
    oR,
    odim,
    obnd,
    emarg,
    rad,
    hv,
    hoff,
    hbody,
    hsph,
    lpo,
    clink,
    refine,
    fold,
    min_step,
    max_evals,
    res,
):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Prove the straight joint segment qa -> qb free by conservative advancement from both
    ends. Returns 1 (proven free), 0 (a configuration on it is below the margin) or -1
    (not proven: clearance too small to advance by ``min_step`` or ``max_evals`` spent).
    ``res`` receives ``[smallest clearance evaluated (m), fraction of the edge proven from qa,
    evaluations]``."""
    dq = np.empty(6)
    dqa = np.empty(6)
    q = np.empty(6)
    for i in range(6):
        dq[i] = qb[i] - qa[i]
        dqa[i] = abs(dq[i])
    info = np.empty(3, dtype=np.int64)
    arrays = (
        dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, obnd, emarg, rad,
        hv, hoff, hbody, hsph, lpo, clink, refine, fold,
    )  # fmt: skip
    # both ends first; then a few coarse samples (midpoint, quarters, eighths) so a segment
    # through an obstacle fails in a few evaluations instead of creeping up to it
    c0, s0 = _evaluate(qa, dqa, *arrays, info)
    c1, s1 = _evaluate(qb, dqa, *arrays, info)
    n = 2
    cmin = min(c0, c1)
    if c0 < 0.0:
        res[0] = cmin
        res[1] = 0.0
        res[2] = n
        return 0
    if c1 < 0.0:
        # the far end collides: advance from qa alone to report how much is proven free
        # (a tree grows that far toward a target in collision)
        lo = s0
        while lo < 1.0 and n < max_evals:
            c, s = _at(qa, dq, lo, q, dqa, arrays, info)
            n += 1
            cmin = min(cmin, c)
            if c < 0.0 or s < min_step:
                break
            lo += s
        res[0] = cmin
        res[1] = min(lo, 1.0)
        res[2] = n
        return 0
    lo = s0
    hi = 1.0 - s1
    status = 1
    if lo < hi:
        for level in range(1, 4):
            den = 1 << level
            for k in range(1, den, 2):
                t = k / den
                if t <= lo or t >= hi:
                    continue
                c, _ = _at(qa, dq, t, q, dqa, arrays, info)
                n += 1
                cmin = min(cmin, c)
                if c < 0.0:
                    res[0] = cmin
                    res[1] = lo
                    res[2] = n
                    return 0
    while lo < hi:
        c, s = _at(qa, dq, lo, q, dqa, arrays, info)
        n += 1
        cmin = min(cmin, c)
        if c < 0.0:
            status = 0
            break
        if s < min_step:
            status = -1
            break
        lo += s
        if lo >= hi:
            break
        c, s = _at(qa, dq, hi, q, dqa, arrays, info)
        n += 1
        cmin = min(cmin, c)
        if c < 0.0:
            status = 0
            break
        if s < min_step:
            status = -1
            break
        hi -= s
        if n >= max_evals:
            status = -1
            break
    res[0] = cmin
    res[1] = min(lo, 1.0)
    res[2] = n
    return status


if HAVE_NUMBA:  # pragma: no cover
    _at = numba.njit(cache=True, nogil=True)(_at)
    _edge = numba.njit(cache=True, nogil=True)(_edge)

edge = _edge
