"""The viewer's Move button runs the real controller on the simulated backend."""

from __future__ import annotations

import socket

import numpy as np
import pytest

import urctl
from urctl import se3

pytest.importorskip("viser")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.sim
def test_move_button_callback_drives_the_shown_robot_to_the_goal() -> None:
    from urctl.viewer import Look, Viewer
    from urctl.viewer._serve import _sim_move_callback

    m = urctl.model("ur5")
    q0 = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    viewer = Viewer(m, port=_free_port(), q=q0, look=Look(shadows=False, environment_map=False))
    try:
        goal = urctl.fk(m, q0) @ se3.pose_from_vector([0.03, -0.02, 0.02, 0.0, 0.0, 0.1])
        _sim_move_callback(viewer, m)("dls", goal)
        # The viewer now shows the configuration the simulated arm ended at: its tool0 is
        # on the goal to the scheme's 0.1 mm tolerance plus the sim's tracking (0.5 mm bound).
        assert np.linalg.norm(urctl.fk(m, viewer.q)[:3, 3] - goal[:3, 3]) < 5e-4
    finally:
        viewer.close()
