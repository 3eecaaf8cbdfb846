"""IK for calibrated (non-nominal) DH tables: closed-form seeds, Newton on the exact FK, and
searches near singularities; every solution found is put into a slot by its branch bits.

A calibrated UR arm differs from UR's nominal structure by millimetres and milliradians; it
is a general 6R arm with up to 16 solutions. Measured (brute force, thousands of Newton
starts per pose): away from the wrist singularity it has the nominal arm's solutions
(at most 8, one per branch; near the elbow and shoulder singularities a branch pair merges
and leaves, as for the nominal arm, but at calibrated, shifted places). Near the wrist
singularity the nominal arm's solutions of one shoulder branch lie on one curve (joints 2, 3,
4 and 6 parallel), which the calibration breaks into isolated points: 2, 4 or 6 of them
(10 solutions in all in about 15 % of the near-wrist poses we sampled).

The solver:

1. seeds: the closed form of a *surrogate* nominal-structure model (the calibrated
   ``d1, a2, a3, d5, d6``, ``d4`` plus the calibrated ``d2 + d3``), re-solved twice for the
   target corrected by the error the calibrated FK shows (``T_k+1 = T fk(q_k)^-1 T_k``),
   which lands within ~1e-6 of a solution away from singularities;
2. damped Newton (Levenberg-Marquardt with step acceptance) on the exact FK to a residual
   at rounding level (``NEWTON_TOL`` in ``_calibrated_newton``);
3. a pose is *clear* when every slot converged onto a distinct solution whose branch bits
   are its slot's, with every singularity factor above :data:`NEAR` (or has no seed: the
   pose is then beyond that branch's reach by far more than a calibration can change);
   that is the answer (the fast path);
4. otherwise the pose is searched: the solutions already found; Newton from ``q_ref``;
   near the wrist singularity a scan of ``q6`` (:data:`Q6_CANDIDATES` values; joints 1-5
   fitted with ``q6`` held, then all six); and near a fold (elbow, shoulder, or any
   solution whose Jacobian is nearly singular) Newton from points on both sides of each
   solution along the Jacobian's weakest direction, where a merging partner lies;
5. the distinct solutions go into slots by their branch bits, nearest ``q_ref`` first; a
   solution whose slot is taken goes into the slot with the bit of its nearest singularity
   flipped (near a calibrated fold both partners can have the same sign of ``sin q3``),
   else any free slot (a shoulder branch next to the wrist singularity can have 6
   solutions while the other has 2); solutions with no free slot left are dropped (only
   near the wrist singularity, where there can be 10: the ones farthest from ``q_ref``).
   So near singularities a row's slot is a preference, not a guarantee of its branch bits.

The caller's FK check (``ik._check``) then keeps only rows that reach the pose.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.kinematics._calibrated_newton import (
    NEWTON_ITERS,
    _dist,
    _error,
    _fk,
    _inv,
    _pose_and_jacobian,
    _wrap,
    newton,
)
from urctl.models import URModel

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Ints = NDArray[Any]

_SURROGATES: weakref.WeakKeyDictionary[URModel, URModel] = weakref.WeakKeyDictionary()

#: acos/asin slack of the seeding closed form: poses a hair outside the surrogate's
#: workspace (the calibrated arm reaches them) still get a seed at the boundary.
#: 0.05 in cosine units is ~0.3 rad of joint angle, far more than millimetre corrections move.
SEED_SLACK = 0.05
#: A candidate is a solution when its residual (m / rad) is below this; the caller's FK
#: check applies its own tolerance (1e-9) on top.
ACCEPT_TOL = 1e-12
#: Two solutions closer than this (rad, largest joint) are the same: near a fold the pose
#: fixes a solution only to about sqrt(rounding) = 1e-8, so closer ones cannot be told apart.
DUPLICATE_RAD = 1e-8
#: A singularity factor (``|sin q3|``, ``|sin q5|``, shoulder reach / (|a2| + |a3|)) below
#: this makes a pose "near" (searched). Calibration moves solutions by ~1e-3 rad at 0.05.
NEAR = 0.05
#: Below this ``|sin q5|`` (closed form, per shoulder branch) a slot without a seed is
#: searched when :data:`WIDE_SLACK` gives it one, and the wrist scan runs.
WRIST_WIDE = 0.3
WIDE_SLACK = 0.5
#: Candidate q6 values of the wrist scan (evenly spaced over the circle).
Q6_CANDIDATES = 32
#: Offsets (rad) along the Jacobian's weakest direction at which merging partners are sought.
FOLD_STEPS = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.2, 0.4)
#: A candidate whose smallest Jacobian singular value is below this is fold-searched.
FOLD_SIGMA = 1e-3
#: ... and along the second weakest direction too when that singular value is below this.
FOLD_SIGMA2 = 1e-2
#: Rounds of the fold search (each searches from the candidates the previous one found).
FOLD_ROUNDS = 2


def surrogate(model: URModel) -> URModel:
    """The nominal-structure model nearest to a calibrated table (cached per model)."""
    got = _SURROGATES.get(model)
    if got is None:
        from urctl.models import _ALPHA

        d = np.array(
            [model.d[0], 0.0, 0.0, model.d[1] + model.d[2] + model.d[3], model.d[4], model.d[5]]
        )
        a = np.array([0.0, model.a[1], model.a[2], 0.0, 0.0, 0.0])
        got = URModel(
            name=model.name + "-surrogate",
            d=d,
            a=a,
            alpha=np.array(_ALPHA),
            q_offset=np.zeros(6),
            q_min=model.q_min,
            q_max=model.q_max,
            qd_max=model.qd_max,
            qdd_max=model.qdd_max,
        )
        _SURROGATES[model] = got
    return got


def _slotwise_closed_form(N: URModel, Tk: Array, q6: Array) -> Array:
    """Slot s of the surrogate's closed form of target ``Tk[..., s]``: ``(n, 8, 4, 4) -> (n, 8, 6)``."""
    from urctl.kinematics.ik import ik_numpy

    with np.errstate(all="ignore"):
        allq = ik_numpy(N, Tk, np.broadcast_to(q6[..., None], Tk.shape[:-2]), SEED_SLACK)
    s = np.arange(8)
    return allq[..., s, s, :]


