"""``urctl draw``: plan a drawing from an image (or SVG) and draw it with a pen.

The paper corner is given as the pen's TCP pose touching the paper's corner (what ``urctl
teach --name corner`` records: jog the pen onto the corner and save the pose): tool z into
the paper, tool x along the paper's width. Default: a sheet on the table centred
0.5 m in front of the base.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from urctl.cli.common import add_run_options, margins_mm, print_outputs, run_options
from urctl.cli.export import add_urscript_options, print_program, program_target
from urctl.cli.output import console, print_json, progress_bar, with_error
from urctl.cli.parse import parse_pose_vector
from urctl.tasks.draw.settings import DEFAULT_LIFT_M, DEFAULT_PEN_SPEED, TRACE_MODES

if TYPE_CHECKING:
    from urctl.runs.draw import DrawRequest, LengthProgress, PlanOnly
    from urctl.runs.options import RunOptions, RunOptionsFor
    from urctl.tasks.draw.session import PlanState

__all__ = ["DRAW_METHODS", "cmd_draw", "draw_request", "register"]

DRAW_METHODS = ("ik", "rr", "dls")  # urctl.runs.draw.DRAW_METHODS


def _paper_help() -> str:
    from urctl.tasks.draw.paper import PAPER_SIZES_MM

    return (
        f"paper: {', '.join(PAPER_SIZES_MM)} (add -landscape to turn it, e.g. a4-landscape) "
        "or WxH in mm (default a4)"
    )


def _add_image_options(p: argparse.ArgumentParser) -> None:
    """How a PNG/JPEG becomes lines (outlines or hatched tones)."""
    p.add_argument(
        "--trace",
        default="auto",
        metavar="|".join(TRACE_MODES),
        help="how a PNG/JPEG becomes lines: edges (outlines, for photos and filled shapes), "
        "centerline (each dark line drawn once, for line art) or auto (centerline for dark "
        "thin lines on a light ground, else edges; default)",
    )
    p.add_argument(
        "--tone",
        default="none",
        choices=("none", "hatch"),
        help="a PNG/JPEG's tones: hatch (each grey level hatched at a density that follows "
        "its darkness, cross-hatched in the darks) or none (outlines only, --trace; default)",
    )
    p.add_argument(
        "--fill",
        default="none",
        choices=("none", "hatch"),
        help="an SVG's fills: hatch (each visible fill hatched at 45 deg, by its fill rule, "
        "at --detail's spacing; a fill-only shape's outline drawn too) or none (strokes only; "
        "default)",
    )
    p.add_argument(
        "--levels",
        type=int,
        default=5,
        metavar="N",
        help="grey levels of --tone hatch, the lightest left as paper (2-9, default 5)",
    )
    p.add_argument(
        "--detail",
        type=float,
        default=None,
        metavar="0-1",
        help="how fine (default 0.5): --tone hatch's line spacing (3 mm at 0 to 0.8 mm at 1) "
        "and smoothing; for outlines the blur before edge detection (0 heavy, 1 light)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="GREY",
        help="0-255: --tone hatch's lightest grey that gets ink (default: equal steps); "
        "outlines: the edge detector's upper threshold (--trace edges) or the darkness cut of "
        "--trace centerline (default: chosen from the image)",
    )


def _add_pen_options(p: argparse.ArgumentParser) -> None:
    """The pen's speed bound and lift height."""
    p.add_argument(
        "--pen-speed",
        type=float,
        default=DEFAULT_PEN_SPEED,
        metavar="M/S",
        help=f"upper bound on the drawing speed (default {DEFAULT_PEN_SPEED:g}; the joint "
        "limits and the strokes' corners decide the speed under it)",
    )
    p.add_argument(
        "--lift",
        type=float,
        default=DEFAULT_LIFT_M,
        metavar="M",
        help=f"pen-up height (default {DEFAULT_LIFT_M:g} m)",
    )


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("draw", help="draw an image (PNG/JPEG edges or SVG paths) with a pen")
    p.add_argument("image", nargs="?", help="PNG/JPEG (its lines are drawn) or SVG (its paths)")
    p.add_argument("--paper", default="a4", help=_paper_help())
    p.add_argument(
        "--margin",
        type=float,
        default=10.0,
        metavar="MM",
        help="free margin of the paper (default 10 mm; the safety margins are --margins)",
    )
    p.add_argument(
        "--corner",
        default=None,
        metavar="X,Y,Z,RX,RY,RZ",
        help="pen TCP pose touching the paper corner, in base (default: sheet centred 0.5 m in front)",
    )
    _add_image_options(p)
    _add_pen_options(p)
    p.add_argument(
        "--plan-only",
        action="store_true",
        help="plan and write plan.svg, no motion (the options and the workspace fit are checked)",
    )
    p.add_argument(
        "--strokes-out", default=None, metavar="FILE.json", help="write the strokes (mm) in order"
    )
    p.add_argument("--svg-out", default=None, metavar="FILE.svg", help="write the plan as SVG")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="report folder (default runs/draw-<time>)"
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue an interrupted drawing in DIR from its first unfinished stroke",
    )
    p.add_argument(
        "--task",
        default=None,
        metavar="FILE.toml",
        help="task file: corner, paper, margin, pen_speed, lift, method, model, backend, speed "
        "and [[obstacles]] (options given on the command line win)",
    )
    add_run_options(p, DRAW_METHODS)
    add_urscript_options(p)
    p.set_defaults(func=cmd_draw)


