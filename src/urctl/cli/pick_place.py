"""``urctl pick-place``: the pick-and-place task with one scheme, with its report folder."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np

from urctl.cli.common import (
    add_run_options,
    add_tool,
    check_choice,
    finish_run,
    load_margins,
    load_scene,
    run_options,
)
from urctl.cli.output import console, progress_bar
from urctl.cli.parse import parse_joints, parse_pose
from urctl.control.params import METHODS
from urctl.errors import InvalidInputError
from urctl.models import model as get_model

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
    add_tool(p, "tool on the flange (default gripper)", None, ("gripper", "none"))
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
    from urctl.cli.export import add_urscript_options

    add_urscript_options(p)
    p.set_defaults(func=cmd_pick_place, method=None)


def resolve(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """Merge the task file and the command line (the command line wins); check everything.
    Returns the :class:`~urctl.runs.pick_place.PickPlaceJob` and the run options the task
    file sets (``backend``, ``speed``).

    Errors about a value from the task file name the file, the line and its key; errors
    about a command-line value name the flag."""
    from urctl.control.params import check_method
    from urctl.runs.pick_place import PickPlaceJob
    from urctl.se3 import pose_from_vector
    from urctl.tasks.pick_place import DEFAULT_Z_OFFSET_M
    from urctl.tasks.taskfile import TaskConfig, load_task_file

    cfg = load_task_file(args.task) if args.task else TaskConfig()
    deg = bool(getattr(args, "deg", False))
    start = (
        parse_pose(args.start, "--start", deg=deg)
        if args.start
        else (pose_from_vector(cfg["start"]) if "start" in cfg else None)
    )
    target = (
        parse_pose(args.target, "--target", deg=deg)
        if args.target
        else (pose_from_vector(cfg["target"]) if "target" in cfg else None)
    )
    if start is None or target is None:
        names = [n for n, v in (("start", start), ("target", target)) if v is None]
        if args.task:
            keys = " and ".join(f"{n} = [x, y, z, rx, ry, rz]" for n in names)
            raise InvalidInputError(
                f"task file {args.task} has no {' or '.join(names)}: add {keys} (m, rad) to it, "
                f"or pass {' and '.join('--' + n for n in names)}"
            )
        raise InvalidInputError(
            f"pick-place needs {' and '.join('--' + n for n in names)} "
            "(or a --task file that has them)"
        )
    method = check_method(args.method) if args.method else cfg.get("method", "ik")
    if args.tool:
        tool = check_choice(args.tool, TOOLS, "tool")
    else:
        tool = cfg.get("tool", "gripper")
        if tool not in TOOLS:
            raise cfg.error(
                "tool", f"tool must be one of {', '.join(TOOLS)} for pick-place, got {tool!r}"
            )
    if args.z_offset is not None:
        z_offset = args.z_offset
        if not (0.0 < z_offset <= 0.5):
            raise InvalidInputError(f"--z-offset must be in (0, 0.5] m, got {z_offset}")
    else:
        z_offset = cfg.get("z_offset", DEFAULT_Z_OFFSET_M)  # checked by the loader
    model_name = args.model if args.model != "ur5" or "model" not in cfg else cfg["model"]
    m = get_model(model_name)
    if args.home:
        home = parse_joints(args.home, "--home", model=m, deg=deg)
    elif "home" in cfg:
        home = np.array(cfg["home"], float)
        bad = [j for j in range(6) if not (m.q_min[j] <= home[j] <= m.q_max[j])]
        if bad:  # the file's own model was checked by the loader; --model may differ
            j = bad[0]
            raise cfg.error(
                "home",
                f"home joint {j + 1} = {home[j]:g} rad is outside the {m.name}'s limits "
                f"[{m.q_min[j]:.4g}, {m.q_max[j]:.4g}]",
            )
    else:
        home = m.home.copy()
    job = PickPlaceJob(
        start=start,
        target=target,
        method=method,
        model=m,
        home=home,
        tool=tool,
        z_offset=float(z_offset),
        scene=load_scene(args, cfg),
        margins=load_margins(args, cfg),
    )
    return job, {k: cfg[k] for k in ("backend", "speed") if k in cfg}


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
    from urctl.runs.pick_place import run_pick_place_job

    job, from_file = resolve(args)
    if getattr(args, "urscript", None):  # write (and send) the plan as a program instead
        from urctl.cli.export import export_pick_place_cmd

        return export_pick_place_cmd(job, args, speed=from_file.get("speed"))
    opts = run_options(args, backend=from_file.get("backend"), speed=from_file.get("speed"))
    report, failure = run_pick_place_job(job, opts, progress=waypoint_progress(not opts.json))
    return finish_run(report, failure, opts, print_report)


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


__all__ = ["METHODS", "cmd_pick_place", "waypoint_progress"]