def factors(model: URModel, q: Array) -> Array:
    """Signed singularity factors ``(..., 3)``: shoulder reach / (|a2| + |a3|), ``sin q5``,
    ``sin q3`` (the calibrated table's offsets applied); their signs are the branch bits."""
    t = q + model.q_offset
    a2, a3, d5 = model.a[1], model.a[2], model.d[4]
    t23 = t[..., 1] + t[..., 2]
    reach = a2 * np.cos(t[..., 1]) + a3 * np.cos(t23) + d5 * np.sin(t23 + t[..., 3])
    return np.stack([reach / (abs(a2) + abs(a3)), np.sin(t[..., 4]), np.sin(t[..., 2])], axis=-1)


def branch_slot(model: URModel, q: Array) -> Array:
    """The IK slot ``4 shoulder + 2 wrist + elbow`` of configurations ``q`` (..., 6)."""
    f = factors(model, q)
    return 4 * (f[..., 0] > 0) + 2 * (f[..., 1] < 0) + (f[..., 2] < 0)


def solve(model: URModel, T: Array, q_ref: Array) -> Array:
    """All solutions ``(..., 8, 6)`` of a calibrated model (NaN rows where there is none).

    ``q_ref`` ``(..., 6)``: near the wrist singularity a calibrated arm can have more
    solutions than slots (see the module docstring); the ones nearest ``q_ref`` are kept.
    """
    batch = T.shape[:-2]
    qr = np.broadcast_to(q_ref, (*batch, 6)).reshape(-1, 6)
    out = _solve_flat(model, T.reshape(-1, 4, 4), qr)
    return out.reshape(*batch, 8, 6)


def _seeds(model: URModel, T: Array, q6_ref: Array) -> tuple[Array, Array]:
    """Closed-form seeds ``(n, 8, 6)`` of the surrogate, after two target corrections, and
    the raw (uncorrected) ones."""
    from urctl.kinematics.ik import ik_numpy

    N = surrogate(model)
    off = model.q_offset
    q6 = q6_ref + off[5]
    with np.errstate(all="ignore"):
        raw = ik_numpy(N, T, q6, SEED_SLACK) - off
    n = len(T)
    Tt = np.broadcast_to(T[:, None], (n, 8, 4, 4))
    qk, Tk = raw, Tt.copy()
    for _ in range(2):
        fin = np.all(np.isfinite(qk), axis=-1)
        Tq = _fk(model, np.where(fin[..., None], qk, 0.0))
        Tk = np.where(fin[..., None, None], Tt @ _inv(Tq) @ Tk, Tk)
        qn = _slotwise_closed_form(N, Tk, q6) - off
        qk = np.where(np.all(np.isfinite(qn), axis=-1)[..., None], qn, qk)
    return qk, raw


