"""IK for calibrated (non-nominal) DH tables: closed-form seeds, then Newton on the exact FK.

A calibrated UR arm differs from UR's nominal structure by millimetres and milliradians, so
the closed form of a *surrogate* nominal-structure model (the calibrated ``d1, a2, a3, d5,
d6``, ``d4`` plus the calibrated ``d2 + d3``, the calibrated joint offsets) lands within
millimetres of each of the 8 solutions. Each branch slot is then solved on the exact FK:

1. corrected-target iterations: the surrogate's closed form is re-solved for the target
   moved by the body-frame error the calibrated FK shows at the current solution
   (``T_k+1 = T @ fk(q_k)^-1 @ T_k``); each round gains about three digits away from
   singularities, and keeps the slot (the closed form's branch bits);
2. damped Newton (Levenberg-Marquardt with step acceptance) on the exact FK from the best
   seed, until the residual is at rounding level;
3. a slot whose row did not converge, or converged onto another slot's solution (near a
   singularity two branches lie close together and a seed can fall into the neighbour's
   basin), is retried from other seeds: the surrogate's closed form of the raw target,
   the neighbour's solution mirrored across the singularity that separates the pair, and
   the pair's midpoint pushed apart.

The caller's FK check (``ik._check``) then keeps only rows that reach the pose.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from numpy.typing import NDArray

from urctl.kinematics.fk import fk_all
from urctl.models import URModel

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = tuple[NDArray[np.intp], ...]

_SURROGATES: weakref.WeakKeyDictionary[URModel, URModel] = weakref.WeakKeyDictionary()

#: acos/asin slack of the seeding closed form: poses a hair outside the surrogate's
#: workspace (the calibrated arm reaches them) still get a seed at the boundary.
SEED_SLACK = 0.05
#: Newton stops when the largest of the position (m) and rotation (rad) residuals is below this.
NEWTON_TOL = 1e-14
NEWTON_ITERS = 25
#: Two rows closer than this (rad, largest joint) are the same solution.
DUPLICATE_RAD = 1e-6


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


def _wrap(x: Array) -> Array:
    return np.mod(x + math.pi, 2.0 * math.pi) - math.pi


def _pose_and_jacobian(model: URModel, q: Array) -> tuple[Array, Array]:
    """Flange pose ``(..., 4, 4)`` and geometric Jacobian at the flange ``(..., 6, 6)``."""
    frames = fk_all(model, q)
    T = frames[..., 6, :, :]
    z = frames[..., :6, :3, 2]
    o = frames[..., :6, :3, 3]
    p = T[..., None, :3, 3]
    J = np.concatenate([np.cross(z, p - o), z], axis=-1)  # (..., joint, 6)
    return T, np.swapaxes(J, -1, -2)


def _error(T: Array, Tt: Array) -> Array:
    """Space-frame error ``[p_t - p; w]`` with ``w`` the rotation vector of ``R_t R^T``."""
    from urctl.se3 import so3_log

    e = np.empty((*T.shape[:-2], 6))
    e[..., :3] = Tt[..., :3, 3] - T[..., :3, 3]
    e[..., 3:] = so3_log(Tt[..., :3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2))
    return e


def _residual(e: Array) -> Array:
    return np.max(np.abs(e), axis=-1)


def newton(
    model: URModel, T: Array, q0: Array, iters: int = NEWTON_ITERS, free: int = 6
) -> tuple[Array, Array]:
    """Newton on the exact FK from ``q0`` ``(..., 6)`` to poses ``T`` ``(..., 4, 4)``, with a
    backtracking line search on the residual (a step is halved until it reduces it).

    Returns the refined angles and their residual (largest of metres / radians; inf for
    rows whose seed is NaN). ``free=5`` keeps ``q6`` fixed (Gauss-Newton on the other five).
    """
    seeded = np.all(np.isfinite(q0), axis=-1)
    q = np.where(seeded[..., None], q0, 0.0)
    Tq, J = _pose_and_jacobian(model, q)
    e = _error(Tq, T)
    r = _residual(e)
    eye = np.eye(6)
    stalled = ~seeded
    for _ in range(iters):
        active = ~stalled & (r > NEWTON_TOL)
        if not np.any(active):
            break
        idx = np.nonzero(active)
        Ja, ea, qa, ra = J[idx][..., :free], e[idx], q[idx], r[idx]
        JT = np.swapaxes(Ja, -1, -2)
        A = JT @ Ja + 1e-14 * eye[:free, :free]
        dq = np.zeros_like(qa)
        dq[:, :free] = np.linalg.solve(A, (JT @ ea[..., None]))[..., 0]
        big = np.max(np.abs(dq), axis=-1)
        dq *= np.minimum(1.0, 0.5 / np.maximum(big, 1e-300))[:, None]  # trust region 0.5 rad
        done = np.zeros(len(ra), dtype=bool)
        alpha = 1.0
        for _ls in range(8):
            todo = ~done
            if not np.any(todo):
                break
            qn = qa[todo] + alpha * dq[todo]
            Tn, Jn = _pose_and_jacobian(model, qn)
            en = _error(Tn, T[idx][todo])
            rn = _residual(en)
            better = rn < ra[todo]
            w = np.nonzero(todo)[0][better]
            sel = tuple(i[w] for i in idx)
            q[sel] = qn[better]
            J[sel] = Jn[better]
            e[sel] = en[better]
            r[sel] = rn[better]
            done[w] = True
            alpha *= 0.5
        stalled[tuple(i[~done] for i in idx)] = True
    r = np.where(seeded, r, np.inf)
    return _wrap(q), r


def _inv(T: Array) -> Array:
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def _slotwise_closed_form(N: URModel, Tk: Array, q6: Array) -> Array:
    """Slot s of the surrogate's closed form of target ``Tk[..., s]``: ``(..., 8, 4, 4) -> (..., 8, 6)``."""
    from urctl.kinematics.ik import ik_numpy

    with np.errstate(all="ignore"):
        allq = ik_numpy(N, Tk, np.broadcast_to(q6[..., None], Tk.shape[:-2]), SEED_SLACK)
    s = np.arange(8)
    return allq[..., s, s, :]


