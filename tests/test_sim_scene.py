"""The simulated work cell built with MjSpec: edits keep the running state, the MJCF dump
compiles, and names say what each geom is."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")

from urctl.backends.base import GRIPPER, PEN
from urctl.backends.sim import SimRobot
from urctl.backends.sim._testing import quintic_path
from urctl.collision.scene import Sphere
from urctl.models import DEFAULT_HOME as DEFAULT_Q0
from urctl.models import model

pytestmark = pytest.mark.sim


def test_a_scene_edit_mid_motion_keeps_the_state_exactly():
    robot = SimRobot(tool=GRIPPER)
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.02)
    robot.add_cube(T)
    q_goal = DEFAULT_Q0 + np.array([0.3, 0.2, -0.3, 0.2, 0.4, 0.5])
    path = quintic_path(DEFAULT_Q0, q_goal, 0.5, robot.control_period)
    for q in path[: len(path) // 2]:  # mid-motion: the joints are moving
        robot.servo(q)
    d = robot.mj_data
    before = (robot.time, d.time, d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.act.copy())
    robot.add_obstacles([Sphere(center=(1.5, 1.5, 0.3), radius=0.1)])  # recompiles the scene
    d = robot.mj_data
    after = (robot.time, d.time, d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.act.copy())
    assert np.abs(before[3]).max() > 0.1  # really moving
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)  # carried over by name, not recomputed
    for q in path[len(path) // 2 :]:
        robot.servo(q)
    assert robot.collisions()["total"] == 0


@pytest.mark.parametrize(("name", "tool"), [("ur5", PEN), ("ur5e", GRIPPER)])
def test_the_mjcf_dump_compiles_to_the_same_model(name, tool):
    import mujoco

    robot = SimRobot(model(name), tool=tool)
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.0)
    robot.add_paper(T, 0.2, 0.15)
    m = mujoco.MjModel.from_xml_string(robot.scene_xml())
    live = robot.mj_model
    assert (m.nbody, m.njnt, m.ngeom, m.nu) == (live.nbody, live.njnt, live.ngeom, live.nu)
    names = {m.geom(i).name for i in range(m.ngeom)}
    expected = {"table", "floor", "paper/paper", "paper_visual/paper"}
    expected |= {"robot/pen_tip"} if tool is PEN else {"robot/pad_left", "robot/pad_right"}
    assert expected <= names
    # every arm and tool geom is named robot/...; nothing else is
    for g in range(m.ngeom):
        body = m.body(m.geom_bodyid[g]).name
        if body not in ("world", "table") and not body.startswith("cube/"):
            assert m.geom(g).name.startswith("robot/"), (body, m.geom(g).name)


def test_a_grasped_cube_has_the_pads_contact_time_constant():
    # a rigid cube on rubber pads: MuJoCo's default 0.02 s on the cube made the pad-cube
    # contact an 11.5 ms soft spring in which a held cube crept (backends/sim/scene.py);
    # the compiled geoms must keep the pad's time constant so that does not come back
    from urctl.backends.sim.scene import OBJECT_SOLREF, PAD_SOLREF
    from urctl.control.carry import sim_grip_creep_s, soft_contact_creep_s

    robot = SimRobot(tool=GRIPPER)
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.02)
    robot.add_cube(T)
    m = robot.mj_model
    pads = [m.geom(f"robot/pad_{side}") for side in ("left", "right")]
    cube = m.geom("cube/cube")
    for pad in pads:
        np.testing.assert_array_equal(cube.solref, pad.solref)  # same source: exact
        np.testing.assert_array_equal(pad.solref, PAD_SOLREF)
    assert tuple(OBJECT_SOLREF) == tuple(PAD_SOLREF)
    # the carry's creep model reads the same contact: d_max 0.97 (the mean of the pad's
    # 0.99 and the cube's 0.95) x 3 ms / 2; 1e-12 for round-off
    expected = soft_contact_creep_s(pads[0].solref, cube.solref, pads[0].solimp, cube.solimp)
    assert sim_grip_creep_s() == pytest.approx(expected, rel=1e-12)
    assert sim_grip_creep_s() == pytest.approx(0.97 * 0.003 / 2, rel=1e-12)


def test_the_ur5_collides_as_the_checkers_convex_pieces():
    """The simulation's UR5 collides the collision checker's convex pieces (and not the whole
    meshes' hulls): each piece geom, placed by MuJoCo's URDF kinematics, has the vertices of
    its piece placed by urctl's ``fk_all``; the drawn meshes collide with nothing and lie
    inside their link's pieces."""
    import mujoco
    from scipy.spatial import ConvexHull, cKDTree

    from urctl.collision.geometry import arm_hulls
    from urctl.kinematics.fk import fk_all

    ur5 = model("ur5")
    robot = SimRobot(ur5, tool=GRIPPER)
    m = robot.mj_model
    d = mujoco.MjData(m)
    hv, off, body = arm_hulls(ur5)
    links = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link")
    links += ("wrist_2_link", "wrist_3_link")
    names = [m.geom(g).name for g in range(m.ngeom)]
    pieces = {
        k: [g for g, n in enumerate(names) if n.startswith(f"robot/{k}/piece")] for k in links
    }
    assert [len(pieces[k]) for k in links] == [int(np.sum(body == i)) for i in range(7)]

    def world(g: int) -> np.ndarray:
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        return v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]

    T_wb = np.eye(4)
    for q in np.random.default_rng(7).uniform(-2 * np.pi, 2 * np.pi, (2, 6)):
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        T_wb[:3, :3], T_wb[:3, 3] = d.site("base").xmat.reshape(3, 3), d.site("base").xpos
        F = T_wb @ fk_all(ur5, q)
        for k, link in enumerate(links):
            mesh = m.geom(f"robot/{link}")
            assert mesh.contype[0] == 0 and mesh.conaffinity[0] == 0  # drawn only
            mine = [h for h in range(len(body)) if body[h] == k]
            for h, g in zip(mine, pieces[link], strict=True):
                assert m.geom_contype[g] and m.geom_conaffinity[g]
                P = hv[off[h] : off[h + 1]] @ F[k, :3, :3].T + F[k, :3, 3]
                # the same points both ways; 1e-6 m: MuJoCo keeps mesh vertices as float32
                # (~5e-8 m at 0.5 m) in the mesh's own frame
                X = world(g)
                assert cKDTree(P).query(X)[0].max() < 1e-6, (link, h)
                assert cKDTree(X).query(P)[0].max() < 1e-6, (link, h)
            eqs = [ConvexHull(world(g)).equations for g in pieces[link]]
            X = world(mesh.id)
            out = np.min([np.max(X @ e[:, :3].T + e[:, 3], axis=1) for e in eqs], axis=0)
            assert out.max() < 1e-6, (link, float(out.max()))  # same float32 rounding


