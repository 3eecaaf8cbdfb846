"""Time-optimal pen motion: strokes with rounded corners and pen hops as one smooth curve.

A drawing is cut into *pieces* between the points where the pen must stop: the first and
last point of every stroke (reached exactly, at the press depth) and a stroke's cusps.

* A **stroke** piece is the stroke's polyline with each corner replaced by a circular arc
  tangent to both segments, no farther than ``blend_tol_m`` from the corner and using at
  most half of each neighbouring segment (so the pen never leaves the plan by more than
  the tolerance, and long straight parts stay straight).
* A **hop** piece lifts the pen from one stroke's end, carries it at the lift height and
  lowers it onto the next stroke's start, all one curve: the two top corners are arcs of
  radius up to ``lift - clear`` (so the pen moves straight up and down while within
  ``clear`` of the paper and never drags) and up to half the hop's length.

Each piece is a dense polyline of TCP positions in ``base`` with the pen's fixed
orientation. Its timing is the time-optimal one under per-joint speed and acceleration
limits and a tool-speed limit, computed on the IK joint path of the samples by
reachability analysis (TOPP-RA: a backward pass of the largest controllable ``sd^2`` per
grid point, then a forward pass taking the largest admissible acceleration), so the pen
runs at the highest speed the limits allow and slows only where the curve bends (its
curvature and the joints' accelerations decide).

The pass meets the limits at its grid points only; between them the curve bends too. So a
piece timed for a controller (``servo_dt``: its period) is timed on a grid three times finer
cut from the same curve, then sampled once per period as the controller streams it (the
very times, and the IK of the very poses): wherever a period's joint acceleration (second
difference of the commands / period^2) exceeds the limit, the limit is lowered at the grid
points that period spans and the piece is timed again, until no period exceeds it (within
1e-6, round-off). Without this, 4 % of the camera drawing's pen-down periods were more than
20 % over the limit (up to 2.9x). Units: m, s, rad.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError
from urctl.kinematics._jit import njit

Array = NDArray[np.float64]
#: ``joints_at(points (m, 3), q_ref (m, 6)) -> q (m, 6)``: the joints that put the TCP at
#: each of ``points`` (the pen's orientation), nearest ``q_ref`` row by row.
JointsAt = Callable[[Array, Array], Array]

__all__ = [
    "DEFAULT_BLEND_TOL_M",
    "DEFAULT_CLEAR_M",
    "PenPiece",
    "blend_polyline",
    "hop_points",
    "smooth_polyline",
    "topp",
]

#: Default largest distance (m) of a rounded stroke corner from the planned corner.
DEFAULT_BLEND_TOL_M = 0.0002
#: The pen moves straight up/down while within this height (m) of the paper.
DEFAULT_CLEAR_M = 0.002
#: Turning angles (rad) above this are cusps: the pen stops there instead of rounding.
CUSP_RAD = math.radians(170.0)
#: Turning angles (rad) below this are straight: the vertex is kept without an arc.
STRAIGHT_RAD = 1e-6
#: Arcs are sampled every this many radians; straight parts at most every LINE_STEP_M.
ARC_STEP_RAD = math.radians(10.0)
LINE_STEP_M = 0.002


def blend_polyline(
    P: ArrayLike, tol_m: float, t_max: ArrayLike | None = None
) -> tuple[Array, NDArray[np.bool_]]:
    """Round the corners of polyline ``P`` ``(n, d)`` with tangent circular arcs.

    A corner's arc stays within ``tol_m`` of the corner and starts no farther from it than
    half of either neighbouring segment (and ``t_max[i]`` for vertex ``i`` when given).
    Returns the dense points ``(m, d)`` (straight parts sampled every
    :data:`LINE_STEP_M` at most, arcs every :data:`ARC_STEP_RAD`) and a mask of the points
    where the motion must stop (the ends and cusps). Consecutive duplicate points are dropped.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or len(P) == 0:
        raise InvalidInputError("a pen path needs (n, d) points")
    keep = np.ones(len(P), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9
    P = P[keep]
    tm = None if t_max is None else np.asarray(t_max, dtype=np.float64)[keep]
    n = len(P)
    if n == 1:
        return P.copy(), np.ones(1, dtype=bool)
    seg = np.diff(P, axis=0)
    L = np.linalg.norm(seg, axis=1)
    U = seg / L[:, None]
    # corner i (1..n-2): entry tangent point, exit tangent point, arc samples
    out: list[Array] = [P[:1]]
    stop: list[bool] = [True]
    cur = P[0]

    def line_to(q: Array, stop_end: bool) -> None:
        nonlocal cur
        d = float(np.linalg.norm(q - cur))
        if d > 1e-12:
            k = max(1, math.ceil(d / LINE_STEP_M))
            f = np.arange(1, k + 1)[:, None] / k
            seg = cur + f * (q - cur)
            seg[-1] = q  # exactly (cur + (q - cur) can differ in the last bit)
            out.append(seg)
            stop.extend([False] * (k - 1) + [stop_end])
        else:
            stop[-1] = stop[-1] or stop_end
        cur = q

    for i in range(1, n - 1):
        u1, u2 = U[i - 1], U[i]
        c = float(np.clip(u1 @ u2, -1.0, 1.0))
        phi = math.acos(c)
        if phi < STRAIGHT_RAD:
            continue
        if phi > CUSP_RAD:
            line_to(P[i], True)
            continue
        half = 0.5 * phi
        # deviation of the arc's middle from the corner: r (1 / cos(half) - 1) <= tol
        r_tol = tol_m / (1.0 / math.cos(half) - 1.0)
        t_lim = 0.5 * min(L[i - 1], L[i])
        if tm is not None:
            t_lim = min(t_lim, float(tm[i]))
        t = min(r_tol * math.tan(half), t_lim)
        if t <= 1e-9:
            line_to(P[i], True)
            continue
        r = t / math.tan(half)
        a = P[i] - t * u1
        b = P[i] + t * u2
        line_to(a, False)
        w = u2 - u1
        w = w / np.linalg.norm(w)
        centre = P[i] + w * (r / math.cos(half))
        va, vb = a - centre, b - centre
        k = max(2, math.ceil(phi / ARC_STEP_RAD))
        th = np.arange(1, k + 1) / k * phi
        # slerp between va and vb (both of length r, angle phi between them)
        sa = np.sin(phi - th) / math.sin(phi)
        sb = np.sin(th) / math.sin(phi)
        arc = centre + sa[:, None] * va + sb[:, None] * vb
        out.append(arc)
        stop.extend([False] * k)
        cur = arc[-1]
    line_to(P[-1], True)
    Q = np.concatenate(out)
    S = np.asarray(stop, dtype=bool)
    # two stops in a row leave the segment between them no speed: add its midpoint
    both = np.flatnonzero(S[:-1] & S[1:])
    if len(both):
        mid = 0.5 * (Q[both] + Q[both + 1])
        Q = np.insert(Q, both + 1, mid, axis=0)
        S = np.insert(S, both + 1, False)
    return Q, S


#: Least fraction of the acceleration limit at the very end of a tapered piece.
TAPER_FLOOR = 0.4

#: Turns tighter than this radius (m) are approached gently like a piece's end.
SHARP_RADIUS_M = 0.0003

#: Length (m) of the slow-in before (and speed-up after) such a turn.
SHARP_TAPER_M = 0.002

#: Spacing (m) of the resampled stroke that :func:`smooth_polyline` smooths.
SMOOTH_STEP_M = 0.0003
#: Smoothing iterations: the curve is smoothed over about ``step * sqrt(iterations)``.
SMOOTH_ITERATIONS = 200


def smooth_polyline(
    P: ArrayLike, tol_m: float, step_m: float = SMOOTH_STEP_M
) -> tuple[Array, NDArray[np.bool_]]:
    """A smooth curve through the ends of polyline ``P`` ``(n, d)``, within ``tol_m`` of it.

    The polyline is resampled every ``step_m`` and smoothed (repeated neighbour averaging,
    each point pulled back to within ``tol_m`` of where it lay on the polyline), so the
    corners and the pixel staircase of traced edges become curves as wide as the tolerance
    allows. The ends and the cusps (turns over :data:`CUSP_RAD`) stay fixed: the motion
    stops there. Returns the dense points and the stop mask, like :func:`blend_polyline`.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or len(P) == 0:
        raise InvalidInputError("a pen path needs (n, d) points")
    keep = np.ones(len(P), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9
    P = P[keep]
    if len(P) == 1:
        return P.copy(), np.ones(1, dtype=bool)
    U = np.diff(P, axis=0)
    U /= np.linalg.norm(U, axis=1)[:, None]
    cos = np.einsum("ij,ij->i", U[:-1], U[1:])
    cusps = np.flatnonzero(cos < math.cos(CUSP_RAD)) + 1
    cuts = [0, *cusps.tolist(), len(P) - 1]
    parts: list[Array] = []
    for a, b in itertools.pairwise(cuts):
        Q = _smooth_part(P[a : b + 1], tol_m, step_m)
        parts.append(Q if not parts else Q[1:])
    Q = np.concatenate(parts)
    stops = np.zeros(len(Q), dtype=bool)
    stops[0] = stops[-1] = True
    at = np.cumsum([len(p) for p in parts])[:-1] - 1
    stops[at] = True
    # smoothing can bring neighbours together: drop repeated points (keeping their stops)
    dup = np.flatnonzero(np.linalg.norm(np.diff(Q, axis=0), axis=1) <= 1e-9) + 1
    if len(dup):
        stops[dup - 1] |= stops[dup]
        Q = np.delete(Q, dup, axis=0)
        stops = np.delete(stops, dup)
        stops[-1] = True
    if len(Q) == 1:
        return Q, np.ones(1, dtype=bool)
    both = np.flatnonzero(stops[:-1] & stops[1:])
    if len(both):
        Q = np.insert(Q, both + 1, 0.5 * (Q[both] + Q[both + 1]), axis=0)
        stops = np.insert(stops, both + 1, False)
    return Q, stops


def _smooth_part(P: Array, tol_m: float, step_m: float) -> Array:
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, math.ceil(cum[-1] / step_m) + 1)
    s = np.linspace(0.0, cum[-1], n)
    Q0 = np.stack([np.interp(s, cum, P[:, k]) for k in range(P.shape[1])], axis=1)
    Q0[0], Q0[-1] = P[0], P[-1]  # the ends exactly
    if n < 3 or tol_m <= 0.0:
        return Q0
    Q = Q0.copy()
    for _ in range(SMOOTH_ITERATIONS):
        Q[1:-1] += 0.5 * (0.5 * (Q[:-2] + Q[2:]) - Q[1:-1])
        D = Q - Q0
        d = np.sqrt(np.einsum("ij,ij->i", D, D))
        over = d > tol_m
        if np.any(over):
            Q[over] = Q0[over] + D[over] * (tol_m / d[over])[:, None]
    return Q


def hop_points(
    end: ArrayLike, start: ArrayLike, up: ArrayLike, lift_m: float, press_m: float
) -> tuple[Array, Array]:
    """The corner polyline of a pen hop in base: ``end`` (a stroke's last point at the
    press depth), straight up to the lift height, across, and down onto ``start``; with the
    largest arc tangent length each corner may use (``t_max``)."""
    e = np.asarray(end, float)
    s = np.asarray(start, float)
    u = np.asarray(up, float)
    h = lift_m + press_m
    P = np.array([e, e + h * u, s + h * u, s])
    across = float(np.linalg.norm(s - e))
    room = max(0.0, lift_m - DEFAULT_CLEAR_M)
    t = np.array([0.0, min(room, 0.5 * across), min(room, 0.5 * across), 0.0])
    return P, t


@njit(cache=True)
def _topp_kernel(ds, qs, qss, vmax, amax, x_cap, x_start, x_end):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Largest feasible sd^2 per grid point (TOPP-RA, collocation at each point).

    Constraints at point i on (x = sd^2, u = sdd): |qs u + qss x| <= amax[i], |qs| sqrt(x)
    <= vmax, x <= x_cap[i]; the path between points i and i+1 has constant u."""
    n, nj = qs.shape
    eps = 1e-12
    # u in [lo_a + lo_b x, hi_a + hi_b x] per joint
    lo_a = np.empty((n, nj))
    lo_b = np.empty((n, nj))
    hi_a = np.empty((n, nj))
    hi_b = np.empty((n, nj))
    mvc = np.empty(n)
    for i in range(n):
        m = x_cap[i]
        for j in range(nj):
            a = qs[i, j]
            b = qss[i, j]
            if abs(a) > eps:
                v = vmax[j] / abs(a)
                if v * v < m:
                    m = v * v
                if a > 0:
                    lo_a[i, j] = -amax[i, j] / a
                    lo_b[i, j] = -b / a
                    hi_a[i, j] = amax[i, j] / a
                    hi_b[i, j] = -b / a
                else:
                    lo_a[i, j] = amax[i, j] / a
                    lo_b[i, j] = -b / a
                    hi_a[i, j] = -amax[i, j] / a
                    hi_b[i, j] = -b / a
            else:
                lo_a[i, j] = -1e30
                lo_b[i, j] = 0.0
                hi_a[i, j] = 1e30
                hi_b[i, j] = 0.0
                if abs(b) > eps and amax[i, j] / abs(b) < m:
                    m = amax[i, j] / abs(b)
        # lower bound j below upper bound k for every pair
        for j in range(nj):
            for k in range(nj):
                db = lo_b[i, j] - hi_b[i, k]
                if db > 1e-300:
                    lim = (hi_a[i, k] - lo_a[i, j]) / db
                    if lim < m:
                        m = lim
        mvc[i] = max(m, 0.0)
    # backward pass: K[i] = largest x from which the end is still reachable
    K = np.empty(n)
    K[n - 1] = min(mvc[n - 1], x_end)
    for i in range(n - 2, -1, -1):
        m = mvc[i]
        d2 = 2.0 * ds[i]
        for j in range(nj):
            c = 1.0 + d2 * lo_b[i, j]
            rhs = K[i + 1] - d2 * lo_a[i, j]
            if c > 1e-12:
                lim = rhs / c
                if lim < m:
                    m = lim
            # the largest admissible u must not overshoot the stop: x + 2 ds u_max >= 0
            c2 = 1.0 + d2 * hi_b[i, j]
            if c2 < -1e-12:
                lim = d2 * hi_a[i, j] / -c2
                if lim < m:
                    m = lim
        K[i] = max(m, 0.0)
    # forward pass: the largest admissible acceleration, staying controllable
    x = np.empty(n)
    x[0] = min(x_start, K[0])
    for i in range(n - 1):
        d2 = 2.0 * ds[i]
        u = 1e30
        for j in range(nj):
            v = hi_a[i, j] + hi_b[i, j] * x[i]
            if v < u:
                u = v
        nxt = x[i] + d2 * u
        if nxt > K[i + 1]:
            nxt = K[i + 1]
        x[i + 1] = max(nxt, 0.0)
    return x


def topp(
    s: ArrayLike,
    q: ArrayLike,
    v_joint: ArrayLike,
    a_joint: ArrayLike,
    *,
    v_tool: float = np.inf,
    stops: ArrayLike | None = None,
    v_start: float = 0.0,
    v_end: float = 0.0,
    a_scale: ArrayLike | None = None,
) -> Array:
    """Time-optimal path speed ``sd`` (m/s along ``s``) at the grid points ``s (n,)`` of a
    joint path ``q (n, 6)`` under joint speed ``v_joint``, acceleration ``a_joint`` (times
    ``a_scale (n,)`` per point when given) and path-speed ``v_tool`` limits, stopping at
    ``stops`` (mask) and at the ends."""
    s = np.asarray(s, float)
    q = np.asarray(q, float)
    n = len(s)
    if n < 2:
        return np.zeros(n)
    ds = np.diff(s)
    qs = np.empty_like(q)
    qss = np.zeros_like(q)
    dq = np.diff(q, axis=0) / ds[:, None]
    qs[0] = dq[0]
    qs[-1] = dq[-1]
    if n > 2:
        h1 = ds[:-1, None]
        h2 = ds[1:, None]
        # non-uniform central differences
        qs[1:-1] = (dq[:-1] * h2 + dq[1:] * h1) / (h1 + h2)
        qss[1:-1] = 2.0 * (dq[1:] - dq[:-1]) / (h1 + h2)
        qss[0] = qss[1]
        qss[-1] = qss[-2]
    cap = np.full(n, float(v_tool) ** 2 if np.isfinite(v_tool) else 1e30)
    if stops is not None:
        cap[np.asarray(stops, bool)] = 0.0
    cap[0] = min(cap[0], v_start**2)
    cap[-1] = min(cap[-1], v_end**2)
    x = _topp_kernel(
        ds,
        qs,
        qss,
        np.asarray(v_joint, float),
        np.asarray(a_joint, float)[None, :]
        * (np.ones((n, 1)) if a_scale is None else np.asarray(a_scale, float)[:, None]),
        cap,
        float(v_start) ** 2,
        float(v_end) ** 2,
    )
    return np.sqrt(x)


@dataclass
class PenPiece:
    """One timed piece of pen motion: TCP positions ``points (n, 3)`` in base at arc
    lengths ``s``, the pen's orientation ``R``, the path speed ``sd`` at each point and the
    times ``t`` at which they are reached. ``kind`` is ``"stroke"``, ``"hop"``, ``"lower"``
    or ``"lift"``; ``q`` the IK joint path the timing was computed on."""

    kind: str
    points: Array
    s: Array
    sd: Array
    t: Array
    R: Array
    q: Array
    #: per segment: 0, or the path acceleration (m/s^2) of a segment from rest to rest
    rest: Array
    #: per segment ``(n - 1, 2, 3)``: the curve's tangent at its start and at its end (the
    #: points are joined by cubic Hermite pieces, so the pen's velocity has no kinks)
    tangents: Array

    @classmethod
    def timed(
        cls,
        kind: str,
        points: Array,
        stops: NDArray[np.bool_],
        R: Array,
        q: Array,
        v_joint: Array,
        a_joint: Array,
        v_tool: float,
        end_taper_m: float = 0.0,
        start_taper_m: float = 0.0,
        *,
        servo_dt: float | None = None,
        joints_at: JointsAt | None = None,
    ) -> PenPiece:
        """Time ``points`` optimally (see :func:`topp`); within ``end_taper_m`` of the end
        the acceleration limit falls linearly to :data:`TAPER_FLOOR` of itself, so the
        motion comes to rest gently (a servo then overshoots the end less).

        With ``servo_dt`` (s, the control period) the joint commands a controller streams
        from this piece, one sample per period (``joints_at(points, q_ref)``: the joints of
        TCP positions ``(m, 3)`` nearest ``q_ref (m, 6)``; default: ``q`` interpolated
        along ``s``), keep every joint's acceleration over a period (second difference /
        ``servo_dt^2``) within ``a_joint``: the TOPP pass meets the limits only at its grid
        points, so where a sampled period exceeds them the limits near it are lowered and
        the piece is timed again (:func:`_fit_servo_accel`)."""
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        scale = _taper_scale(points, s, end_taper_m, start_taper_m)
        if servo_dt is None or len(s) < 2:
            return cls._timed_with(kind, points, stops, R, q, s, v_joint, a_joint, v_tool, scale)
        tangents = _tangents(points, s, stops)
        points, s, q, stops, tangents, scale = _refine(
            points, s, q, stops, tangents, scale, SERVO_REFINE, joints_at
        )
        pc = cls._timed_with(
            kind, points, stops, R, q, s, v_joint, a_joint, v_tool, scale, tangents
        )
        return _fit_servo_accel(pc, stops, v_joint, a_joint, v_tool, scale, servo_dt, joints_at)

    @classmethod
    def _timed_with(
        cls,
        kind: str,
        points: Array,
        stops: NDArray[np.bool_],
        R: Array,
        q: Array,
        s: Array,
        v_joint: Array,
        a_joint: Array,
        v_tool: float,
        scale: Array | None,
        tangents: Array | None = None,
    ) -> PenPiece:
        """The piece timed by :func:`topp` with the acceleration limit ``a_joint`` times
        ``scale (n,)`` per grid point (``tangents``: the curve's, default
        :func:`_tangents`)."""
        sd = topp(s, q, v_joint, a_joint, v_tool=v_tool, stops=stops, a_scale=scale)
        t = np.zeros(len(s))
        rest = np.zeros(max(len(s) - 1, 0))
        if len(s) > 1:
            h = np.diff(s)
            # rest-to-rest time of each segment at the joints' limits: the discrete optimum
            # can leave a segment next to a stop with (almost) no speed at both ends; such a
            # segment accelerates and brakes within itself instead
            dq = np.abs(np.diff(q, axis=0)) / h[:, None]
            a_seg = np.asarray(a_joint, float)[None, :]
            if scale is not None:
                a_seg = a_seg * np.minimum(scale[:-1], scale[1:])[:, None]
            acc = np.min(a_seg / np.maximum(dq, 1e-12), axis=1)
            t_rest = 2.0 * np.sqrt(h / acc)
            slow = np.zeros(len(h), dtype=bool)
            for _ in range(len(h)):
                v = sd[:-1] + sd[1:]
                new = ~slow & (2.0 * h > v * t_rest)
                if not np.any(new):
                    break
                slow |= new
                sd[:-1][slow] = 0.0
                sd[1:][slow] = 0.0
            v = sd[:-1] + sd[1:]
            dt = np.where(slow, t_rest, 2.0 * h / np.where(slow, 1.0, np.maximum(v, 1e-300)))
            rest[slow] = acc[slow]
            if not np.all(np.isfinite(dt)):
                raise InvalidInputError(f"{kind}: the limits leave no speed along the pen path")
            t[1:] = np.cumsum(dt)
        if tangents is None:
            tangents = _tangents(points, s, stops)
        return cls(kind, points, s, sd, t, R, q, rest, tangents)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    @property
    def T_start(self) -> Array:
        return self._pose(self.points[0])

    @property
    def T_end(self) -> Array:
        return self._pose(self.points[-1])

    def _pose(self, p: Array) -> Array:
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = p
        return T

    def at(self, t: float) -> tuple[float, float]:
        """Arc length ``s`` (m) and path speed (m/s) at time ``t`` (constant path
        acceleration between grid points)."""
        if t >= self.t[-1]:
            return float(self.s[-1]), 0.0
        if t <= 0.0:
            return 0.0, float(self.sd[0])
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        tau = t - self.t[i]
        h = self.s[i + 1] - self.s[i]
        a = self.rest[i]
        if a > 0.0:  # rest to rest: accelerate over the first half, brake over the second
            half = 0.5 * (self.t[i + 1] - self.t[i])
            if tau <= half:
                return float(self.s[i] + 0.5 * a * tau * tau), float(a * tau)
            r = 2.0 * half - tau
            return float(self.s[i + 1] - 0.5 * a * r * r), float(a * r)
        v0, v1 = self.sd[i], self.sd[i + 1]
        u = (v1 * v1 - v0 * v0) / (2.0 * h)
        s = self.s[i] + v0 * tau + 0.5 * u * tau * tau
        return float(min(s, self.s[i + 1])), float(v0 + u * tau)

    def sample(self, t: float) -> tuple[Array, Array]:
        """Pose ``T_base_tcp`` and body twist ``[v; w]`` at time ``t`` (s)."""
        s, sd = self.at(t)
        if len(self.s) < 2:
            return self._pose(self.points[0]), np.zeros(6)
        if s >= self.s[-1]:
            return self._pose(self.points[-1]), np.zeros(6)
        i = int(np.searchsorted(self.s, s, side="right")) - 1
        i = min(max(i, 0), len(self.s) - 2)
        h = self.s[i + 1] - self.s[i]
        u = (s - self.s[i]) / h
        a, b = self.points[i], self.points[i + 1]
        m0, m1 = self.tangents[i, 0] * h, self.tangents[i, 1] * h
        u2, u3 = u * u, u * u * u
        p = (2 * u3 - 3 * u2 + 1) * a + (u3 - 2 * u2 + u) * m0 + (3 * u2 - 2 * u3) * b
        p = p + (u3 - u2) * m1
        d = ((6 * u2 - 6 * u) * (a - b) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1) / h
        T = self._pose(p)
        out = np.zeros(6)
        out[:3] = self.R.T @ (sd * d)
        return T, out

    def s_at(self, t: ArrayLike) -> Array:
        """Arc length ``s`` (m) at each time of ``t`` (vectorised :meth:`at`)."""
        tt = np.asarray(t, float)
        n = len(self.s)
        if n < 2:
            return np.zeros(tt.shape)
        i = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, n - 2)
        tau = tt - self.t[i]
        s0, s1 = self.s[i], self.s[i + 1]
        v0, v1 = self.sd[i], self.sd[i + 1]
        u = (v1 * v1 - v0 * v0) / (2.0 * (s1 - s0))
        out = np.minimum(s0 + v0 * tau + 0.5 * u * tau * tau, s1)
        a = self.rest[i]
        if np.any(a > 0.0):
            half = 0.5 * (self.t[i + 1] - self.t[i])
            r = 2.0 * half - tau
            rest = np.where(tau <= half, s0 + 0.5 * a * tau * tau, s1 - 0.5 * a * r * r)
            out = np.where(a > 0.0, rest, out)
        out = np.where(tt <= 0.0, 0.0, out)
        return np.where(tt >= self.t[-1], self.s[-1], out)

    def points_at(self, s: ArrayLike) -> Array:
        """TCP positions ``(m, 3)`` at arc lengths ``s (m,)`` (vectorised :meth:`sample`)."""
        ss = np.asarray(s, float)
        n = len(self.s)
        if n < 2:
            return np.repeat(self.points[:1], len(ss), axis=0)
        i = np.clip(np.searchsorted(self.s, ss, side="right") - 1, 0, n - 2)
        h = (self.s[i + 1] - self.s[i])[:, None]
        u = (ss - self.s[i])[:, None] / h
        a, b = self.points[i], self.points[i + 1]
        m0, m1 = self.tangents[i, 0] * h, self.tangents[i, 1] * h
        u2, u3 = u * u, u * u * u
        p = (2 * u3 - 3 * u2 + 1) * a + (u3 - 2 * u2 + u) * m0 + (3 * u2 - 2 * u3) * b
        p = p + (u3 - u2) * m1
        return np.where((ss >= self.s[-1])[:, None], self.points[-1], p)

    def servo_accel_ratio(
        self, dt: float, a_joint: ArrayLike, joints_at: JointsAt | None = None
    ) -> tuple[Array, Array]:
        """The joint commands streamed from this piece once per period ``dt`` (s): at
        ``t_k = k dt``, ``k = 0..K`` with ``K dt`` the first at or past the end, the joints
        ``joints_at`` gives for ``sample(t_k)`` (default: ``q`` interpolated along ``s``).
        Returns, per ``k``, the largest joint acceleration over a period (second difference
        / ``dt^2``) as a fraction of ``a_joint``, and the arc length ``s(t_k)``. The first
        and last entry are the first and last step instead, as a fraction of *half* the
        limit: the piece starts and ends at rest, so a piece that follows another (each
        step at most half the limit) keeps the limit across their joint too."""
        K = max(1, math.ceil(self.duration / dt))
        while K > 1 and (K - 1) * dt >= self.duration:
            K -= 1
        while K * dt < self.duration:
            K += 1
        S = self.s_at(np.arange(K + 1) * dt)
        q_ref = np.stack([np.interp(S, self.s, self.q[:, j]) for j in range(6)], axis=1)
        Q = q_ref if joints_at is None else joints_at(self.points_at(S), q_ref)
        lim = np.asarray(a_joint, float) * (dt * dt)
        ratio = np.zeros(K + 1)
        if K >= 2:
            dd = Q[2:] - 2.0 * Q[1:-1] + Q[:-2]
            ratio[1:-1] = np.max(np.abs(dd) / lim, axis=1)
        ratio[0] = np.max(np.abs(Q[1] - Q[0]) / (0.5 * lim))
        ratio[-1] = max(ratio[-1], float(np.max(np.abs(Q[-1] - Q[-2]) / (0.5 * lim))))
        return ratio, S


