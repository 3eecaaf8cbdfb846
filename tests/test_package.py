"""`import urctl`, the kinematics and the control loop on the kinematic backend need numpy only."""

from __future__ import annotations

import os
import subprocess
import sys

HEAVY = (
    "numba",
    "mujoco",
    "cv2",
    "scipy",
    "rich",
    "viser",
    "matplotlib",
    "rtde_control",
    "imageio",
)

SCRIPT = f"""
import sys
for name in {HEAVY!r}:
    sys.modules[name] = None  # any import of them now fails
import numpy as np
import urctl
from urctl.backends.kinematic import KinematicRobot
from urctl.control import Controller
m = urctl.model("ur5")
q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
T = urctl.fk(m, q)
assert np.isfinite(urctl.ik(m, T)).any()
res = Controller(KinematicRobot(m), "dls").move_to(urctl.se3.pose_from_vector([-0.4, 0.3, 0.2, 3.14, 0, 0]))
assert res.converged, res.message
print("ok")
"""


def test_core_needs_numpy_only() -> None:
    env = dict(os.environ, URCTL_NO_NUMBA="1")
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_python_dash_m_urctl_is_the_cli():
    """``python -m urctl`` runs the same command line as the ``urctl`` script."""
    import subprocess
    import sys

    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "urctl",
            "fk",
            "--model",
            "ur5",
            "0",
            "-1.57",
            "1.57",
            "-1.57",
            "-1.57",
            "0",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "tool0 in base" in out.stdout
