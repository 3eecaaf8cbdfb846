"""``urctl pose``: the current joint angles and TCP pose from a backend.

On the simulated backends the arm stands at ``--from-q`` (default home); with
``--backend rtde --host IP`` both are read from the robot (``getActualQ``,
``getActualTCPPose``). Nothing moves.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from urctl.backends import BACKEND_NAMES
from urctl.cli.common import (
    add_deg,
    add_from_q,
    add_json,
    add_model,
    add_tool,
    from_q,
    run_options,
    tool_from,
)
from urctl.cli.output import console, print_json
from urctl.models import model as get_model
from urctl.se3 import pose_to_vector


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "pose",
        help="print the current joint angles and TCP pose (from the robot with --backend rtde)",
        description="Print the joint angles (rad) and the TCP pose in base (a UR pose vector "
        "x,y,z,rx,ry,rz in m and rad, what the pendant shows) of a backend. Nothing moves.",
    )
    p.add_argument(
        "--backend",
        default=None,
        metavar="|".join(BACKEND_NAMES),
        help="sim, kinematic (the arm at --from-q) or rtde (the real robot at --host) "
        "(default sim when MuJoCo is installed, else kinematic)",
    )
    p.add_argument("--host", default=None, help="robot IP address for --backend rtde")
    add_from_q(p, "joint angles of the simulated arm")
    add_tool(p, "tool whose TCP is reported: none (tool0, default), gripper, pen")
    add_deg(p)
    add_model(p)
    add_json(p)
    p.set_defaults(func=cmd_pose)


def cmd_pose(args: argparse.Namespace) -> int:

    m = get_model(args.model)
    tool = tool_from(args)
    opts = run_options(args)
    backend = opts.backend
    if args.from_q is not None and backend == "rtde":
        from urctl.errors import InvalidInputError

        raise InvalidInputError("--from-q sets the simulated arm; the robot's own joints are read")
    q0 = from_q(args, m)
    q0 = m.home if q0 is None else q0
    from urctl.runs.robot import make_robot

    robot = make_robot(opts, m, q0, tool)
    try:
        q = np.asarray(robot.q(), float)
        reported = getattr(robot, "tcp_pose_vector", None)  # the robot's own vector (rtde)
        vec = np.asarray(reported(), float) if reported else pose_to_vector(robot.tcp_pose())
    finally:
        robot.close()
    report: dict[str, Any] = {
        "model": m.name,
        "backend": backend,
        "tool": args.tool,
        "q": [float(v) for v in q],
        "tcp_pose": [float(v) for v in vec],
    }
    if backend == "rtde":
        report["host"] = args.host
    if args.json:
        print_json(report)
        return 0
    c = console()
    where = f"robot at {args.host}" if backend == "rtde" else f"{backend} backend"
    c.print(f"[bold]{m.name}[/] ({where}), TCP of tool {args.tool}:")
    c.print("q (rad)            = " + ",".join(f"{v:.6f}" for v in q))
    c.print("q (deg)            = " + ",".join(f"{math.degrees(v):.3f}" for v in q))
    c.print("tcp_pose (m, rad)  = " + ",".join(f"{v:.6f}" for v in vec))
    c.print(
        "tcp_pose (mm, deg) = "
        + ",".join(f"{v * 1000:.2f}" for v in vec[:3])
        + ","
        + ",".join(f"{math.degrees(v):.3f}" for v in vec[3:])
    )
    return 0