def _tangents(points: Array, s: Array, stops: NDArray[np.bool_]) -> Array:
    """Start and end tangent of each segment (unit chords averaged at smooth points,
    one-sided at stops, so a cusp keeps its corner)."""
    n = len(points)
    out = np.zeros((max(n - 1, 0), 2, 3))
    if n < 2:
        return out
    h = np.diff(s)
    d = np.diff(points, axis=0) / h[:, None]
    out[:, 0] = d
    out[:, 1] = d
    if n > 2:
        h1, h2 = h[:-1, None], h[1:, None]
        c = (d[:-1] * h2 + d[1:] * h1) / (h1 + h2)
        smooth = ~np.asarray(stops, bool)[1:-1]
        out[1:, 0][smooth] = c[smooth]
        out[:-1, 1][smooth] = c[smooth]
    return out


#: Relative slack of the servo-rate acceleration check (:func:`_fit_servo_accel`): the check
#: samples the very times and joints the controller commands, so only round-off is allowed.
SERVO_ACCEL_TOL = 1e-6
#: Each pass lowers the limits at the grid points an over-limit period spans to
#: ``SERVO_SHRINK / ratio`` of themselves (small steps: a period's excess falls with the
#: limit or its square root, and lowering more than needed costs time).
SERVO_SHRINK = 0.995
#: Passes of :func:`_fit_servo_accel` before it slows the whole piece instead.
SERVO_PASSES = 40
#: With a servo period, the pieces are timed on a grid this many times finer than their
#: points (:func:`_refine`): fewer periods then need lowering (logo: 7.53 -> 7.24 s).
SERVO_REFINE = 3


