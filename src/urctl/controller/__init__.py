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

from dataclasses import dataclass
from typing import Any

from urctl.controller.core import Controller, default_version, parse_version
from urctl.controller.faults import KINDS, Injection, parse_injection

__all__ = [
    "KINDS",
    "Cell",
    "Controller",
    "Injection",
    "Serving",
    "build_controller",
    "default_version",
    "parse_injection",
    "parse_version",
]


@dataclass(frozen=True)
class Cell:
    """The work cell a controller serves (:func:`build_controller`).

    Attributes:
        model: the robot model's name (ignored with ``calibration``).
        backend: what moves the arm: ``"sim"`` (MuJoCo) or ``"kinematic"``.
        calibration: a cal.toml file whose calibrated model is served, or None.
        tool: ``"none"``, ``"gripper"`` or ``"pen"`` on the flange (the sim builds it).
        gripper_tool_output: the tool digital output (0 or 1) that closes a gripper.
        cube: a UR pose vector (m, rad) where the sim puts urctl's pick-and-place cube.
        paper: ``(corner, width_m, height_m)``, a sheet fixed on the table with its corner
            frame at the UR pose vector ``corner`` (sim only).
    """

    model: str = "ur5e"
    backend: str = "sim"
    calibration: str | None = None
    tool: str = "none"
    gripper_tool_output: int = 0
    cube: Any = None
    paper: Any = None


@dataclass(frozen=True)
class Serving:
    """How a controller serves (:func:`build_controller`): its ``host`` address, the
    controller ``version`` it reports (None: the series' default), the faults it
    ``injections`` on schedule, the ``unlock_delay`` (s) before a protective stop can be
    unlocked, its fault/control line port (``control_port``; 0: any free one), and whether
    the arm runs in ``realtime`` even with no client."""

    host: str = "127.0.0.1"
    version: str | None = None
    injections: list[Injection] | None = None
    unlock_delay: float = 5.0
    control_port: int = 30010
    realtime: bool = False


def build_controller(cell: Cell | None = None, serving: Serving | None = None) -> Controller:
    """A controller of ``cell`` (default :class:`Cell`: a simulated UR5e) whose arm starts at
    the model's home, served as ``serving`` says (default :class:`Serving`). A gripper
    closes while the cell's tool digital output is high (a URScript program's
    ``set_tool_digital_out``); the pen's contacts with the paper are recorded. Not
    started: call :meth:`Controller.start`.
    """
    cell = cell or Cell()
    serving = serving or Serving()
    model, backend, calibration, tool = cell.model, cell.backend, cell.calibration, cell.tool
    gripper_tool_output, cube, paper = cell.gripper_tool_output, cell.cube, cell.paper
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
    ctl = Controller(
        robot,
        m,
        host=serving.host,
        version=parse_version(serving.version) if serving.version else None,
        injections=serving.injections,
        unlock_delay=serving.unlock_delay,
        control_port=serving.control_port,
        realtime=serving.realtime,
    )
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
