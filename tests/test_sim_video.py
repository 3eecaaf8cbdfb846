"""Offscreen rendering: an MP4 that imageio reads back, with frames that change; PNGs."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
pytest.importorskip("mujoco")
imageio = pytest.importorskip("imageio.v2")

from urctl.backends.base import GRIPPER, Video  # noqa: E402
from urctl.backends.sim import SimRobot  # noqa: E402
from urctl.backends.sim._testing import move  # noqa: E402
from urctl.errors import InvalidInputError  # noqa: E402
from urctl.models import DEFAULT_HOME as DEFAULT_Q0  # noqa: E402

pytestmark = pytest.mark.sim


def test_mp4_is_valid_and_shows_motion(tmp_path):
    robot = SimRobot(tool=GRIPPER)
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.02)
    robot.add_cube(T)
    path = tmp_path / "run.mp4"
    robot.start_video(path, Video(fps=20, width=320, height=240))
    move(robot, DEFAULT_Q0 + np.array([1.0, 0.3, -0.4, 0.3, 0.5, 1.0]), duration=1.0)
    assert robot.stop_video() == path
    assert path.stat().st_size > 1000
    reader = imageio.get_reader(str(path))
    frames = [np.asarray(f) for f in reader]
    meta = reader.get_meta_data()
    reader.close()
    assert meta["fps"] == pytest.approx(20)
    assert len(frames) == 21  # t = 0, 0.05, ..., 1.0 s: rendered at video rate
    assert frames[0].shape == (240, 320, 3)
    diffs = [np.abs(frames[i].astype(int) - frames[i - 1].astype(int)).mean() for i in range(1, 21)]
    assert min(diffs[:15]) > 0.05  # the robot moves in every frame of the move
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 1.0
    assert frames[0].std() > 10  # not a blank picture


def test_png_and_cameras(tmp_path):
    robot = SimRobot()
    out = robot.render_png(tmp_path / "frame.png", width=320, height=240)
    img = imageio.imread(out)
    assert img.shape == (240, 320, 3) and img.std() > 10
    top = robot.render(160, 120, camera="top")
    assert top.shape == (120, 160, 3)
    with pytest.raises(InvalidInputError):
        robot.render(camera="nowhere")
    with pytest.raises(InvalidInputError):
        robot.render(width=5000)


def test_video_survives_a_scene_rebuild(tmp_path):
    robot = SimRobot()
    path = tmp_path / "rebuild.mp4"
    robot.start_video(path, Video(fps=10, width=160, height=128))
    for _ in range(50):
        robot.servo(robot.q())
    T = np.eye(4)
    T[:3, 3] = (-0.5, -0.1, 0.05)
    robot.add_cube(T)  # recompiles the model while recording
    for _ in range(100):
        robot.servo(robot.q())
    robot.close()  # finishes the file
    reader = imageio.get_reader(str(path))
    n = sum(1 for _ in reader)
    reader.close()
    assert n == 4  # t = 0, 0.1, 0.2, 0.3 s
