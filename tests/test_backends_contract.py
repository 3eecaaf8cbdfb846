"""The Robot protocol's contract, checked on every backend alike: the kinematic backend, the
MuJoCo simulation and the RTDE backend against the ur_rtde stand-in (tests/rtde_standin.py).

What every backend promises (urctl.backends.base): one servo call advances robot time by one
control period; a target outside the model's joint limits raises JointLimitError and one that
is not 6 finite angles InvalidInputError, before anything moves (joints and time unchanged);
tcp_pose() is T_base_tcp of the mounted tool; stop() and close() are safe twice. A wrapper
(the fault injector) keeps the contract.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from rtde_standin import StandinController
from urctl.backends.base import GRIPPER, NO_TOOL, PEN, Robot
from urctl.errors import InvalidInputError, JointLimitError
from urctl.kinematics.fk import fk
from urctl.models import model

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported

UR5 = model("ur5")
Q0 = np.array([0.1, -1.4, 1.5, -1.6, -1.5, 0.2])
#: tcp_pose vs forward kinematics: exact for kinematic and the stand-in (same fk), and for
#: the simulation 1e-9 m (MuJoCo's kinematic tree rebuilt from the URDF/DH data).
POSE_TOL = 1e-9
#: The simulation's joints after one held period at rest: within 1e-6 rad of the target
#: (gravity-compensated PD servo; see test_sim_robot's settle tolerance).
SIM_HOLD_TOL_RAD = 1e-6


def _kinematic():
    from urctl.backends.kinematic import KinematicRobot

    return KinematicRobot(UR5, q0=Q0)


def _sim():
    pytest.importorskip("mujoco")
    from urctl.backends.sim import SimRobot

    return SimRobot(UR5, q0=Q0)


def _rtde():
    from urctl.backends.rtde import RtdeLink, RtdeRobot

    sc = StandinController(model="ur5", series="cb3", q0=Q0.tolist())
    return RtdeRobot(UR5, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))


def _wrapped_sim():
    from urctl.backends.faults import FaultInjectingRobot, FaultSpec

    return FaultInjectingRobot(_sim(), FaultSpec("stall", at_time_s=1e3))  # never due here


BACKENDS = {"kinematic": _kinematic, "sim": _sim, "rtde": _rtde, "sim+injector": _wrapped_sim}


@pytest.fixture(params=list(BACKENDS))
def robot(request):
    r = BACKENDS[request.param]()
    yield r
    r.close()


def test_is_a_robot_and_servo_takes_one_control_period(robot):
    assert isinstance(robot, Robot)
    assert robot.name in ("kinematic", "sim", "rtde") and robot.control_period > 0
    np.testing.assert_allclose(robot.q(), Q0, atol=SIM_HOLD_TOL_RAD)
    t0 = robot.time
    robot.servo(Q0)
    assert robot.time == pytest.approx(t0 + robot.control_period, abs=1e-12)
    assert robot.q().shape == (6,) and robot.qd().shape == (6,)


@pytest.mark.parametrize("joint", range(6))
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_servo_refuses_a_target_outside_the_joint_limits(robot, joint, side):
    q_bad = Q0.copy()
    q_bad[joint] = (UR5.q_max if side > 0 else UR5.q_min)[joint] + side * 1e-6
    q_before, t_before = robot.q(), robot.time
    with pytest.raises(JointLimitError) as exc:
        robot.servo(q_bad)
    assert exc.value.joint == joint and exc.value.value == q_bad[joint]
    assert (exc.value.lower, exc.value.upper) == (UR5.q_min[joint], UR5.q_max[joint])
    assert robot.time == t_before
    np.testing.assert_array_equal(robot.q(), q_before)
    robot.servo(Q0)  # the robot still works afterwards


@pytest.mark.parametrize(
    "bad", [np.zeros(5), np.zeros((2, 6)), [0, 0, np.nan, 0, 0, 0], [np.inf] * 6, "six"]
)
def test_servo_refuses_a_malformed_target(robot, bad):
    t_before = robot.time
    with pytest.raises(InvalidInputError):
        robot.servo(bad)
    assert robot.time == t_before


@pytest.mark.parametrize("tool", [NO_TOOL, GRIPPER, PEN], ids=lambda t: t.name)
def test_tcp_pose_is_the_mounted_tools_centre_point_in_base(robot, tool):
    robot.set_tool(tool)
    T = robot.tcp_pose()
    assert T.shape == (4, 4)
    expected = fk(UR5, robot.q()) @ tool.T_tool0_tcp
    np.testing.assert_allclose(T, expected, atol=POSE_TOL)


def test_stop_and_close_are_safe_twice(robot):
    robot.servo(Q0)
    robot.stop()
    robot.stop()
    assert isinstance(robot.events(), list)
    robot.close()
    robot.close()
