"""Per-configuration collision kernels: capsule FK, pair distances, clearance and the motion
bound that proves joint-space edges free (conservative advancement).

Written element by element so numba compiles them (``urctl[fast]``); without numba the same
Python functions run (about 1000x slower; :mod:`urctl.collision._numpy` is the batched numpy
path used then). Geometry: C. Ericson, *Real-Time Collision Detection* (2005), 5.1.2
(point-segment) and 5.1.9 (segment-segment); signed distances of a segment to a box or a
cylinder by golden-section search along the segment (the signed distance to a convex solid
is convex along a line).

Array layout (built by :class:`urctl.collision.checker.CollisionChecker`):

- ``cb (C,)`` body of each capsule (0 base, k = link moved by joint k), ``cp (C, 2, 3)``
  endpoints in the body's DH frame, ``cr (C,)`` radii;
- ``ctab (C,)`` 1 when the capsule is checked against the table, ``cmarg (C,)`` its table margin;
- ``plane (4,)``: world height of a base point ``p`` is ``plane[:3] @ p + plane[3]``;
- ``pairs (P, 2)`` self-collision pairs of capsule indices, ``smarg`` their margin;
- obstacles: ``ok (K,)`` kind (0 sphere, 1 box, 2 cylinder), ``oc (K, 3)`` centre,
  ``oR (K, 3, 3)`` axes in base, ``odim (K, 3)`` (sphere r; box half edges; cylinder r,
  half height), ``obnd (K,)`` bounding-sphere radius, ``emarg`` their margin;
- ``rad (C, 6)``: ``rad[c, i]`` bounds the distance from joint i's axis of every point of
  capsule c when joint i moves it (see :func:`urctl.collision.checker.motion_radii`).

``info`` receives the closest pair: ``[kind, a, b]`` with kind 0 self (capsules a, b),
1 table (capsule a), 2 obstacle (capsule a, obstacle b).
"""

from __future__ import annotations

import math

import numpy as np

from urctl.collision._borrow import borrow
from urctl.collision._gjk import GJK_WORK
from urctl.collision._gjk import gjk_to as _gjk_to
from urctl.collision._gjk import hull_height as _hull_height
from urctl.collision._primitives import _INF, GOLDEN_ITERATIONS
from urctl.collision._primitives import pt_seg as _pt_seg
from urctl.collision._primitives import seg_seg as _seg_seg
from urctl.collision._primitives import seg_solid as _seg_solid
from urctl.collision._primitives import seg_solid_to as _seg_solid_to
from urctl.collision._primitives import slab_gap as _slab_gap
from urctl.kinematics._frames import frames as _frames
from urctl.kinematics._jit import HAVE_NUMBA

if HAVE_NUMBA:  # pragma: no cover
    import numba

#: Configurations per block of the parallel batches (one workspace per block).
PAR_BLOCK = 64

__all__ = [
    "GOLDEN_ITERATIONS",
    "HAVE_NUMBA",
    "edge_p",
    "evaluate",
    "evaluate_p",
    "pack",
    "pt_seg",
    "query_batch_p",
    "query_batch_par_p",
    "seg_seg",
    "seg_solid",
    "world",
]


def _world(q, dh, cb, cp, W):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Capsule endpoints in base into W (C, 2, 3)."""
    F = np.empty((7, 4, 4))
    _world_frames(q, dh, cb, cp, W, F)


def _world_frames(q, dh, cb, cp, W, F):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Capsule endpoints in base into W (C, 2, 3), the DH frames into F (7, 4, 4)."""
    _frames(q, dh, F)
    for c in range(cb.shape[0]):
        b = cb[c]
        for e in range(2):
            x, y, z = cp[c, e, 0], cp[c, e, 1], cp[c, e, 2]
            for i in range(3):
                W[c, e, i] = F[b, i, 0] * x + F[b, i, 1] * y + F[b, i, 2] * z + F[b, i, 3]


def _centre(Fh, hsph, h):  # type: ignore[no-untyped-def]  # pragma: no cover
    """World centre of piece ``h``'s bounding sphere (its body frame ``Fh``)."""
    x = Fh[0, 0] * hsph[h, 0] + Fh[0, 1] * hsph[h, 1] + Fh[0, 2] * hsph[h, 2] + Fh[0, 3]
    y = Fh[1, 0] * hsph[h, 0] + Fh[1, 1] * hsph[h, 1] + Fh[1, 2] * hsph[h, 2] + Fh[1, 3]
    z = Fh[2, 0] * hsph[h, 0] + Fh[2, 1] * hsph[h, 1] + Fh[2, 2] * hsph[h, 2] + Fh[2, 3]
    return x, y, z


