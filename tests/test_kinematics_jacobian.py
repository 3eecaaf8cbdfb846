"""Space and body Jacobians against central differences of FK; singularity measures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import urctl
from urctl import se3

joint_space = arrays(np.float64, 6, elements=st.floats(-2 * math.pi, 2 * math.pi))
models = st.sampled_from(urctl.MODEL_NAMES).map(urctl.model)

#: Finite-difference step (rad). Central differences err by ~h^2/6 * |third derivative|;
#: FK's third derivatives are bounded by the arm's reach (< 2 m for a UR20), so the
#: truncation error is < 2 * 1e-10 / 6 ~ 3e-11, and rounding adds eps * |T| / h ~ 2e-16 *
#: 2 / 1e-5 ~ 4e-11.
H = 1e-5
#: Tolerance for Jacobian entries vs. central differences: the two errors above, ~1e-10,
#: times a safety factor of 10.
FD_TOL = 1e-9


def body_jacobian_fd(model, q):
    """Column i: (log(T^-1 T(q + h e_i)) - log(T^-1 T(q - h e_i))) / 2h, a body twist [v; w]."""
    T_inv = se3.inverse(urctl.fk(model, q))
    cols = []
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = H
        plus = se3.se3_log(T_inv @ urctl.fk(model, q + dq))
        minus = se3.se3_log(T_inv @ urctl.fk(model, q - dq))
        cols.append((plus - minus) / (2 * H))
    return np.stack(cols, axis=-1)


def space_jacobian_fd(model, q):
    """Column i: (log(T(q + h e_i) T^-1) - log(T(q - h e_i) T^-1)) / 2h, a spatial twist."""
    T_inv = se3.inverse(urctl.fk(model, q))
    cols = []
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = H
        plus = se3.se3_log(urctl.fk(model, q + dq) @ T_inv)
        minus = se3.se3_log(urctl.fk(model, q - dq) @ T_inv)
        cols.append((plus - minus) / (2 * H))
    return np.stack(cols, axis=-1)


@given(models, joint_space)
def test_body_jacobian_matches_central_differences(model, q):
    np.testing.assert_allclose(
        urctl.jacobian_body(model, q), body_jacobian_fd(model, q), rtol=0, atol=FD_TOL
    )


@given(models, joint_space)
def test_space_jacobian_matches_central_differences(model, q):
    np.testing.assert_allclose(
        urctl.jacobian_space(model, q), space_jacobian_fd(model, q), rtol=0, atol=FD_TOL
    )


@given(models, joint_space)
def test_body_is_adjoint_of_space(model, q):
    Js = urctl.jacobian_space(model, q)
    Jb = urctl.jacobian_body(model, q)
    T = urctl.fk(model, q)
    # Products of O(1 m) entries: rounding only.
    np.testing.assert_allclose(Jb, se3.adjoint(se3.inverse(T)) @ Js, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Js, se3.adjoint(T) @ Jb, rtol=0, atol=1e-12)


def test_body_jacobian_in_tcp_frame():
    m = urctl.model("ur5")
    q = np.array([0.2, -1.4, 1.3, -0.8, 1.1, 0.4])
    T_tool0_tcp = se3.pose_from_vector([0.0, 0.02, 0.16, 0.0, 0.0, 0.3])
    Jb_tcp = urctl.jacobian_body(m, q, T_tool0_tcp=T_tool0_tcp)
    Jb = urctl.jacobian_body(m, q)
    # The tcp body twist is the tool0 body twist seen from the tcp: Ad(T_tcp_tool0).
    expected = se3.adjoint(se3.inverse(T_tool0_tcp)) @ Jb
    np.testing.assert_allclose(Jb_tcp, expected, rtol=0, atol=1e-12)  # rounding only


def test_jacobian_batches():
    m = urctl.model("ur3e")
    rng = np.random.default_rng(4)
    q = rng.uniform(-math.pi, math.pi, (2, 3, 6))
    Js = urctl.jacobian_space(m, q)
    Jb = urctl.jacobian_body(m, q)
    assert Js.shape == Jb.shape == (2, 3, 6, 6)
    np.testing.assert_array_equal(Js[1, 2], urctl.jacobian_space(m, q[1, 2]))
    np.testing.assert_allclose(Jb[0, 1], urctl.jacobian_body(m, q[0, 1]), rtol=0, atol=1e-15)
    assert urctl.manipulability(m, q).shape == (2, 3)
    assert urctl.singularity_measure(m, q).shape == (2, 3)


@given(models, joint_space)
def test_manipulability_is_det_and_factorises(model, q):
    """|det J| == |a2 a3 sin(q3) sin(q5)| * shoulder distance (UR's structure)."""
    w = urctl.manipulability(model, q)
    assert w == pytest.approx(abs(np.linalg.det(urctl.jacobian_body(model, q))), abs=1e-14)
    f = urctl.singularity_factors(model, q)
    a2, a3 = model.a[1], model.a[2]
    # Independent evaluation of the factors.
    q2, q3, q4, q5 = q[1], q[2], q[3], q[4]
    shoulder = abs(a2 * math.cos(q2) + a3 * math.cos(q2 + q3) + model.d[4] * math.sin(q2 + q3 + q4))
    assert f.shoulder_m == pytest.approx(shoulder, abs=1e-15)
    assert f.elbow_sin == pytest.approx(abs(math.sin(q3)), abs=1e-15)
    assert f.wrist_sin == pytest.approx(abs(math.sin(q5)), abs=1e-15)
    # det of a 6x6 with O(1) entries by LU: ~1e-15 absolute; the product is < 0.6 m^3.
    assert w == pytest.approx(abs(a2 * a3) * f.elbow_sin * f.wrist_sin * f.shoulder_m, abs=1e-13)


@given(models, joint_space)
def test_singularity_measure_in_unit_interval(model, q):
    s = urctl.singularity_measure(model, q)
    assert 0.0 <= s <= 1.0


@pytest.mark.parametrize("name", urctl.MODEL_NAMES)
@pytest.mark.parametrize(
    ("joint", "value"),
    [(4, 0.0), (4, 1e-9), (4, math.pi), (2, 0.0), (2, 1e-9), (2, -math.pi)],
    ids=["q5=0", "q5=1e-9", "q5=pi", "q3=0", "q3=1e-9", "q3=-pi"],
)
def test_singularity_measure_vanishes_at_wrist_and_elbow_singularities(name, joint, value):
    m = urctl.model(name)
    q = np.array([0.3, -1.0, 1.2, -0.7, 0.8, 0.1])
    q[joint] = value
    # |sin(value)| <= 1e-9, and sin(pi) rounds to 1.2e-16.
    assert urctl.singularity_measure(m, q) <= 1e-9 + 1e-15
    assert urctl.manipulability(m, q) <= 1e-9  # |det J| shares the factor; J entries < 2 m


def test_singularity_measure_vanishes_at_shoulder_singularity():
    m = urctl.model("ur5")
    q = np.array([0.3, -math.pi / 2, 0.2, 0.0, 0.8, 0.1])  # upper arm vertical
    a2, a3, d5 = m.a[1], m.a[2], m.d[4]
    # Choose q4 so the wrist centre lies on joint 1's axis: a2 c2 + a3 c23 + d5 s234 = 0.
    x = -(a2 * math.cos(q[1]) + a3 * math.cos(q[1] + q[2])) / d5
    assert abs(x) < 1.0
    q[3] = math.asin(x) - q[1] - q[2]
    f = urctl.singularity_factors(m, q)
    assert f.shoulder_m <= 1e-15  # rounding of three O(0.4 m) terms
    assert urctl.singularity_measure(m, q) <= 1e-14
    # And the Jacobian really is rank deficient there.
    assert np.linalg.svd(urctl.jacobian_space(m, q), compute_uv=False)[-1] <= 1e-14


def test_singularity_measure_is_large_at_home():
    m = urctl.model("ur5")
    home = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    assert urctl.singularity_measure(m, home) > 0.1