def _mirrors(model: URModel, q: Array, bit: int) -> Array:
    """Approximate neighbour-branch seeds of solutions ``q`` (..., 6) across branch ``bit``."""
    off = model.q_offset
    out = q.copy()
    if bit == 1:  # wrist: flip joint 5 about its singular value, joints 4 and 6 by pi
        out[..., 3] += math.pi
        out[..., 4] = -(q[..., 4] + off[4]) - off[4]
        out[..., 5] += math.pi
    elif bit == 0:  # elbow: flip joint 3 about the stretched arm, keep q2 + q3 + q4
        a2, a3 = model.a[1], model.a[2]
        t3 = q[..., 2] + off[2]
        t3n = -t3
        shift = np.arctan2(a3 * np.sin(t3), a2 + a3 * np.cos(t3)) - np.arctan2(
            a3 * np.sin(t3n), a2 + a3 * np.cos(t3n)
        )
        out[..., 1] = q[..., 1] + shift
        out[..., 2] = t3n - off[2]
        out[..., 3] = q[..., 3] - (out[..., 1] - q[..., 1]) - (out[..., 2] - q[..., 2])
    return _wrap(out)


def solve(model: URModel, T: Array, q_ref: Array) -> Array:
    """All 8 solutions ``(..., 8, 6)`` of a calibrated model (NaN rows where none converged).

    ``q_ref`` ``(..., 6)``: near the wrist singularity (see :data:`WRIST_NEAR_SIN`) a
    calibrated arm can have more than 8 solutions (a general 6R arm has up to 16); each
    wrist pair of slots then holds the two nearest to ``q_ref``.
    """
    batch = T.shape[:-2]
    qr = np.broadcast_to(q_ref, (*batch, 6)).reshape(-1, 6)
    out = _solve_flat(model, T.reshape(-1, 4, 4), qr)
    return out.reshape(*batch, 8, 6)


