"""Explicit backend wrappers (the fault injector, the preview's watch): the Robot protocol
forwarded, and exactly the optional capabilities of the wrapped backend, no __getattr__."""

from __future__ import annotations

import os

import numpy as np
import pytest

from urctl.backends.base import (
    RemoteRobot,
    Robot,
    SupportsContacts,
    SupportsNativeJointMoves,
    SupportsObjects,
    SupportsPaper,
    SupportsPeriodHook,
    SupportsTracking,
    SupportsVideo,
)
from urctl.backends.faults import FaultInjectingRobot, FaultSpec
from urctl.backends.kinematic import KinematicRobot
from urctl.models import model

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported

UR5 = model("ur5")
SIM_ONLY = (SupportsObjects, SupportsPaper, SupportsVideo, SupportsTracking, SupportsPeriodHook)


def _late_fault() -> FaultSpec:
    return FaultSpec("stall", at_time_s=100.0)


def test_the_kinematic_backend_and_its_wrapper_have_the_same_capabilities():
    inner = KinematicRobot(UR5)
    robot = FaultInjectingRobot(inner, _late_fault())
    assert isinstance(robot, Robot) and isinstance(robot, FaultInjectingRobot)
    for proto in (SupportsContacts, *SIM_ONLY, SupportsNativeJointMoves, RemoteRobot):
        assert isinstance(robot, proto) == isinstance(inner, proto), proto.__name__
    # no contact model on either: no collision count to forward
    assert not isinstance(robot, SupportsContacts) and not isinstance(robot, SupportsPaper)
    with pytest.raises(AttributeError):
        robot.reset  # noqa: B018 - backend extras are not passed through
    robot.servo(inner.q())
    assert robot.steps == 1 and robot.time == inner.time
    np.testing.assert_array_equal(robot.tcp_pose(), inner.tcp_pose())


@pytest.mark.sim
def test_a_wrapped_simulation_keeps_its_capabilities_and_forwards_them(tmp_path):
    pytest.importorskip("mujoco")
    from urctl.backends.sim import SimRobot

    inner = SimRobot(UR5)
    robot = FaultInjectingRobot(inner, _late_fault())
    for proto in (
        SupportsContacts,
        SupportsObjects,
        SupportsPaper,
        SupportsVideo,
        SupportsTracking,
    ):
        assert isinstance(inner, proto) and isinstance(robot, proto), proto.__name__
    # the injector takes the period hook itself: the wrapper offers none
    assert isinstance(inner, SupportsPeriodHook) and not isinstance(robot, SupportsPeriodHook)
    assert inner.period_hook is not None  # the injector fires due faults during dwells
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.0)
    robot.add_paper(T, 0.2, 0.15)
    assert inner.mj_model.geom("paper/paper").id >= 0
    assert len(robot.pen_trace()) == 0 and len(robot.tracking_log()) == 0
    assert type(robot) is not type(FaultInjectingRobot(KinematicRobot(UR5), _late_fault()))


def test_native_joint_moves_come_with_the_wrapped_backend_only():
    from rtde_standin import StandinController
    from urctl.backends.rtde import RtdeLink, RtdeRobot

    sc = StandinController(model="ur5", series="cb3")
    real = FaultInjectingRobot(
        RtdeRobot(UR5, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces())), _late_fault()
    )
    assert isinstance(real, SupportsNativeJointMoves)
    assert not isinstance(
        FaultInjectingRobot(KinematicRobot(UR5), _late_fault()), SupportsNativeJointMoves
    )
    real.move_joints(np.array([real.q()]), 1.0, 1.0)  # forwarded to moveJ
    assert "moveJ" in sc.commands()
