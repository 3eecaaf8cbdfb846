"""Closed-form IK: all 8 solutions, fixed branch slots, FK-checked rows, singular poses.

Peer check: ur-analytic-ik (a C++ analytic UR IK; its FK uses the same base and tool0
frames and the same published DH tables, checked below) finds the same solution sets.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import urctl
from urctl import se3
from urctl.errors import InvalidInputError, InvalidPoseError, UnreachablePoseError
from urctl.kinematics import _fast
from urctl.kinematics.ik import IK_CHECK_TOL_M, IK_CHECK_TOL_ROT, WRIST_SINGULAR_SIN, slot_branches

#: The brief's bound on a returned row's FK residual: metres, and DESIGN.md's rotation
#: metric (unitless, ~ radians for small errors).
RESID_M = 1e-9
RESID_ROT = 1e-9
#: Joint-space distance (rad) at which a returned row "is" the original configuration,
#: for configurations at least 1e-3 (singularity_measure) from any singularity: rounding
#: of ~1e-15 in the closed form is amplified by at most ~1/1e-3, so errors stay < 1e-11
#: (measured worst 9e-12 over 18k random configurations); 1e-8 leaves margin and is far
#: below the spacing of distinct branches there (>= ~1e-3 rad).
RECOVER_RAD = 1e-8
#: At a workspace boundary (arm stretched, q3 ~ 0) acos(c3) with c3 ~ 1 turns rounding of
#: 1e-16 into sqrt(2e-16) ~ 1.5e-8 in q3, and the branches merge; q2, q4 follow. Measured
#: worst 5e-7 rad; 1e-5 rad is still ~10 um at the tool.
RECOVER_BOUNDARY_RAD = 1e-5
MIN_MEASURE = 1e-3

joint_space = arrays(np.float64, 6, elements=st.floats(-2 * math.pi, 2 * math.pi))
model_names = st.sampled_from(urctl.MODEL_NAMES)
ik_module = sys.modules["urctl.kinematics.ik"]  # the module (urctl.kinematics.ik is the function)


def wrap(x):
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def ang_dist(sols, q):
    """Largest per-joint distance modulo 2 pi between each row of sols and q (inf for NaN)."""
    d = np.max(np.abs(wrap(sols - q)), axis=-1)
    return np.where(np.isnan(d), np.inf, d)


def finite_rows(sols):
    return np.all(np.isfinite(sols), axis=-1)


def assert_rows_pass_fk(model, T, sols):
    """Every non-NaN row reaches T; a row is either all NaN or all finite."""
    ok = finite_rows(sols)
    assert np.array_equal(ok, np.any(np.isfinite(sols), axis=-1)), "partly NaN row"
    Tq = urctl.fk(model, np.where(ok[..., None], sols, 0.0))
    pe = se3.position_error(Tq, T[..., None, :, :])
    re = se3.rotation_error(Tq, T[..., None, :, :])
    assert np.all(pe[ok] <= RESID_M), pe[ok].max()
    assert np.all(re[ok] <= RESID_ROT), re[ok].max()
    assert np.all(sols[ok] >= model.q_min) and np.all(sols[ok] <= model.q_max)


def at_reach_boundary(model, q):
    """Arm stretched or folded (|sin q3| < 1e-6): NaN rows are allowed there (the issue).

    Measured: with q3 = 0 *and* the wrist within 1e-10..1e-6 of singular, q6's rounding
    error (~1e-16 / |sin q5|) moves the wrist-1 origin by up to d5 * 1e-6 and can push it
    just out of the stretched arm's reach, so every row is NaN.
    """
    return bool(urctl.singularity_factors(model, q).elbow_sin < 1e-6)


def random_q(seed, n, lim=2 * math.pi):
    return np.random.default_rng(seed).uniform(-lim, lim, (n, 6))


def shoulder_q1(model, T):
    """Independent q1 of the two shoulder branches: p5 = p - d6 z, q1 = atan2 + pi/2 +- acos."""
    p5 = T[:3, 3] - model.d[5] * T[:3, 2]
    r = math.hypot(p5[0], p5[1])
    psi = math.atan2(p5[1], p5[0])
    phi = math.acos(min(1.0, model.d[3] / r))
    return psi + phi + math.pi / 2, psi - phi + math.pi / 2


@pytest.fixture(params=urctl.MODEL_NAMES)
def model(request):
    return urctl.model(request.param)


@pytest.fixture(params=["fast", "numpy"])
def path(request, monkeypatch):
    if request.param == "fast" and not _fast.available():
        pytest.skip("numba not installed")
    if request.param == "numpy":
        monkeypatch.setattr(_fast, "available", lambda: False)
    return request.param


def test_tolerance_constants_match_the_brief():
    assert IK_CHECK_TOL_M <= RESID_M and IK_CHECK_TOL_ROT <= RESID_ROT
    # The compiled kernels keep copies of the constants; they must stay equal.
    assert _fast._CHECK_TOL_M == IK_CHECK_TOL_M
    assert _fast._CHECK_TOL_ROT == IK_CHECK_TOL_ROT
    assert _fast._WRIST_SINGULAR_SIN == WRIST_SINGULAR_SIN
    assert _fast._ORTHO_TOL == se3.ORTHONORMAL_TOL
    assert _fast._CLIP_SLACK == ik_module._CLIP_SLACK


# --- random configurations on every model ------------------------------------------


def test_original_configuration_is_among_the_solutions(model, path):
    q = random_q(urctl.MODEL_NAMES.index(model.name), 400)
    q = q[urctl.singularity_measure(model, q) >= MIN_MEASURE]
    T = urctl.fk(model, q)
    sols = urctl.ik(model, T)
    assert sols.shape == (len(q), 8, 6)
    assert_rows_pass_fk(model, T, sols)
    best = ang_dist(sols, q[:, None, :]).min(axis=-1)
    assert np.all(best <= RECOVER_RAD), (best.max(), q[np.argmax(best)])


@given(model_names, joint_space)
def test_ik_property_whole_joint_space(name, q):
    m = urctl.model(name)
    T = urctl.fk(m, q)
    sols = urctl.ik(m, T, q)  # q as reference: the wrist-singular rule keeps q6 = q[5]
    assert sols.shape == (8, 6)
    assert_rows_pass_fk(m, T, sols)
    if not at_reach_boundary(m, q):
        assert finite_rows(sols).any(), "a pose made by FK must have a solution"
    if urctl.singularity_measure(m, q) >= MIN_MEASURE:
        assert ang_dist(sols, q).min() <= RECOVER_RAD


@pytest.fixture(scope="module")
def ur_analytic_ik():
    return pytest.importorskip("ur_analytic_ik")


def test_peer_fk_uses_the_same_frames(model, ur_analytic_ik):
    peer = getattr(ur_analytic_ik, model.name)
    for q in random_q(1, 20):
        # Same published DH table, same base/tool0: agreement to rounding (1e-12 m).
        np.testing.assert_allclose(
            peer.forward_kinematics(*q), urctl.fk(model, q), rtol=0, atol=1e-12
        )


def test_solution_set_equals_peer_solutions(model, ur_analytic_ik):
    """The brute-force/peer check: same number of solutions, and the same solutions."""
    peer = getattr(ur_analytic_ik, model.name)
    q = random_q(100 + urctl.MODEL_NAMES.index(model.name), 150, lim=math.pi)
    q = q[urctl.singularity_measure(model, q) >= MIN_MEASURE]
    counts = []
    for qk in q:
        T = urctl.fk(model, qk)
        ours = urctl.ik(model, T)
        ours = ours[finite_rows(ours)]
        theirs = np.array(peer.inverse_kinematics(np.ascontiguousarray(T))).reshape(-1, 6)
        # Distinct branches are >= ~1e-3 rad apart here; 1e-7 rad matches the same branch
        # computed by two implementations (each accurate to < 1e-11).
        assert len(ours) == len(theirs), (qk, len(ours), len(theirs))
        for row in theirs:
            assert ang_dist(ours, row).min() <= 1e-7
        for row in ours:
            assert ang_dist(theirs, row).min() <= 1e-7
        counts.append(len(ours))
    # The sample covers poses with fewer than 8 solutions too (one shoulder branch out of
    # reach), not only the easy case.
    assert len(set(counts)) >= 2, counts


# --- branch slots --------------------------------------------------------------------


def test_slot_branches_decoding():
    assert [slot_branches(k) for k in range(8)] == [
        (s, w, e) for s in (0, 1) for w in (0, 1) for e in (0, 1)
    ]
    for bad in (8, -1):
        with pytest.raises(InvalidInputError):
            slot_branches(bad)


@given(model_names, joint_space)
def test_branch_slots_are_fixed(name, q):
    m = urctl.model(name)
    T = urctl.fk(m, q)
    sols = urctl.ik(m, T)
    q1_branch = shoulder_q1(m, T)
    for k in range(8):
        if not finite_rows(sols[k]):
            continue
        shoulder, wrist, elbow = slot_branches(k)
        # Wrist bit: q5 = +acos / -acos, i.e. q5 in [0, pi] / [-pi, 0] (never shifted by
        # 2 pi inside +-2 pi limits, since the kernels keep q5 in [-pi, pi]).
        assert (sols[k, 4] >= 0.0) if wrist == 0 else (sols[k, 4] <= 0.0)
        # Elbow bit: q3 = +acos / -acos.
        assert (sols[k, 2] >= 0.0) if elbow == 0 else (sols[k, 2] <= 0.0)
        # Shoulder bit: q1 = psi + pi/2 + acos(d4/r) / - acos(...). 1e-9 rad: atan2 and
        # acos of well-scaled values, away from r == d4 (where both branches merge).
        assert (
            abs(wrap(sols[k, 0] - q1_branch[shoulder])) <= 1e-9
            or abs(wrap(q1_branch[0] - q1_branch[1])) <= 1e-6
        )


def test_original_configuration_sits_in_its_own_slot(model):
    q = random_q(5, 200, lim=math.pi)
    q = q[urctl.singularity_measure(model, q) >= 1e-2]
    for qk in q:
        T = urctl.fk(model, qk)
        sols = urctl.ik(model, T)
        wrist = int(wrap(qk[4]) < 0)
        elbow = int(wrap(qk[2]) < 0)
        q1a, q1b = shoulder_q1(model, T)
        shoulder = int(abs(wrap(qk[0] - q1a)) > abs(wrap(qk[0] - q1b)))
        slot = 4 * shoulder + 2 * wrist + elbow
        assert ang_dist(sols[slot], qk) <= RECOVER_RAD, (qk, slot)


# --- near singularities and at the workspace boundary --------------------------------


@st.composite
def near_singular(draw):
    """Configurations with one joint within 1e-12..1e-6 of a singular value."""
    q = draw(joint_space)
    kind = draw(st.sampled_from(["wrist0", "wristpi", "elbow0", "elbowpi"]))
    eps = draw(st.sampled_from([0.0, 1e-12, 1e-10, 1e-9, 1e-8, 1e-6])) * draw(
        st.sampled_from([-1.0, 1.0])
    )
    if kind == "wrist0":
        q[4] = eps
    elif kind == "wristpi":
        q[4] = math.pi - eps
    elif kind == "elbow0":
        q[2] = eps
    else:
        q[2] = math.pi - abs(eps)
    return q


@given(model_names, near_singular())
def test_near_singular_rows_pass_fk(name, q):
    m = urctl.model(name)
    T = urctl.fk(m, q)
    sols = urctl.ik(m, T, q)
    assert_rows_pass_fk(m, T, sols)
    if not at_reach_boundary(m, q):
        assert finite_rows(sols).any()


@pytest.mark.parametrize("q5", [1e-9, -1e-9, 1e-8, 1e-6, -1e-6, math.pi - 1e-9])
def test_near_wrist_singularity_keeps_a_solution(model, path, q5):
    """Regression: q5 came from acos(arg5), which near arg5 = +-1 loses half the digits
    (q5 = 1e-9 came out as 0, the FK check then rejected every row: no solution at all
    for ~4 % of such poses). Now q5 = atan2(|sin q5| from R, arg5)."""
    q = random_q(17, 100, lim=math.pi)
    q[:, 4] = q5
    T = urctl.fk(model, q)
    sols = urctl.ik(model, T)
    assert_rows_pass_fk(model, T, sols)
    assert finite_rows(sols).any(axis=-1).all()
    # The original configuration, up to the near-singular amplification: q6's error is
    # ~1e-16 / |sin q5| (1e-7 at 1e-9), q4 absorbs it; 1e-4 rad bounds it with margin.
    best = ang_dist(sols, q[:, None, :]).min(axis=-1)
    assert np.all(best <= 1e-4)


@pytest.mark.parametrize("q5", [0.0, 1e-12, -1e-12, 5e-11, math.pi])
def test_wrist_singular_rule_keeps_reference_q6(model, path, q5):
    """|sin q5| < WRIST_SINGULAR_SIN: q6 = q_ref[5] where the wrist is reachable with it,
    else the nearest of 16 evenly spaced values around it; q2..q4 follow."""
    rng = np.random.default_rng(23)
    step = 2 * math.pi / 16
    for qk in random_q(29, 40, lim=math.pi):
        qk[4] = q5
        T = urctl.fk(model, qk)
        # With the true configuration as reference, it is recovered exactly.
        sols = urctl.ik(model, T, qk)
        assert_rows_pass_fk(model, T, sols)
        singular = finite_rows(sols) & (np.abs(np.sin(sols[:, 4])) < WRIST_SINGULAR_SIN)
        assert singular.any()
        # Every singular row's q6 is the reference's plus a multiple of 2 pi / 16 (1e-12 rad:
        # the multiple is added in float64), and the reference's own q6 appears (it reaches).
        k = wrap(sols[singular, 5] - qk[5]) / step
        np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-12)
        assert np.any(np.abs(wrap(sols[singular, 5] - qk[5])) <= 1e-15)
        # 1e-8 rad: with q6 given, the rest is the regular planar problem (rounding only).
        assert ang_dist(sols, qk).min() <= RECOVER_RAD
        # Another reference q6: the same rule around it.
        ref = qk.copy()
        ref[5] = qk[5] + rng.uniform(-0.05, 0.05)
        sols = urctl.ik(model, T, ref)
        assert_rows_pass_fk(model, T, sols)
        singular = finite_rows(sols) & (np.abs(np.sin(sols[:, 4])) < WRIST_SINGULAR_SIN)
        k = wrap(sols[singular, 5] - ref[5]) / step
        np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-12)


@pytest.mark.parametrize("q3", [0.0, 1e-12, -1e-12, 1e-9, 1e-6])
def test_stretched_arm_workspace_boundary(model, path, q3):
    q = random_q(31, 100, lim=math.pi)
    q[:, 2] = q3
    T = urctl.fk(model, q)
    sols = urctl.ik(model, T, q)
    assert_rows_pass_fk(model, T, sols)
    best = ang_dist(sols, q[:, None, :]).min(axis=-1)
    assert np.all(best <= RECOVER_BOUNDARY_RAD), best.max()


def test_folded_arm_and_shoulder_singularity(model, path):
    q = random_q(37, 200, lim=math.pi)
    q[:100, 2] = math.pi  # folded elbow
    # Shoulder singular: wrist centre on joint 1's axis (a2 c2 + a3 c23 + d5 s234 = 0).
    a2, a3, d5 = model.a[1], model.a[2], model.d[4]
    x = -(a2 * np.cos(q[100:, 1]) + a3 * np.cos(q[100:, 1] + q[100:, 2])) / d5
    q[100:, 3] = np.where(np.abs(x) < 1, np.arcsin(np.clip(x, -1, 1)), 0) - q[100:, 1] - q[100:, 2]
    T = urctl.fk(model, q)
    sols = urctl.ik(model, T, q)
    assert_rows_pass_fk(model, T, sols)
    assert finite_rows(sols).any(axis=-1).all()


# --- unreachable poses ---------------------------------------------------------------


@pytest.mark.parametrize(
    "vec",
    [[2.5, 0.0, 0.4, 0.0, math.pi, 0.0], [0.0, 0.0, 0.3, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 1, 0, 0]],
    ids=["far", "on-base-axis", "above"],
)
def test_unreachable_pose(path, vec):
    m = urctl.model("ur5")
    T = se3.pose_from_vector(vec)
    assert np.isnan(urctl.ik(m, T)).all()
    with pytest.raises(UnreachablePoseError) as exc:
        urctl.select_ik(m, T, np.zeros(6))
    assert exc.value.distance_out_of_reach_m > 0
    assert "no IK solution" in str(exc.value)


def test_orientation_unreachable_pose_reports_a_positive_distance():
    m = urctl.model("ur5")
    # Stretched-arm pose (q3 = 0) with the tool turned by ~0.3 rad about its own origin.
    T = se3.pose_from_vector([0.702900, -0.246728, -0.471166, 2.260344, -0.434024, 0.631944])
    assert np.isnan(urctl.ik(m, T)).all()
    with pytest.raises(UnreachablePoseError) as exc:
        urctl.select_ik(m, T, np.zeros(6))
    assert exc.value.distance_out_of_reach_m > 0


def test_unreachable_distance_is_about_right():
    m = urctl.model("ur5")
    # Straight out along x at the shoulder's height, tool pointing outwards: the wrist
    # centre is ~2.5 m from the shoulder, the arm reaches |a2| + |a3| + d5 ~ 0.91 m.
    T = se3.pose_from_vector([2.5, 0.0, m.d[0], 0.0, math.pi / 2, 0.0])
    with pytest.raises(UnreachablePoseError) as exc:
        urctl.select_ik(m, T, np.zeros(6))
    # Within 10 cm of the straight-line estimate (the report ignores the d4/d6 offsets).
    assert exc.value.distance_out_of_reach_m == pytest.approx(2.5 - m.d[5] - 0.91, abs=0.1)


def test_batch_mixes_reachable_and_unreachable(path):
    m = urctl.model("ur5")
    good = urctl.fk(m, np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2]))
    bad = se3.pose_from_vector([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    sols = urctl.ik(m, np.stack([good, bad, good]))
    assert finite_rows(sols[0]).any() and finite_rows(sols[2]).any()
    assert np.isnan(sols[1]).all()


# --- batching, paths, limits ---------------------------------------------------------


def test_batch_equals_per_pose(model, path):
    n = 300 if path == "fast" else 60  # >= 256: the parallel kernel; numpy is slower
    q = random_q(41, n)
    q[:20, 4] = 0.0  # include wrist-singular poses
    q[20:40, 2] = 0.0  # and stretched arms
    T = urctl.fk(model, q)
    batch = urctl.ik(model, T, q)
    single = np.stack([urctl.ik(model, T[k], q[k]) for k in range(len(q))])
    np.testing.assert_array_equal(batch, single)  # same kernel per pose: bit-identical
    assert batch.shape == (n, 8, 6)
    nested = urctl.ik(model, T[:6].reshape(2, 3, 4, 4), q[:6].reshape(2, 3, 6))
    assert nested.shape == (2, 3, 8, 6)
    np.testing.assert_array_equal(nested.reshape(6, 8, 6), batch[:6])


def test_numba_and_numpy_paths_agree(model, monkeypatch):
    if not _fast.available():
        pytest.skip("numba not installed")
    q = random_q(43, 300)
    q[:30, 4] = 1e-8
    q[30:60, 2] = 1e-12
    q[60:90, 4] = 0.0
    T = urctl.fk(model, q)
    fast = urctl.ik(model, T, q)
    fast_single = urctl.ik(model, T[100], q[100])  # a regular pose
    monkeypatch.setattr(_fast, "available", lambda: False)
    slow = urctl.ik(model, T, q)
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(slow))
    # Same formulas in a different order; near-singular rows amplify the rounding
    # difference (q6 ~ 1e-16 / sin q5 = 1e-8 at q5 = 1e-8; q3 ~ sqrt(eps) at q3 ~ 0).
    ok = finite_rows(fast)
    regular = np.arange(len(q)) >= 90
    np.testing.assert_allclose(fast[regular], slow[regular], rtol=0, atol=1e-10)
    assert np.max(np.abs(wrap(fast[ok] - slow[ok]))) <= 1e-6
    np.testing.assert_allclose(fast_single, slow[100], rtol=0, atol=1e-10)


@pytest.mark.parametrize("window", [(0.0, 2 * math.pi), (-2 * math.pi, 0.0)], ids=["up", "down"])
def test_angles_inside_narrow_joint_limits(path, window):
    """Angles come back shifted by 2 pi into the limits (up or down), or the row is NaN."""
    base = urctl.model("ur5")
    m = dataclasses.replace(base, q_min=np.full(6, window[0]), q_max=np.full(6, window[1]))
    assert m.is_nominal_ur_geometry
    q = random_q(47, 100, lim=math.pi)
    T = urctl.fk(base, q)
    wide = urctl.ik(base, T)
    narrow = urctl.ik(m, T)
    assert_rows_pass_fk(m, T, narrow)
    ok = finite_rows(wide)
    # Same rows exist (every angle has a 2 pi equivalent in the 2 pi window), shifted.
    np.testing.assert_array_equal(finite_rows(narrow), ok)
    np.testing.assert_allclose(wrap(narrow[ok] - wide[ok]), 0.0, rtol=0, atol=1e-12)
    # A limit no 2 pi shift can satisfy removes the row.
    tight = dataclasses.replace(base, q_min=np.full(6, -0.5), q_max=np.full(6, 0.5))
    sols = urctl.ik(tight, T)
    inside = np.all(np.abs(wrap(wide)) <= 0.5, axis=-1)
    np.testing.assert_array_equal(finite_rows(sols), inside & ok)
    assert_rows_pass_fk(tight, T, sols)  # a removed row is NaN in every joint


@pytest.mark.parametrize("q6", [-2.5, 2.5])
def test_a_joint_no_2pi_shift_brings_inside_removes_its_row(path, q6):
    """Limits [-1, 1] on every joint and q6 = +-2.5: q6 -+ pi would be inside but the only
    equivalent angles are q6 +- 2 pi, outside; so that configuration's row is removed (the
    others too: none of them is inside [-1, 1])."""
    base = urctl.model("ur5")
    m = dataclasses.replace(base, q_min=np.full(6, -1.0), q_max=np.full(6, 1.0))
    q = np.array([0.3, -0.8, 0.9, -0.7, 0.5, q6])
    T = urctl.fk(base, q)
    sols = urctl.ik(m, T, q)
    assert_rows_pass_fk(m, T, sols)  # every returned row inside the limits
    assert not finite_rows(sols).any()
    q_in = q.copy()
    q_in[5] = 0.5
    assert finite_rows(urctl.ik(m, urctl.fk(base, q_in), q_in)).any()  # the case is sharp


def test_check_false_returns_the_same_for_valid_poses(path):
    """On exact poses of the nominal geometry every closed-form row is right: the check
    removes nothing (no false rejections). The tests below show what it does remove."""
    m = urctl.model("ur10e")
    q = random_q(53, 50, lim=math.pi)
    T = urctl.fk(m, q)
    np.testing.assert_array_equal(urctl.ik(m, T, check=False), urctl.ik(m, T))


def _residuals(model, T, sols):
    ok = finite_rows(sols)
    Tq = urctl.fk(model, np.where(ok[..., None], sols, 0.0))
    return (
        ok,
        se3.position_error(Tq, T[..., None, :, :]),
        se3.rotation_error(Tq, T[..., None, :, :]),
    )


@pytest.mark.parametrize("skew", [3e-7, 3e-9])
@pytest.mark.parametrize("single", [False, True], ids=["batch", "one-pose"])
def test_check_removes_rows_that_miss_a_nearly_orthonormal_pose(path, single, skew):
    """A rotation 3e-7 off orthonormal passes validation (tolerance 1e-6) but no joint
    configuration reaches it: the unchecked closed form still fills rows, each 3e-7 off
    (300x the check's 1e-9), and the check must remove every one. Regular and near-singular
    configurations (wrist and elbow within 1e-7 of singular), both kernels. At 3e-9 the rows'
    position is still within 1e-9 (measured <= 4.1e-10): the rotation test alone removes them."""
    m = urctl.model("ur5e")
    q = random_q(59, 30, lim=math.pi)
    q[:10, 4] = 1e-7
    q[10:20, 2] = 1e-7
    T = urctl.fk(m, q)
    T[:, :3, 0] *= 1.0 + skew
    if single:
        unchecked = np.stack([urctl.ik(m, T[k], q[k], check=False) for k in range(len(q))])
        checked = np.stack([urctl.ik(m, T[k], q[k]) for k in range(len(q))])
    else:
        unchecked = urctl.ik(m, T, q, check=False)
        checked = urctl.ik(m, T, q)
    ok, pe, re = _residuals(m, T, unchecked)
    assert ok.any(axis=-1).all()  # the closed form answers every pose...
    assert np.all((pe[ok] > IK_CHECK_TOL_M) | (re[ok] > IK_CHECK_TOL_ROT))  # ...wrongly
    if skew < 1e-8:
        assert np.all(pe[ok] <= IK_CHECK_TOL_M) and np.all(re[ok] > IK_CHECK_TOL_ROT)
    assert np.isnan(checked).all()
    # A 1e-13 perturbation (rounding level) keeps the rows: the check is not blanket.
    T2 = urctl.fk(m, q)
    T2[:, :3, 0] *= 1.0 + 1e-13
    assert finite_rows(urctl.ik(m, T2, q)).any(axis=-1).all()


def test_calibrated_model_rows_all_converge_near_singularities():
    """On a calibrated model (closed-form seeds continued onto the exact FK, see
    kinematics/_calibrated.py) seeds near a wrist or elbow singularity all converge: the
    unchecked rows already pass the FK check, and the configuration is among them (the
    Newton-only refinement this replaced left 32 rows of these 60 poses up to 1.6 m off)."""
    from test_models import calibrated_ur5

    cal = calibrated_ur5()
    rng = np.random.default_rng(3)
    q = rng.uniform(-math.pi, math.pi, (60, 6))
    q[:30, 4] = rng.uniform(-1e-3, 1e-3, 30)
    q[30:, 2] = rng.uniform(-1e-3, 1e-3, 30)
    T = urctl.fk(cal, q)
    unchecked = urctl.ik(cal, T, q, check=False)
    checked = urctl.ik(cal, T, q)
    ok, pe, re = _residuals(cal, T, unchecked)
    assert not np.any(ok & ((pe > IK_CHECK_TOL_M) | (re > IK_CHECK_TOL_ROT)))
    np.testing.assert_array_equal(finite_rows(checked), ok)
    assert_rows_pass_fk(cal, T, checked)
    # 1e-6 rad: near these singularities rounding (1e-16) over |sin q| >= 1e-6 stays < 1e-9.
    assert np.all(np.min(ang_dist(checked, q[:, None]), axis=-1) < 1e-6)


# --- the numpy path's helpers, at their exact boundaries -------------------------------


def test_acos_branch_slack_is_inclusive_and_clipped():
    """|x| up to 1 + _CLIP_SLACK is rounding (clipped, acos of +-1); beyond it, no solution."""
    slack = ik_module._CLIP_SLACK
    x = np.array([1.0 + slack, -1.0 - slack, -1.0 - 1e-12, 1.0 + 2 * slack, 0.5])
    with np.errstate(invalid="ignore"):
        got = ik_module._acos_branch(x)
    np.testing.assert_array_equal(got[:3], [0.0, math.pi, math.pi])
    assert np.isnan(got[3]) and got[4] == pytest.approx(math.acos(0.5), abs=1e-15)


def test_wrap_maps_onto_minus_pi_exclusive_to_pi_inclusive():
    """(-pi, pi]: pi and -pi (where x + pi is exactly 0 or 2 pi) both come out as +pi."""
    got = ik_module._wrap(np.array([math.pi, -math.pi, 3 * math.pi, 0.25]))
    np.testing.assert_array_equal(got[:2], [math.pi, math.pi])
    assert got[2] == pytest.approx(math.pi, abs=1e-15) and got[3] == pytest.approx(0.25, abs=1e-15)


def test_into_limits_at_the_exact_limits():
    """Angles on a limit are inside (not shifted, not removed); a 2 pi shift that lands
    exactly on a limit is taken; shifts go both ways; a row is removed only if one of its
    own joints cannot be brought inside."""
    lim = ik_module._into_limits
    two_pi = 2.0 * math.pi
    lo, hi = np.full(6, -two_pi), np.zeros(6)  # [-2 pi, 0]: needs the -2 pi shift
    q = np.array([[0.0, -two_pi, 1.0, -0.5, 0.5, -1.0]])
    np.testing.assert_array_equal(
        lim(q, lo, hi), [[0.0, -two_pi, 1.0 - two_pi, -0.5, 0.5 - two_pi, -1.0]]
    )
    lo, hi = np.zeros(6), np.full(6, two_pi)  # [0, 2 pi]: the +2 pi shift
    q = np.array([[-two_pi, 2 * two_pi, 0.0, two_pi, -1.0, 1.0]])
    np.testing.assert_array_equal(lim(q, lo, hi), [[0.0, two_pi, 0.0, two_pi, two_pi - 1.0, 1.0]])
    lo, hi = np.full(6, -0.5), np.full(6, 0.5)  # no shift fits: only that row goes
    q = np.array([[[0.5, -0.5, 0.0, 0.1, -0.1, 0.2], [0.0, 0.0, 0.0, 0.0, 0.0, 0.9]]])
    out = lim(q, lo, hi)  # (1 pose, 2 rows, 6): the row axis is not the first or the last
    np.testing.assert_array_equal(out[0, 0], q[0, 0])
    assert np.isnan(out[0, 1]).all()


def test_newton_survives_an_exactly_singular_jacobian():
    """A seed at q = 0 (elbow stretched, wrist singular: J is exactly singular) does not
    break the batched solve (J^T J is regularised by 1e-14); the good seed next to it
    converges (1e-9 rad: the FK check's tolerance)."""
    from urctl.kinematics import _calibrated

    m = urctl.model("ur5")
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    seeds = np.stack([q + 1e-3, np.zeros(6)])
    T = np.broadcast_to(urctl.fk(m, q), (2, 4, 4))
    out, r = _calibrated.newton(m, T, seeds)
    np.testing.assert_allclose(out[0], q, atol=1e-9)
    assert r[0] < 1e-12


def test_arguments_by_name_and_check_by_keyword_only(path):
    m = urctl.model("ur5")
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    T = urctl.fk(m, q)
    sols = urctl.ik(model=m, T_base_tool0=T, q_ref=q)
    assert ang_dist(sols, q).min() <= RECOVER_RAD
    with pytest.raises(TypeError):
        urctl.ik(m, T, q, False)  # check is keyword-only: a stray positional is an error


def test_a_pose_given_as_nested_lists(path):
    m = urctl.model("ur5")
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    T = urctl.fk(m, q)
    np.testing.assert_array_equal(urctl.ik(m, T.tolist()), urctl.ik(m, T))
    np.testing.assert_array_equal(urctl.ik(m, [T.tolist()]), urctl.ik(m, T[None]))


@pytest.mark.parametrize(
    "window", [None, (0.0, 2 * math.pi), (-2 * math.pi, 0.0)], ids=["wide", "up", "down"]
)
@pytest.mark.parametrize("single", [True, False], ids=["one-pose", "batch"])
def test_wrist_singular_without_reference_keeps_q6_zero(path, single, window):
    """No q_ref: the singular rule's reference q6 is 0 (documented default). An angle exactly
    on a joint limit (q6 = 0 with limits [0, 2 pi] or [-2 pi, 0]) is inside: not shifted."""
    m = urctl.model("ur5e")
    if window is not None:
        m = dataclasses.replace(m, q_min=np.full(6, window[0]), q_max=np.full(6, window[1]))
    step = 2 * math.pi / 16
    for qk in random_q(61, 10, lim=math.pi):
        qk[4] = 0.0
        T = urctl.fk(m, qk)
        sols = urctl.ik(m, T) if single else urctl.ik(m, T[None])[0]
        singular = finite_rows(sols) & (np.abs(np.sin(sols[:, 4])) < WRIST_SINGULAR_SIN)
        assert singular.any()
        k = wrap(sols[singular, 5]) / step
        np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-12)  # around 0, not 1
        assert np.any(np.abs(sols[singular, 5]) <= 1e-15) or np.all(np.abs(k) >= 1)
        if window is not None:  # q6 = 0 exactly, on the limit: kept (not 0 +- 2 pi)
            assert np.all(np.abs(sols[singular, 5]) < 2 * math.pi - 1e-9)


# --- bad input ------------------------------------------------------------------------


def _pose():
    return urctl.fk(urctl.model("ur5"), np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2]))