#: A wrist pair whose seeds have ``|sin q5|`` below this is searched densely (the extra
#: solutions of a calibrated arm lie within about the calibration size of the singularity).
WRIST_NEAR_SIN = 0.02


def _solve_flat(model: URModel, T: Array, q_ref: Array) -> Array:
    from urctl.kinematics.ik import ik_numpy

    q6_ref = q_ref[:, 5]

    N = surrogate(model)
    n = len(T)
    Tt = np.broadcast_to(T[:, None], (n, 8, 4, 4))
    with np.errstate(all="ignore"):
        exact = ik_numpy(N, T, q6_ref)
    qc, rc = continuation(model, Tt.reshape(-1, 4, 4), exact.reshape(-1, 6))
    q, r = qc.reshape(n, 8, 6), rc.reshape(n, 8)
    with np.errstate(all="ignore"):
        wide = ik_numpy(N, T, q6_ref + model.q_offset[5], SEED_SLACK)
    # A slot without even a wide-slack seed, in a pose away from singularities, has no
    # solution (out of reach): only the other rows are searched further.
    unsolved = (r > ACCEPT_TOL) & (np.all(np.isfinite(wide), axis=-1) | _near(model, wide)[:, None])
    bad = unsolved | _duplicates(q, r)
    if np.any(bad):
        rows = np.nonzero(np.any(bad, axis=-1))[0]
        qs, rs = q[rows], r[rows]
        _fallback(model, N, T[rows], q6_ref[rows], qs, rs)
        q[rows], r[rows] = qs, rs
    with np.errstate(all="ignore"):
        s5 = np.abs(np.sin(exact[..., 4]))
    near = s5 < WRIST_NEAR_SIN
    with np.errstate(all="ignore"):
        near |= (np.abs(np.sin(q[..., 4] + model.q_offset[4])) < WRIST_NEAR_SIN) & (r <= ACCEPT_TOL)
    groups: Mask = np.asarray(near.reshape(n, 2, 2, 2).any(axis=2))  # (row, shoulder, elbow)
    if np.any(groups):
        _wrist_groups(model, N, T, q_ref, q, r, groups)
    _include_from_ref(model, T, q_ref, q, r)
    return np.where((r <= ACCEPT_TOL)[..., None], q, np.nan)


#: q6 offsets (rad) around q_ref's at which the other joints are solved first (see below).
REF_Q6_OFFSETS = (0.0, -0.02, 0.02, -0.05, 0.05)


def _include_from_ref(model: URModel, T: Array, q_ref: Array, q: Array, r: Array) -> None:
    """The solution Newton reaches from ``q_ref`` is always among the rows (in place): near
    singularities a calibrated arm's solutions crowd together and a pose taught at ``q`` is
    then solved with ``q_ref = q``. It goes into an empty slot if there is one, else into
    the slot holding the solution nearest to it."""
    from urctl.kinematics.jacobian import singularity_measure

    valid0 = r <= ACCEPT_TOL
    d0 = np.where(valid0, np.max(np.abs(_wrap(q - q_ref[:, None])), axis=-1), np.inf)
    k0 = np.argmin(d0, axis=-1)
    nearest = q[np.arange(len(q)), k0]
    with np.errstate(all="ignore"):
        clear = singularity_measure(model, np.where(np.isfinite(nearest), nearest, 0.0)) > 0.05
    # Away from singularities Newton from q_ref lands on the row next to it: nothing to add.
    todo = np.nonzero(~((d0[np.arange(len(q)), k0] < 0.1) & clear))[0]
    if not len(todo):
        return
    sub_q, sub_r = q[todo], r[todo]
    _include_rows(model, T[todo], q_ref[todo], sub_q, sub_r)
    q[todo], r[todo] = sub_q, sub_r


