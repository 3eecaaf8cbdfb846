"""``urctl plan``: a collision-free joint path, printed or as JSON (nothing moves)."""

from __future__ import annotations

import argparse

import numpy as np

from urctl.cli.common import (
    add_deg,
    add_from_q,
    add_goal,
    add_json,
    add_margins,
    add_model,
    add_scene,
    add_tool,
    from_q,
    load_margins,
    load_scene,
    tool_from,
)
from urctl.cli.output import console, print_json
from urctl.cli.parse import margins_dict, margins_text, parse_joints, parse_pose
from urctl.errors import InvalidInputError
from urctl.models import model as get_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "plan",
        help="plan a collision-free joint path (self, table, obstacles) without moving",
        description="Plan a collision-free joint path from --from-q to a TCP pose (--to) or "
        "joint angles (--to-q): the straight joint segment when it is free, else RRT-Connect "
        "and shortcutting. Every segment of the printed path is proven to keep the safety "
        "margins (default 10 mm to the table and obstacles, 5 mm between links; --margins).",
    )
    add_from_q(p, "start joint angles")
    goal = add_goal(p)
    goal.add_argument(
        "--to-q", metavar="Q1,...,Q6", help="goal joint angles in radians (degrees with --deg)"
    )
    add_tool(
        p, "mounted tool (its volume is checked; --to is its TCP): none (default), gripper, pen"
    )
    p.add_argument(
        "--seed", type=int, default=0, help="random seed (same seed, same path; default 0)"
    )
    p.add_argument(
        "--timeout", type=float, default=1.0, metavar="S", help="planning time limit (default 1 s)"
    )
    add_margins(p)
    add_deg(p)
    add_scene(p)
    add_model(p)
    add_json(p)
    p.set_defaults(func=cmd_plan)


def cmd_plan(args: argparse.Namespace) -> int:
    from urctl.planning import PlanOptions, plan

    m = get_model(args.model)
    deg = args.deg
    q0 = from_q(args, m)
    q0 = m.home if q0 is None else q0
    tool = tool_from(args)
    if not (np.isfinite(args.timeout) and 0 < args.timeout <= 600):
        raise InvalidInputError(f"--timeout must be in (0, 600] s, got {args.timeout}")
    goal = (
        parse_pose(args.to, "--to", deg=deg)
        if args.to is not None
        else parse_joints(args.to_q, "--to-q", model=m, deg=deg)
    )
    scene = load_scene(args)
    margins = load_margins(args)
    path = plan(
        m,
        q0,
        goal,
        scene=scene,
        tool=None if tool.kind == "none" else tool,
        margins=margins,
        options=PlanOptions(args.seed, args.timeout),
    )
    from urctl.kinematics.fk import fk
    from urctl.se3 import pose_to_vector

    q_end = np.asarray(path.q[-1], float)
    report = {
        "model": m.name,
        "tool": tool.name,
        "margins": margins_dict(margins),
        **path.to_dict(),
        # where the path ends (nothing moved: the planned end, not a measured one)
        "final_q": [float(v) for v in q_end],
        "final_tcp_pose": [float(v) for v in pose_to_vector(fk(m, q_end) @ tool.T_tool0_tcp)],
    }
    if args.json:
        print_json(report)
        return 0
    from rich.table import Table

    c = console()
    kind = "direct (one straight joint segment)" if path.direct else "planned (RRT-Connect)"
    c.print(
        f"[bold]{m.name}[/] path: {kind}, {len(path.q)} waypoints, "
        f"{path.length_rad:.3f} rad, min clearance {path.min_clearance_m * 1000:.1f} mm, "
        f"planned in {path.plan_time_s * 1000:.2f} ms{_loading_text(path.load_time_s)}; "
        f"{margins_text(margins)}"
    )
    t = Table(show_header=True)
    t.add_column("#", justify="right")
    for j in range(6):
        t.add_column(f"q{j + 1} (rad)", justify="right")
    for i, q in enumerate(path.q):
        t.add_row(str(i), *(f"{v:.4f}" for v in q))
    c.print(t)
    return 0


def _loading_text(load_s: float) -> str:
    """Loading (the collision model's build, the kernels' first load from numba's cache) apart
    from the plan time, when it was worth a mention (a first call in a process)."""
    return f" (plus {load_s * 1000:.0f} ms loading the model and kernels)" if load_s >= 1e-3 else ""
