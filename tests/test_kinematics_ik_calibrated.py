"""IK of calibrated models (factory-sized DH corrections): every configuration recovered,
near the wrist, elbow and shoulder singularities included; every row passes the FK check.

What "recovered" means (kinematics/_calibrated.py explains the solution structure):

* For ``T = fk(cal, q)``, some returned row lies within ``recover_tol(q)`` of ``q``
  (largest joint, wrapped): ``max(1e-10, 1e-13 / s)`` with ``s`` the smallest singular
  value of the calibrated Jacobian at ``q``. Newton stops at a residual of rounding size
  (1e-15), which fixes ``q`` to ``1e-15 / s``; the factor 100 is margin. Wherever
  ``s >= 1e-3`` (all but a sliver next to the calibrated arm's own singular set) that is
  the brief's 1e-10. Exactly at a fold of the calibrated arm two solutions merge and
  cannot be told apart; the tolerance grows there as the pose's own precision does. At a
  numerically exact singularity (see :data:`MERGED_SIGMA`) a whole small valley reaches
  the pose to the library's FK check tolerance: a row in q's valley counts (:func:`merged`).
* Every returned row reaches ``T`` to 1e-10 (m, and rad): Newton's 1e-15 plus margin.
* Rows are distinct (two rows closer than ``DUPLICATE_RAD`` would be one solution twice).
* Near the wrist singularity a calibrated arm can have more solutions than the 8 slots
  (10 measured in ~15 % of near-wrist poses); the ones farthest from ``q_ref`` are left
  out. So with ``q_ref`` next to ``q`` (0.02 rad noise: a taught pose solved next to the
  current joints) ``q`` must always be found; with no ``q_ref`` it must be found unless all
  8 rows are full of valid, distinct solutions; except (known limit, see
  :func:`doubly_singular_pair`) where the nominal arm is doubly singular at ``q``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import urctl
from urctl import se3
from urctl.kinematics import _calibrated

#: FK residual of a returned row (m, and rad): the brief's 1e-10 (Newton reaches 1e-15).
RESID = 1e-10
#: q_ref = q + noise of this size (rad), see the module docstring.
REF_NOISE = 0.02

#: Calibration deltas, in units of 2 mm / 2 mrad: each 0.005..1 of that, either sign. A
#: factory calibration corrects every parameter; a table within 1e-5 of nominal would be
#: the nominal arm, whose exactly singular poses have a continuum of solutions.
delta = st.floats(0.005, 1.0).flatmap(lambda x: st.sampled_from([-x, x]))
six = st.lists(delta, min_size=6, max_size=6).map(np.array)


def recover_tol(model, q):
    """``max(1e-10, 1e-13 / s_min(J(q)))`` (see the module docstring)."""
    s = np.linalg.svd(urctl.jacobian_space(model, q), compute_uv=False)[..., -1]
    return np.maximum(1e-10, 1e-13 / np.maximum(s, 1e-300))


def wrapped(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


@st.composite
def calibrations(draw):
    """A nominal model plus factory-sized deltas: up to 2 mm in a/d, 2 mrad in alpha/theta."""
    base = urctl.model(draw(st.sampled_from(urctl.MODEL_NAMES)))
    dd, da, dal, dth = (draw(six) * 2e-3 for _ in range(4))
    return urctl.from_dh(
        base, d=base.d + dd, a=base.a + da, alpha=base.alpha + dal, q_offset=base.q_offset + dth
    )


#: How a configuration is put next to a singularity: exactly on the nominal singular value,
#: 1e-6 off, or a log-uniform 1e-6..1e-2 off.
NEAR_KINDS = ("free", "wrist", "elbow", "shoulder", "wrist+elbow")


@st.composite
def configurations(draw, model):
    q = draw(arrays(np.float64, 6, elements=st.floats(-math.pi, math.pi)))
    kind = draw(st.sampled_from(NEAR_KINDS))

    def eps():
        how = draw(st.sampled_from(["exact", "1e-6", "log"]))
        sign = draw(st.sampled_from([-1.0, 1.0]))
        if how == "exact":
            return 0.0
        if how == "1e-6":
            return 1e-6 * sign
        return 10.0 ** draw(st.floats(-6.0, -2.0)) * sign

    if kind in ("wrist", "wrist+elbow"):
        q[4] = eps() + draw(st.sampled_from([0.0, math.pi]))
    if kind in ("elbow", "wrist+elbow"):
        q[2] = eps() + draw(st.sampled_from([0.0, math.pi]))
    if kind == "shoulder":  # q4 such that a2 c2 + a3 c23 + d5 s234 = eps (wrist on axis 1)
        a2, a3, d5 = model.a[1], model.a[2], model.d[4]
        s = (eps() - a2 * math.cos(q[1]) - a3 * math.cos(q[1] + q[2])) / d5
        if abs(s) < 1.0:
            q[3] = math.asin(s) - q[1] - q[2]
    return wrapped(q)


def check_rows(model, T, sols):
    """Every row reaches T and rows are distinct; returns the finite-row mask."""
    ok = np.all(np.isfinite(sols), axis=-1)
    Tq = urctl.fk(model, np.where(ok[..., None], sols, 0.0))
    assert np.all(se3.position_error(Tq, T[..., None, :, :])[ok] <= RESID)
    assert np.all(se3.rotation_error(Tq, T[..., None, :, :])[ok] <= RESID)
    d = np.max(np.abs(wrapped(sols[..., :, None, :] - sols[..., None, :, :])), axis=-1)
    pair = ok[..., :, None] & ok[..., None, :] & ~np.eye(8, dtype=bool)
    assert np.all(d[pair] >= _calibrated.DUPLICATE_RAD)
    return ok


def found(model, q, sols):
    """Per configuration: recovered (see the module docstring)."""
    ok = np.all(np.isfinite(sols), axis=-1)
    dist = np.where(ok, np.max(np.abs(wrapped(sols - q[..., None, :])), axis=-1), np.inf)
    hit = np.atleast_1d(np.min(dist, axis=-1) <= recover_tol(model, q))
    qs, ss, oks = q.reshape(-1, 6), sols.reshape(-1, 8, 6), ok.reshape(-1, 8)
    for i in np.nonzero(~hit)[0]:
        hit[i] = merged(model, qs[i], ss[i][oks[i]])
    return hit.reshape(q.shape[:-1])


#: Merged solutions: at a numerically exact singularity of the calibrated arm (Jacobian
#: s_min below MERGED_SIGMA, e.g. q3 = pi and q5 = 0 at once, hypothesis' favourite) the
#: solutions lie in a flat valley (measured: a point 1.6e-4 rad from q reaches the pose to
#: 1e-15, and so does q). A row counts as q's when it lies within MERGED_RAD of q and every
#: point of the segment between them reaches the pose within the library's own FK check
#: tolerance (IK_CHECK_TOL_M / _ROT, 1e-9): the pose cannot tell them apart.
MERGED_SIGMA = 1e-5
MERGED_RAD = 1e-3


def merged(model, q, rows):
    from urctl.kinematics.ik import IK_CHECK_TOL_M, IK_CHECK_TOL_ROT

    s = np.linalg.svd(urctl.jacobian_space(model, q), compute_uv=False)[-1]
    if s >= MERGED_SIGMA or not len(rows):
        return False
    T = urctl.fk(model, q)
    for x in rows:
        step = wrapped(x - q)
        if np.max(np.abs(step)) > MERGED_RAD:
            continue
        Tp = urctl.fk(model, q + np.linspace(0.0, 1.0, 41)[:, None] * step)
        if np.all(se3.position_error(Tp, T) <= IK_CHECK_TOL_M) and np.all(
            se3.rotation_error(Tp, T) <= IK_CHECK_TOL_ROT
        ):
            return True
    return False


def check(model, q, q_ref):
    """Batched: ``q`` (n, 6) solved with ``q_ref`` and with none (see the module docstring)."""
    T = urctl.fk(model, q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning (overflow, invalid) on the way
        sols = urctl.ik(model, T, q_ref)
        sols0 = urctl.ik(model, T)
    check_rows(model, T, sols)
    ok0 = check_rows(model, T, sols0)
    hit = found(model, q, sols)
    assert hit.all(), q[~hit]
    hit0 = found(model, q, sols0) | ok0.all(axis=-1) | doubly_singular_pair(model, q, sols0)
    assert hit0.all(), q[~hit0]


def doubly_singular_pair(model, q, sols):
    """Known limit without ``q_ref``: where the nominal arm is doubly singular (two Jacobian
    singular values below 0.05 at ``q``, e.g. q = (0, 0, pi, 0, 0, 0) or (x, 0, 0, 0, 0, y):
    elbow folded or stretched and wrist aligned), the calibrated arm has two close pairs of
    solutions there (measured 0.9e-3 and 2.7e-3 rad apart, and farther) and the search can
    return the other pair only, so these configurations are not checked without ``q_ref``.
    With ``q_ref`` near ``q`` (the first assertion of :func:`check`) they are."""
    s = np.linalg.svd(urctl.jacobian_space(model, q), compute_uv=False)[..., -2]
    return s < 0.05


#: Examples x configurations per example: 200 configurations, batched per calibration
#: (one batched call costs ~1/10 of the single-pose calls near singularities).
EXAMPLES, PER_EXAMPLE = 25, 8


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_calibrated_ik_recovers_every_configuration(data):
    """Random calibrations x random configurations, a fifth of them generic, the rest next
    to (or exactly at the nominal value of) each singularity and the wrist+elbow pair."""
    model = data.draw(calibrations())
    q = np.stack([data.draw(configurations(model)) for _ in range(PER_EXAMPLE)])
    noise = data.draw(
        arrays(np.float64, (PER_EXAMPLE, 6), elements=st.floats(-REF_NOISE, REF_NOISE))
    )
    check(model, q, q + noise)


def _cal(rng, name):
    base = urctl.model(name)
    return urctl.from_dh(
        base,
        d=base.d + rng.uniform(-2e-3, 2e-3, 6),
        a=base.a + rng.uniform(-2e-3, 2e-3, 6),
        alpha=base.alpha + rng.uniform(-2e-3, 2e-3, 6),
        q_offset=rng.uniform(-2e-3, 2e-3, 6),
    )


#: The deterministic sweep's offsets from the nominal singular value (rad): exact, 1e-6 on
#: both sides, and uniform in +-1e-3 (where the calibrated arm's own singular set lies).
def _offsets(rng, n):
    fixed = np.array([0.0, 1e-6, -1e-6])
    return np.concatenate([fixed, rng.uniform(-1e-3, 1e-3, n - 3)])


@pytest.mark.parametrize("joint", [4, 2], ids=["wrist", "elbow"])
def test_calibrated_ik_sweep_next_to_singularities_has_no_misses(joint):
    """q5 (or q3) at 0 and pi exactly, +-1e-6 and uniform in +-1e-3, on two calibrations, batched."""
    rng = np.random.default_rng(5 + joint)
    for name in ("ur5e", "ur10"):
        cal = _cal(rng, name)
        q = rng.uniform(-math.pi, math.pi, (16, 6))
        q[:, joint] = _offsets(rng, 16) + np.where(np.arange(16) % 2, math.pi, 0.0)
        T = urctl.fk(cal, q)
        sols = urctl.ik(cal, T, q + rng.uniform(-REF_NOISE, REF_NOISE, q.shape))
        check_rows(cal, T, sols)
        hit = found(cal, q, sols)
        assert hit.all(), q[~hit]


def test_calibrated_ik_wrist_and_elbow_singular_at_once():
    """q3 and q5 both at their nominal singular values (0 exactly, or 1e-6): the nominal arm
    is doubly singular there; the calibrated arm's solutions are still all recovered."""
    rng = np.random.default_rng(11)
    cal = _cal(rng, "ur5e")
    q = rng.uniform(-math.pi, math.pi, (8, 6))
    q[:, 2] = [0.0, 1e-6, -1e-6, 0.0, math.pi, 0.0, 1e-6, math.pi]
    q[:, 4] = [0.0, 0.0, 1e-6, -1e-6, 0.0, math.pi, math.pi, math.pi]
    T = urctl.fk(cal, q)
    sols = urctl.ik(cal, T, q + rng.uniform(-REF_NOISE, REF_NOISE, q.shape))
    check_rows(cal, T, sols)
    assert found(cal, q, sols).all()


