"""``urctl teach``: record a TCP frame by moving the real robot by hand (freedrive).

Puts the robot at ``--host`` in freedrive (ur_rtde ``teachMode``), waits for Enter, reads
the TCP pose the robot reports (``getActualTCPPose``, in ``base``, for the tool's TCP, which
is set first with ``setTcp``), leaves freedrive and writes the pose into a task file as
``start``, ``target`` or ``corner`` (what ``pick-place --task`` and ``draw --task`` read).
Ctrl-C leaves freedrive and exits 130 without writing anything.

Tests drive it in-process against the ur_rtde stand-in through
:func:`urctl.backends.rtde.set_interface_factory` (no robot is attached here).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from urctl.cli.common import add_json, add_model, add_tool
from urctl.cli.output import console, print_json
from urctl.errors import InvalidInputError
from urctl.models import model as get_model

NAMES = ("start", "target", "corner")
TOOLS = ("gripper", "pen", "none")
#: The tool whose TCP a frame is taught with, by default: the gripper's for the pick-place
#: frames, the pen tip for the paper corner.
DEFAULT_TOOL = {"start": "gripper", "target": "gripper", "corner": "pen"}


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "teach",
        help="move the real robot by hand (freedrive) and save its TCP frame into a task file",
    )
    p.add_argument("--host", required=True, help="robot IP address (RTDE, ur_rtde)")
    p.add_argument(
        "--save",
        required=True,
        metavar="FILE.toml",
        help="task file to write (created if missing; other lines are kept)",
    )
    p.add_argument(
        "--name",
        default="start",
        metavar="|".join(NAMES),
        help="which frame to record: start, target or corner (default start)",
    )
    add_tool(p, "tool whose TCP is recorded (default gripper, pen for corner)", None, TOOLS)
    add_model(p)
    add_json(p)
    p.set_defaults(func=cmd_teach)


def read_line(prompt: str) -> str:
    """Wait for the user (Enter); a module attribute so tests can replace it."""
    sys.stderr.write(prompt)
    sys.stderr.flush()
    line = sys.stdin.readline()
    if line == "":
        raise EOFError
    return line


def cmd_teach(args: argparse.Namespace) -> int:
    from urctl.backends.rtde import connect
    from urctl.kinematics.fk import fk
    from urctl.se3 import pose_from_vector, pose_to_vector
    from urctl.tasks.taskfile import update_task_file
    from urctl.tools import TOOLS_BY_NAME

    if args.name not in NAMES:
        raise InvalidInputError(
            f"unknown frame name {args.name!r}; choose one of: {', '.join(NAMES)}"
        )
    tool_name = args.tool or DEFAULT_TOOL[args.name]
    if tool_name not in TOOLS:
        raise InvalidInputError(f"unknown tool {tool_name!r}; choose one of: {', '.join(TOOLS)}")
    tool = TOOLS_BY_NAME[tool_name]
    m = get_model(args.model)
    robot = connect(m, args.host, tool=tool)
    try:
        robot.teach_mode()
        try:
            read_line(
                f"Freedrive is on: move the {tool_name} TCP to the {args.name} frame by hand, "
                "then press Enter (Ctrl-C cancels)... "
            )
        except EOFError:
            raise InvalidInputError(
                "teach needs you to press Enter, but stdin is closed; run it in a terminal"
            ) from None
        pose = robot.tcp_pose_vector()
        q = robot.q()
        robot.end_teach_mode()
    finally:
        robot.end_teach_mode()
        robot.close()
    # Our nominal forward kinematics at the same joints, for comparison (mm): a calibrated
    # robot differs from the nominal DH table by a few millimetres.
    T_fk = fk(m, q, frame="tcp", T_tool0_tcp=tool.T_tool0_tcp)
    d_mm = float(np.linalg.norm(T_fk[:3, 3] - pose_from_vector(pose)[:3, 3]) * 1000.0)
    vec = [float(v) for v in pose]
    update_task_file(args.save, args.name, vec)
    report: dict[str, Any] = {
        "saved": str(args.save),
        "name": args.name,
        "pose": vec,
        "tool": tool_name,
        "q": [float(v) for v in q],
        "host": args.host,
        "model": m.name,
        "nominal_fk_difference_mm": d_mm,
        "nominal_fk_pose": [float(v) for v in pose_to_vector(T_fk)],
    }
    if args.json:
        print_json(report)
    else:
        console().print(
            f"saved {args.name} = [{', '.join(f'{v:.4f}' for v in vec)}] (m, rad; {tool_name} TCP "
            f"in base) to {args.save}; nominal FK differs by {d_mm:.1f} mm"
        )
    return 0