def _taper_scale(points: Array, s: Array, end_taper_m: float, start_taper_m: float) -> Array | None:
    """Per grid point, the fraction of the acceleration limit left by the gentle end (and
    before tight turns) and the gentle start; None when neither applies."""
    scale = None
    if end_taper_m > 0.0:
        # distance to the end and to the tight turns (radius under SHARP_RADIUS_M)
        d = s[-1] - s
        if len(s) > 2:
            seg = np.diff(points, axis=0)
            h = np.linalg.norm(seg, axis=1)
            u = seg / h[:, None]
            ang = np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0))
            rad = 0.5 * (h[:-1] + h[1:]) / np.maximum(ang, 1e-12)
            sharp = s[1:-1][rad < SHARP_RADIUS_M]
            if len(sharp):
                j = np.clip(np.searchsorted(sharp, s), 1, len(sharp)) - 1
                near = np.minimum(
                    np.abs(s - sharp[j]), np.abs(s - sharp[np.minimum(j + 1, len(sharp) - 1)])
                )
                d = np.minimum(d, near * (end_taper_m / SHARP_TAPER_M))
        scale = np.clip(d / end_taper_m, TAPER_FLOOR, 1.0)
    if start_taper_m > 0.0:
        first = np.clip(s / start_taper_m, TAPER_FLOOR, 1.0)
        scale = first if scale is None else np.minimum(scale, first)
    return scale