def _graph(hoff, hbody):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Where the pieces' edge graph starts in ``hoff`` (after the ``H + 1`` piece offsets;
    :func:`urctl.collision.checker._hull_arrays`), -1 when it has none."""
    H = hbody.shape[0]
    return H + 1 if hoff.shape[0] > H + 1 else -1


def _link_height(hv, hoff, hbody, hsph, lpo, lk, F, plane, low, gw):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Lowest height above the table of link ``lk``'s convex pieces (m); a piece whose bounding
    sphere is higher than the lowest so far is skipped (it cannot be lower). Stops once a
    piece is below ``low`` (m; ``-inf``: never): the value is then below ``low`` but maybe not
    the lowest. ``gw``: the work array of :func:`_workspace`'s GJK part."""
    lo = _INF
    g0 = _graph(hoff, hbody)
    for h in range(lpo[lk], lpo[lk + 1]):
        Fh = F[hbody[h]]
        x, y, z = _centre(Fh, hsph, h)
        s = plane[0] * x + plane[1] * y + plane[2] * z + plane[3]
        if s - hsph[h, 3] >= lo:
            continue
        lo = min(lo, _hull_height(hv, hoff, g0, hoff[h], hoff[h + 1], Fh, plane, gw, h))
        if lo < low:
            break
    return lo


