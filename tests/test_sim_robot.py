"""SimRobot as a Robot backend: time, servo tracking, errors, contacts, determinism."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")

from urctl.backends.base import GRIPPER, NO_TOOL, PEN, Cube, Robot, SupportsNativeJointMoves
from urctl.backends.sim import SimRobot
from urctl.backends.sim._testing import ik_numeric, move, quintic_path
from urctl.errors import BackendError, InvalidInputError, JointLimitError
from urctl.kinematics.fk import fk
from urctl.models import DEFAULT_HOME as DEFAULT_Q0
from urctl.models import model

pytestmark = pytest.mark.sim

TRACK_TOL_RAD = 3e-3  # max |q_cmd - q| while streaming a smooth move at up to ~1 rad/s
SETTLE_TOL_RAD = 1e-6  # after 0.5 s holding the goal (gravity is compensated)
SETTLE_TOL_M = 1e-5  # tool0 position error after settling


def test_is_a_robot_and_time_advances_one_period_per_servo():
    robot = SimRobot()
    assert isinstance(robot, Robot)
    assert robot.name == "sim"
    assert robot.control_period == pytest.approx(0.002)
    assert robot.n_substeps == 2 and robot.physics_dt == pytest.approx(0.001)
    assert robot.time == 0.0
    np.testing.assert_array_equal(robot.q(), DEFAULT_Q0)
    for k in range(1, 11):
        robot.servo(robot.q())
        assert robot.time == pytest.approx(k * 0.002, abs=1e-15)
    assert len(robot.tracking_log()) == 10


def test_cb3_rate_and_custom_physics_step():
    robot = SimRobot(model("ur5"), control_rate_hz=125.0, physics_dt=0.002)
    assert robot.control_period == pytest.approx(0.008)
    assert robot.n_substeps == 4
    robot.servo(robot.q())
    assert robot.time == pytest.approx(0.008)


def test_servo_tracks_a_smooth_trajectory_and_settles():
    robot = SimRobot()
    q_goal = DEFAULT_Q0 + np.array([0.8, 0.4, -0.6, 0.6, 0.8, 1.2])
    move(robot, q_goal, duration=1.5, settle=0.5)
    log = robot.tracking_log()
    n_move = round(1.5 / robot.control_period)
    err = np.abs(log.error[:n_move])
    assert err.max() < TRACK_TOL_RAD, err.max(axis=0)
    assert np.abs(log.qd).max() > 0.5  # it really moved fast
    assert np.abs(robot.q() - q_goal).max() < SETTLE_TOL_RAD
    p_err = robot.tool0_pose()[:3, 3] - fk(robot.model, q_goal)[:3, 3]
    assert np.linalg.norm(p_err) < SETTLE_TOL_M
    # effort is within the URDF's limits (150 N m big joints, 28 N m wrists)
    assert np.all(np.abs(log.effort) <= np.array([150, 150, 150, 28, 28, 28]) + 1e-9)
    assert robot.collisions()["total"] == 0


def test_bad_targets_raise_urctl_errors():
    robot = SimRobot()
    with pytest.raises(InvalidInputError):
        robot.servo(np.zeros(5))
    with pytest.raises(InvalidInputError):
        robot.servo([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(JointLimitError) as exc:
        robot.servo([0, 0, 7.0, 0, 0, 0])
    assert exc.value.joint == 2
    assert not isinstance(robot, SupportsNativeJointMoves)  # streamed servo targets only
    with pytest.raises(InvalidInputError):
        SimRobot(control_rate_hz=0)
    with pytest.raises(InvalidInputError):
        SimRobot(T_world_base=np.ones((4, 4)))
    with pytest.raises(InvalidInputError):
        robot.add_cube(np.eye(4))  # centre on the table plane: half inside the table
    with pytest.raises(InvalidInputError):
        robot.object_pose("nothing")
    robot.close()
    with pytest.raises(BackendError):
        robot.servo(DEFAULT_Q0)
    robot.close()  # twice is fine


def test_reset_teleports_and_stop_holds():
    robot = SimRobot()
    q = DEFAULT_Q0 + np.array([0.5, 0.1, -0.1, 0.0, 0.0, 0.3])
    robot.reset(q)
    np.testing.assert_array_equal(robot.q(), q)
    move(robot, q + 0.3, duration=0.3)
    robot.stop()
    assert np.abs(robot.qd()).max() < 1e-3
    q_stop = robot.q()
    for _ in range(50):
        robot.servo(q_stop)
    assert np.abs(robot.q() - q_stop).max() < 1e-4
    assert [e.kind for e in robot.events()] == ["stop"]


def _tcp_down_at(robot, p_base, q_seed):
    T = fk(robot.model, DEFAULT_Q0) @ robot.tool.T_tool0_tcp
    T[:3, 3] = p_base
    return ik_numeric(robot.model, T, q_seed, robot.tool.T_tool0_tcp)


def test_driving_the_tool_into_the_table_is_counted():
    robot = SimRobot(tool=GRIPPER)
    q_above = _tcp_down_at(robot, [-0.5, -0.1, 0.03], DEFAULT_Q0)
    q_into = _tcp_down_at(robot, [-0.5, -0.1, -0.03], q_above)
    move(robot, q_above, 0.8, 0.1)
    assert robot.collisions()["robot_table"] == 0
    move(robot, q_into, 0.4, 0.2)
    c = robot.collisions()
    assert c["robot_table"] > 0 and c["total"] >= c["robot_table"]
    assert any(e.kind == "collision" and e.data["kind"] == "robot_table" for e in robot.events())
    pairs = robot.collision_pairs()["robot_table"]
    assert any("table" in p for p in pairs)


def test_self_and_object_contacts_are_counted():
    robot = SimRobot()
    # elbow folded until the wrist reaches the upper arm
    robot.reset([0.0, -1.2, 2.9, 2.6, 1.6, 0.0])
    robot.servo(robot.q())
    assert robot.collisions()["robot_self"] > 0, robot.collision_pairs()
    other = SimRobot(tool=NO_TOOL)
    T = fk(other.model, other.q())  # a cube where the flange is
    other.add_cube(T, Cube(size=0.05))
    other.servo(other.q())
    assert other.collisions()["robot_object"] > 0


def test_same_commands_same_trajectory():
    def run():
        robot = SimRobot(tool=GRIPPER)
        T = np.eye(4)
        T[:3, 3] = (-0.5, -0.1, 0.02)
        robot.add_cube(T)
        q_goal = DEFAULT_Q0 + np.array([0.3, 0.2, -0.3, 0.2, 0.4, 0.5])
        path = quintic_path(DEFAULT_Q0, q_goal, 0.5, 0.002)
        for q in path:
            robot.servo(q)
        robot.set_gripper(True)
        log = robot.tracking_log()
        return log.q, log.effort, robot.object_pose(), robot.time

    a, b = run(), run()
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert a[3] == b[3]


def test_set_tool_rebuilds_and_keeps_the_arm_state():
    robot = SimRobot()
    q = np.array([0.2, -1.4, 1.3, -1.5, -1.6, 0.1])
    robot.reset(q)
    robot.set_tool(PEN)
    np.testing.assert_allclose(robot.q(), q, atol=1e-12)
    np.testing.assert_allclose(robot.tcp_pose(), fk(robot.model, q) @ PEN.T_tool0_tcp, atol=1e-9)
    robot.set_gripper(True)  # no gripper: a no-op
    assert robot.gripper_width() is None


def test_urctl_imports_without_loading_mujoco_and_reports_a_missing_extra():
    import subprocess
    import sys

    code = (
        "import sys, urctl, urctl.backends\n"
        "assert 'mujoco' not in sys.modules, 'import urctl loaded mujoco'\n"
        "sys.modules['mujoco'] = None  # as if the sim extra were not installed\n"
        "from urctl.errors import OptionalDependencyError\n"
        "try:\n"
        "    from urctl.backends.sim import SimRobot\n"
        "except OptionalDependencyError as exc:\n"
        "    assert 'urctl[sim]' in str(exc), exc\n"
        "else:\n"
        "    raise SystemExit('no OptionalDependencyError')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