def _mutated(i, j, value):
    T = _pose()
    T[i, j] = value
    return T


def _reflected():
    T = _pose()
    T[:3, 0] *= -1
    return T


@pytest.mark.parametrize(
    ("T", "pattern"),
    [
        (_mutated(0, 3, np.nan), "NaN or infinity"),
        (_mutated(1, 1, np.inf), "NaN or infinity"),
        (_mutated(0, 0, 0.9), "orthonormal"),
        (_reflected(), "reflection"),
        (_mutated(3, 2, 1.0), "last row"),
        (np.eye(3), "shape"),
        (np.eye(4)[:3], "shape"),
        (np.zeros(6), "shape"),
    ],
    ids=["nan", "inf", "non-orthonormal", "reflection", "last-row", "3x3", "3x4", "vector"],
)
@pytest.mark.parametrize("batched", [False, True])
def test_bad_pose_raises_invalid_pose_error(path, T, pattern, batched):
    m = urctl.model("ur5")
    if batched and T.shape == (4, 4):
        T = np.stack([_pose(), T])
    with pytest.raises(InvalidPoseError, match=pattern) as exc:
        urctl.ik(m, T)
    assert "T_base_tool0" in str(exc.value)


def test_bad_pose_in_a_batch_names_its_index():
    if not _fast.available():
        pytest.skip("the index is reported by the compiled batch kernel")
    T = np.stack([_pose(), _pose(), _mutated(0, 0, np.nan)])
    with pytest.raises(InvalidPoseError, match="pose 2 of the batch"):
        urctl.ik(urctl.model("ur5"), T)
    with pytest.raises(InvalidPoseError, match="pose 1 of the batch"):
        urctl.ik(urctl.model("ur5"), T[1:])
    # A batch of one is just "the pose" (no index).
    with pytest.raises(InvalidPoseError) as exc:
        urctl.ik(urctl.model("ur5"), T[2:])
    assert "of the batch" not in str(exc.value) and "NaN or infinity" in str(exc.value)


@pytest.mark.parametrize(
    "q_ref", [np.zeros(5), [0, 0, 0, 0, 0, np.nan]], ids=["five-joints", "nan"]
)
def test_bad_reference_raises(path, q_ref):
    """Regression: the single-pose fast path indexed q_ref[..., 5] and raised IndexError."""
    with pytest.raises(InvalidInputError, match="q_ref"):
        urctl.ik(urctl.model("ur5"), _pose(), q_ref)


def test_calibrated_model_rejects_bad_pose():
    m = urctl.from_dh("ur5", d=urctl.model("ur5").d + 1e-3)
    with pytest.raises(InvalidPoseError, match="orthonormal"):
        urctl.ik(m, _mutated(0, 0, 0.9))


def test_home_pose_example():
    m = urctl.model("ur5")
    home = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    sols = urctl.ik(m, urctl.fk(m, home))
    assert ang_dist(sols, home).min() <= RECOVER_RAD
    assert finite_rows(sols).sum() == 8