def _wrist_sin(model: URModel, T: Array) -> Array:
    """``|sin q5|`` ``(n, 2)`` of the surrogate's closed form per shoulder branch (it follows
    from the position alone, so it exists where the rest of the closed form, thrown off by
    an ill-determined ``q6`` near the wrist singularity, does not); NaN without a branch."""
    N = surrogate(model)
    d4, d6 = N.d[3], N.d[5]
    p = T[:, :3, 3]
    p5 = p - d6 * T[:, :3, 2]
    r5 = np.hypot(p5[:, 0], p5[:, 1])
    with np.errstate(all="ignore"):
        x = d4 / r5
        phi = np.where(np.abs(x) > 1.0 + SEED_SLACK, np.nan, np.arccos(np.clip(x, -1.0, 1.0)))
        psi = np.arctan2(p5[:, 1], p5[:, 0])
        q1 = np.stack([psi + phi, psi - phi], axis=-1) + math.pi / 2
        arg5 = (p[:, 0, None] * np.sin(q1) - p[:, 1, None] * np.cos(q1) - d4) / d6
        return np.where(
            np.abs(arg5) > 1.0 + SEED_SLACK, np.nan, np.sqrt(np.maximum(0.0, 1.0 - arg5 * arg5))
        )


def _solve_flat(model: URModel, T: Array, q_ref: Array) -> Array:
    n = len(T)
    seeds, raw = _seeds(model, T, q_ref[:, 5])
    q, r = newton(model, np.broadcast_to(T[:, None], (n, 8, 4, 4)), seeds)
    ok = r <= ACCEPT_TOL
    has_seed = np.all(np.isfinite(raw), axis=-1)
    f = factors(model, np.where(ok[..., None], q, 0.0))
    clear_rows = np.all(np.where(ok, np.all(np.abs(f) >= NEAR, axis=-1), ~has_seed), axis=-1)
    slot_ok = branch_slot(model, q) == np.arange(8)
    clear_rows &= np.all(~ok | slot_ok, axis=-1)
    with np.errstate(all="ignore"):
        fs = factors(model, raw)
    clear_rows &= ~np.any(has_seed & np.any(np.abs(fs) < NEAR, axis=-1), axis=-1)
    s5 = _wrist_sin(model, T)
    clear_rows &= ~np.any(s5 < NEAR, axis=-1)
    # A slot without a seed has no solution, unless its wrist is within WRIST_WIDE of
    # singular and a wider acos slack gives it one: the surrogate's q6 is then off by
    # ~calibration / |sin q5|, which can throw its elbow out of reach (seen at |sin q5| = 0.065).
    from urctl.kinematics.ik import ik_numpy

    unseeded = ~has_seed & np.repeat(s5 < WRIST_WIDE, 4, axis=-1)
    maybe = np.nonzero(np.any(unseeded, axis=-1) & clear_rows)[0]
    if len(maybe):
        with np.errstate(all="ignore"):
            wide = ik_numpy(surrogate(model), T[maybe], q_ref[maybe, 5], WIDE_SLACK)
        clear_rows[maybe] &= ~np.any(unseeded[maybe] & np.all(np.isfinite(wide), axis=-1), axis=-1)
    d = _dist(q[:, :, None], q[:, None, :])
    same = (d < DUPLICATE_RAD) & ok[:, :, None] & ok[:, None, :] & ~np.eye(8, dtype=bool)
    clear_rows &= ~np.any(same, axis=(1, 2))
    out = np.where(ok[..., None], q, np.nan)
    hard = np.nonzero(~clear_rows)[0]
    if len(hard):
        wrist = np.any(s5[hard] < WRIST_WIDE, axis=-1)
        out[hard] = _search(model, T[hard], q_ref[hard], q[hard], r[hard], raw[hard], wrist)
    return out


