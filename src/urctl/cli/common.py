"""Arguments and set-up shared by several subcommands."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from urctl.backends import BACKEND_NAMES
from urctl.backends.base import VIEWS
from urctl.control.params import METHODS
from urctl.models import MODEL_NAMES
from urctl.runs.options import DEFAULT_VIEWER_PORT, RunOptions, check_choice, default_backend

__all__ = [
    "add_deg",
    "add_dry_run",
    "add_json",
    "add_margins",
    "add_model",
    "add_run_options",
    "add_scene",
    "check_choice",
    "default_backend",
    "finish_run",
    "load_margins",
    "load_scene",
    "margins_mm",
    "print_outputs",
    "run_options",
]


def run_options(
    args: argparse.Namespace, backend: str | None = None, speed: float | None = None
) -> RunOptions:
    """The run options of ``args``, checked (bad input: exit 2 before any run folder exists);
    ``backend`` and ``speed`` (e.g. a resumed run's or a task file's) are used where
    ``--backend`` and ``--speed`` are not given."""
    keep = bool(getattr(args, "keep_viewer", False))
    return RunOptions(
        backend=getattr(args, "backend", None) or backend or default_backend(),
        host=getattr(args, "host", None),
        speed=speed if getattr(args, "speed", None) is None else args.speed,
        preview=getattr(args, "preview", None),
        yes=bool(getattr(args, "yes", False)),
        ask=input if sys.stdin.isatty() else None,  # nobody to answer: the run needs --yes
        gripper_output=getattr(args, "gripper_output", None),
        video=getattr(args, "video", None),
        camera=getattr(args, "camera", None) or "auto",
        scene_file=getattr(args, "scene", None),
        inject=getattr(args, "inject", None),
        viewer=bool(getattr(args, "viewer", False) or keep),
        viewer_port=int(getattr(args, "viewer_port", DEFAULT_VIEWER_PORT)),
        no_browser=bool(getattr(args, "no_browser", False)),
        keep_viewer=keep,
        json=bool(getattr(args, "json", False)),
        out=getattr(args, "out", None),
        dry_run=bool(getattr(args, "dry_run", False)),
        plots=getattr(args, "plots", None),
    )


def add_model(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        default=None,
        metavar="NAME",
        help=f"robot model: {', '.join(MODEL_NAMES)} (default ur5; with --backend rtde the "
        "controller's own, and --model is checked against it)",
    )
    add_calibration(p)


def add_calibration(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--calibration",
        metavar="FILE",
        help="the robot's calibration (cal.toml from 'urctl calibration --save'): the model "
        "is then the calibrated one, and the file names it",
    )


def add_json(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--json",
        action="store_true",
        help='print only JSON on stdout (errors too: {"error": ..., "exit_code": ...})',
    )


def add_from_q(p: argparse.ArgumentParser, what: str, note: str = "") -> None:
    """``--from-q``: ``what`` (start joints), radians or degrees with --deg, default home."""
    p.add_argument(
        "--from-q",
        default=None,
        metavar="Q1,...,Q6",
        help=f"{what} in radians, degrees with --deg (default home "
        f"0,-pi/2,pi/2,-pi/2,-pi/2,0{note})",
    )


def add_goal(p: argparse.ArgumentParser) -> argparse._MutuallyExclusiveGroup:
    """The required goal: ``--to`` (a TCP pose in base) or another option the caller adds
    to the returned group."""
    goal = p.add_mutually_exclusive_group(required=True)
    goal.add_argument(
        "--to",
        metavar="X,Y,Z,RX,RY,RZ",
        help="goal TCP pose in base (metres, rotation vector in radians; degrees with --deg)",
    )
    return goal


def from_q(args: argparse.Namespace, model: Any) -> Any:
    """The joints of ``--from-q`` (rad), checked against ``model``; None when not given."""
    if args.from_q is None:
        return None
    from urctl.cli.parse import parse_joints

    return parse_joints(args.from_q, "--from-q", model=model, deg=bool(getattr(args, "deg", False)))


#: The tools a command may mount by name (``--tool``).
TOOL_CHOICES = ("none", "gripper", "pen")


def add_tool(
    p: argparse.ArgumentParser,
    text: str,
    default: str | None = "none",
    tools: tuple[str, ...] = TOOL_CHOICES,
) -> None:
    """``--tool``: one of ``tools`` (``text``: what it is for and the default)."""
    p.add_argument("--tool", default=default, metavar="|".join(tools), help=text)


def tool_from(args: argparse.Namespace) -> Any:
    """The :class:`~urctl.tools.Tool` that ``--tool`` names (checked)."""
    from urctl.tools import TOOLS_BY_NAME

    return TOOLS_BY_NAME[check_choice(args.tool, TOOL_CHOICES, "tool")]


def add_deg(p: argparse.ArgumentParser) -> None:
    """``--deg``: joint angles and rotation vectors on the command line are in degrees."""
    p.add_argument(
        "--deg",
        action="store_true",
        help="joint angles and rotation vectors (rx,ry,rz) given on the command line are in "
        "degrees (default radians); positions stay in metres",
    )


def add_dry_run(p: argparse.ArgumentParser) -> None:
    """``--dry-run``: every check of a real run, executed on the kinematic backend."""
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check everything a real run checks (option ranges, reachability, collisions "
        "with the scene) by running it on the kinematic backend; nothing moves on the chosen "
        "backend and no run folder is kept unless --out is given; exits non-zero where the "
        "real run would fail",
    )


def add_run_options(p: argparse.ArgumentParser, methods: tuple[str, ...] = METHODS) -> None:
    p.add_argument(
        "--method",
        default="ik",
        metavar="|".join(methods),
        help=f"control scheme: {', '.join(methods)} (default ik)",
    )
    p.add_argument(
        "--backend",
        default=None,
        metavar="|".join(BACKEND_NAMES),
        help="sim (MuJoCo, default when installed), kinematic (ideal), rtde (real robot)",
    )
    p.add_argument("--host", default=None, help="robot IP address for --backend rtde")
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="FRACTION",
        help="fraction of the joint speed limits to use, in (0, 1] "
        "(default 0.5; 0.25 with --backend rtde)",
    )
    p.add_argument(
        "--preview",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the plan on the simulator first and refuse it if it breaks a limit, "
        "collides or fails (default: on with --backend rtde)",
    )
    p.add_argument(
        "--yes",
        "-y",
        action="store_true",
        help="with --backend rtde: run after a clean preview without asking",
    )
    p.add_argument(
        "--gripper-output",
        type=int,
        default=None,
        metavar="N",
        help="standard digital output 0-7 that closes the gripper (--backend rtde)",
    )
    p.add_argument(
        "--video",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="record an MP4 of the simulated run (sim backend)",
    )
    p.add_argument(
        "--camera",
        default="auto",
        metavar="|".join((*VIEWS, "NAME")),
        help="the video's camera: auto (default) frames the arm, the task's points, the "
        "paper and the obstacles the whole run; front, side, top, iso fix the direction; "
        "overview, the simulation's fixed camera, or NAME, a [[cameras]] table of the "
        "--scene file, stands still",
    )
    p.add_argument(
        "--inject",
        default=None,
        metavar="KIND@T",
        help="inject a fault in the simulated backends: protective-stop|emergency-stop|"
        "disconnect|stall @12.5s or @step:3000 (tests and drills)",
    )
    from urctl.cli.view import add_viewer_options

    add_viewer_options(p)  # --viewer, --viewer-port, --no-browser, --keep-viewer
    add_dry_run(p)
    add_deg(p)
    add_scene(p)
    add_margins(p)
    add_model(p)
    add_json(p)


def add_scene(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scene",
        default=None,
        metavar="FILE",
        help="obstacles to plan around: a TOML file of [[obstacles]] tables (box, sphere, "
        "cylinder; base frame, metres; see the README); self-collision and the table are "
        "always checked",
    )


def add_margins(p: argparse.ArgumentParser) -> None:
    """``--margins MM[,MM,MM]``: the safety margins the run keeps (mm)."""
    p.add_argument(
        "--margins",
        default=None,
        metavar="MM[,MM,MM]",
        help="safety margins in mm: one number for the table, the obstacles and between "
        "links alike, or TABLE,OBSTACLE,SELF (default 10,10,5; a task or scene file's "
        "margins apply when not given)",
    )


def load_margins(args: argparse.Namespace) -> Any:
    """The margins of ``--margins``, else the ``--scene`` file's, else the defaults (``plan``
    and ``view``; the run commands take theirs in the run layer, with a task file's)."""
    from urctl.tasks.scenefile import margins_of

    return margins_of(margins_mm(getattr(args, "margins", None)), getattr(args, "scene", None))


