"""Exact narrow phase on convex pieces: a sound lower bound on the distance between two convex
polytopes (a link's mesh pieces), or a polytope and a sphere, box or cylinder, by GJK
(Gilbert, Johnson and Keerthi, IEEE J. Robotics and Automation 1988; the simplex sub-steps are
C. Ericson's closest-point tests, *Real-Time Collision Detection*, 2005, 5.1.5 and 5.1.6).

What is returned is never the GJK iterate's length (an upper bound) but the best *separation*
seen: for the iterate ``v`` of the Minkowski difference ``M = A - B`` and its support point
``w`` (the point of ``M`` least along ``v``), every point of ``M`` lies at least
``w . v / |v|`` along ``v``, so that value is a lower bound on the distance (and on the signed
distance when the two overlap: the signed distance is the largest such separation over all
directions). Whatever the rounding or the iteration count, the result is sound; at
convergence (``|v|`` minus the bound below ``GJK_TOL_M``) it is the distance to within that.
"""

from __future__ import annotations

import math

import numpy as np

from urctl.kinematics._jit import HAVE_NUMBA

if HAVE_NUMBA:  # pragma: no cover
    import numba

#: GJK stops when its upper and lower bounds on the distance are this close (m).
GJK_TOL_M = 1e-6
#: ... or after this many support steps (the bound so far is returned: still sound).
GJK_MAX_ITER = 48
_INF = 1e300
_NO_GRAPH = np.zeros(1, dtype=np.int64)
#: Floats of GJK's work array ``gw`` (the simplex, its scratch, the iterate, two supports).
GJK_WORK = 33


