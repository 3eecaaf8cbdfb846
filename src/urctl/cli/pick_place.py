"""``urctl pick-place``: the pick-and-place task with one scheme, with its report folder."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from urctl.cli.common import add_run_options, add_tool, finish_run, margins_mm, run_options
from urctl.cli.export import add_urscript_options, print_program, program_target
from urctl.cli.output import console, progress_bar
from urctl.cli.parse import parse_joint_angles, parse_pose_vector

if TYPE_CHECKING:
    from urctl.runs.options import RunOptions
    from urctl.runs.pick_place import PickPlaceRequest

TOOLS = ("gripper", "none")  # urctl.runs.pick_place.TOOLS


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "pick-place", help="pick an object at a start frame and place it at a target frame"
    )
    p.add_argument(
        "--start",
        metavar="X,Y,Z,RX,RY,RZ",
        help="TCP frame at the pickup, in base (m, rad; degrees with --deg)",
    )
    p.add_argument(
        "--target",
        metavar="X,Y,Z,RX,RY,RZ",
        help="TCP frame at the place, in base (m, rad; degrees with --deg)",
    )
    p.add_argument("--task", metavar="FILE.toml", help="task file with start, target and options")
    p.add_argument(
        "--z-offset",
        type=float,
        default=None,
        metavar="M",
        help="approach height above the frames (default 0.15 m)",
    )
    add_tool(p, "tool on the flange (default gripper)", None, TOOLS)
    p.add_argument(
        "--home",
        default=None,
        metavar="Q1,...,Q6",
        help="home joint angles, rad or deg with --deg (default the model's home "
        "0,-pi/2,pi/2,-pi/2,-pi/2,0)",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="report folder (default runs/pick-place-<time>)"
    )
    add_run_options(p)
    p.add_argument(
        "--plots",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="write errors.png and joints.png even when the run fails (default: after a "
        "successful run only); --no-plots never",
    )
    add_urscript_options(p)
    p.set_defaults(func=cmd_pick_place, method=None)


def pick_place_request(args: argparse.Namespace) -> PickPlaceRequest:
    """The :class:`~urctl.runs.pick_place.PickPlaceRequest` of ``urctl pick-place``'s
    arguments: the text parsed into numbers (m, rad), names and paths; the run layer merges
    them with the task file and checks the rest."""
    from urctl.runs.pick_place import PickPlaceRequest

    deg = bool(getattr(args, "deg", False))

    def options_for(backend: str | None, speed: float | None) -> RunOptions:
        return run_options(args, backend=backend, speed=speed)

    return PickPlaceRequest(
        how=program_target(args) if getattr(args, "urscript", None) else options_for,
        task=args.task,
        start=parse_pose_vector(args.start, "--start", deg=deg) if args.start else None,
        target=parse_pose_vector(args.target, "--target", deg=deg) if args.target else None,
        method=args.method,
        model=args.model,
        tool=args.tool,
        z_offset=args.z_offset,
        home=parse_joint_angles(args.home, "--home", deg=deg) if args.home else None,
        scene=getattr(args, "scene", None),
        margins=margins_mm(getattr(args, "margins", None)),
        gripper_tool_output=args.gripper_tool_output,
    )


@contextlib.contextmanager
def progress(enabled: bool, total: int, label: str) -> Iterator[Any]:
    """A rich progress bar over the waypoints (None when disabled or stderr is no terminal)."""
    with progress_bar(enabled, "{task.completed}/{task.total}") as prog:
        if prog is None:
            yield None
            return
        task_id = prog.add_task(label, total=total)
        yield lambda i, n, name: prog.update(task_id, completed=i, description=f"{label}: {name}")
        prog.update(task_id, completed=total)


def waypoint_progress(enabled: bool) -> Any:
    """The progress display :func:`urctl.runs.pick_place.pick_place_once` opens."""
    return lambda total, label: progress(enabled, total, label)


def cmd_pick_place(args: argparse.Namespace) -> int:
    """Parse, run (or write the program) in one call to the run layer, print the result."""
    from urctl.runs.pick_place import run

    json = bool(getattr(args, "json", False))
    report, failure = run(pick_place_request(args), progress=waypoint_progress(not json))
    if getattr(args, "urscript", None):  # the task was written as a program
        print_program(report, json)
        return 0
    return finish_run(report, failure, json, print_report)


def waypoint_error_text(w: dict[str, Any]) -> str:
    """A waypoint's position error (mm); a blended one is passed, not reached, so its row
    says how near the TCP passed."""
    mm = w["position_error_m"] * 1000
    return f"passed within {mm:.1f} mm (blended)" if w.get("pass_through") else f"{mm:.4f}"


def clearance_text(r: dict[str, Any]) -> str:
    """The clearances, each named for what it measures: the TCP's lowest height above the
    table (the safety filter's table check; the arm's links are in the capsule model) and
    the closest approach of any two parts (capsule model), naming them."""
    text = f"TCP at least {r['min_table_clearance_m'] * 1000:.1f} mm above the table"
    if r.get("min_clearance_m") is not None:
        pair = r.get("closest_pair")
        between = f": {pair[0]} to {pair[1]}" if pair else ""
        text += f", closest approach {r['min_clearance_m'] * 1000:.1f} mm{between}"
    return text


def print_report(r: dict[str, Any]) -> None:
    from rich.table import Table

    c = console()
    t = Table(title=f"pick-place with {r['method']} on {r['model']} ({r['backend']})")
    t.add_column("waypoint")
    t.add_column("pos. error (mm)", justify="right")
    t.add_column("rot. error", justify="right")
    t.add_column("time (s)", justify="right")
    t.add_column("steps", justify="right")
    for w in r["waypoints"]:
        t.add_row(
            w["name"],
            waypoint_error_text(w),
            f"{w['rotation_error']:.1e}",
            f"{w['duration_s']:.2f}",
            str(w["steps"]),
        )
    c.print(t)
    ok = "[green]success[/]" if r["success"] else f"[red]failed[/]: {r['message']}"
    obj = r.get("object_final_error_m")
    c.print(
        f"{ok}; robot time {r['total_duration_s']:.2f} s, wall {r['wall_time_s']:.2f} s, "
        f"max joint speed {r['max_joint_speed_ratio']:.2f} x limit, "
        f"{clearance_text(r)}, "
        + (
            f"collisions {r['collisions']}"
            if r["collisions"] is not None
            else "collisions not measured (no contact model on this backend)"
        )
        + (f", object {obj * 1000:.1f} mm from target" if obj is not None else "")
    )
    if r.get("margins"):
        mg = r["margins"]
        c.print(
            f"margins: table {mg['table_mm']:g} mm, obstacles {mg['obstacle_mm']:g} mm, "
            f"between links {mg['self_mm']:g} mm"
        )
    for note in r.get("approach_notes") or ():
        c.print(note)
    if r.get("final_tcp_pose"):
        c.print("final TCP pose (m, rad): " + ",".join(f"{v:.4f}" for v in r["final_tcp_pose"]))
    split = r.get("time_split") or {}
    if split and r.get("lower_bound_s") is not None:
        c.print(
            "time: "
            + ", ".join(f"{k.removesuffix('_s')} {v:.2f} s" for k, v in split.items())
            + f"; planned {r['planned_s']:.2f} s, stopping at every waypoint would take "
            f">= {r['lower_bound_s']:.2f} s"
        )


__all__ = ["cmd_pick_place", "pick_place_request", "waypoint_progress"]