def _sphere_solid(x, y, z, kind, c, R, dim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Lower bound (m) on the distance from the point ``(x, y, z)`` to an obstacle (kind 0
    sphere, 1 box: exact; 2 cylinder: its bounding sphere's)."""
    ex, ey, ez = x - c[0], y - c[1], z - c[2]
    if kind == 1:  # box: the point in the box frame, clamped
        acc = 0.0
        for k in range(3):
            u = abs(R[0, k] * ex + R[1, k] * ey + R[2, k] * ez) - dim[k]
            if u > 0.0:
                acc += u * u
        return math.sqrt(acc)
    r = dim[0] if kind == 0 else math.sqrt(dim[0] * dim[0] + dim[1] * dim[1])
    return math.sqrt(ex * ex + ey * ey + ez * ez) - r


def _link_solid(hv, hoff, hbody, hsph, lpo, lk, F, kind, c, R, dim, enough, low, gw):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Lower bound (m) on the distance of link ``lk``'s convex pieces to an obstacle; a piece
    whose bounding sphere is farther than the best so far is skipped. Each piece's GJK stops
    once its bound reaches ``enough`` (m; ``inf`` for the distance itself). Stops once a
    piece's bound is below ``low`` (m; ``-inf``: never): the value is then below ``low``, a
    piece's bound, but maybe not the link's. ``gw``: GJK's work array."""
    best = _INF
    for h in range(lpo[lk], lpo[lk + 1]):
        Fh = F[hbody[h]]
        x, y, z = _centre(Fh, hsph, h)
        sb = _sphere_solid(x, y, z, kind, c, R, dim) - hsph[h, 3]
        if sb >= best:
            continue
        if sb >= enough:  # enough: the sphere's bound stands for the piece
            best = sb
            continue
        e = min(enough, best)  # a piece at or above the best so far cannot lower it
        if kind == 0:
            e += dim[0]
        d = _gjk_to(hv, hoff, _graph(hoff, hbody), hoff[h], hoff[h + 1], Fh, 0, 0, F[0], kind,
                    c, R, dim, e, c[0] - x, c[1] - y, c[2] - z, gw, h, -1)  # fmt: skip
        if kind == 0:
            d -= dim[0]
        best = min(best, d)
        if best < low:
            break
    return best


def _link_link(hv, hoff, hbody, hsph, lpo, la, lb, F):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Lower bound (m) on the distance between links ``la`` and ``lb`` (their convex pieces):
    the smallest over piece pairs, taken in the order of their bounding spheres' distances,
    stopping at the first pair whose spheres are farther apart than the best so far. A piece
    whose ``hsph[h, 4]`` names the other link is left out (a joint's own piece)."""
    gw = np.full(_gjk_work_len(lpo), -1.0)  # -1: no piece's support climb has ended yet
    return _link_link_to(hv, hoff, hbody, hsph, lpo, la, lb, F, _INF, -_INF, gw)


def _gjk_work_len(lpo):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Floats of the exact stage's work array ``gw`` for links' pieces ``lpo``: GJK's own
    (``GJK_WORK``), the vertex each piece's last support climb ended at (one per piece), and
    room for one link pair's piece pairs' bounds (:func:`_link_link_to`)."""
    most = 0
    for lk in range(lpo.shape[0] - 1):
        most = max(most, lpo[lk + 1] - lpo[lk])
    return GJK_WORK + lpo[lpo.shape[0] - 1] + most * most


def _link_link_to(hv, hoff, hbody, hsph, lpo, la, lb, F, enough, low, gw):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`_link_link` whose GJK calls stop once their bound reaches ``enough`` (m): the
    value is then a sound lower bound that is >= ``enough`` or the distance. It stops once a
    piece pair's bound is below ``low`` (m; ``-inf``: never): the value is then below ``low``,
    a piece pair's bound, but maybe not the link pair's (a caller that needs only "below
    ``low``" is done, and must not keep it as the pair's bound). ``gw``: GJK's
    work array and its pieces' last support vertices, then room for the piece pairs' bounds
    (:func:`_workspace`)."""
    na = lpo[la + 1] - lpo[la]
    nb = lpo[lb + 1] - lpo[lb]
    H = lpo[lpo.shape[0] - 1]  # the pieces (as _workspace counts them)
    bound = gw[GJK_WORK + H : GJK_WORK + H + na * nb]
    for i in range(na):
        hi = lpo[la] + i
        xa, ya, za = _centre(F[hbody[hi]], hsph, hi)
        for j in range(nb):
            hj = lpo[lb] + j
            xb, yb, zb = _centre(F[hbody[hj]], hsph, hj)
            ex, ey, ez = xa - xb, ya - yb, za - zb
            bound[i * nb + j] = math.sqrt(ex * ex + ey * ey + ez * ez) - hsph[hi, 3] - hsph[hj, 3]
            if hsph[hi, 4] == lb or hsph[hj, 4] == la:
                bound[i * nb + j] = _INF  # a joint's own piece, not checked against that link
    best = _INF
    # the pairs closest first, picked one at a time (most pairs never come up: sorting them
    # all costs more than the few picks)
    for _ in range(na * nb):
        o = 0
        for t in range(1, na * nb):
            if bound[t] < bound[o]:
                o = t
        if bound[o] >= best:
            break
        if bound[o] >= enough:  # enough: the spheres' bound stands for every pair left
            best = bound[o]
            break
        bound[o] = _INF  # taken
        hi = lpo[la] + o // nb
        hj = lpo[lb] + o % nb
        Fa = F[hbody[hi]]
        Fb = F[hbody[hj]]
        # GJK starts along the line from piece hi's bounding-sphere centre to hj's
        xa, ya, za = _centre(Fa, hsph, hi)
        xb, yb, zb = _centre(Fb, hsph, hj)
        dx, dy, dz = xb - xa, yb - ya, zb - za
        if dx * dx + dy * dy + dz * dz < 1e-24:
            dx = 1.0
        d = _gjk_to(
            hv, hoff, _graph(hoff, hbody), hoff[hi], hoff[hi + 1], Fa, hoff[hj], hoff[hj + 1], Fb,
            -1, Fa[0, :3], Fa[:3, :3], Fa[0, :3], min(enough, best), dx, dy, dz, gw, hi, hj,
        )  # fmt: skip
        best = min(best, d)
        if best < low:
            break
    return best


def _fold_fill(q, fold, selfc, NL):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Put the tabulated pieces distance of each fold pair at ``q`` into the pair cache
    ``selfc`` (so the exact stage reads it instead of calling GJK). ``fold``: the number of
    tables, then per table ``link a, link b, joint j, n, rate a, rate b`` and ``n * n`` grid
    values (m) over ``(q[j], q[j + 1])``, point ``(r, c)`` at ``2 pi (r, c) / n``. The value at
    ``q`` is the largest of the four cones ``g(v) - rate a |q[j] - v_a| - rate b |q[j+1] - v_b|``
    from the grid points around it: a lower bound on the two links' pieces distance, Lipschitz
    with the rates (m/rad) (:func:`urctl.collision.geometry.fold_tables`, ``scripts/fit_folds.py``)."""
    o = 1
    for _ in range(int(fold[0])):
        la = int(fold[o])
        lb = int(fold[o + 1])
        j = int(fold[o + 2])
        n = int(fold[o + 3])
        per = n / (2.0 * math.pi)
        h = 2.0 * math.pi / n
        x = (q[j] % (2.0 * math.pi)) * per
        y = (q[j + 1] % (2.0 * math.pi)) * per
        r0 = int(x)
        c0 = int(y)
        u = (x - r0) * h  # rad from the lower grid lines
        w = (y - c0) * h
        r0 %= n
        c0 %= n
        r1 = (r0 + 1) % n
        c1 = (c0 + 1) % n
        ra = fold[o + 4]
        rb = fold[o + 5]
        g = fold[o + 6 :]
        v = max(
            max(g[r0 * n + c0] - ra * u - rb * w, g[r1 * n + c0] - ra * (h - u) - rb * w),
            max(
                g[r0 * n + c1] - ra * u - rb * (h - w), g[r1 * n + c1] - ra * (h - u) - rb * (h - w)
            ),
        )
        selfc[la * NL + lb] = v
        selfc[lb * NL + la] = v
        o += 6 + n * n


def _fold_rate(fold, la, lb, dqa):  # type: ignore[no-untyped-def]  # pragma: no cover
    """How fast the fold table of links ``la``, ``lb`` can change per unit of the step ``dqa``
    (m): its rates times the step of its two joints; 0 when the pair has no table."""
    o = 1
    for _ in range(int(fold[0])):
        if (int(fold[o]) == la and int(fold[o + 1]) == lb) or (
            int(fold[o]) == lb and int(fold[o + 1]) == la
        ):
            j = int(fold[o + 2])
            return fold[o + 4] * dqa[j] + fold[o + 5] * dqa[j + 1]
        o += 6 + int(fold[o + 3]) ** 2
    return 0.0


def _refined(kind, a, b, d, need, low, hv, hoff, hbody, hsph, lpo, clink, F, plane, cmarg, smarg,
             emarg, ok, oc, oR, odim, tabc, selfc, obsc, selfl, obsl, gw):  # type: ignore[no-untyped-def]  # pragma: no cover  # fmt: skip
    """The pair's capsule bound ``d`` (margin off) raised to its links' convex pieces' bound
    (both are sound lower bounds; the pieces' is computed once per link pair per call and kept
    in ``tabc`` / ``selfc`` / ``obsc``). ``kind`` 0 self (capsules a, b), 1 table (capsule a),
    2 obstacle (capsule a, obstacle b). Returns ``d`` when a link has no pieces.

    The caller needs the value only up to ``need`` (m, margin off): the pieces' GJK stops once
    its bound reaches it. ``selfl`` / ``obsl`` keep the level each cached value was computed
    to: a value at or above its level is only a bound, computed again when a later pair
    needs more.

    ``low`` (m, margin on: 0 for a target query, ``-inf`` for a full one): a caller that
    needs a value below it only as "below" gets one as soon as a piece is that close (the
    value is then below ``low`` but maybe not the pair's smallest; it is not cached). The
    sign is the same as the full value's: that is below it too."""
    NL = lpo.shape[0] - 1
    la = clink[a]
    if lpo[la + 1] == lpo[la]:
        return d
    if kind == 1:
        h = tabc[la]
        if h != h:
            h = _link_height(hv, hoff, hbody, hsph, lpo, la, F, plane, low + cmarg[a], gw)
            tabc[la] = h if h >= low + cmarg[a] else np.nan
        return max(d, h - cmarg[a])
    if kind == 2:
        K = ok.shape[0]
        i = la * K + b
        h = obsc[i]
        e = need + emarg
        if h != h or (h >= obsl[i] and h < e):
            h = _link_solid(
                hv, hoff, hbody, hsph, lpo, la, F, ok[b], oc[b], oR[b], odim[b], e, low + emarg, gw
            )  # fmt: skip
            obsc[i] = h if h >= low + emarg else np.nan
            obsl[i] = e
        return max(d, h - emarg)
    lb = clink[b]
    if lpo[lb + 1] == lpo[lb]:
        return d
    i = la * NL + lb
    h = selfc[i]
    e = need + smarg
    if h != h or (h >= selfl[i] and h < e):
        h = _link_link_to(hv, hoff, hbody, hsph, lpo, la, lb, F, e, low + smarg, gw)
        selfc[i] = h if h >= low + smarg else np.nan
        selfl[i] = e
    return max(d, h - smarg)


def _evaluate_t(
    q,
    dqa,
    target,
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
    info,
    ws,
    iw,
):  # type: ignore[no-untyped-def]  # pragma: no cover
    """(clearance, step) at q: the smallest pair distance minus its margin (m), and the
    largest fraction of the joint step ``dqa = |dq|`` proven to keep every pair at or above
    its margin (inf when dqa is zero). Fills info with the closest pair.

    With a finite ``target`` (a fraction of the step) the query asks less, for an edge proof
    that needs no more than ``target``: the step returned is ``min(target, step)``, and the
    clearance only keeps its sign (negative, and then returned at once, when a pair is below
    its margin; otherwise some value >= 0 that may exceed the smallest). Pairs whose bound
    already shows them non-negative and not limiting below ``target`` are skipped, and their
    exact stage too. ``target = inf`` is the full query.

    ``ws`` / ``iw``: the float and int workspaces of :func:`_workspace`, the caller's (so that
    one allocation serves a whole edge or batch). Every array here is taken as a borrowed view
    (:mod:`urctl.collision._borrow`): the caller holds them for the call, and handing them on
    to the exact stage then counts no references."""
    info[0] = -1
    info[1] = -1
    info[2] = -1
    for i in range(6):
        if not (math.isfinite(q[i]) and math.isfinite(dqa[i])):
            # a NaN configuration or step is never clear (NaN < best would read as clear)
            return -_INF, 0.0
    C = cb.shape[0]
    K = ok.shape[0]
    NL = lpo.shape[0] - 1
    ws = borrow(ws)
    iw = borrow(iw)
    q = borrow(q)
    fold = borrow(fold)
    W = ws[: 6 * C].reshape((C, 2, 3))
    F = ws[6 * C : 6 * C + 112].reshape((7, 4, 4))
    o = 6 * C + 112
    _world_frames(q, dh, cb, cp, W, F)
    # pre[c, j]: motion bound of capsule c's points for the joints below j. The lever of
    # joint i is the capsule's distance from axis i *here* plus how far the joints after i
    # can move the capsule relative to that axis over the whole step (rad, global bound):
    # joints up to i move capsule and axis together, joint i turns it about the axis.
    pre = ws[o : o + 7 * C].reshape((C, 7))
    pre[:, :] = 0.0
    o += 7 * C
    moving = False
    for i in range(6):
        if dqa[i] > 0.0:
            moving = True
    if moving:
        for c in range(C):
            tail = 0.0
            for i in range(cb[c] - 1, -1, -1):
                ox, oy, oz = F[i, 0, 3], F[i, 1, 3], F[i, 2, 3]
                zx, zy, zz = F[i, 0, 2], F[i, 1, 2], F[i, 2, 2]
                lever = 0.0
                for e in range(2):
                    rx = W[c, e, 0] - ox
                    ry = W[c, e, 1] - oy
                    rz = W[c, e, 2] - oz
                    t = rx * zx + ry * zy + rz * zz
                    ax = rx - t * zx
                    ay = ry - t * zy
                    az = rz - t * zz
                    lever = max(lever, math.sqrt(ax * ax + ay * ay + az * az))
                lever = min(lever + cr[c] + tail, rad[c, i])
                pre[c, i + 1] = dqa[i] * lever  # per-joint terms first, summed below
                tail += dqa[i] * rad[c, i]
            for i in range(6):
                pre[c, i + 1] += pre[c, i]
    # exact distances of the links' convex pieces, computed at most once per link (pair)
    # here: NaN until needed (a capsule bound below ``refine``)
    o2 = 6 * C + 112 + 7 * C + 4 * C
    tabc = ws[o2 : o2 + NL]
    selfc = ws[o2 + NL : o2 + NL + NL * NL]
    obsc = ws[o2 + NL + NL * NL : o2 + NL * (1 + NL + K)]
    # the level each cached pieces' value was computed to (inf: the distance itself)
    o3 = o2 + NL * (1 + NL + K)
    selfl = ws[o3 : o3 + NL * NL]
    obsl = ws[o3 + NL * NL : o3 + NL * (NL + K)]
    tabc[:] = np.nan
    selfc[:] = np.nan
    obsc[:] = np.nan
    selfl[:] = _INF
    obsl[:] = _INF
    _fold_fill(q, fold, selfc, NL)
    # pairs left for the exact stage: capsule bound, its motion bound (0 for a clearance
    # query), kind, a, b
    M = pairs.shape[0] + C + C * K if refine > -_INF else 0
    o4 = o3 + NL * (NL + K)
    Mf = pairs.shape[0] + C + C * K  # the workspace's room (_workspace), M or more
    cd = ws[o4 : o4 + M]
    cm = ws[o4 + Mf : o4 + Mf + M]
    gw = ws[o4 + 2 * Mf :]
    ci = iw[: 3 * M].reshape((3, M))
    ck = ci[0]
    ca = ci[1]
    cx = ci[2]
    nc = 0
    best = _INF
    step = target
    # values below ``cut`` must be known exactly: the best so far (full query) or 0 (target)
    floor = _INF if target == _INF else 0.0
    cut = floor
    info[0] = -1
    info[1] = -1
    info[2] = -1
    tilt = math.sqrt(plane[0] * plane[0] + plane[1] * plane[1])
    # table plane
    for c in range(C):
        if ctab[c] == 0:
            continue
        z0 = plane[0] * W[c, 0, 0] + plane[1] * W[c, 0, 1] + plane[2] * W[c, 0, 2] + plane[3]
        z1 = plane[0] * W[c, 1, 0] + plane[1] * W[c, 1, 1] + plane[2] * W[c, 1, 2] + plane[3]
        d = min(z0, z1) - cr[c] - cmarg[c]
        # joint 1 turns about the base's z axis: it changes a point's height above the table
        # only as far as that axis tilts from the table's normal (not at all when upright)
        r = pre[c, cb[c]] - pre[c, 1] * (1.0 - tilt)
        if d < refine and lpo[clink[c] + 1] > lpo[clink[c]]:
            # decided after the capsule pass, closest first, and only if it can still matter
            if d < cut or (r > 0.0 and d < step * r):
                cd[nc], cm[nc], ck[nc], ca[nc], cx[nc] = d, r, 1, c, -1
                nc += 1
            continue
        if d < best:
            best = d
            info[0] = 1
            info[1] = c
            info[2] = -1
            cut = min(best, floor)
            if best < 0.0 and floor == 0.0:
                return best, step
        if r > 0.0:
            step = min(step, d / r)
    # bounding spheres of the capsules
    mx = ws[o : o + C]
    my = ws[o + C : o + 2 * C]
    mz = ws[o + 2 * C : o + 3 * C]
    mr = ws[o + 3 * C : o + 4 * C]
    for c in range(C):
        mx[c] = 0.5 * (W[c, 0, 0] + W[c, 1, 0])
        my[c] = 0.5 * (W[c, 0, 1] + W[c, 1, 1])
        mz[c] = 0.5 * (W[c, 0, 2] + W[c, 1, 2])
        hx = W[c, 1, 0] - W[c, 0, 0]
        hy = W[c, 1, 1] - W[c, 0, 1]
        hz = W[c, 1, 2] - W[c, 0, 2]
        mr[c] = 0.5 * math.sqrt(hx * hx + hy * hy + hz * hz) + cr[c]
    # obstacles
    for c in range(C):
        r = pre[c, cb[c]]
        for k in range(ok.shape[0]):
            ex = mx[c] - oc[k, 0]
            ey = my[c] - oc[k, 1]
            ez = mz[c] - oc[k, 2]
            lb = math.sqrt(ex * ex + ey * ey + ez * ez) - mr[c] - obnd[k] - emarg
            if lb >= cut and (r <= 0.0 or lb >= step * r):
                continue
            if ok[k] != 0:
                lb2 = (
                    _slab_gap(
                        W[c, 0, 0],
                        W[c, 0, 1],
                        W[c, 0, 2],
                        W[c, 1, 0],
                        W[c, 1, 1],
                        W[c, 1, 2],
                        ok[k],
                        oc[k],
                        oR[k],
                        odim[k],
                    )
                    - cr[c]
                    - emarg
                )
                if lb2 >= cut and (r <= 0.0 or lb2 >= step * r):
                    continue
            if ok[k] == 0:
                d = (
                    _pt_seg(
                        oc[k, 0],
                        oc[k, 1],
                        oc[k, 2],
                        W[c, 0, 0],
                        W[c, 0, 1],
                        W[c, 0, 2],
                        W[c, 1, 0],
                        W[c, 1, 1],
                        W[c, 1, 2],
                    )
                    - odim[k, 0]
                )
            else:
                # asked only as far as it can matter: below ``cut`` or setting the step (a
                # bound at or above that level is skipped below, as the exact value would be)
                need = cut if r <= 0.0 else max(cut, step * r)
                d = _seg_solid_to(
                    W[c, 0, 0],
                    W[c, 0, 1],
                    W[c, 0, 2],
                    W[c, 1, 0],
                    W[c, 1, 1],
                    W[c, 1, 2],
                    ok[k],
                    oc[k],
                    oR[k],
                    odim[k],
                    need + cr[c] + emarg,
                )
            d = d - cr[c] - emarg
            if d < refine and lpo[clink[c] + 1] > lpo[clink[c]]:
                if d < cut or (r > 0.0 and d < step * r):
                    cd[nc], cm[nc], ck[nc], ca[nc], cx[nc] = d, r, 2, c, k
                    nc += 1
                continue
            if d < best:
                best = d
                info[0] = 2
                info[1] = c
                info[2] = k
                cut = min(best, floor)
                if best < 0.0 and floor == 0.0:
                    return best, step
            if r > 0.0:
                step = min(step, d / r)
    # self-collision pairs
    for p in range(pairs.shape[0]):
        a = pairs[p, 0]
        b = pairs[p, 1]
        # only the joints between the two bodies change their distance
        if cb[a] < cb[b]:
            r = pre[b, cb[b]] - pre[b, cb[a]]
        else:
            r = pre[a, cb[a]] - pre[a, cb[b]]
        if fold[0] > 0.0 and moving:
            # a fold pair's value is its table's: the step must follow the table's rates
            r = max(r, _fold_rate(fold, clink[a], clink[b], dqa))
        ex = mx[a] - mx[b]
        ey = my[a] - my[b]
        ez = mz[a] - mz[b]
        lb = math.sqrt(ex * ex + ey * ey + ez * ez) - mr[a] - mr[b] - smarg
        if lb >= cut and (r <= 0.0 or lb >= step * r):
            continue
        d = (
            _seg_seg(
                W[a, 0, 0],
                W[a, 0, 1],
                W[a, 0, 2],
                W[a, 1, 0],
                W[a, 1, 1],
                W[a, 1, 2],
                W[b, 0, 0],
                W[b, 0, 1],
                W[b, 0, 2],
                W[b, 1, 0],
                W[b, 1, 1],
                W[b, 1, 2],
            )
            - cr[a]
            - cr[b]
            - smarg
        )
        if d < refine and lpo[clink[a] + 1] > lpo[clink[a]] and lpo[clink[b] + 1] > lpo[clink[b]]:
            if d < cut or (r > 0.0 and d < step * r):
                cd[nc], cm[nc], ck[nc], ca[nc], cx[nc] = d, r, 0, a, b
                nc += 1
            continue
        if d < best:
            best = d
            info[0] = 0
            info[1] = a
            info[2] = b
            cut = min(best, floor)
            if best < 0.0 and floor == 0.0:
                return best, step
        if r > 0.0:
            step = min(step, d / r)
    # the pairs within ``refine``, decided closest first and only while their capsule bound
    # could still be the smallest value or set the step: the pieces' value is never below the
    # capsules', so a pair whose capsule bound is at or above the best so far (and whose
    # capsule step, bound / motion, is at or above the step so far) cannot lower either. The
    # same (best, step) as refining every such pair, with fewer GJK calls.
    # a target query needs a pair below its margin only as "below" (_refined's low)
    low = -_INF if floor == _INF else 0.0
    while nc > 0:
        j = -1
        m = _INF
        for i in range(nc):
            if cd[i] < m and (cd[i] < cut or (cm[i] > 0.0 and cd[i] < step * cm[i])):
                m = cd[i]
                j = i
        if j < 0:
            break
        # what decides: below ``cut`` it is the answer, below ``step * motion`` it sets the step
        need = cut
        if cm[j] > 0.0:
            need = max(need, step * cm[j])
        v = _refined(
            ck[j],
            ca[j],
            cx[j],
            cd[j],
            need,
            low,
            hv,
            hoff,
            hbody,
            hsph,
            lpo,
            clink,
            F,
            plane,
            cmarg,
            smarg,
            emarg,
            ok,
            oc,
            oR,
            odim,
            tabc,
            selfc,
            obsc,
            selfl,
            obsl,
            gw,
        )
        cd[j] = _INF
        if v < best:
            best = v
            info[0] = ck[j]
            info[1] = ca[j]
            info[2] = cx[j]
            cut = min(best, floor)
            if best < 0.0 and floor == 0.0:
                return best, step
        if cm[j] > 0.0:
            step = min(step, v / cm[j])
    return best, step


def _workspace(cb, ok, lpo, pairs):  # type: ignore[no-untyped-def]  # pragma: no cover
    """The float and int workspaces that :func:`_evaluate_t` works in, for a model with these
    capsules, obstacles, links' pieces and pairs: the capsules' world points, the DH frames,
    the motion bounds, the bounding spheres, the pieces' distance caches and their levels,
    the pairs left for the exact stage, and the exact stage's work array (:func:`_gjk_work_len`;
    the vertices where the pieces' support climbs ended are kept from one evaluation to the
    next, so that an edge's near configurations climb from near vertices)."""
    C = cb.shape[0]
    K = ok.shape[0]
    NL = lpo.shape[0] - 1
    M = pairs.shape[0] + C + C * K
    H = lpo[NL]  # the pieces
    o = 6 * C + 112 + 7 * C + 4 * C + NL * (1 + 2 * NL + 2 * K) + 2 * M
    ws = np.empty(o + _gjk_work_len(lpo))
    ws[o + GJK_WORK : o + GJK_WORK + H] = -1.0  # no piece's support climb has ended yet
    return ws, np.empty(3 * M, dtype=np.int64)


def _evaluate(
    q, dqa, dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim, obnd, emarg,
    rad, hv, hoff, hbody, hsph, lpo, clink, refine, fold, info,
):  # type: ignore[no-untyped-def]  # pragma: no cover  # fmt: skip
    """The full query of :func:`_evaluate_t` (``target = inf``), in a workspace of its own."""
    ws, iw = _workspace(cb, ok, lpo, pairs)
    return _evaluate_t(
        q, dqa, _INF, dh, cb, cp, cr, ctab, cmarg, plane, pairs, smarg, ok, oc, oR, odim,
        obnd, emarg, rad, hv, hoff, hbody, hsph, lpo, clink, refine, fold, info, ws, iw,
    )  # fmt: skip


if HAVE_NUMBA:  # pragma: no cover
    _jit = numba.njit(cache=True, nogil=True, fastmath=False)
    _world_frames = _jit(_world_frames)
    _world = _jit(_world)
    _link_height = _jit(_link_height)
    _sphere_solid = _jit(_sphere_solid)
    _centre = _jit(_centre)
    _graph = _jit(_graph)
    _link_solid = _jit(_link_solid)
    _link_link_to = _jit(_link_link_to)
    _link_link = _jit(_link_link)
    _fold_fill = _jit(_fold_fill)
    _fold_rate = _jit(_fold_rate)
    _refined = numba.njit(cache=True, nogil=True, inline="always")(_refined)
    _gjk_work_len = _jit(_gjk_work_len)
    _workspace = _jit(_workspace)
    _evaluate_t = _jit(_evaluate_t)
    _evaluate = _jit(_evaluate)

evaluate = _evaluate
world = _world
seg_seg = _seg_seg
pt_seg = _pt_seg
seg_solid = _seg_solid

# the packed entry points and conservative advancement on them, importable from here too
from urctl.collision._advance import edge as edge_p  # noqa: E402
from urctl.collision._packed import (  # noqa: E402
    evaluate_p,
    pack,
    query_batch_p,
    query_batch_par_p,
)