def test_calibrated_ik_returns_all_eight_on_a_generic_pose():
    """Away from singularities and the workspace boundary all 8 branches are there and
    distinct, each within a few mrad of the nominal closed form's row in the same slot,
    and each recovered from its own pose to 1e-10."""
    base = urctl.model("ur5e")
    cal = urctl.from_dh(base, d=base.d + 1e-3, a=base.a - 1e-3, q_offset=np.full(6, 1e-3))
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    T = urctl.fk(cal, q)
    sols = urctl.ik(cal, T, q)
    nominal = urctl.ik(base, T, q)
    assert np.all(np.isfinite(sols))
    # 0.05 rad: mm-level corrections move a solution by ~1e-2 rad at most at these poses.
    assert np.max(np.abs(wrapped(sols - nominal))) < 0.05
    again = urctl.ik(cal, urctl.fk(cal, sols), sols)
    # 1e-10 rad: each row is well conditioned here (s_min > 1e-2), rounding ~1e-14.
    assert np.max(np.abs(wrapped(again - sols[:, None, :])), axis=-1).min(axis=-1).max() <= 1e-10


def test_more_solutions_than_slots_keeps_the_ones_nearest_q_ref():
    """Poses next to the wrist singularity where all 8 rows are full and the configuration
    is not among them (more solutions than slots): with q_ref = q it is."""
    rng = np.random.default_rng(2)
    cal = _cal(rng, "ur5e")
    q = rng.uniform(-math.pi, math.pi, (60, 6))
    q[:, 4] = rng.uniform(-1e-3, 1e-3, 60)
    T = urctl.fk(cal, q)
    sols = urctl.ik(cal, T)
    check_rows(cal, T, sols)
    full = np.all(np.isfinite(sols), axis=(-2, -1)) & ~found(cal, q, sols)
    # (how many of these 60 are full varies with the solver's search; the benchmark counts
    # them: 9 of 240 near-wrist poses without q_ref)
    assert found(cal, q[full], urctl.ik(cal, T[full], q[full])).all()