def _search(
    model: URModel, T: Array, q_ref: Array, q: Array, r: Array, raw: Array, wrist: Mask
) -> Array:
    """Poses near a singularity: collect candidates from several searches, then slot them."""
    n = len(T)
    pool: list[list[Array]] = [[] for _ in range(n)]
    _add(pool, np.arange(n)[:, None].repeat(8, 1), q, r)
    # Newton from q_ref, plain and with q6 held first (near the wrist singularity the other
    # five joints are well conditioned with q6 held).
    qn, rn = newton(model, T, q_ref)
    _add(pool, np.arange(n), qn, rn)
    q5, _ = newton(model, T, q_ref, iters=10, hold=5)
    qn, rn = newton(model, T, q5)
    _add(pool, np.arange(n), qn, rn)
    # The raw seeds too (the corrected ones can be thrown across a fold).
    qn, rn = newton(model, np.broadcast_to(T[:, None], (n, 8, 4, 4)), raw)
    _add(pool, np.arange(n)[:, None].repeat(8, 1), qn, rn)
    # Wrist scan where a seed or a solution is near the wrist singularity.
    with np.errstate(all="ignore"):
        s5 = np.abs(factors(model, np.concatenate([raw, q], axis=1))[..., 1])
    wrist_rows = np.nonzero(wrist | np.any(s5 < NEAR, axis=-1))[0]
    if len(wrist_rows):
        _wrist_scan(model, T, pool, wrist_rows)
    # Folds: both sides of every candidate along the Jacobian's weakest direction.
    _fold_search(model, T, pool)
    out = np.full((n, 8, 6), np.nan)
    for i in range(n):
        out[i] = _assign(model, pool[i], q_ref[i])
    # Polish: candidates accepted at ACCEPT_TOL after a slow (near-fold) convergence get
    # the last digits.
    qp, rp = newton(model, np.broadcast_to(T[:, None], (n, 8, 4, 4)), out, iters=2 * NEWTON_ITERS)
    ok = rp <= ACCEPT_TOL
    # two candidates just over DUPLICATE_RAD apart can polish onto one point: keep one
    d = _dist(qp[:, :, None], qp[:, None, :])
    lower = np.tril(np.ones((8, 8), dtype=bool), k=-1)
    ok &= ~np.any((d < DUPLICATE_RAD) & ok[:, None, :] & lower, axis=-1)
    return np.where(ok[..., None], qp, np.nan)


def _add(pool: list[list[Array]], rows: Ints, q: Array, r: Array) -> None:
    """Append the converged candidates ``q`` (rows ``rows``) that are new to their row's pool."""
    ok = r <= ACCEPT_TOL
    rows_ok, q_ok = rows[ok], q[ok]
    if not len(rows_ok):
        return
    order = np.argsort(rows_ok, kind="stable")
    rows_ok, q_ok = rows_ok[order], q_ok[order]
    bounds = np.nonzero(np.diff(rows_ok))[0] + 1
    for idx, X in zip(np.split(rows_ok, bounds), np.split(q_ok, bounds), strict=True):
        i = int(idx[0])
        have = np.array(pool[i]).reshape(-1, 6)
        if len(have):
            X = X[np.min(_dist(X[:, None], have[None]), axis=-1) >= DUPLICATE_RAD]
        while len(X):
            pool[i].append(X[0])
            X = X[1:][_dist(X[1:], X[0]) >= DUPLICATE_RAD]


def _wrist_scan(model: URModel, T: Array, pool: list[list[Array]], rows: Ints) -> None:
    """Solutions from ``q6`` held at evenly spaced values: joints 1-5 fitted with q6 held,
    then all six (the q6 curve of the nominal arm's singular wrist, broken by calibration)."""
    from urctl.kinematics.ik import ik_numpy

    off = model.q_offset
    K = Q6_CANDIDATES
    G = len(rows)
    cand = np.linspace(-math.pi, math.pi, K, endpoint=False)
    Tg = np.broadcast_to(T[rows][:, None], (G, K, 4, 4))
    with np.errstate(all="ignore"):
        allq = ik_numpy(
            surrogate(model), Tg, np.zeros((G, K)), SEED_SLACK, q6_fixed=cand[None, :] + off[5]
        )
    seeds = allq - off  # (G, K, 8, 6)
    with np.errstate(all="ignore"):
        near = np.abs(factors(model, seeds)[..., 1]) < WRIST_WIDE + NEAR
    fin = np.all(np.isfinite(seeds), axis=-1) & near
    gi, ki, si = np.nonzero(fin)
    if not len(gi):
        return
    Ts = T[rows][gi]
    s0 = seeds[gi, ki, si]
    s5, _ = newton(model, Ts, s0, iters=10, hold=5)
    qn, rn = newton(model, Ts, s5)
    _add(pool, rows[gi], qn, rn)
    # Walk the curve from one start per (row, shoulder, elbow) slot group (the first q6
    # value whose seed exists): the scan above misses roots closer together than its
    # spacing and roots where q6 turns back along the curve (the curve's elbow fold).
    close = np.abs(factors(model, s5)[:, 1]) < 2 * NEAR
    key = np.where(close, gi * 8 + (si & 5), -1)
    _, first = np.unique(key, return_index=True)
    first = first[key[first] >= 0]
    if not len(first):
        return
    idx, qs = _walk(model, Ts[first], s5[first])
    if len(idx):
        qn, rn = newton(model, Ts[first][idx], qs)
        _add(pool, rows[gi[first]][idx], qn, rn)


