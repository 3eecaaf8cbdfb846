"""The collision kernels' entry points on two flat buffers instead of twenty-three arrays: a
compiled call then type-checks two arguments (numba's dispatch costs ~0.15 us per argument,
more than half of a single-configuration query). :func:`pack` builds the buffers once per
checker; the ``*_p`` kernels unpack views of them and call :mod:`urctl.collision._kernels`.
A third argument ``ft``, the fold pairs' distance tables
(:func:`urctl.collision.geometry.fold_tables`, megabytes, shared by every checker of a
model), is passed as it is rather than copied into each checker's buffers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from urctl.collision._borrow import borrow
from urctl.collision._kernels import (
    HAVE_NUMBA,
    PAR_BLOCK,
    _evaluate,
    _evaluate_t,
    _workspace,
)

if HAVE_NUMBA:  # pragma: no cover
    import numba


def pack(args, hull):  # type: ignore[no-untyped-def]
    """The kernels' arrays as two flat buffers ``(floats, ints)``: a compiled call then
    type-checks two arguments instead of twenty-three (numba's dispatch costs ~0.15 us per
    argument, more than half of a single-configuration query). ``args`` are the checker's
    sixteen model and margin arrays (``dh`` .. ``rad``), ``hull`` the exact stage's seven
    (``hv`` .. ``refine``), in the kernels' order."""
    dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, obnd, emarg, rad = args
    hv, hoff, hbody, hsph, lpo, clink, refine = hull
    C = cb.shape[0]
    P = pairs.shape[0]
    K = ok.shape[0]
    H = hbody.shape[0]
    V = hv.shape[0]
    NL = lpo.shape[0] - 1
    fparts = [dh, cp, cr, cmarg, plane, oc, oR, odim, obnd, rad, np.array([smarg, emarg, refine])]
    fparts += [hv, hsph]
    fb = np.ascontiguousarray(
        np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in fparts])
    )
    ib = np.ascontiguousarray(
        np.concatenate(
            [np.array([C, P, K, H, V, NL, hoff.shape[0]], dtype=np.int64)]
            + [
                np.asarray(a, dtype=np.int64).ravel()
                for a in (cb, ctab, pairs, ok, hoff, hbody, lpo, clink)
            ]
        )
    )
    return fb, ib


def _unpack(fb, ib):  # type: ignore[no-untyped-def]  # pragma: no cover
    C = ib[0]
    P = ib[1]
    K = ib[2]
    H = ib[3]
    V = ib[4]
    NL = ib[5]
    HO = ib[6]  # the pieces' offsets and their edge graph (checker._hull_arrays)
    o = 0
    dh = fb[o : o + 30].reshape((5, 6))
    o += 30
    cp = fb[o : o + 6 * C].reshape((C, 2, 3))
    o += 6 * C
    cr = fb[o : o + C]
    o += C
    cmarg = fb[o : o + C]
    o += C
    plane = fb[o : o + 4]
    o += 4
    oc = fb[o : o + 3 * K].reshape((K, 3))
    o += 3 * K
    oR = fb[o : o + 9 * K].reshape((K, 3, 3))
    o += 9 * K
    odim = fb[o : o + 3 * K].reshape((K, 3))
    o += 3 * K
    obnd = fb[o : o + K]
    o += K
    rad = fb[o : o + 6 * C].reshape((C, 6))
    o += 6 * C
    smarg = fb[o]
    emarg = fb[o + 1]
    refine = fb[o + 2]
    o += 3
    hv = fb[o : o + 3 * V].reshape((V, 3))
    o += 3 * V
    hsph = fb[o : o + 5 * H].reshape((H, 5))
    j = 7
    cb = ib[j : j + C]
    j += C
    ctab = ib[j : j + C]
    j += C
    pairs = ib[j : j + 2 * P].reshape((P, 2))
    j += 2 * P
    ok = ib[j : j + K]
    j += K
    hoff = ib[j : j + HO]
    j += HO
    hbody = ib[j : j + H]
    j += H
    lpo = ib[j : j + NL + 1]
    j += NL + 1
    clink = ib[j : j + C]
    return (
        dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, obnd, emarg, rad,
        hv, hoff, hbody, hsph, lpo, clink, refine,
    )  # fmt: skip


