"""Time-optimal timing of a sampled path (TOPP-RA, reachability analysis) under per-joint
speed and acceleration limits and a tool-speed limit: :func:`topp`, used by the pen
motion of :mod:`urctl.tasks.draw.motion`. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.kinematics._jit import njit

Array = NDArray[np.float64]

__all__ = ["topp"]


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