def _refine(
    points: Array,
    s: Array,
    q: Array,
    stops: NDArray[np.bool_],
    tangents: Array,
    scale: Array | None,
    k: int,
    joints_at: JointsAt | None,
) -> tuple[Array, Array, Array, NDArray[np.bool_], Array, Array | None]:
    """The same curve on a grid ``k`` times finer: each cubic Hermite segment is cut into
    ``k`` at equal steps of ``s``, the new points and their tangents taken on the segment
    (so the pieces join into exactly the same curve), their joints from ``joints_at``
    (default: ``q`` interpolated along ``s``). The timing then sees how the curve (and the
    joints) bend between the original points."""
    n = len(s)
    h = np.diff(s)
    f = np.arange(k) / k
    seg = np.repeat(np.arange(n - 1), k)
    u = np.tile(f, n - 1)[:, None]
    hh = h[seg][:, None]
    a, b = points[seg], points[seg + 1]
    m0, m1 = tangents[seg, 0] * hh, tangents[seg, 1] * hh
    u2, u3 = u * u, u * u * u
    p = (2 * u3 - 3 * u2 + 1) * a + (u3 - 2 * u2 + u) * m0 + (3 * u2 - 2 * u3) * b
    p = p + (u3 - u2) * m1
    d = ((6 * u2 - 6 * u) * (a - b) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1) / hh
    P = np.concatenate([p, points[-1:]])
    S = np.concatenate([s[seg] + u[:, 0] * h[seg], s[-1:]])
    first = u[:, 0] == 0.0
    P[:-1][first] = points[:-1]  # the original points exactly
    D = np.concatenate([d, tangents[-1:, 1]])
    T = np.empty((len(P) - 1, 2, 3))
    T[:, 0] = D[:-1]
    T[:, 1] = D[1:]
    T[:, 0][first] = tangents[:, 0]  # one-sided at the original points, as before
    T[:, 1][np.r_[first[1:], True]] = tangents[:, 1]
    St = np.zeros(len(P), dtype=bool)
    St[:-1][first] = stops[:-1]
    St[-1] = stops[-1]
    q_ref = np.stack([np.interp(S, s, q[:, j]) for j in range(q.shape[1])], axis=1)
    Q = q_ref if joints_at is None else joints_at(P, q_ref)
    Q[:-1][first] = q[:-1]
    Q[-1] = q[-1]
    sc = None if scale is None else np.interp(S, s, scale)
    return P, S, Q, St, T, sc