def _hull_support(hv, hg, g0, v0, v1, k0, F, dx, dy, dz, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """World point of the piece ``hv[v0:v1]`` (body frame ``F``, 4x4) farthest along ``d``
    into ``out``; returns its vertex index. With the pieces' edge graph (``g0 >= 0``: vertex
    ``i``'s neighbours are ``hg[g0 + V + 1 + e]`` for ``e`` in ``hg[g0 + i] .. hg[g0 + i + 1]``,
    ``V = len(hv)``) it climbs from vertex ``k0``, a few neighbours at a time: on a convex
    hull a vertex that no neighbour beats is the farthest of all (the simplex method's
    argument), and GJK's directions change little from one step to the next, so the climb
    from the last answer is short. Without it (``g0 < 0``) every vertex is read."""
    lx = F[0, 0] * dx + F[1, 0] * dy + F[2, 0] * dz
    ly = F[0, 1] * dx + F[1, 1] * dy + F[2, 1] * dz
    lz = F[0, 2] * dx + F[1, 2] * dy + F[2, 2] * dz
    if g0 < 0:
        best = -_INF
        k = v0
        for i in range(v0, v1):
            s = hv[i, 0] * lx + hv[i, 1] * ly + hv[i, 2] * lz
            if s > best:
                best = s
                k = i
    else:
        e0 = g0 + hv.shape[0] + 1
        k = k0
        best = hv[k, 0] * lx + hv[k, 1] * ly + hv[k, 2] * lz
        moved = True
        while moved:
            moved = False
            for e in range(hg[g0 + k], hg[g0 + k + 1]):
                j = hg[e0 + e]
                s = hv[j, 0] * lx + hv[j, 1] * ly + hv[j, 2] * lz
                if s > best:
                    best = s
                    k = j
                    moved = True
                    break
    x, y, z = hv[k, 0], hv[k, 1], hv[k, 2]
    out[0] = F[0, 0] * x + F[0, 1] * y + F[0, 2] * z + F[0, 3]
    out[1] = F[1, 0] * x + F[1, 1] * y + F[1, 2] * z + F[1, 3]
    out[2] = F[2, 0] * x + F[2, 1] * y + F[2, 2] * z + F[2, 3]
    return k


def _solid_support(kind, c, R, dim, dx, dy, dz, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Point of an obstacle farthest along ``d``: kind 0 the sphere's centre (its radius is
    taken off by the caller), 1 a box (half edges ``dim``), 2 a cylinder (radius ``dim[0]``,
    half height ``dim[1]``, along its local z)."""
    out[0] = c[0]
    out[1] = c[1]
    out[2] = c[2]
    if kind == 1:
        for k in range(3):
            s = R[0, k] * dx + R[1, k] * dy + R[2, k] * dz
            h = dim[k] if s >= 0.0 else -dim[k]
            out[0] += R[0, k] * h
            out[1] += R[1, k] * h
            out[2] += R[2, k] * h
    elif kind == 2:
        # in the cylinder's frame, so the rim point is exactly perpendicular to its axis
        lx = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
        ly = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
        lz = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
        n = math.sqrt(lx * lx + ly * ly)
        f = dim[0] / n if n > 1e-300 else 0.0
        px, py = lx * f, ly * f
        pz = dim[1] if lz >= 0.0 else -dim[1]
        out[0] += R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz
        out[1] += R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz
        out[2] += R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz


def _closest_triangle(S, i, j, k, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Closest point to the origin on triangle ``S[i] S[j] S[k]`` (Ericson 5.1.5) into ``out``;
    returns the bit mask of the vertices it depends on (1 = i, 2 = j, 4 = k)."""
    ax, ay, az = S[i, 0], S[i, 1], S[i, 2]
    abx, aby, abz = S[j, 0] - ax, S[j, 1] - ay, S[j, 2] - az
    acx, acy, acz = S[k, 0] - ax, S[k, 1] - ay, S[k, 2] - az
    d1 = -(abx * ax + aby * ay + abz * az)
    d2 = -(acx * ax + acy * ay + acz * az)
    if d1 <= 0.0 and d2 <= 0.0:
        out[0], out[1], out[2] = ax, ay, az
        return 1
    bx, by, bz = S[j, 0], S[j, 1], S[j, 2]
    d3 = -(abx * bx + aby * by + abz * bz)
    d4 = -(acx * bx + acy * by + acz * bz)
    if d3 >= 0.0 and d4 <= d3:
        out[0], out[1], out[2] = bx, by, bz
        return 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        out[0], out[1], out[2] = ax + t * abx, ay + t * aby, az + t * abz
        return 3
    cx, cy, cz = S[k, 0], S[k, 1], S[k, 2]
    d5 = -(abx * cx + aby * cy + abz * cz)
    d6 = -(acx * cx + acy * cy + acz * cz)
    if d6 >= 0.0 and d5 <= d6:
        out[0], out[1], out[2] = cx, cy, cz
        return 4
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        out[0], out[1], out[2] = ax + t * acx, ay + t * acy, az + t * acz
        return 5
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[0] = bx + t * (cx - bx)
        out[1] = by + t * (cy - by)
        out[2] = bz + t * (cz - bz)
        return 6
    den = va + vb + vc
    if den <= 0.0:  # degenerate (a flat sliver): fall back to the best vertex
        out[0], out[1], out[2] = ax, ay, az
        return 1
    v = vb / den
    w = vc / den
    out[0] = ax + abx * v + acx * w
    out[1] = ay + aby * v + acy * w
    out[2] = az + abz * v + acz * w
    return 7


def _outside(S, i, j, k, m):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Whether the origin and ``S[m]`` lie on opposite sides of plane ``S[i] S[j] S[k]``
    (Ericson 5.1.6); a degenerate plane counts as outside."""
    ax, ay, az = S[i, 0], S[i, 1], S[i, 2]
    ux, uy, uz = S[j, 0] - ax, S[j, 1] - ay, S[j, 2] - az
    wx, wy, wz = S[k, 0] - ax, S[k, 1] - ay, S[k, 2] - az
    nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    sp = -(nx * ax + ny * ay + nz * az)
    sd = nx * (S[m, 0] - ax) + ny * (S[m, 1] - ay) + nz * (S[m, 2] - az)
    return sp * sd <= 0.0


def _reduce(S, n, v, tmp, T):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Closest point ``v`` to the origin on the simplex ``S[:n]``; keeps in ``S`` only the
    vertices it depends on and returns their count (4: the origin is inside)."""
    if n == 1:
        v[0], v[1], v[2] = S[0, 0], S[0, 1], S[0, 2]
        return 1
    if n == 2:
        dx, dy, dz = S[1, 0] - S[0, 0], S[1, 1] - S[0, 1], S[1, 2] - S[0, 2]
        L = dx * dx + dy * dy + dz * dz
        t = -(S[0, 0] * dx + S[0, 1] * dy + S[0, 2] * dz) / L if L > 1e-300 else 0.0
        if t <= 0.0:
            v[0], v[1], v[2] = S[0, 0], S[0, 1], S[0, 2]
            return 1
        if t >= 1.0:
            S[0, 0], S[0, 1], S[0, 2] = S[1, 0], S[1, 1], S[1, 2]
            v[0], v[1], v[2] = S[0, 0], S[0, 1], S[0, 2]
            return 1
        v[0], v[1], v[2] = S[0, 0] + t * dx, S[0, 1] + t * dy, S[0, 2] + t * dz
        return 2
    best = _INF
    mask = 0
    if n == 3:
        mask = _closest_triangle(S, 0, 1, 2, v)
        idx0, idx1, idx2 = 0, 1, 2
    else:
        idx0, idx1, idx2 = 0, 1, 2
        faces = ((0, 1, 2, 3), (0, 1, 3, 2), (0, 2, 3, 1), (1, 2, 3, 0))
        for f in range(4):
            i, j, k, m = faces[f]
            if not _outside(S, i, j, k, m):
                continue
            mk = _closest_triangle(S, i, j, k, tmp)
            dd = tmp[0] * tmp[0] + tmp[1] * tmp[1] + tmp[2] * tmp[2]
            if dd < best:
                best = dd
                mask = mk
                idx0, idx1, idx2 = i, j, k
                v[0], v[1], v[2] = tmp[0], tmp[1], tmp[2]
        if mask == 0:
            return 4  # inside every face: the origin is in the tetrahedron
    keep = 0
    for bit, src in ((1, idx0), (2, idx1), (4, idx2)):
        if mask & bit:
            T[keep, 0], T[keep, 1], T[keep, 2] = S[src, 0], S[src, 1], S[src, 2]
            keep += 1
    for r in range(keep):
        S[r, 0], S[r, 1], S[r, 2] = T[r, 0], T[r, 1], T[r, 2]
    return keep


def _gjk(hv, a0, a1, FA, b0, b1, FB, kind, c, R, dim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Sound lower bound (m) on the signed distance between the piece ``hv[a0:a1]`` in frame
    ``FA`` and either the piece ``hv[b0:b1]`` in ``FB`` (``kind`` -1) or an obstacle
    (``kind`` 0 a sphere's centre point, 1 a box, 2 a cylinder; see :func:`_solid_support`),
    to convergence."""
    gw = np.empty(GJK_WORK)
    return _gjk_to(
        hv, _NO_GRAPH, -1, a0, a1, FA, b0, b1, FB, kind, c, R, dim, _INF, 1.0, 0.0, 0.0, gw,
        -1, -1,
    )  # fmt: skip


def _start(gw, h, v0, v1):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Where piece ``h``'s support climb starts: the vertex its last climb in this workspace
    ended at (``gw[GJK_WORK + h]``, -1 for none), else its first vertex ``v0``. Any vertex is
    a correct start on a convex hull; the last answer is a short climb away."""
    if h < 0:
        return v0
    k = gw[GJK_WORK + h]
    if k >= v0 and k < v1:
        return int(k)
    return v0


def _gjk_to(hv, hg, g0, a0, a1, FA, b0, b1, FB, kind, c, R, dim, enough, dx, dy, dz, gw, ha, hb):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`_gjk` that stops as soon as its lower bound reaches ``enough`` (m): a caller that
    only asks whether the distance is at least that gets its answer in the first steps (the
    value returned is then a sound lower bound >= ``enough``, not the distance). The search
    starts along ``(dx, dy, dz)``, best from the first shape toward the second (their
    bounding spheres' centres): the first separation is then already close to the distance.
    ``hg``, ``g0``: the pieces' edge graph for the support function (:func:`_hull_support`;
    ``g0 = -1``: none, every vertex is read). ``gw``: ``GJK_WORK`` floats to work in (a
    caller's workspace: GJK runs once per piece pair, and six allocations cost more than its
    first steps), then, when ``ha`` / ``hb`` name the pieces (-1: not kept), one float per
    piece: the vertex its last support climb ended at (:func:`_start`)."""
    S = gw[0:12].reshape((4, 3))
    T = gw[12:21].reshape((3, 3))
    v = gw[21:24]
    tmp = gw[24:27]
    pa = gw[27:30]
    pb = gw[30:33]
    # first point: the two shapes' points farthest toward each other along d
    ka = _hull_support(hv, hg, g0, a0, a1, _start(gw, ha, a0, a1), FA, dx, dy, dz, pa)
    kb = b0
    if kind < 0:
        kb = _hull_support(hv, hg, g0, b0, b1, _start(gw, hb, b0, b1), FB, -dx, -dy, -dz, pb)
    else:
        _solid_support(kind, c, R, dim, -dx, -dy, -dz, pb)
    S[0, 0], S[0, 1], S[0, 2] = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
    n = 1
    v[0], v[1], v[2] = S[0, 0], S[0, 1], S[0, 2]
    lb = -_INF
    for _ in range(GJK_MAX_ITER):
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if vv < 1e-24:
            return max(lb, 0.0) if lb > 0.0 else lb  # touching / overlapping
        ka = _hull_support(hv, hg, g0, a0, a1, ka, FA, -v[0], -v[1], -v[2], pa)
        if ha >= 0:
            gw[GJK_WORK + ha] = ka
        if kind < 0:
            kb = _hull_support(hv, hg, g0, b0, b1, kb, FB, v[0], v[1], v[2], pb)
            if hb >= 0:
                gw[GJK_WORK + hb] = kb
        else:
            _solid_support(kind, c, R, dim, v[0], v[1], v[2], pb)
        wx, wy, wz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
        nv = math.sqrt(vv)
        sep = (v[0] * wx + v[1] * wy + v[2] * wz) / nv
        if sep > lb:
            lb = sep
        if nv - lb <= GJK_TOL_M or lb >= enough:
            return lb
        S[n, 0], S[n, 1], S[n, 2] = wx, wy, wz
        n = _reduce(S, n + 1, v, tmp, T)
        if n == 4:
            return lb  # the origin is inside: overlapping; lb is still a lower bound
    return lb


def _hull_height(hv, hg, g0, v0, v1, F, plane, gw, h):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Lowest height above the plane (``plane[:3] . p + plane[3]``) of the piece ``hv[v0:v1]``:
    its point farthest along the plane's downward normal (:func:`_hull_support`); ``gw``:
    GJK's work array (:func:`_gjk_to`), ``h`` the piece (its climb starts where its last
    ended; -1: from ``v0``)."""
    p = gw[0:3]
    k = _hull_support(
        hv, hg, g0, v0, v1, _start(gw, h, v0, v1), F, -plane[0], -plane[1], -plane[2], p
    )
    if h >= 0:
        gw[GJK_WORK + h] = k
    return plane[0] * p[0] + plane[1] * p[1] + plane[2] * p[2] + plane[3]


if HAVE_NUMBA:  # pragma: no cover
    _jit = numba.njit(cache=True, nogil=True)
    # inlined into GJK's loop: a call that passes arrays costs two atomic reference counts per
    # array, more than these functions' arithmetic
    _jit_inline = numba.njit(cache=True, nogil=True, inline="always")
    _hull_support = _jit_inline(_hull_support)
    _start = _jit_inline(_start)
    _solid_support = _jit_inline(_solid_support)
    _closest_triangle = _jit_inline(_closest_triangle)
    _outside = _jit_inline(_outside)
    _reduce = _jit_inline(_reduce)
    _gjk_to = _jit(_gjk_to)
    _gjk = _jit(_gjk)
    _hull_height = _jit(_hull_height)

gjk = _gjk
gjk_to = _gjk_to
hull_height = _hull_height