def _include_rows(model: URModel, T: Array, q_ref: Array, q: Array, r: Array) -> None:
    qn, rn = newton(model, T, q_ref, iters=NEWTON_ITERS)
    # Near the wrist singularity plain Newton from q_ref can slide to a neighbour; holding
    # q6 first (the other five joints are well conditioned there) at a few values around
    # q_ref's stays nearer. The converged candidate nearest q_ref wins.
    best_d = np.where(rn <= ACCEPT_TOL, np.max(np.abs(_wrap(qn - q_ref)), axis=-1), np.inf)
    for dq6 in REF_Q6_OFFSETS:
        seed = q_ref.copy()
        seed[:, 5] += dq6
        q5, _r5 = newton(model, T, seed, iters=10, free=5)
        qh, rh = newton(model, T, q5, iters=NEWTON_ITERS)
        d_h = np.where(rh <= ACCEPT_TOL, np.max(np.abs(_wrap(qh - q_ref)), axis=-1), np.inf)
        take = d_h < best_d
        qn = np.where(take[:, None], qh, qn)
        rn = np.where(take, rh, rn)
        best_d = np.where(take, d_h, best_d)
    valid = r <= ACCEPT_TOL
    dist = np.max(np.abs(_wrap(q - qn[:, None])), axis=-1)
    have = np.any(valid & (dist < DUPLICATE_RAD), axis=-1)
    for i in np.nonzero((rn <= ACCEPT_TOL) & ~have)[0]:
        empty = np.nonzero(~valid[i])[0]
        s = int(empty[0]) if len(empty) else int(np.argmin(dist[i]))
        q[i, s], r[i, s] = qn[i], rn[i]


def _wrist_groups(
    model: URModel, N: URModel, T: Array, q_ref: Array, q: Array, r: Array, groups: Mask
) -> None:
    """Near the wrist singularity: find a wrist pair's solutions from ``q6`` held at evenly
    spaced values, keep the two distinct ones nearest ``q_ref``; in place."""
    from urctl.kinematics.ik import ik_numpy

    off = model.q_offset
    gi = np.nonzero(groups)  # row, shoulder, elbow
    G = len(gi[0])
    K = Q6_CANDIDATES
    cand = np.linspace(-math.pi, math.pi, K, endpoint=False)
    Tg = np.broadcast_to(T[gi[0]][:, None], (G, K, 4, 4))
    with np.errstate(all="ignore"):
        allq = ik_numpy(N, Tg, np.zeros((G, K)), SEED_SLACK, q6_fixed=cand[None, :] + off[5])
    slots = 4 * gi[1][:, None] + 2 * np.arange(2)[None, :] + gi[2][:, None]  # (G, 2)
    seeds = allq[np.arange(G)[:, None, None], np.arange(K)[None, :, None], slots[:, None, :]]
    seeds = (seeds - off).reshape(G, 2 * K, 6)
    seeds = np.concatenate([seeds, q_ref[gi[0]][:, None, :]], axis=1)  # and q_ref itself
    Ts = np.broadcast_to(T[gi[0]][:, None], (G, 2 * K + 1, 4, 4))
    seeds, _ = newton(model, Ts, seeds, iters=10, free=5)
    qn, rn = newton(model, Ts, seeds)
    for g in range(G):
        row = int(gi[0][g])
        found = [q[row, s] for s in slots[g] if r[row, s] <= ACCEPT_TOL]
        found += list(qn[g][rn[g] <= ACCEPT_TOL])
        uniq: list[Array] = []
        for x in found:
            if all(np.max(np.abs(_wrap(x - u))) >= DUPLICATE_RAD for u in uniq):
                uniq.append(x)
        others = [q[row, s] for s in range(8) if s not in slots[g] and r[row, s] <= ACCEPT_TOL]
        uniq = [
            x for x in uniq if all(np.max(np.abs(_wrap(x - o))) >= DUPLICATE_RAD for o in others)
        ]
        uniq.sort(key=lambda x: float(np.max(np.abs(_wrap(x - q_ref[row])))))
        keep = uniq[:2]
        # wrist bit 0 is the larger q5 (the closed form's +acos branch)
        keep.sort(key=lambda x: -float(np.sin(x[4] + off[4])))
        for j, s in enumerate(slots[g]):
            if j < len(keep):
                q[row, s], r[row, s] = keep[j], 0.0
            else:
                r[row, s] = np.inf


