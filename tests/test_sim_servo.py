"""The simulated servo's feed-forward (urctl.backends.sim.servo): with the trajectory's
velocity and acceleration the joints track a streamed ramp far closer than with the plain
backward-difference feed-forward."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco")

from urctl.backends.base import SupportsServoFeedForward
from urctl.backends.sim import SimRobot


def _track(ff: bool) -> np.ndarray:
    """Joint errors (rad) streaming 0.3 s of a ramp: 8 rad/s^2 up to 1-2 rad/s, then cruise."""
    robot = SimRobot()
    try:
        dt = robot.control_period
        q = robot.q().copy()
        v_max = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])
        vel = np.zeros(6)
        errs = []
        for _ in range(150):
            acc = np.where(vel < v_max, 8.0, 0.0)
            vel = np.minimum(vel + acc * dt, v_max)
            q = q + vel * dt
            if ff:
                robot.servo_ff(q, vel, acc)
            else:
                robot.servo(q)
            errs.append(q - robot.q())
        return np.array(errs)
    finally:
        robot.close()


@pytest.mark.sim
def test_feed_forward_tracks_a_ramp_far_closer():
    assert isinstance(SimRobot(), SupportsServoFeedForward)
    plain, ff = np.abs(_track(False)).max(), np.abs(_track(True)).max()
    # measured: 3.0 mrad without, 0.3 mrad with; a factor 4 leaves room for other physics
    # settings, 1 mrad bounds the result (0.8 mm at the UR5's reach)
    assert ff < plain / 4 and ff < 1e-3
