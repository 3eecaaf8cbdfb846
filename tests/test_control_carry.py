"""A held object's carry limit (urctl.control.carry): the creep model that predicts its slip
(predicted_slip), on motions whose answer is known in closed form, and the level search."""

from __future__ import annotations

import numpy as np
import pytest

from urctl.control.carry import (
    CarryLimit,
    predicted_slip,
    search_level,
    sim_grip_creep_s,
    soft_contact_creep_s,
)
from urctl.errors import InvalidInputError
from urctl.kinematics.fk import fk
from urctl.models import model
from urctl.tools import GRIPPER

UR5 = model("ur5")


class _PanTurn:
    """The shoulder pan turning at a constant ``w`` (rad/s) for ``duration`` s from home."""

    def __init__(self, w: float, duration: float) -> None:
        self.w, self.duration = w, duration

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        q = np.broadcast_to(UR5.home, (*t.shape, 6)).copy()
        q[..., 0] += self.w * t
        qd = np.zeros_like(q)
        qd[..., 0] = self.w
        return q, qd, np.zeros_like(q)


@pytest.mark.parametrize("w", [0.5, 2.0])
def test_predicted_slip_of_a_pan_turn_is_the_centripetal_creep(w):
    T = GRIPPER.T_tool0_tcp
    turn = _PanTurn(w, 1.0)
    # the TCP circles the pan axis: Jdot qd = w^2 r towards the axis, constant in the TCP
    # frame (the tool turns with the pan); its component across the pads creeps
    T0 = fk(UR5, UR5.home) @ T
    r_vec = np.array([T0[0, 3], T0[1, 3], 0.0])
    inward_tcp = T0[:3, :3].T @ (-r_vec / np.linalg.norm(r_vec))
    across = np.linalg.norm(inward_tcp[1:]) * w * w * np.linalg.norm(r_vec)
    creep = sim_grip_creep_s()  # the simulated grip's (1.46 ms)
    if creep == 0.0:
        pytest.skip("the simulated grip's creep needs MuJoCo (the sim extra)")
    slip = predicted_slip(UR5, T, turn, CarryLimit(1.0, creep_s=creep))
    # the integral is a 2 ms sum of a constant: exact but for the FK differences (1e-6)
    assert slip == pytest.approx(creep * across * turn.duration, rel=1e-4)


def test_predicted_slip_along_the_closing_axis_counts_gravity():
    T = GRIPPER.T_tool0_tcp
    still = _PanTurn(0.0, 2.0)
    R = (fk(UR5, UR5.home) @ T)[:3, :3]
    g_x = (R.T @ np.array([0.0, 0.0, -9.81]))[0]
    slip = predicted_slip(UR5, T, still, CarryLimit(1.0, axial_creep_s=1e-4))
    # standing still: only the weight's component along the fingers' axis, 1e-4 s x
    # |g_x| x 2 s (exact sums of a constant; 1e-9 for round-off)
    assert slip == pytest.approx(1e-4 * abs(g_x) * 2.0, rel=1e-9, abs=1e-12)


def test_search_level_finds_the_fastest_level_within_the_budget():
    # a stand-in motion: its slip grows as sqrt(level) (the creep's rate times the time)
    def time_at(level):
        return level

    def slip(level):
        return 1e-3 * np.sqrt(level)

    got = search_level(64.0, 64.0, time_at, slip, 3e-3)
    # sqrt(level) <= 3 -> level <= 9: halving finds 8, bisection toward 16 gets nearer 9
    assert 8.0 <= got <= 9.0
    # nothing within the budget: the least slipping (the lowest level tried, 64 / 2^10)
    assert search_level(64.0, 64.0, time_at, slip, 1e-9) == pytest.approx(64.0 / 1024)


def test_soft_contact_creep_is_d_max_times_the_mixed_time_constant_over_two():
    pad, pad_imp = (0.003, 1.0), (0.95, 0.99, 0.001, 0.5, 2.0)
    default_ref, default_imp = (0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo's
    # the old soft cube: (0.003 + 0.02) / 2 = 0.0115 s, d_max (0.99 + 0.95) / 2 = 0.97:
    # the 5.6 ms measured as ~1/180 s (1e-12: the same arithmetic)
    old = soft_contact_creep_s(pad, default_ref, pad_imp, default_imp)
    assert old == pytest.approx(0.97 * 0.0115 / 2, rel=1e-12)
    # a cube with the pad's time constant: 3.9 times less creep
    new = soft_contact_creep_s(pad, pad, pad_imp, default_imp)
    assert new == pytest.approx(0.97 * 0.003 / 2, rel=1e-12)
    with pytest.raises(InvalidInputError, match="timeconst"):
        soft_contact_creep_s((0.0, 1.0), (0.0, 1.0), pad_imp, default_imp)
