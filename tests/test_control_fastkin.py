"""The compiled per-step kernels of the control loop agree with the numpy kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import urctl
from urctl import se3
from urctl.control import _kernels
from urctl.control.fastkin import StepKinematics
from urctl.control.safety import SafetyConfig, table_clearance

pytestmark = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba not installed")

# Both paths do the same float64 arithmetic in a different order: they agree to a few ulps
# of the O(1) quantities involved; 1e-12 leaves margin for the 4x4 products.
TOL = 1e-12

joints = st.lists(st.floats(-2 * np.pi, 2 * np.pi), min_size=6, max_size=6).map(np.array)
vec6 = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).map(np.array)


def _pair(model_name: str = "ur5") -> tuple[StepKinematics, StepKinematics, SafetyConfig]:
    m = urctl.model(model_name)
    T_tcp = se3.pose_from_vector([0.01, -0.02, 0.15, 0.1, -0.2, 0.3])
    cfg = SafetyConfig(
        T_tool0_tcp=T_tcp, T_world_base=se3.pose_from_vector([0.1, 0.2, 0.3, 0.05, 0.1, 0.2])
    )
    fast = StepKinematics(m, T_tcp, cfg)
    slow = StepKinematics(m, T_tcp, cfg)
    slow.compiled = False
    return fast, slow, cfg


@settings(max_examples=60, deadline=None)
@given(q=joints, model_name=st.sampled_from(urctl.MODEL_NAMES))
def test_state_matches_numpy(q: np.ndarray, model_name: str) -> None:
    fast, slow, cfg = _pair(model_name)
    a, b = fast.state(q), slow.state(q)
    assert np.allclose(a.T_tcp, b.T_tcp, atol=TOL)
    assert np.allclose(a.J_body, b.J_body, atol=TOL)
    assert a.manipulability == pytest.approx(b.manipulability, abs=TOL)
    assert a.singularity == pytest.approx(b.singularity, abs=TOL)
    assert a.height == pytest.approx(b.height, abs=TOL)
    assert fast.clearance(q) == pytest.approx(float(table_clearance(fast.model, q, cfg)), abs=TOL)


@settings(max_examples=80, deadline=None)
@given(q=joints, x=vec6)
def test_error_twist_matches_se3_log(q: np.ndarray, x: np.ndarray) -> None:
    fast, _, _ = _pair()
    st_ = fast.state(q)
    G = se3.pose_from_vector(x * np.array([1, 1, 1, 3, 3, 3]))
    expected = se3.se3_log(se3.inverse(st_.T_tcp) @ G)
    # log is well conditioned except right at an angle of pi, where its axis flips sign;
    # 1e-9 is far below anything a controller notices.
    assert np.allclose(fast.error_twist(st_, G), expected, atol=1e-9)


def test_error_twist_near_pi_and_identity() -> None:
    fast, _, _ = _pair()
    st_ = fast.state(np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2]))
    for angle in (0.0, 1e-9, 1e-5, np.pi - 1e-6, np.pi):
        G = st_.T_tcp @ se3.pose_from_vector([0.01, 0.02, -0.03, 0.0, angle, 0.0])
        xi = fast.error_twist(st_, G)
        # exp(xi) must reproduce the relative pose; 1e-9 as above.
        assert np.allclose(se3.se3_exp(xi), se3.inverse(st_.T_tcp) @ G, atol=1e-9)


def test_body_jacobian_is_the_tcp_twist_map() -> None:
    """J_body columns are the TCP's body twist per joint rate: check with central differences."""
    fast, _, _ = _pair()
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    J = fast.state(q).J_body
    h = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        Tp, Tm = fast.state(q + dq).T_tcp, fast.state(q - dq).T_tcp
        col = (
            se3.se3_log(se3.inverse(fast.state(q).T_tcp) @ Tp)
            - se3.se3_log(se3.inverse(fast.state(q).T_tcp) @ Tm)
        ) / (2 * h)
        # central differences: O(h^2) ~ 1e-12 truncation plus ~1e-10 rounding (eps/h).
        assert np.allclose(J[:, i], col, atol=1e-7)
