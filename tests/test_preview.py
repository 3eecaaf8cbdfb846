"""The simulator preview before a run on the real robot (``urctl.runs.preview``): it refuses a
plan that is too fast or fails, sends nothing to the robot, and asks through the prompt the
CLI passes in. The robot is the ur_rtde stand-in (``tests/rtde_standin.py``)."""

from __future__ import annotations

import io

import pytest

from rtde_standin import StandinController
from urctl.backends.rtde import SPEED_CHECK_SLACK as SLACK
from urctl.backends.rtde import RtdeLink, RtdeRobot
from urctl.control import Controller, ControlParams
from urctl.kinematics.fk import fk
from urctl.models import model
from urctl.runs.preview import PreviewOptions, PreviewRefused, preview_then_confirm

UR5E = model("ur5e")
UR5 = model("ur5")


def connect(m=UR5E, series="e"):
    sc = StandinController(model=m.name, series=series)
    return sc, RtdeRobot(m, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))


def goal_from(r, dx=0.0):
    """A TCP goal ``dx`` metres along base x from the current tool0 pose."""
    T = fk(r.model, r.q())
    T[0, 3] += dx
    return T


def _plan(goal, speed=0.25, method="rr"):
    def run(robot):
        return Controller(robot, method, ControlParams(speed_fraction=speed)).move_to(goal)

    return run


def test_preview_passes_and_sends_nothing_to_the_robot():
    sc, r = connect()
    n0 = len(sc.log)
    out = io.StringIO()
    rep = preview_then_confirm(
        _plan(goal_from(r, dx=0.1)),
        r,
        options=PreviewOptions(yes=True, backend="kinematic", stream=out),
    )
    assert rep.confirmed and rep.steps > 0 and rep.problems == []
    assert rep.max_joint_speed_ratio <= 0.25 * (1 + SLACK)
    assert len(sc.log) == n0
    assert "preview on the kinematic backend" in out.getvalue()


def test_preview_refuses_a_plan_faster_than_the_robot_allows():
    sc, r = connect()  # speed_fraction 0.25 on the robot
    with pytest.raises(PreviewRefused, match=r"speed fraction 0\.25"):
        preview_then_confirm(
            _plan(goal_from(r, dx=0.2), speed=0.6),
            r,
            options=PreviewOptions(yes=True, backend="kinematic", stream=io.StringIO()),
        )
    assert sc.commands({"servoJ", "moveJ"}) == []


def test_preview_refuses_a_failing_plan():
    _, r = connect()
    with pytest.raises(PreviewRefused, match="nothing was sent"):
        preview_then_confirm(
            _plan(goal_from(r, dx=2.0)),
            r,
            options=PreviewOptions(yes=True, backend="kinematic", stream=io.StringIO()),
        )  # 2 m away: unreachable


@pytest.mark.parametrize(("answer", "ok"), [("y", True), ("yes", True), ("", False), ("n", False)])
def test_preview_asks_unless_yes(answer, ok):
    _, r = connect()
    kw = PreviewOptions(backend="kinematic", stream=io.StringIO(), ask=lambda prompt: answer)
    if ok:
        assert preview_then_confirm(_plan(goal_from(r, dx=0.05)), r, kw).confirmed
    else:
        with pytest.raises(PreviewRefused, match="not confirmed"):
            preview_then_confirm(_plan(goal_from(r, dx=0.05)), r, kw)


def test_preview_without_a_terminal_needs_yes():
    _, r = connect()
    with pytest.raises(PreviewRefused, match=r"\-\-yes"):
        preview_then_confirm(
            _plan(goal_from(r, dx=0.05)),
            r,
            options=PreviewOptions(backend="kinematic", stream=io.StringIO(), ask=None),
        )


def test_preview_on_the_mujoco_simulator_counts_collisions():
    pytest.importorskip("mujoco")
    _, r = connect(UR5, "cb3")
    rep = preview_then_confirm(
        _plan(goal_from(r, dx=0.05)), r, options=PreviewOptions(yes=True, stream=io.StringIO())
    )
    assert rep.backend == "sim" and rep.collisions == 0
