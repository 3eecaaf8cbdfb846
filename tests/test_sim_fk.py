"""The simulated arm and urctl's kinematics agree (MuJoCo backend, ``urctl[sim]``).

Frames of the published ``ur5_robot.urdf`` (example-robot-data): its root link
``base_link`` is ROS's base; its link ``base`` is urctl's ``base`` (base_link turned by pi
about z, ``T_BASE_LINK_BASE``); its link ``tool0`` is urctl's ``tool0`` (DH frame 6).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")

from urctl.backends.base import GRIPPER, PEN
from urctl.backends.sim import SimRobot
from urctl.backends.sim.assets import (
    UR5_LINKS,
    example_robot_data_dir,
    load_urdf_model,
    ur5_urdf_path,
)
from urctl.errors import OptionalDependencyError
from urctl.kinematics.fk import T_BASE_LINK_BASE, fk
from urctl.models import from_dh, model

pytestmark = pytest.mark.sim

URDF_TOL = 1e-9  # MuJoCo's URDF reading vs the DH product: both exact up to rounding
SIM_TOL = 1e-6  # the bound for the simulated tool0 vs urctl.fk


def _body_pose(m, d, name: str) -> np.ndarray:
    import mujoco  # noqa: F401 - the model is MuJoCo's

    T = np.eye(4)
    T[:3, :3] = d.body(name).xmat.reshape(3, 3)
    T[:3, 3] = d.body(name).xpos
    return T


def test_urdf_tool0_equals_fk_at_random_angles():
    import mujoco

    m = load_urdf_model()
    d = mujoco.MjData(m)
    assert [m.joint(i).name for i in range(m.njnt)] == [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ]
    assert [m.body(m.jnt_bodyid[i]).name for i in range(6)] == list(UR5_LINKS)
    rng = np.random.default_rng(4)
    ur5 = model("ur5")
    for q in rng.uniform(-np.pi, np.pi, size=(50, 6)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T_world_base_link = _body_pose(m, d, "base_link")
        T_base_tool0 = np.linalg.inv(_body_pose(m, d, "base")) @ _body_pose(m, d, "tool0")
        assert np.abs(T_base_tool0 - fk(ur5, q)).max() < URDF_TOL
        # base_link vs base: the URDF's base link is base_link turned by pi about z
        T_base_link_tool0 = np.linalg.inv(T_world_base_link) @ _body_pose(m, d, "tool0")
        assert np.abs(T_base_link_tool0 - T_BASE_LINK_BASE @ fk(ur5, q)).max() < URDF_TOL
        # ee_link: same point as tool0, x out of the flange
        T_base_ee = np.linalg.inv(_body_pose(m, d, "base")) @ _body_pose(m, d, "ee_link")
        assert np.abs(T_base_ee - fk(ur5, q, frame="ee_link")).max() < URDF_TOL


def test_urdf_file_is_the_published_one():
    p = ur5_urdf_path()
    assert p.name == "ur5_robot.urdf" and "example-robot-data" in str(p)
    assert (p.parent.parent / "meshes" / "ur5" / "collision" / "wrist3.stl").is_file()


@pytest.mark.parametrize(
    ("name", "tool"),
    [("ur5", GRIPPER), ("ur5", PEN), ("ur5e", GRIPPER), ("ur10e", PEN), ("ur3", None)],
    ids=["ur5-gripper", "ur5-pen", "ur5e-gripper", "ur10e-pen", "ur3-none"],
)
def test_sim_tool0_equals_fk_after_reset(name, tool):
    from urctl.backends.base import NO_TOOL

    T_world_base = np.eye(4)
    T_world_base[:3, 3] = (0.3, -0.2, 0.0)
    c, s = np.cos(0.7), np.sin(0.7)
    T_world_base[:2, :2] = [[c, -s], [s, c]]
    robot = SimRobot(model(name), tool=tool or NO_TOOL, T_world_base=T_world_base)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-np.pi, np.pi, size=(20, 6)):
        robot.reset(q)
        assert np.abs(robot.tool0_pose() - fk(robot.model, q)).max() < SIM_TOL
        T_tcp = fk(robot.model, q) @ robot.tool.T_tool0_tcp
        assert np.abs(robot.tcp_pose() - T_tcp).max() < SIM_TOL
        assert np.array_equal(robot.q(), q)
        assert np.all(robot.qd() == 0.0)


def test_calibrated_model_uses_its_own_dh_table():
    ur5 = model("ur5")
    d_cal = ur5.d + np.array([0.001, 0, 0, -0.0005, 0.0002, 0])
    cal = from_dh(ur5, d=d_cal, q_offset=[0, 0.001, -0.002, 0, 0, 0.003])
    robot = SimRobot(cal)
    q = np.array([0.3, -1.2, 1.4, -1.1, -1.6, 0.5])
    robot.reset(q)
    assert np.abs(robot.tool0_pose() - fk(cal, q)).max() < SIM_TOL


def test_missing_example_robot_data_raises_optional_dependency(monkeypatch):
    import importlib.metadata
    import sys

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.delenv("URCTL_EXAMPLE_ROBOT_DATA", raising=False)
    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    monkeypatch.setattr(sys, "path", [])
    with pytest.raises(OptionalDependencyError, match=r"urctl\[sim\]"):
        example_robot_data_dir()