def draw_request(args: argparse.Namespace) -> DrawRequest:
    """The :class:`~urctl.runs.draw.DrawRequest` of ``urctl draw``'s arguments: the text
    parsed into numbers (m, rad), names and paths; the run layer merges them with the task
    file and checks the rest."""
    from urctl.runs.draw import DrawRequest, PlanOnly

    def options_for(backend: str | None, speed: float | None) -> RunOptions:
        return run_options(args, backend=backend, speed=speed)

    how: RunOptionsFor | PlanOnly = options_for
    if args.plan_only and not args.resume:  # a resumed drawing is drawn
        how = PlanOnly(out=args.out, backend=args.backend, speed=args.speed)
    urscript = getattr(args, "urscript", None) and not args.resume
    deg = bool(getattr(args, "deg", False))
    return DrawRequest(
        how=how,
        program=program_target(args) if urscript else None,
        image=args.image,
        resume=args.resume,
        task=args.task,
        paper=args.paper,
        margin=args.margin,
        corner=parse_pose_vector(args.corner, "--corner", deg=deg) if args.corner else None,
        trace=getattr(args, "trace", "auto"),
        tone=getattr(args, "tone", "none"),
        levels=getattr(args, "levels", 5),
        detail=getattr(args, "detail", None),
        threshold=getattr(args, "threshold", None),
        fill=getattr(args, "fill", "none"),
        pen_speed=args.pen_speed,
        lift=args.lift,
        method=args.method,
        model=args.model,
        scene=getattr(args, "scene", None),
        margins=margins_mm(getattr(args, "margins", None)),
        strokes_out=args.strokes_out,
        svg_out=args.svg_out,
    )


def cmd_draw(args: argparse.Namespace) -> int:
    """Parse, draw (or plan, resume, write the program) in one call to the run layer, print
    the result."""
    from urctl.runs.draw import PlanOnly, run

    json = bool(getattr(args, "json", False))
    request = draw_request(args)
    say = None if json else console().print
    report, err = run(request, progress=length_progress(not json), say=say)
    if report.get("already_drawn"):  # a resumed drawing with nothing left to draw
        n, out = report["strokes"], report["out"]
        console(stderr=True).print(f"all {n} strokes of {out} are already drawn")
        return 0
    if request.program is not None:  # the drawing was written as a program
        print_program(report, json)
        return 0
    if isinstance(request.how, PlanOnly):
        return _print_plan_only(report, json)
    return _finish(report, err, json)


