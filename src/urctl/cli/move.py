"""``urctl move``: drive the TCP to one goal frame with one scheme."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from urctl.cli.common import (
    add_from_q,
    add_goal,
    add_run_options,
    finish_run,
    margins_mm,
    run_options,
)
from urctl.cli.export import add_urscript_options, print_program, program_target
from urctl.cli.output import console
from urctl.cli.parse import (
    check_rotation_vector,
    parse_floats,
    parse_joint_angles,
    parse_pose_vector,
)
from urctl.errors import InvalidInputError

FRAMES = ("base", "tool")  # the axes of --by (urctl.runs.move.FRAMES)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "move",
        help="move the tool to a goal frame (--to) or by an offset (--by) with one control scheme",
    )
    goal = add_goal(p)
    goal.add_argument(
        "--by",
        metavar="DX,DY,DZ[,RX,RY,RZ]",
        help="relative move from the current TCP pose: a translation (m) and optionally a "
        "rotation vector (rad; degrees with --deg), in the axes of --frame",
    )
    p.add_argument(
        "--frame",
        default="base",
        metavar="|".join(FRAMES),
        help="axes of --by: base (translation and rotation about the base axes, the TCP "
        "stays the rotation centre) or tool (in the TCP's own axes) (default base)",
    )
    add_from_q(p, "start joint angles", "; simulated backends only")
    p.add_argument(
        "--straight",
        action="store_true",
        help="move the goal on a Cartesian straight line (at --tool-speed)",
    )
    p.add_argument(
        "--tool-speed",
        type=float,
        default=0.25,
        metavar="M/S",
        help="TCP speed of --straight moves (default 0.25 m/s)",
    )
    p.add_argument(
        "--tol-p",
        type=float,
        default=1e-4,
        metavar="M",
        help="position tolerance (default 1e-4 m = 0.1 mm)",
    )
    p.add_argument(
        "--tol-r",
        type=float,
        default=1e-3,
        help="rotation tolerance, the Frobenius norm of R - R_goal (2 sqrt 2 sin(angle/2): 1e-3 "
        "is 0.71 mrad, 0.04 deg) "
        "(see docs/design.md) (default 1e-3)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="run folder for log.jsonl and report.json (default runs/move-<time>)",
    )
    add_run_options(p)
    add_urscript_options(p)
    p.set_defaults(func=cmd_move)


def _parse_by(text: str, deg: bool) -> np.ndarray:
    vec = parse_floats(text, None, "--by", " dx,dy,dz or dx,dy,dz,rx,ry,rz (m, rad)")
    if len(vec) not in (3, 6):
        raise InvalidInputError(
            f"--by needs 3 (dx,dy,dz in m) or 6 (and rx,ry,rz) comma-separated numbers, "
            f"got {len(vec)}: {text.strip()!r}"
        )
    if len(vec) == 6:
        if deg:
            vec[3:] = np.radians(vec[3:])
        check_rotation_vector(vec[3:], "--by")
    return vec


def move_request(args: argparse.Namespace) -> Any:
    """The :class:`~urctl.runs.move.MoveRequest` of ``urctl move``'s arguments: the text
    parsed into numbers (m, rad), names and paths; the run layer checks the rest."""
    from urctl.runs.move import MoveRequest

    deg = bool(getattr(args, "deg", False))
    return MoveRequest(
        model=args.model,
        method=args.method,
        how=program_target(args) if getattr(args, "urscript", None) else run_options(args),
        to=parse_pose_vector(args.to, "--to", deg=deg) if args.to is not None else None,
        by=_parse_by(args.by, deg) if args.by is not None else None,
        frame=args.frame,
        from_q=(
            parse_joint_angles(args.from_q, "--from-q", deg=deg)
            if args.from_q is not None
            else None
        ),
        straight=bool(args.straight),
        tool_speed=args.tool_speed,
        tol_p=args.tol_p,
        tol_r=args.tol_r,
        scene=getattr(args, "scene", None),
        margins=margins_mm(getattr(args, "margins", None)),
        goal_text=args.to.strip() if args.to is not None else None,
    )


def cmd_move(args: argparse.Namespace) -> int:
    """Parse, run (or write the program) in one call to the run layer, print the result."""
    from urctl.runs.move import run

    request = move_request(args)
    report, failure = run(request)
    if getattr(args, "urscript", None):  # the move was written as a program
        print_program(report, bool(getattr(args, "json", False)))
        return 0
    return finish_run(report, failure, request.how.json, _print)


def _print(r: dict[str, Any]) -> None:
    from rich.table import Table

    dry = f", dry run for {r['dry_run_for']}" if r.get("dry_run") else ""
    t = Table(
        title=f"urctl move ({r['method']}, {r['model']}, {r['backend']}{dry})", show_header=False
    )
    t.add_column("quantity")
    t.add_column("value", justify="right")
    ok = "[green]yes[/]" if r["converged"] else "[red]no[/]"
    rows = [
        ("converged", ok),
        ("position error", f"{r['position_error_m'] * 1000:.4f} mm"),
        ("rotation error", f"{r['rotation_error']:.2e}"),
        ("robot time", f"{r['duration_s']:.3f} s ({r['steps']} steps)"),
        ("wall time", f"{r['wall_time_s']:.2f} s"),
        ("max joint speed / limit", f"{r['max_joint_speed_ratio']:.2f}"),
        ("lowest TCP height above the table", f"{r['min_table_clearance_m'] * 1000:.1f} mm"),
        ("closest approach (capsule model)", _closest_text(r)),
        ("margins (table, obstacles, links)", _margins(r.get("margins"))),
        ("planned path", "yes" if r["planned"] else "no (direct)"),
        ("min manipulability", f"{r['min_manipulability']:.4f}"),
        ("collisions", "-" if r["collisions"] is None else str(r["collisions"])),
        ("final q (rad)", _vec(r.get("final_q"))),
        ("final TCP pose (m, rad)", _vec(r.get("final_tcp_pose"))),
    ]
    for a, b in rows:
        t.add_row(a, b)
    console().print(t)


def _margins(m: dict[str, float] | None) -> str:
    if not m:
        return "-"
    return f"{m['table_mm']:g}, {m['obstacle_mm']:g}, {m['self_mm']:g} mm"


def _vec(v: Any) -> str:
    return "-" if v is None else ",".join(f"{x:.4f}" for x in v)


def _closest_text(r: dict[str, Any]) -> str:
    """The closest approach of any two parts over the move, and which two."""
    pair = r.get("closest_pair")
    return f"{r['min_clearance_m'] * 1000:.1f} mm" + (f", {pair[0]} to {pair[1]}" if pair else "")