def margins_mm(text: str | None) -> list[float] | None:
    """The numbers of ``--margins MM[,MM,MM]`` (mm, not yet checked), None when not given."""
    if text is None:
        return None
    from urctl.cli.parse import parse_floats

    return parse_floats(text, None, "--margins", " in mm: MM or TABLE,OBSTACLE,SELF").tolist()


def load_scene(args: argparse.Namespace) -> Any:
    """The obstacles of ``--scene`` (None without one), and the scene file's cameras."""
    from urctl.tasks.scenefile import scene_of

    return scene_of(getattr(args, "scene", None))


def print_outputs(out: Path | str, files: list[str], *, dry_run: bool = False) -> None:
    """Print the run folder and every file the run wrote (one line each, never wrapped);
    a dry run's temporary folder is not shown (it is removed at exit)."""
    from urctl.cli.output import console
    from urctl.runs.folder import is_temporary

    c = console()
    if dry_run:
        c.print("dry run: every check passed on the kinematic backend; nothing moved")
    if is_temporary(out):
        c.print("no run folder kept (pass --out DIR to keep the dry run's log and report)")
        return
    c.print(f"run folder: {out}")
    for f in files:
        c.print(f"  wrote {f}")


def finish_run(
    report: dict[str, Any],
    failure: Exception | None,
    json: bool,
    print_table: Callable[[dict[str, Any]], None],
) -> int:
    """Print a run's report (``json``: the report, with the error if it failed; else the
    table and the files written), then raise the run's error; exit 0 when there is none."""
    from urctl.cli.output import print_json, with_error

    if json:
        print_json(with_error(report, failure) if failure else report)
    else:
        print_table(report)
        print_outputs(report["out"], report["files"], dry_run=bool(report.get("dry_run")))
    if failure is not None:
        raise failure
    return 0