def _print_plan_only(report: dict[str, Any], json: bool) -> int:
    if json:
        print_json(report)
        return 0
    console().print(
        f"planned {report['strokes']} strokes, {report['points']} points; "
        f"pen down {report['pen_down_length_mm'] / 1000:.3f} m, pen-up travel "
        f"{report['pen_up_travel_mm'] / 1000:.3f} m, in {report['plan_time_s']:.2f} s; "
        "fits the workspace"
    )
    print_outputs(report["out"], report["files"])
    return 0


def length_progress(enabled: bool) -> Any:
    """The progress display :func:`urctl.runs.draw.draw_plan` opens."""
    return lambda state, first_stroke: _length_progress(enabled, state, first_stroke)


@contextlib.contextmanager
def _length_progress(
    enabled: bool, state: PlanState, first_stroke: int
) -> Iterator[LengthProgress | None]:
    """A rich progress bar driven by :class:`LengthProgress` (None when disabled or stderr
    is not a terminal)."""
    from urctl.runs.draw import LengthProgress

    with progress_bar(enabled, "{task.completed:.0f}/{task.total:.0f} mm") as prog:
        if prog is None:
            yield None
            return
        label = f"draw {state.method}"
        task_id = prog.add_task(label, total=1.0)
        bar = LengthProgress(
            state,
            first_stroke,
            lambda mm, what: prog.update(task_id, completed=mm, description=f"{label}: {what}"),
        )
        prog.update(task_id, total=bar.total_mm, completed=bar.completed_mm)
        yield bar
        prog.update(task_id, completed=bar.total_mm)


def _finish(report: dict[str, Any], err: Exception | None, as_json: bool) -> int:
    """Print the drawing's report (a table line, or JSON), then raise its error if any."""
    out = report["out"]
    video = report.get("video")
    files = report["files"]
    if as_json:
        print_json(with_error(report, err) if err is not None else report)
    else:
        c = console()
        ok = "[green]done[/]" if report["success"] else f"[red]stopped[/]: {report['message']}"
        dev = report.get("max_path_deviation_m")
        clear = report.get("min_table_clearance_m")
        dry = ""
        if report.get("dry_run"):
            dry = f"dry run for --backend {report.get('dry_run_for')} (on the kinematic backend, nothing moved): "
        c.print(
            dry
            + f"{ok}: {report['strokes_done']}/{report['strokes']} strokes ({report['points']} points), "
            f"pen down {report['pen_down_length_m']:.3f} m, pen-up travel {report['pen_up_travel_m']:.3f} m, "
            f"plan {report['plan_time_s']:.2f} s, drawing {report['drawing_time_s']:.1f} s robot time "
            f"({report['wall_time_s']:.1f} s wall), max pen deviation "
            + (f"{dev * 1000:.3f} mm" if dev is not None else "-")
            + (
                f", collisions {report['collisions']}"
                if report.get("collisions") is not None
                else ", collisions not measured (no contact model on this backend)"
            )
            + (
                f", min clearance with the pen up {clear * 1000:.1f} mm"
                if clear is not None
                else ""
            )
        )
        mg = report.get("margins")
        if mg:
            c.print(
                f"margins: table {mg['table_mm']:g} mm, obstacles {mg['obstacle_mm']:g} mm, "
                f"between links {mg['self_mm']:g} mm"
            )
        pen = report.get("pen") or {}
        tip = pen.get("min_tip_height_m")
        if tip is not None and tip < 0:
            c.print(
                f"pen: its tip went {-tip * 1000:.1f} mm into the paper while drawing "
                f"(commanded {pen.get('press_m', 0) * 1000:.0f} mm: the sprung pen presses on "
                "the paper; expected, not a collision)"
            )
        if report.get("drawn_png") is None:
            c.print("drawn: nothing (no stroke was drawn)")
        if report.get("video_replaced"):
            c.print(f"video: {video} replaced the stopped run's partial video")
        print_outputs(out, files, dry_run=bool(report.get("dry_run")))
    if err is not None:
        raise err
    return 0
