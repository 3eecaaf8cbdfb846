"""``urctl controller``: a Universal Robots controller emulator on one host address.

The real ur_rtde library (and any RTDE client) connects to it as to a robot: RTDE on
30004, the dashboard server on 29999, the script ports 30003 and 30002 (ur_rtde's
``rtde_control.script`` is recognised and its register protocol emulated; any other
program runs on the URScript interpreter of :mod:`urctl.controller.urscript`), the
primary interface on 30001 (KinematicsInfo with the served calibration), and a small
fault/control line port (30010). A urctl backend moves the arm: the MuJoCo
simulation by default, or the ideal kinematic one.

Start it from the command line (``urctl controller --help``) or with
:func:`build_controller` and :meth:`Controller.start`.
"""

from __future__ import annotations

from typing import Any

from urctl.controller.core import Controller, default_version, parse_version
from urctl.controller.faults import KINDS, Injection, parse_injection

__all__ = [
    "KINDS",
    "Controller",
    "Injection",
    "build_controller",
    "default_version",
    "parse_injection",
    "parse_version",
]


def build_controller(
    model: str = "ur5e",
    backend: str = "sim",
    host: str = "127.0.0.1",
    version: str | None = None,
    calibration: str | None = None,
    injections: list[Injection] | None = None,
    unlock_delay: float = 5.0,
    control_port: int = 30010,
    realtime: bool = False,
    tool: str = "none",
    cube: Any = None,
    gripper_tool_output: int = 0,
    paper: Any = None,
) -> Controller:
    """A controller for ``model`` (or the calibrated model in the ``calibration`` cal.toml
    file) whose arm is the ``backend`` (``"sim"`` or ``"kinematic"``) at the model's home.

    ``tool``: ``"none"``, ``"gripper"`` or ``"pen"`` mounted on the flange (the sim builds
    it); a gripper closes while tool digital output ``gripper_tool_output`` is high (a
    URScript program's ``set_tool_digital_out``). ``cube``: a UR pose vector (m, rad) where
    the sim puts urctl's 4 cm pick-and-place cube. ``paper``: ``(corner, width_m,
    height_m)``, a sheet fixed on the table with its corner frame at the UR pose vector
    ``corner`` (sim only; the pen's contacts with it are recorded). Not started: call
    :meth:`Controller.start`.
    """
    from urctl.errors import InvalidInputError
    from urctl.models import model as get_model

    if calibration:
        from urctl.calibration import load

        m = load(calibration)
    else:
        m = get_model(model)
    from urctl.tools import TOOLS_BY_NAME

    if tool not in TOOLS_BY_NAME:
        raise InvalidInputError(f"unknown tool {tool!r}; choose {', '.join(TOOLS_BY_NAME)}")
    if gripper_tool_output not in (0, 1):
        raise InvalidInputError("the gripper's tool output must be 0 or 1")
    mounted = TOOLS_BY_NAME[tool]
    robot: Any
    if backend == "sim":
        from urctl.backends.sim import SimRobot

        robot = SimRobot(m, control_rate_hz=m.control_rate_hz, tool=mounted)
    elif backend == "kinematic":
        from urctl.backends.kinematic import KinematicRobot

        robot = KinematicRobot(m, control_rate_hz=m.control_rate_hz, tool=mounted)
    else:
        raise InvalidInputError(f"unknown backend {backend!r}; choose sim or kinematic")
    if cube is not None:
        if backend != "sim":
            raise InvalidInputError("a cube needs the sim backend")
        from urctl.se3 import pose_from_vector

        robot.add_cube(pose_from_vector(cube))  # the pick-and-place's cube
    if paper is not None:
        if backend != "sim":
            raise InvalidInputError("a paper sheet needs the sim backend")
        from urctl.se3 import pose_from_vector

        corner, width_m, height_m = paper
        robot.add_paper(pose_from_vector(corner), float(width_m), float(height_m))
    ctl = _controller(robot, m, host, version, injections, unlock_delay, control_port, realtime)
    if mounted.kind == "gripper" and hasattr(robot, "set_gripper"):
        bit = 16 + gripper_tool_output

        def on_digital_out(n: int, value: bool) -> None:
            if n == bit:
                try:
                    robot.set_gripper(value, wait=False)
                except TypeError:  # a backend without the non-blocking form
                    robot.set_gripper(value)

        ctl.on_digital_out = on_digital_out  # type: ignore[attr-defined]
    return ctl


def _controller(
    robot: Any,
    m: Any,
    host: str,
    version: str | None,
    injections: list[Injection] | None,
    unlock_delay: float,
    control_port: int,
    realtime: bool,
) -> Controller:
    return Controller(
        robot,
        m,
        host=host,
        version=parse_version(version) if version else None,
        injections=injections,
        unlock_delay=unlock_delay,
        control_port=control_port,
        realtime=realtime,
    )