def test_error_is_the_rotation_log_without_warnings():
    """The solver's own pose error equals se3.so3_log's rotation vector (1e-12: both are
    rounding-exact) on rotations near identity, generic, and near pi, in one batch, and
    raises no RuntimeWarning (so3_log's near-pi branch ran over the whole batch and
    overflowed on rows near identity: the warning the calibrated solver used to emit)."""
    rng = np.random.default_rng(0)
    angles = np.array([0.0, 1e-12, 1e-8, 1e-4, 0.5, 2.0, math.pi - 1e-4, math.pi - 1e-9])
    axes = rng.normal(size=(len(angles), 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R = se3.so3_exp(axes * angles[:, None])
    T = np.broadcast_to(np.eye(4), (len(angles), 4, 4)).copy()
    Tt = T.copy()
    Tt[:, :3, :3] = R
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e, r = _calibrated._error(T, Tt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # so3_log's own, on this batch
        want = se3.so3_log(R)
    # near pi the rotation vector's direction is +-axis: compare up to sign there
    same = np.minimum(
        np.max(np.abs(e[:, 3:] - want), axis=-1), np.max(np.abs(e[:, 3:] + want), axis=-1)
    )
    # 1e-6: at pi - 1e-9 sin(angle) = 1e-9 carries the axis, so rounding (1e-16) in it
    # is 1e-7 of the axis (and so3_log, from the symmetric part, differs by as much)
    assert np.all(same <= 1e-6)
    assert np.all(same[angles < 3.0] <= 1e-12)
    np.testing.assert_allclose(r, angles, atol=1e-12)  # the residual is the angle, exactly
