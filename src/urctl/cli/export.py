"""``urctl export``: a pick-and-place task file or a drawing plan as a URScript program for
the controller, planned and written in one call to the run layer; ``--send --host IP`` sends
it to the controller's script port. Also the ``--urscript`` options that ``move``,
``pick-place`` and ``draw`` share, and the program summary they all print."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from urctl.cli.output import console, print_json
from urctl.cli.parse import parse_pose_vector


def add_urscript_options(p: argparse.ArgumentParser, *, with_host: bool = False) -> None:
    """``--urscript FILE``, ``--send``, ``--port``, ``--gripper-tool-output`` (and ``--host``)."""
    p.add_argument(
        "--urscript",
        default=None,
        metavar="FILE",
        help="write the planned motion as a URScript program to FILE instead of running it",
    )
    p.add_argument(
        "--send",
        action="store_true",
        help="send the program to the controller's script port (needs --host)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=30002,
        metavar="N",
        help="script port for --send: 30001, 30002 (default) or 30003",
    )
    p.add_argument(
        "--gripper-tool-output",
        type=int,
        default=0,
        metavar="N",
        help="tool digital output that closes the gripper when high (0 or 1, default 0)",
    )
    if with_host:
        p.add_argument("--host", default=None, help="the controller's IP address for --send")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "export", help="write a task or a drawing plan as a URScript program for the controller"
    )
    p.add_argument(
        "task",
        metavar="TASK.toml|STROKES.json",
        help="a pick-and-place task file (start, target), or a drawing plan (draw --strokes-out)",
    )
    p.add_argument(
        "--corner",
        default=None,
        metavar="X,Y,Z,RX,RY,RZ",
        help="drawing: the pen's TCP pose at the paper's corner (default: centred 0.5 m ahead)",
    )
    p.add_argument("--method", default=None, metavar="ik|rr|tj|dls", help="scheme of the plan")
    p.add_argument("--model", default="ur5", metavar="NAME", help="robot model (default ur5)")
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="FRACTION",
        help="fraction of the joint speed limits the plan uses (default 0.5)",
    )
    p.add_argument("--scene", default=None, metavar="FILE", help="obstacles (TOML)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    add_urscript_options(p, with_host=True)
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """A drawing plan, or a pick-and-place task file planned and written in one call to the
    run layer; prints the program's summary."""
    if args.task.endswith(".json"):
        return export_drawing_cmd(args)
    from urctl.runs.pick_place import PickPlaceRequest, run

    if args.urscript is None:
        args.urscript = str(Path(args.task).with_suffix(".script"))
    request = PickPlaceRequest(
        how=program_target(args),
        task=args.task,
        method=args.method,
        model=args.model,
        scene=args.scene,
        gripper_tool_output=args.gripper_tool_output,
    )
    summary, _ = run(request)
    print_program(summary, bool(args.json))
    return 0


def export_drawing_cmd(args: argparse.Namespace) -> int:
    """A strokes JSON plan as a program (parts of at most 500 moves), in one call to the run
    layer; prints the program's summary."""
    from urctl.runs.draw import export_strokes

    corner = parse_pose_vector(args.corner, "--corner") if args.corner else None
    if args.urscript is None:
        args.urscript = str(Path(args.task).with_suffix(".script"))
    summary = export_strokes(args.task, corner, args.model, program_target(args))
    print_program(summary, bool(args.json))
    return 0


def program_target(args: argparse.Namespace) -> Any:
    """The :class:`~urctl.export.deliver.ProgramTarget` of ``--urscript``, ``--send``,
    ``--host``, ``--port`` and ``--speed``."""
    from urctl.export.deliver import ProgramTarget

    return ProgramTarget(
        path=args.urscript,
        send=bool(args.send),
        host=getattr(args, "host", None),
        port=args.port,
        speed=getattr(args, "speed", None),
    )


def print_program(summary: dict[str, Any], json: bool) -> None:
    """The summary of a delivered program (``json``: as JSON)."""
    if json:
        print_json(summary)
    else:
        _print(summary)


def _print(s: dict[str, Any]) -> None:
    from rich.table import Table

    c = console()
    t = Table(
        title="blends (radius cut to half the adjacent moves, refereed by the collision model)"
    )
    for col in (
        "waypoint",
        "move",
        "plan r (mm)",
        "written r (mm)",
        "program: closest to waypoint (mm)",
        "plan: closest (mm)",
    ):
        t.add_column(col, justify="left" if col in ("waypoint", "move") else "right")
    for b in s["blends"]:
        plan_d = b.get("plan_deviation_m")
        t.add_row(
            b["waypoint"],
            b["move"],
            f"{b['r_plan_m'] * 1000:.1f}",
            f"{b['r_written_m'] * 1000:.1f}",
            f"{b['deviation_m'] * 1000:.1f}",
            "-" if plan_d is None else f"{plan_d * 1000:.1f}",
        )
    if s["blends"]:
        c.print(t)
    c.print(
        f"{s['moves']} moves; the program runs {s['program_duration_s']:.2f} s on urctl's "
        f"interpreter, the streamed plan {s['streamed_plan_s']:.2f} s; min clearance "
        f"{s['min_clearance_m'] * 1000:.1f} mm"
    )
    for p in s["program"]:
        c.print(f"wrote {p}")
    if s["sent_to"]:
        c.print(f"sent to {s['sent_to']}")


__all__ = [
    "add_urscript_options",
    "cmd_export",
    "export_drawing_cmd",
    "print_program",
    "program_target",
]