def _near(model: URModel, seeds: Array) -> Mask:
    """``(n, 8, 6) -> (n,)``: a finite seed within 0.05 of a singularity (singularity_measure)."""
    from urctl.kinematics.jacobian import singularity_measure

    fin = np.all(np.isfinite(seeds), axis=-1)
    with np.errstate(all="ignore"):
        m = singularity_measure(model, np.where(fin[..., None], seeds, 1.0))
    return np.asarray(np.any(fin & (m < 0.05), axis=-1))


#: A row is kept when its residual (m / rad) is below this; the caller's FK check applies
#: its own tolerance on top.
ACCEPT_TOL = 1e-12


def _fallback(model: URModel, N: URModel, T: Array, q6_ref: Array, q: Array, r: Array) -> None:
    """Rows the continuation did not solve (no exact surrogate seed: the pose is within
    millimetres of the nominal workspace boundary; or a step failed): seeds with wider
    acos slack, corrected targets, mirrored neighbours and a q6 search; in place."""
    from urctl.kinematics.fk import fk
    from urctl.kinematics.ik import ik_numpy

    off = model.q_offset
    q6 = q6_ref + off[5]
    Tt = np.broadcast_to(T[:, None], (len(T), 8, 4, 4))
    with np.errstate(all="ignore"):
        raw = ik_numpy(N, T, q6, SEED_SLACK) - off
    seeds = [raw]
    qk, Tk = raw, Tt.copy()
    for _ in range(2):
        fin = np.all(np.isfinite(qk), axis=-1)
        Tq = fk(model, np.where(fin[..., None], qk, 0.0))
        Tk = np.where(fin[..., None, None], Tt @ _inv(Tq) @ Tk, Tk)
        qk = _slotwise_closed_form(N, Tk, q6) - off
        seeds.append(qk)
    for attempt in range(len(seeds) + 2):
        dup = _duplicates(q, r)
        bad = (r > ACCEPT_TOL) | dup
        if not np.any(bad):
            return
        idx = np.nonzero(bad)
        if attempt < len(seeds):
            seed = seeds[attempt][idx]
        else:
            bit = (1, 0)[attempt - len(seeds)]
            seed = _mirrors(model, q[_partner(idx, bit)], bit)
        qn, rn = newton(model, Tt[idx], seed)
        _take(q, r, idx, qn, rn, dup)
    bad = (r > ACCEPT_TOL) | _duplicates(q, r)
    if np.any(bad):
        _q6_search(model, N, T, Tt, q, r, bad)


def _take(q: Array, r: Array, idx: Index, qn: Array, rn: Array, dup: Mask) -> None:
    """Store converged new rows that are better than the old ones and no other slot's."""
    cand, cand_r = q.copy(), r.copy()
    cand[idx], cand_r[idx] = qn, rn
    ok = ((rn < r[idx]) | dup[idx]) & (rn <= ACCEPT_TOL) & ~_duplicates(cand, cand_r)[idx]
    sel = tuple(i[ok] for i in idx)
    q[sel] = qn[ok]
    r[sel] = rn[ok]


#: Candidate q6 values tried for a row that did not converge (near the wrist singularity
#: the closed form's q6 is set by millimetre-level calibration differences, not the pose).
Q6_CANDIDATES = 32


