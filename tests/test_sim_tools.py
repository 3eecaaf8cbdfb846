"""Simulated tools: the friction gripper holds and releases a cube; the pen leaves a trace."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")

from urctl.backends.base import GRIPPER, PEN, Cube
from urctl.backends.sim import SimRobot
from urctl.backends.sim._testing import ik_numeric, move
from urctl.kinematics.fk import fk
from urctl.models import DEFAULT_HOME as DEFAULT_Q0

pytestmark = pytest.mark.sim

LIFT_TOL_M = 2e-3  # the cube follows a 10 cm lift to within 2 mm (slip + arm sag)
LINE_TOL_M = 5e-4  # pen trace off the commanded straight line


def _tcp_goal(robot: SimRobot, p_base) -> np.ndarray:
    """TCP pointing down (the start pose's orientation) at ``p_base`` (m)."""
    T = fk(robot.model, DEFAULT_Q0) @ robot.tool.T_tool0_tcp
    T[:3, 3] = p_base
    return T


def _ik(robot: SimRobot, p_base, q_seed) -> np.ndarray:
    return ik_numeric(robot.model, _tcp_goal(robot, p_base), q_seed, robot.tool.T_tool0_tcp)


def test_gripper_picks_lifts_moves_and_releases_a_cube():
    robot = SimRobot(tool=GRIPPER)
    T_cube = np.eye(4)
    T_cube[:3, 3] = (-0.5, -0.1, 0.02)  # resting on the table (world z = 0, base at origin)
    robot.add_cube(T_cube, Cube(size=0.04))
    q_above = _ik(robot, [-0.5, -0.1, 0.12], DEFAULT_Q0)
    q_grasp = _ik(robot, [-0.5, -0.1, 0.02], q_above)
    q_over = _ik(robot, [-0.5, 0.05, 0.12], q_above)
    q_place = _ik(robot, [-0.5, 0.05, 0.022], q_over)

    move(robot, q_above, 1.0, 0.1)
    move(robot, q_grasp, 0.8, 0.2)
    robot.set_gripper(True)
    grip = robot.events()[-1]
    assert grip.kind == "grip" and grip.data["object"] == "cube"
    assert 0.035 < robot.gripper_width() < 0.041  # squeezing a 4 cm cube
    p0 = robot.object_pose()[:3, 3]
    move(robot, q_above, 0.8, 0.3)
    p1 = robot.object_pose()[:3, 3]
    assert robot.grasped() == "cube"
    np.testing.assert_allclose(p1 - p0, [0, 0, 0.10], atol=LIFT_TOL_M)
    move(robot, q_over, 0.8, 0.1)
    move(robot, q_place, 0.8, 0.2)
    robot.set_gripper(False)
    assert robot.events()[-1].kind == "release"
    move(robot, q_over, 0.6, 0.3)
    assert robot.grasped() is None
    p2 = robot.object_pose()[:3, 3]
    np.testing.assert_allclose(p2, [-0.5, 0.05, 0.02], atol=3e-3)  # moved 15 cm, on the table
    assert np.linalg.norm(p2 - p0) > 0.14
    assert robot.collisions()["total"] == 0, robot.collision_pairs()


def test_open_gripper_does_not_hold():
    robot = SimRobot(tool=GRIPPER)
    robot.set_gripper(True)  # nothing between the fingers
    assert robot.events()[-1].data["object"] is None
    assert robot.gripper_width() < 1e-3
    robot.set_gripper(False)
    assert robot.gripper_width() == pytest.approx(0.085, abs=2e-3)
    assert robot.collisions()["robot_self"] == 0  # the fingers' contact is not a collision


@pytest.mark.parametrize("corner_z", ["up", "down"])
def test_pen_draws_a_line_on_the_paper(corner_z):
    robot = SimRobot(tool=PEN)
    T_corner = np.eye(4)
    if corner_z == "up":
        T_corner[:3, 3] = (-0.65, -0.2, 0.0)  # an A4 sheet on the table, x along base x
        y_expected = (0.05, 0.15)
    else:  # the same sheet, its corner taught as a pen-down TCP pose (z into the table)
        T_corner[:3, :3] = np.diag([1.0, -1.0, -1.0])
        T_corner[:3, 3] = (-0.65, 0.01, 0.0)
        y_expected = (0.06, 0.16)
    robot.add_paper(T_corner, 0.297, 0.21)
    q_up = _ik(robot, [-0.5, -0.15, 0.03], DEFAULT_Q0)
    q_down = _ik(robot, [-0.5, -0.15, -0.002], q_up)  # 2 mm into the sprung pen
    move(robot, q_up, 0.8, 0.05)
    move(robot, q_down, 0.4, 0.05)
    q = q_down
    n = 400  # a 10 cm line in 0.8 s along base y
    for k in range(1, n + 1):
        s = k / n
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        q = _ik(robot, [-0.5, -0.15 + 0.1 * s, -0.002], q)
        robot.servo(q)
    move(robot, q_up, 0.4, 0.05)
    trace = robot.pen_trace()
    assert len(trace) > 0.8 * n
    assert set(trace.paper) == {"paper"}
    # in the corner frame: x = 0.15, y over 10 cm, on the surface
    np.testing.assert_allclose(trace.points[:, 0], 0.15, atol=LINE_TOL_M)
    assert trace.xy[:, 1].min() == pytest.approx(y_expected[0], abs=2e-3)
    assert trace.xy[:, 1].max() == pytest.approx(y_expected[1], abs=2e-3)
    assert np.abs(trace.points[:, 2]).max() < 5e-4
    assert np.all(trace.force_n > 0) and np.median(trace.force_n) < 5.0
    assert np.all(np.diff(trace.time_s) > 0)
    kinds = [e.kind for e in robot.events()]
    assert kinds.count("pen_down") == 1 and kinds.count("pen_up") == 1
    assert robot.collisions()["total"] == 0, robot.collision_pairs()
    # the ink drawn in pictures: one straight stroke, merged into very few segments
    ink = robot._ink_segments()
    assert 1 <= len(ink) <= 3
    assert np.linalg.norm(ink[-1][1] - ink[0][0]) == pytest.approx(0.1, abs=3e-3)


def test_pen_pressed_into_the_table_beside_the_paper_is_a_collision():
    robot = SimRobot(tool=PEN)
    T_corner = np.eye(4)
    T_corner[:3, 3] = (-0.65, -0.2, 0.0)
    robot.add_paper(T_corner, 0.297, 0.21)
    q_up = _ik(robot, [-0.5, 0.1, 0.03], DEFAULT_Q0)  # beside the sheet (y > 0.01)
    q_in = _ik(robot, [-0.5, 0.1, -0.005], q_up)
    move(robot, q_up, 0.8, 0.05)
    assert robot.collisions()["robot_table"] == 0
    move(robot, q_in, 0.4, 0.05)
    assert robot.collisions()["robot_table"] > 0
    assert len(robot.pen_trace()) == 0