def _fit_servo_accel(
    pc: PenPiece,
    stops: NDArray[np.bool_],
    v_joint: Array,
    a_joint: Array,
    v_tool: float,
    scale: Array | None,
    dt: float,
    joints_at: JointsAt | None,
) -> PenPiece:
    """Re-time ``pc`` until no streamed period exceeds the acceleration limits.

    Each pass samples the piece once per control period, as the controller streams it
    (:meth:`PenPiece.servo_accel_ratio`), and lowers the limits at the grid points whose
    segments a period over the limit (by more than :data:`SERVO_ACCEL_TOL`) spans, then
    times the piece again. After :data:`SERVO_PASSES` passes the
    limits of the whole piece are lowered instead, which ends (slower means smaller
    accelerations) within a few more passes."""
    n = len(pc.s)
    sc = np.ones(n) if scale is None else np.asarray(scale, float).copy()
    for k in range(SERVO_PASSES + 20):
        ratio, S = pc.servo_accel_ratio(dt, np.asarray(a_joint, float), joints_at)
        bad = np.flatnonzero(ratio > 1.0 + SERVO_ACCEL_TOL)
        if len(bad) == 0:
            return pc
        f = np.ones(n)
        if k < SERVO_PASSES:
            lo = S[np.maximum(bad - 1, 0)]
            hi = S[np.minimum(bad + 1, len(S) - 1)]
            i0 = np.maximum(np.searchsorted(pc.s, lo, side="right") - 1, 0)
            i1 = np.minimum(np.searchsorted(pc.s, hi, side="left"), n - 1)
            shrink = SERVO_SHRINK / ratio[bad]
            for a, b, g in zip(i0, i1, shrink, strict=True):
                f[a : b + 1] = np.minimum(f[a : b + 1], g)
        else:
            f[:] = (SERVO_SHRINK / float(ratio.max())) ** 2
        sc = sc * f
        pc = PenPiece._timed_with(
            pc.kind, pc.points, stops, pc.R, pc.q, pc.s, v_joint, a_joint, v_tool, sc, pc.tangents
        )
    raise InvalidInputError(  # pragma: no cover - the uniform slow-down always ends first
        f"{pc.kind}: no timing keeps the joint accelerations within the limits per period"
    )


def joint_path(
    points: Array, R: Array, q0: Array, nearest_ik: Callable[[Array, Array], Array]
) -> Array:
    """IK joint path ``(n, 6)`` of TCP positions ``points`` with orientation ``R``, each
    solution the one nearest the previous (``nearest_ik(T_base_tcp, q_prev)``), from ``q0``."""
    out = np.empty((len(points), 6))
    q = np.asarray(q0, float)
    T = np.eye(4)
    T[:3, :3] = R
    for i, p in enumerate(points):
        T[:3, 3] = p
        q = nearest_ik(T, q)
        out[i] = q
    return out