def _q6_search(
    model: URModel, N: URModel, T: Array, Tt: Array, q: Array, r: Array, bad: Mask
) -> None:
    """Re-solve ``bad`` rows (in place) from closed-form seeds with ``q6`` fixed at evenly
    spaced values; take the first candidate that converges and is no other slot's solution."""
    from urctl.kinematics.ik import ik_numpy

    off = model.q_offset
    idx = np.nonzero(bad)
    n = len(idx[0])
    batch_idx = idx[:-1]
    slot = idx[-1]
    cand = np.linspace(-math.pi, math.pi, Q6_CANDIDATES, endpoint=False)
    Tb = T[batch_idx]  # (n, 4, 4)
    Trep = np.broadcast_to(Tb[:, None], (n, Q6_CANDIDATES, 4, 4))
    with np.errstate(all="ignore"):
        allq = ik_numpy(
            N, Trep, np.zeros((n, Q6_CANDIDATES)), SEED_SLACK, q6_fixed=cand[None, :] + off[5]
        )
    seeds = allq[np.arange(n), :, slot, :] - off  # (n, K, 6)
    # With q6 held, the other five joints are well conditioned at the wrist singularity.
    seeds, _r5 = newton(model, Trep, seeds, iters=10, free=5)
    qn, rn = newton(model, Trep, seeds)
    for k in range(n):
        row = tuple(i[k] for i in batch_idx)
        s = int(slot[k])
        for j in np.argsort(rn[k]):
            if rn[k, j] > ACCEPT_TOL:
                break
            others = np.delete(np.arange(8), s)
            ok_o = r[row][others] <= ACCEPT_TOL
            dist = np.max(np.abs(_wrap(q[row][others] - qn[k, j])), axis=-1)
            if np.any(ok_o & (dist < DUPLICATE_RAD)):
                continue
            q[(*row, s)] = qn[k, j]
            r[(*row, s)] = rn[k, j]
            break


def _partner(idx: Index, bit: int) -> Index:
    return (*idx[:-1], idx[-1] ^ (1 << bit))


def _duplicates(q: Array, r: Array) -> Mask:
    """Rows that repeat a lower slot's converged solution."""
    ok = r < np.inf
    d = np.max(np.abs(_wrap(q[..., :, None, :] - q[..., None, :, :])), axis=-1)
    same = (d < DUPLICATE_RAD) & ok[..., :, None] & ok[..., None, :]
    lower = np.tril(np.ones((8, 8), dtype=bool), k=-1)
    return np.any(same & lower, axis=-1)


