"""Time-parametrised joint and Cartesian motion within limits."""

from urctl.trajectory.cartesian import CartesianPath
from urctl.trajectory.joint import JointTrajectory

__all__ = ["CartesianPath", "JointTrajectory"]
