"""``urctl draw``: plan a drawing from an image (or SVG) and draw it with a pen.

The paper corner is given as the pen's TCP pose touching the paper's corner (what ``urctl
teach --name corner`` records: jog the pen onto the corner and save the pose): tool z into
the paper, tool x along the paper's width. Default: a sheet on the table centred
0.5 m in front of the base.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from urctl.cli.common import (
    RunOptions,
    add_obstacles,
    add_run_options,
    load_scene,
    make_robot,
    maybe_video,
    preview_guard,
    speed_fraction,
)
from urctl.cli.output import console, print_json
from urctl.cli.parse import parse_pose
from urctl.errors import DrawingStoppedError, InvalidInputError
from urctl.models import model as get_model
from urctl.reports.rundir import write_json_atomic
from urctl.tasks.draw.run import DEFAULT_LIFT_M, DEFAULT_PEN_SPEED
from urctl.tasks.draw.session import DrawSession, PlanState, default_corner, first_undone_stroke

__all__ = ["DRAW_METHODS", "cmd_draw", "default_corner", "demo_drawings", "execute", "register"]

DRAW_METHODS = ("ik", "rr", "dls")


def _setup_preview(robot: Any, session: DrawSession) -> None:
    """The preview simulator gets the same sheet and obstacles as the run."""
    session.add_paper(robot)
    add_obstacles(robot, session.scene)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("draw", help="draw an image (PNG/JPEG edges or SVG paths) with a pen")
    p.add_argument("image", nargs="?", help="PNG/JPEG (its edges are drawn) or SVG (its paths)")
    p.add_argument("--paper", default="a4", help="a4, a5, letter or WxH in mm (default a4)")
    p.add_argument(
        "--margin", type=float, default=10.0, metavar="MM", help="free margin (default 10 mm)"
    )
    p.add_argument(
        "--corner",
        default=None,
        metavar="X,Y,Z,RX,RY,RZ",
        help="pen TCP pose touching the paper corner, in base (default: sheet centred 0.5 m in front)",
    )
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
    p.add_argument("--plan-only", action="store_true", help="plan and write plan.svg, no motion")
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
        "--task", default=None, metavar="FILE.toml", help="task file with corner and options"
    )
    add_run_options(p, DRAW_METHODS)
    p.set_defaults(func=cmd_draw)


def _plan(args: argparse.Namespace) -> Any:
    from urctl.tasks.draw import plan_drawing

    if not args.image:
        raise InvalidInputError("draw needs an IMAGE (PNG, JPEG or SVG), or --resume DIR")
    return plan_drawing(args.image, paper=args.paper, margin_mm=args.margin)


def cmd_draw(args: argparse.Namespace) -> int:
    from urctl.reports.rundir import make_run_dir

    if args.method is None or args.method not in DRAW_METHODS:
        raise InvalidInputError(
            f"unknown drawing method {args.method!r}; choose one of: {', '.join(DRAW_METHODS)}"
        )
    cfg: dict[str, Any] = {}
    if args.task:
        from urctl.tasks.taskfile import load_task_file

        cfg = load_task_file(args.task)
    if args.resume:
        return _resume(args)
    plan = _plan(args)
    corner_vec = (
        parse_pose(args.corner, "--corner")
        if args.corner
        else (cfg["corner"] if "corner" in cfg else default_corner(plan.paper_mm))
    )
    from urctl.se3 import as_pose
    from urctl.tasks.draw import T_base_paper_from_tcp

    T_base_paper = T_base_paper_from_tcp(as_pose(np.asarray(corner_vec, float), "--corner"))
    if args.strokes_out:
        _write_checked(args.strokes_out, plan.write_strokes_json)
    if args.svg_out:
        _write_checked(args.svg_out, plan.write_svg)
    out = make_run_dir(args.out, "draw")
    plan.write_svg(out / "plan.svg")
    state = PlanState.from_plan(
        plan,
        T_base_paper,
        str(args.image),
        method=args.method,
        model=args.model,
        backend=args.backend,
        pen_speed=args.pen_speed,
        lift=args.lift,
        speed=speed_fraction(args),
        scene=load_scene(args, cfg),
    )
    write_json_atomic(out / "plan.json", state.to_dict())
    if args.plan_only:
        report = {
            "task": "draw",
            "plan_only": True,
            **plan.summary(),
            "out": str(out),
            "drawing_time_s": 0.0,
            "max_path_deviation_m": None,
            "collisions": 0,
        }
        write_json_atomic(out / "report.json", report)
        if args.json:
            print_json(report)
        else:
            console().print(
                f"planned {plan.stroke_count} strokes, {plan.point_count} points; "
                f"pen down {plan.pen_down_length_mm / 1000:.3f} m, pen-up travel "
                f"{plan.pen_up_travel_mm / 1000:.3f} m, in {plan.plan_time_s:.2f} s; "
                f"plan: {out / 'plan.svg'}"
            )
        return 0
    opts = RunOptions.from_args(args, state.backend)
    report = execute(state, opts, out, first_stroke=0, edges_img=plan.edges_raster(4.0))
    return _finish(report, opts, out)


def _write_checked(path: str, writer: Any) -> None:
    p = Path(path)
    if p.parent and not p.parent.exists():
        raise InvalidInputError(f"cannot write {path!r}: folder {str(p.parent)!r} does not exist")
    try:
        writer(p)
    except OSError as exc:
        raise InvalidInputError(f"cannot write {path!r}: {exc.strerror or exc}") from None


def execute(
    state: PlanState,
    opts: RunOptions,
    out: Path,
    *,
    first_stroke: int,
    edges_img: Any = None,
    show_progress: bool | None = None,
) -> dict[str, Any]:
    """Draw the strokes of ``state`` from ``first_stroke`` on; write the run folder's log
    and report. The drawing and its report are
    :class:`~urctl.tasks.draw.session.DrawSession`'s; this opens and closes the backend,
    the log, the viewer and the video around it."""
    from urctl.backends.base import PEN
    from urctl.cli.common import RunResources, chain_observers, start_viewer, viewer_observer
    from urctl.cli.pick_place import progress
    from urctl.reports.runlog import LOG_NAME, RunLogger, read_log

    m = get_model(state.model)
    # bad --pen-speed, --lift or --speed values fail before the backend starts
    settings, params = state.settings(), state.params()
    state.backend = opts.backend
    robot = make_robot(opts, m, m.home, PEN)
    session = DrawSession(robot, state, first_stroke, settings=settings, params=params)
    add_obstacles(robot, session.scene)
    log_path = out / LOG_NAME
    logger = RunLogger(log_path)
    video = None if opts.video is None else (opts.video or str(out / "video.mp4"))
    show = (not opts.json) if show_progress is None else show_progress
    with RunResources(robot, logger) as run:
        session.prepare()
        viewer = run.viewer = start_viewer(opts, m, PEN.T_tool0_tcp)
        if viewer is not None:
            viewer.show_path(session.path_points_base())
        preview_guard(
            opts, robot, session.run_on, tool=PEN, setup=lambda r: _setup_preview(r, session)
        )
        logger.event("start", **session.start_event())
        with (
            progress(show, len(state.strokes), f"draw {state.method}") as cb,
            maybe_video(robot, video),
        ):
            rep = session.draw(
                logger.event,
                observer=chain_observers(logger, viewer_observer(viewer)),
                on_stroke=(lambda k, n: cb(k, n, f"stroke {k + 1}/{n}")) if cb else None,
                viewer=viewer,
            )
        logger.event(
            "end",
            t=robot.time,
            success=rep.success,
            message=rep.message,
            strokes_done=rep.strokes_done,
        )
    # the traces of every stroke drawn so far (this run's and a resumed run's earlier ones)
    previous = [
        (int(r["stroke"]), r.get("trace_mm", []))
        for r in read_log(log_path)
        if r.get("event") == "stroke_done"
    ]
    report = session.report(
        rep, out, previous_traces=previous, edges_img=edges_img, sim_tracking=run.sim_tracking
    )
    if video:
        report["video"] = video
    write_json_atomic(out / "report.json", report)
    return report


def _finish(report: dict[str, Any], opts: RunOptions, out: Path) -> int:
    if opts.json:
        print_json(report)
    else:
        c = console()
        ok = "[green]done[/]" if report["success"] else f"[red]stopped[/]: {report['message']}"
        dev = report.get("max_path_deviation_m")
        c.print(
            f"{ok}: {report['strokes_done']}/{report['strokes']} strokes ({report['points']} points), "
            f"pen down {report['pen_down_length_m']:.3f} m, pen-up travel {report['pen_up_travel_m']:.3f} m, "
            f"plan {report['plan_time_s']:.2f} s, drawing {report['drawing_time_s']:.1f} s robot time "
            f"({report['wall_time_s']:.1f} s wall), max deviation "
            + (f"{dev * 1000:.3f} mm" if dev is not None else "-")
            + f", collisions {report['collisions']}"
        )
        c.print(
            f"report: {out}/report.json, plan: {out}/plan.svg"
            + (f", drawn: {report['drawn_png']}" if report.get("drawn_png") else "")
        )
    if not report["success"]:
        from urctl.cli.common import fault_exit

        fault_exit(report, f"Continue the drawing with: urctl draw --resume {out}")
        raise DrawingStoppedError(report["message"], str(out))
    return 0


def _resume(args: argparse.Namespace) -> int:
    from urctl.reports.runlog import LOG_NAME, read_log

    out = Path(args.resume)
    state = PlanState.load(out, f"--resume {args.resume}")
    log_path = out / LOG_NAME
    first = first_undone_stroke(read_log(log_path) if log_path.exists() else [])
    n = len(state.strokes)
    if first >= n:
        console(stderr=True).print(f"all {n} strokes of {out} are already drawn")
        return 0
    opts = RunOptions.from_args(args, args.backend or state.backend)
    report = execute(state, opts, out, first_stroke=first)
    report["resumed_from_stroke"] = first
    write_json_atomic(out / "report.json", report)
    return _finish(report, opts, out)


def demo_drawings(
    root: Path, backend: str, video: bool, quiet: bool, c: Any
) -> list[dict[str, Any]]:
    """The demo's drawings: the smiley and the logo silhouette shipped with urctl."""
    import time

    import urctl.tasks.draw as draw_pkg
    from urctl.reports.rundir import make_run_dir
    from urctl.tasks.draw import T_base_paper_from_tcp, plan_drawing

    asset_dir = Path(draw_pkg.__file__).parent / "assets"
    assets = {name: asset_dir / f"{name}.png" for name in ("smiley", "logo")}
    if not all(p.is_file() for p in assets.values()):
        from urctl.tasks.draw.demo_images import write_assets

        assets = {p.stem: p for p in write_assets(root / "images")}
    rows = []
    for name, paper, method in (("smiley", "120x120", "ik"), ("logo", "150x150", "rr")):
        out = make_run_dir(str(root / f"draw-{name}"), "draw")
        wall0 = time.perf_counter()
        plan = plan_drawing(str(assets[name]), paper=paper, margin_mm=10.0)
        plan.write_svg(out / "plan.svg")
        T = T_base_paper_from_tcp(default_corner(plan.paper_mm))
        state = PlanState.from_plan(
            plan,
            T,
            str(assets[name]),
            method=method,
            model="ur5",
            backend=backend,
            pen_speed=DEFAULT_PEN_SPEED,
            lift=DEFAULT_LIFT_M,
            speed=0.5,
        )
        write_json_atomic(out / "plan.json", state.to_dict())
        opts = RunOptions(
            backend=backend, json=quiet, video=(str(out / "video.mp4") if video else None)
        )
        rep = execute(
            state,
            opts,
            out,
            first_stroke=0,
            edges_img=plan.edges_raster(4.0),
            show_progress=not quiet,
        )
        wall = time.perf_counter() - wall0
        dev = rep.get("max_path_deviation_m")
        rows.append(
            {
                "task": f"draw {name}",
                "method": method,
                "success": rep["success"],
                "max_position_error_m": dev if dev is not None else float("nan"),
                "max_rotation_error": float("nan"),
                "object_final_error_m": None,
                "collisions": rep["collisions"],
                "robot_time_s": rep["drawing_time_s"],
                "wall_time_s": wall,
                "max_joint_speed_ratio": rep["max_joint_speed_ratio"],
                "out": str(out),
                "message": rep["message"],
                "strokes": rep["strokes"],
            }
        )
        c.print(
            f"  draw {name} ({method}): {'ok' if rep['success'] else 'FAILED ' + rep['message']} "
            f"({rep['strokes']} strokes, {rep['drawing_time_s']:.1f} s robot time, {wall:.1f} s wall)"
        )
    return rows