def _fk_jac_params(P: Array, q: Array) -> tuple[Array, Array]:
    """Flange pose ``(n, 4, 4)`` and geometric Jacobian ``(n, 6, 6)`` for per-row DH tables.

    ``P`` ``(n, 4, 6)``: rows ``d, a, alpha, theta offset``; ``q`` ``(n, 6)``.
    """
    d, a, al, off = P[:, 0], P[:, 1], P[:, 2], P[:, 3]
    th = q + off
    ct, st = np.cos(th), np.sin(th)
    ca, sa = np.cos(al), np.sin(al)
    n = len(q)
    A = np.zeros((n, 6, 4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = d
    A[..., 3, 3] = 1.0
    z = np.empty((n, 6, 3))
    o = np.empty((n, 6, 3))
    z[:, 0] = (0.0, 0.0, 1.0)
    o[:, 0] = 0.0
    T = A[:, 0]
    for i in range(1, 6):
        z[:, i] = T[:, :3, 2]
        o[:, i] = T[:, :3, 3]
        T = T @ A[:, i]
    J = np.concatenate([np.cross(z, T[:, None, :3, 3] - o), z], axis=-1)
    return T, np.swapaxes(J, -1, -2)


def _params(model: URModel) -> Array:
    return np.stack([model.d, model.a, model.alpha, model.q_offset])


#: Continuation: a step in t is accepted when Newton reaches this residual within
#: CORRECTOR_ITERS iterations without moving a joint by more than MAX_JUMP_RAD.
CORRECTOR_TOL = 1e-9
CORRECTOR_ITERS = 4
MAX_JUMP_RAD = 0.3
MIN_STEP = 1.0 / 4096


def continuation(model: URModel, T: Array, q0: Array) -> tuple[Array, Array]:
    """Track solutions ``q0`` ``(n, 6)`` of the surrogate (exact there) to ``model`` by
    moving the DH table from the surrogate's to the model's in adaptive steps, correcting
    with Newton at each step. A branch keeps its identity along the path; one that ceases
    to exist (the pose leaves the calibrated workspace) fails and returns inf.

    A straight path in DH space can pass within a hair of the wrist singularity (joints 4
    and 6 aligned), where the solution turns by up to pi over a tiny step; rows that fail
    are tracked again along bent paths through a perturbed midpoint table.

    ``T`` ``(n, 4, 4)``. Returns angles ``(n, 6)`` and residuals ``(n,)``.
    """
    P0 = _params(surrogate(model))
    P1 = _params(model)
    q, ok = _track(P0, P1, T, q0)
    rng = np.random.default_rng(0)
    for _ in range(DETOURS):
        redo = np.nonzero(~ok & np.all(np.isfinite(q0), axis=-1))[0]
        if not len(redo):
            break
        Pm = 0.5 * (P0 + P1) + rng.uniform(-1.0, 1.0, P0.shape) * np.abs(P1 - P0)
        qm, okm = _track(P0, Pm, T[redo], q0[redo])
        q2, ok2 = _track(Pm, P1, T[redo], np.where(okm[:, None], qm, np.nan))
        q[redo[ok2]] = q2[ok2]
        ok[redo[ok2]] = True
    return newton(model, T, np.where(ok[:, None], q, np.nan), iters=6)


#: Bent paths tried for a row whose straight continuation failed.
DETOURS = 3


def _track(P0: Array, P1: Array, T: Array, q0: Array) -> tuple[Array, Mask]:
    """Continuation of solutions ``q0`` of DH table ``P0`` to table ``P1`` (see above)."""
    dP = P1 - P0
    n = len(q0)
    q = q0.copy()
    t = np.zeros(n)
    h = np.full(n, 0.25)
    failed = ~np.all(np.isfinite(q0), axis=-1)
    q[failed] = 0.0
    eye = np.eye(6)
    while True:
        act = np.nonzero(~failed & (t < 1.0))[0]
        if not len(act):
            break
        tn = np.minimum(t[act] + h[act], 1.0)
        P = P0[None] + tn[:, None, None] * dP[None]
        qa = q[act].copy()
        Ta = T[act]
        moved = np.zeros(len(act))
        for _ in range(CORRECTOR_ITERS):
            Tq, J = _fk_jac_params(P, qa)
            e = _error(Tq, Ta)
            done = _residual(e) < CORRECTOR_TOL
            if np.all(done):
                break
            JT = np.swapaxes(J, -1, -2)
            dq = np.linalg.solve(JT @ J + 1e-14 * eye, JT @ e[..., None])[..., 0]
            dq[done] = 0.0
            qa += dq
            moved = np.maximum(moved, np.max(np.abs(dq), axis=-1))
        Tq, _J = _fk_jac_params(P, qa)
        ok = (_residual(_error(Tq, Ta)) < CORRECTOR_TOL) & (moved < MAX_JUMP_RAD)
        good, bad = act[ok], act[~ok]
        q[good] = qa[ok]
        t[good] = tn[ok]
        h[good] = np.minimum(h[good] * 2.0, 0.5)
        h[bad] *= 0.5
        failed[bad[h[bad] < MIN_STEP]] = True
    return q, ~failed