# The entry points borrow the buffers (:mod:`urctl.collision._borrow`; their Python caller holds
# them): the views unpacked from them then count no references wherever they are handed on.


def _workspace_of(arrays):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`~urctl.collision._kernels._workspace` for the unpacked buffers."""
    return _workspace(arrays[1], arrays[9], arrays[20], arrays[7])  # cb, ok, lpo, pairs


def _at(q, dqa, target, arrays, ft, info, ws, iw):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`~urctl.collision._kernels._evaluate_t` on the unpacked buffers ``arrays``.
    Inlined where it is called: a compiled call that hands over the 23 arrays, or splats
    them from the tuple there, counts each one's reference up and down (measured with perf:
    ~5 % of a plan)."""
    (dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, obnd, emarg, rad,
     hv, hoff, hbody, hsph, lpo, clink, refine) = arrays  # fmt: skip
    return _evaluate_t(
        q, dqa, target, dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim,
        obnd, emarg, rad, hv, hoff, hbody, hsph, lpo, clink, refine, ft, info, ws, iw,
    )  # fmt: skip


def _evaluate_p(q, dqa, fb, ib, ft, info):  # type: ignore[no-untyped-def]  # pragma: no cover
    return _evaluate(q, dqa, *_unpack(borrow(fb), borrow(ib)), borrow(ft), info)  # type: ignore[call-arg]


def _query_batch_p(Q, fb, ib, ft, target, out, info):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``out[n]``, ``info[n]``: :func:`~urctl.collision._kernels._evaluate_t`'s query at
    ``Q[n]`` with no step, in one workspace. ``target`` inf: the clearance and its closest
    pair; ``target`` 0: only the clearance's sign is kept (a pair whose bound shows it clear
    is skipped with its exact stage, and a configuration stops at its first pair below its
    margin): ``out[n] >= 0`` says the same as the clearance's, faster."""
    arrays = _unpack(borrow(fb), borrow(ib))
    ws, iw = _workspace_of(arrays)
    dqa = np.zeros(6)
    inf = np.empty(3, dtype=np.int64)
    Q = borrow(Q)
    ft = borrow(ft)
    for n in range(Q.shape[0]):
        out[n], _ = _at(Q[n], dqa, target, arrays, ft, inf, ws, iw)
        for k in range(3):
            info[n, k] = inf[k]


def _query_batch_par_p(Q, fb, ib, ft, target, out, info):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`_query_batch_p` over both cores, in blocks of ``PAR_BLOCK`` configurations (one
    workspace per block: one per configuration cost about as much as a clearance)."""
    N = Q.shape[0]
    for blk in _prange((N + PAR_BLOCK - 1) // PAR_BLOCK):
        lo = blk * PAR_BLOCK
        hi = min(N, lo + PAR_BLOCK)
        _query_batch_p(Q[lo:hi], fb, ib, ft, target, out[lo:hi], info[lo:hi])


evaluate_p: Any
query_batch_p: Any
query_batch_par_p: Any
_prange: Any
if HAVE_NUMBA:  # pragma: no cover
    _jit = numba.njit(cache=True, nogil=True)
    _unpack = _jit(_unpack)
    _workspace_of = _jit(_workspace_of)
    _at = numba.njit(cache=True, nogil=True, inline="always")(_at)
    evaluate_p = _jit(_evaluate_p)
    query_batch_p = _jit(_query_batch_p)
    _query_batch_p = query_batch_p
    _prange = numba.prange
    query_batch_par_p = numba.njit(cache=True, nogil=True, parallel=True)(_query_batch_par_p)
else:  # pragma: no cover
    evaluate_p = _evaluate_p
    query_batch_p = _query_batch_p
    _prange = range
    query_batch_par_p = _query_batch_par_p
