"""Geometric primitives of the collision kernels, one pair at a time, compiled by numba:
segment-segment and point-segment distances (C. Ericson, *Real-Time Collision Detection*,
2005, 5.1.9 and 5.1.2), signed distances of a point and of a segment to a box or a cylinder
(golden-section search along the segment: the signed distance to a convex solid is convex
along a line), and a cheap signed lower bound (slab gap) used to skip pairs.
"""

from __future__ import annotations

import math

from urctl.kinematics._jit import HAVE_NUMBA

if HAVE_NUMBA:  # pragma: no cover
    import numba

#: Golden-section iterations along a segment for boxes and cylinders: the bracket shrinks to
#: 0.618**26 ~ 4e-6 of the segment, i.e. < 2 um on a 0.5 m link.
GOLDEN_ITERATIONS = 26
_GR = 0.6180339887498949
_INF = 1e300


def _seg_seg(p1x, p1y, p1z, q1x, q1y, q1z, p2x, p2y, p2z, q2x, q2y, q2z):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Distance between segments p1-q1 and p2-q2 (Ericson 5.1.9)."""
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if a <= eps and e <= eps:
        s = 0.0
        t = 0.0
    elif a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom > eps * a * e:
                s = min(max((b * f - c * e) / denom, 0.0), 1.0)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    cx = p1x + d1x * s - (p2x + d2x * t)
    cy = p1y + d1y * s - (p2y + d2y * t)
    cz = p1z + d1z * s - (p2z + d2z * t)
    return math.sqrt(cx * cx + cy * cy + cz * cz)


def _pt_seg(px, py, pz, ax, ay, az, bx, by, bz):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Distance from point p to segment a-b (Ericson 5.1.2)."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    L = dx * dx + dy * dy + dz * dz
    t = 0.0
    if L > 1e-18:
        t = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / L
        t = min(max(t, 0.0), 1.0)
    cx = ax + t * dx - px
    cy = ay + t * dy - py
    cz = az + t * dz - pz
    return math.sqrt(cx * cx + cy * cy + cz * cz)


def _sdf(px, py, pz, kind, c, R, dim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Signed distance of a point to a box (kind 1) or a cylinder (kind 2)."""
    rx, ry, rz = px - c[0], py - c[1], pz - c[2]
    lx = R[0, 0] * rx + R[1, 0] * ry + R[2, 0] * rz
    ly = R[0, 1] * rx + R[1, 1] * ry + R[2, 1] * rz
    lz = R[0, 2] * rx + R[1, 2] * ry + R[2, 2] * rz
    if kind == 1:
        qx = abs(lx) - dim[0]
        qy = abs(ly) - dim[1]
        qz = abs(lz) - dim[2]
        ox = max(qx, 0.0)
        oy = max(qy, 0.0)
        oz = max(qz, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
    dr = math.sqrt(lx * lx + ly * ly) - dim[0]
    dz = abs(lz) - dim[1]
    ox = max(dr, 0.0)
    oz = max(dz, 0.0)
    return math.sqrt(ox * ox + oz * oz) + min(max(dr, dz), 0.0)


def _seg_solid(ax, ay, az, bx, by, bz, kind, c, R, dim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Smallest signed distance of segment a-b to a box or cylinder (golden section)."""
    return _seg_solid_to(ax, ay, az, bx, by, bz, kind, c, R, dim, _INF)


def _seg_solid_to(ax, ay, az, bx, by, bz, kind, c, R, dim, enough):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`_seg_solid` that stops once a lower bound reaches ``enough`` (m) and returns
    that bound: the signed distance is convex along the segment, so its minimum stays in the
    golden bracket ``[lo, hi]``, and it is 1-Lipschitz in space, so no point of the bracket is
    below ``min(f1, f2) - |ab| (hi - lo)``. A caller that only asks whether the segment keeps
    ``enough`` away gets its answer in the first steps."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    L = math.sqrt(dx * dx + dy * dy + dz * dz)
    lo = 0.0
    hi = 1.0
    x1 = hi - _GR * (hi - lo)
    x2 = lo + _GR * (hi - lo)
    f1 = _sdf(ax + x1 * dx, ay + x1 * dy, az + x1 * dz, kind, c, R, dim)
    f2 = _sdf(ax + x2 * dx, ay + x2 * dy, az + x2 * dz, kind, c, R, dim)
    for _ in range(GOLDEN_ITERATIONS):
        lb = min(f1, f2) - L * (hi - lo)
        if lb >= enough:
            return lb
        if f1 < f2:
            hi = x2
            x2 = x1
            f2 = f1
            x1 = hi - _GR * (hi - lo)
            f1 = _sdf(ax + x1 * dx, ay + x1 * dy, az + x1 * dz, kind, c, R, dim)
        else:
            lo = x1
            x1 = x2
            f1 = f2
            x2 = lo + _GR * (hi - lo)
            f2 = _sdf(ax + x2 * dx, ay + x2 * dy, az + x2 * dz, kind, c, R, dim)
    best = min(f1, f2)
    best = min(best, _sdf(ax, ay, az, kind, c, R, dim))
    best = min(best, _sdf(bx, by, bz, kind, c, R, dim))
    return best


def _slab_gap(ax, ay, az, bx, by, bz, kind, c, R, dim):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A lower bound of the distance from segment a-b to a box (kind 1) or a cylinder (kind
    2): the largest gap between their projections on the solid's axes (the distance is at
    least the separation along any unit direction). Cheap, and tight for thin walls and
    shelf boards, where a bounding sphere says nothing. Signed: negative inside."""
    gap = -_INF
    for k in range(3):
        if kind == 2 and k < 2:
            continue  # a cylinder: only its axis gives a slab
        ux, uy, uz = R[0, k], R[1, k], R[2, k]
        pa = (ax - c[0]) * ux + (ay - c[1]) * uy + (az - c[2]) * uz
        pb = (bx - c[0]) * ux + (by - c[1]) * uy + (bz - c[2]) * uz
        h = dim[k] if kind == 1 else dim[1]
        lo = min(pa, pb)
        hi = max(pa, pb)
        g = max(lo - h, -h - hi)
        if g > gap:
            gap = g
    return gap


if HAVE_NUMBA:  # pragma: no cover
    _jit = numba.njit(cache=True, nogil=True)
    _seg_seg = _jit(_seg_seg)
    _pt_seg = _jit(_pt_seg)
    _sdf = _jit(_sdf)
    _seg_solid_to = _jit(_seg_solid_to)
    _seg_solid = _jit(_seg_solid)
    _slab_gap = _jit(_slab_gap)

seg_seg = _seg_seg
pt_seg = _pt_seg
sdf = _sdf
seg_solid = _seg_solid
seg_solid_to = _seg_solid_to
slab_gap = _slab_gap