def test_a_scene_camera_sits_at_its_eye_and_looks_at_its_target():
    """A scene's named camera (``--camera NAME``) is a MuJoCo camera at its eye (base frame,
    here on a base raised 0.3 m and turned 90 deg), its view axis (-z) through its target,
    the image's up towards world +z, with its field of view; a picture from it renders."""
    from urctl.collision import Camera, Scene

    Tb = np.eye(4)
    Tb[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    Tb[2, 3] = 0.3
    cam = Camera("door", eye=(-1.2, -0.9, 0.7), target=(-0.3, 0.1, 0.2), fovy=50.0)
    robot = SimRobot(T_world_base=Tb)
    try:
        robot.add_obstacles(Scene(T_world_base=Tb, cameras=(cam,)))
        m, d = robot._m, robot._d
        import mujoco

        mujoco.mj_forward(m, d)
        c = m.camera("door")
        eye_w = Tb[:3, :3] @ np.array(cam.eye) + Tb[:3, 3]
        target_w = Tb[:3, :3] @ np.array(cam.target) + Tb[:3, 3]
        np.testing.assert_allclose(d.cam_xpos[c.id], eye_w, atol=1e-9)
        R = d.cam_xmat[c.id].reshape(3, 3)
        view = target_w - eye_w
        np.testing.assert_allclose(-R[:, 2], view / np.linalg.norm(view), atol=1e-9)
        assert R[2, 1] > 0 and abs(R[2, 0]) < 1e-9  # image up has world +z, x is level
        assert float(m.cam_fovy[c.id]) == 50.0
        img = robot.render(64, 48, camera="door")
        assert img.shape == (48, 64, 3) and img.std() > 0
    finally:
        robot.close()
