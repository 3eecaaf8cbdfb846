"""What :class:`~urctl.backends.rtde.RtdeRobot` refuses before anything is sent to the arm:
settings out of range, joint targets outside the model's limits
(:func:`~urctl.backends.base.check_servo_target`), streamed steps faster than
the robot's ``speed_fraction`` of the joint speed limits, malformed moveJ paths.

Each check raises a urctl error with a one-line message and sends nothing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.backends.base import SPEED_CHECK_SLACK, check_servo_target
from urctl.errors import InvalidInputError, SafetyError
from urctl.models import URModel

__all__ = [
    "DEFAULT_SPEED_FRACTION",
    "SPEED_CHECK_SLACK",
    "STEP_CHECK_SLACK_RAD",
    "UR_JOINT_ACCELERATION_MAX",
    "UR_JOINT_VELOCITY_MAX",
    "check_gripper_output",
    "check_move_path",
    "check_range",
    "check_step",
]

Array = NDArray[np.float64]

#: The robot's default cap on the fraction of the model's joint speed limits it uses.
DEFAULT_SPEED_FRACTION = 0.25
#: The largest moveJ/servoJ joint speed (rad/s) ur_rtde accepts: ``UR_JOINT_VELOCITY_MAX``
#: in its rtde_control_interface.h (1.4-1.6); above it ``verifyValueIsWithin`` throws
#: ``std::range_error`` (``ValueError`` in Python). It is below a UR5e's pi rad/s, so
#: ``--speed 1.0`` is capped here.
UR_JOINT_VELOCITY_MAX = 3.14
#: The largest joint acceleration (rad/s^2) it accepts (``UR_JOINT_ACCELERATION_MAX``).
UR_JOINT_ACCELERATION_MAX = 40.0

#: Relative slack on the streamed speed check: :data:`urctl.backends.base.SPEED_CHECK_SLACK`.
#: Absolute slack of the streamed step check (rad per period), for the same reason.
STEP_CHECK_SLACK_RAD = 1e-4


def check_range(v: Any, lo: float, hi: float, name: str, open_low: bool = False) -> None:
    """``v`` a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``open_low``)."""
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v > lo if open_low else v >= lo) and v <= hi
    if not ok:
        lo_s = f"({lo:g}" if open_low else f"[{lo:g}"
        raise InvalidInputError(f"{name} must be in {lo_s}, {hi:g}], got {v!r}")


def check_gripper_output(output: Any) -> None:
    """``None`` or a standard digital output number 0-7."""
    if output is not None and (
        isinstance(output, bool) or not isinstance(output, int) or not 0 <= output <= 7
    ):
        raise InvalidInputError(
            f"gripper_output must be a standard digital output 0-7, got {output!r}"
        )


def check_step(model: URModel, step: Array, speed_fraction: float, control_period: float) -> None:
    """One streamed step ``step`` (rad in one ``control_period``) within ``speed_fraction``
    of the joint speed limits (with :data:`SPEED_CHECK_SLACK` and
    :data:`STEP_CHECK_SLACK_RAD`); :class:`~urctl.errors.SafetyError` otherwise."""
    lim = speed_fraction * model.qd_max * control_period
    over = np.abs(step) > lim * (1.0 + SPEED_CHECK_SLACK) + STEP_CHECK_SLACK_RAD
    if over.any():
        j = int(np.flatnonzero(over)[0])
        raise SafetyError(
            f"servo target moves joint {j + 1} by {step[j]:.4g} rad in one "
            f"{control_period * 1000:.3g} ms period "
            f"({abs(step[j]) / control_period:.3g} rad/s; the robot backend allows "
            f"{speed_fraction:g} x {model.qd_max[j]:.3g} rad/s): refused, nothing "
            "sent; lower --speed or check the plan"
        )


def check_move_path(model: URModel, path: ArrayLike, speed: Any, accel: Any) -> Array:
    """moveJ waypoints ``path`` as ``(n, 6)`` (rad, one row allowed as ``(6,)``), each inside
    the joint limits, and positive finite ``speed`` (rad/s) and ``accel`` (rad/s^2)."""
    try:
        P = np.array(path, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError("path must be an (n, 6) array of joint angles (rad)") from None
    if P.ndim == 1:
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != 6 or P.shape[0] == 0:
        raise InvalidInputError(f"path must have shape (n, 6), got {P.shape}")
    for i, q in enumerate(P):
        check_servo_target(model, q, f"moveJ waypoint {i + 1}")
    for v, nm in ((speed, "speed (rad/s)"), (accel, "acceleration (rad/s^2)")):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InvalidInputError(f"moveJ {nm} must be a positive number, got {v!r}")
    return P