#: Curve walk near the wrist singularity: arclength step bounds (rad) and step budget.
WALK_STEP = (0.01, 0.15)
WALK_MAX = 250


def _svd_last(J: Array) -> tuple[Array, Array, Array, Array, Array]:
    U, S, Vt = np.linalg.svd(J)
    return U, S, Vt, U[:, :, -1], Vt[:, -1, :]


def _project(model: URModel, T: Array, q: Array, iters: int = 3) -> Array:
    """Gauss-Newton on the five strong directions of the Jacobian: onto the curve where
    only the weakest component of the error is left."""
    for _ in range(iters):
        Tq, J = _pose_and_jacobian(model, q)
        e, _r = _error(Tq, T)
        U, S, Vt = np.linalg.svd(J)
        c = np.einsum("nij,ni->nj", U[:, :, :5], e) / S[:, :5]
        q = q + np.einsum("nji,nj->ni", Vt[:, :5, :], c)
    return q


def _walk(model: URModel, T: Array, q0: Array) -> tuple[Ints, Array]:
    """Walk the curve through ``q0`` (n, 6) on which the error is along the Jacobian's
    weakest left direction ``u`` (near the wrist singularity: the nominal arm's singular
    curve, perturbed), all the way round, and return seeds ``(index, q)`` at each sign change
    of ``g = u . e`` (a root between two steps) and at each local minimum of ``|g|`` (two
    roots closer than a step). ``u`` and the tangent keep their orientation by continuity."""
    n = len(q0)
    q = _project(model, T, q0.copy())
    Tq, J = _pose_and_jacobian(model, q)
    e, _r = _error(Tq, T)
    _, _, _, u, v = _svd_last(J)
    g = np.einsum("ni,ni->n", u, e)
    start = q.copy()
    g_prev = g.copy()
    h = np.full(n, WALK_STEP[1] / 2)
    travelled = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    out_i: list[Ints] = []
    out_q: list[Array] = []
    for _ in range(WALK_MAX):
        act = np.nonzero(alive)[0]
        if not len(act):
            break
        qa = q[act] + h[act, None] * v[act]
        qa = _project(model, T[act], qa, iters=2)
        Tq, J = _pose_and_jacobian(model, qa)
        en, _r = _error(Tq, T[act])
        _, _, _, un, vn = _svd_last(J)
        flip_v = np.einsum("ni,ni->n", vn, v[act]) < 0.0
        vn[flip_v] *= -1.0
        flip_u = np.einsum("ni,ni->n", un, u[act]) < 0.0
        un[flip_u] *= -1.0
        gn = np.einsum("ni,ni->n", un, en)
        ga = g[act]
        cross = np.sign(gn) != np.sign(ga)
        lmin = (np.abs(ga) < np.abs(gn)) & (np.abs(ga) < np.abs(g_prev[act]))
        for sel, pts in ((cross, (q[act], qa)), (lmin, (q[act],))):
            w = np.nonzero(sel)[0]
            for pt in pts:
                out_i.append(act[w])
                out_q.append(pt[w])
            if sel is cross and len(w):  # and the secant estimate of the crossing
                t = (ga[w] / (ga[w] - gn[w]))[:, None]
                out_i.append(act[w])
                out_q.append(q[act][w] + t * (qa[w] - q[act][w]))
        step = np.max(np.abs(_wrap(qa - q[act])), axis=-1)
        travelled[act] += step
        slope = np.abs(gn - ga) / np.maximum(step, 1e-12)
        h[act] = np.clip(0.5 * np.abs(gn) / np.maximum(slope, 1e-300), *WALK_STEP)
        g_prev[act] = ga
        q[act], g[act], u[act], v[act] = qa, gn, un, vn
        back = (_dist(qa, start[act]) < 2 * WALK_STEP[1]) & (travelled[act] > 8 * WALK_STEP[1])
        alive[act[back]] = False
    if not out_i:
        return np.zeros(0, dtype=np.intp), np.zeros((0, 6))
    return np.concatenate(out_i), np.concatenate(out_q)


def _fold_search(model: URModel, T: Array, pool: list[list[Array]]) -> None:
    """Newton from both sides of each candidate along the Jacobian's weakest direction,
    where a merging partner (elbow, shoulder fold) or a neighbour on the broken wrist curve
    lies: the joint that direction moves most is held first at the offset value (the other
    five are then well conditioned and find the point of the curve there), then all six.
    Candidates found this way are searched from in turn (:data:`FOLD_ROUNDS`)."""
    start = [0] * len(pool)
    for _ in range(FOLD_ROUNDS):
        rows, xs = [], []
        for i, cands in enumerate(pool):
            for x in cands[start[i] :]:
                rows.append(i)
                xs.append(x)
            start[i] = len(cands)
        if not xs:
            return
        X = np.array(xs)
        R = np.array(rows)
        f = np.abs(factors(model, X))
        _, J = _pose_and_jacobian(model, X)
        _, S, Vt = np.linalg.svd(J)
        # elbow or shoulder near, or nearly singular otherwise (a fold of the calibrated
        # arm; the wrist curve away from its folds is the walk's)
        near = np.any(f[:, [0, 2]] < NEAR, axis=-1) | (S[:, -1] < FOLD_SIGMA)
        if not np.any(near):
            return
        X, R, Vt, S = X[near], R[near], Vt[near], S[near]
        # the weakest direction; where two singular values are small (e.g. the elbow
        # folded and the wrist singular at once) the second weakest as well
        two = np.nonzero(S[:, -2] < FOLD_SIGMA2)[0]
        v = np.concatenate([Vt[:, -1, :], Vt[two, -2, :]])
        X, R = np.concatenate([X, X[two]]), np.concatenate([R, R[two]])
        steps = np.array(FOLD_STEPS)
        steps = np.concatenate([steps, -steps])
        seeds = X[:, None, :] + steps[None, :, None] * v[:, None, :]
        Ts = np.broadcast_to(T[R][:, None], (len(R), len(steps), 4, 4))
        qn, rn = newton(model, Ts, seeds)
        _add(pool, np.broadcast_to(R[:, None], rn.shape), qn, rn)
        dom = np.argmax(np.abs(v), axis=-1)
        for j in range(6):
            sel = np.nonzero(dom == j)[0]
            if not len(sel):
                continue
            h, _ = newton(model, Ts[sel], seeds[sel], iters=8, hold=j)
            qn, rn = newton(model, Ts[sel], h)
            _add(pool, np.broadcast_to(R[sel][:, None], rn.shape), qn, rn)


def _assign(model: URModel, cands: list[Array], q_ref: Array) -> Array:
    """Slot the distinct solutions (see the module docstring, step 5)."""
    out = np.full((8, 6), np.nan)
    if not cands:
        return out
    X = np.array(cands)
    order = np.argsort(_dist(X, q_ref), kind="stable")
    f = factors(model, X)
    slots = branch_slot(model, X)
    taken = np.zeros(8, dtype=bool)
    for k in order:
        s = int(slots[k])
        if taken[s]:
            alt = [t for t in _alternatives(s, np.abs(f[k])) if not taken[t]]
            if not alt:
                continue
            s = alt[0]
        out[s] = X[k]
        taken[s] = True
    return out


def _alternatives(slot: int, f: Array) -> list[int]:
    """Other slots for a solution whose own is taken, in order of preference: flips of the
    bits whose singularity is near (fewest flips first; bit 2 shoulder, 1 wrist, 0 elbow),
    then, near the wrist singularity, the rest of its shoulder branch (the broken wrist curve
    runs through both elbows)."""
    near = [2 - j for j in range(3) if f[j] < NEAR]
    masks: list[int] = []
    for m in (1, 2, 4, 3, 5, 6, 7):
        if all((m >> b) & 1 == 0 or b in near for b in range(3)):
            masks.append(m)
    if 1 in near:  # wrist bit
        masks += [m for m in (1, 2, 3) if m not in masks]
    # last, any slot: a shoulder branch next to the wrist singularity can hold 6 solutions
    # while the other has 2 (measured); the 8 rows then hold all of them
    masks += [m for m in (1, 2, 4, 3, 5, 6, 7) if m not in masks]
    return [slot ^ m for m in masks]
