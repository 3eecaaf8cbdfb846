"""One ``draw`` run: a planned drawing (:class:`~urctl.tasks.draw.session.PlanState`) drawn
in a run session, from its first stroke or resumed from a stopped run's folder."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import PEN
from urctl.collision import Scene
from urctl.control.params import ControlParams
from urctl.errors import DrawingStoppedError, InvalidInputError, UrctlError
from urctl.export.deliver import ProgramTarget
from urctl.models import model as get_model
from urctl.reports.rundir import write_json_atomic
from urctl.reports.runlog import LOG_NAME, read_log
from urctl.runs.folder import dry_run_copy, run_files, run_folder
from urctl.runs.options import RunOptions, RunOptionsFor, check_choice, speed_fraction_for
from urctl.runs.session import RunSession, fault_error
from urctl.tasks.draw.session import (
    DrawHow,
    DrawSession,
    PlanState,
    check_fit,
    default_corner,
    first_undone_stroke,
)
from urctl.tasks.draw.settings import DEFAULT_LIFT_M, DEFAULT_PEN_SPEED, TRACE_MODES, DrawSettings
from urctl.tasks.scenefile import margins_of, scene_of
from urctl.tasks.taskfile import TaskConfig, load_task_file

__all__ = [
    "DRAW_METHODS",
    "DrawProgress",
    "DrawRequest",
    "LengthProgress",
    "PlanOnly",
    "draw_plan",
    "resume_drawing",
    "run",
    "stroke_traces",
    "write_plan_only",
    "write_strokes_program",
]

Array = NDArray[np.float64]

#: The control schemes ``urctl draw`` takes.
DRAW_METHODS = ("ik", "rr", "dls")


class LengthProgress:
    """How far a drawing is, in mm of pen-down path: set at each stroke's start and end,
    advanced every control period while a stroke is drawn (at the pen speed), so a long
    stroke moves the bar too. ``redraw(completed_mm, label)`` is called on every change
    (at most every 50 ms of robot time mid-stroke)."""

    #: Robot time (s) between mid-stroke redraws.
    REDRAW_S = 0.05

    def __init__(self, state: PlanState, first_stroke: int, redraw: Any) -> None:
        self.lengths = [
            float(np.sum(np.linalg.norm(np.diff(np.asarray(s, float), axis=0), axis=1)))
            for s in state.strokes
        ]
        self.cum = np.concatenate([[0.0], np.cumsum(self.lengths)])
        self.total_mm = float(self.cum[-1])
        self.pen_speed_mm_s = state.pen_speed * 1000.0
        self.n = len(state.strokes)
        self.k = first_stroke
        self.t_down: float | None = None
        self.last = -1.0
        self.completed_mm = float(self.cum[first_stroke])
        self.label = ""
        self.redraw = redraw

    def _set(self, mm: float) -> None:
        self.completed_mm = mm
        self.redraw(mm, self.label)

    def on_stroke(self, k: int, n: int) -> None:
        self.k, self.t_down = k, None
        self.label = f"stroke {k + 1}/{n}"
        self._set(float(self.cum[k]))

    def on_event(self, kind: str, data: dict[str, Any]) -> None:
        if kind == "pen_down":
            self.t_down = float(data["t"])
        elif kind == "pen_up":
            self.t_down = None
            self._set(float(self.cum[self.k + 1]))

    def observe(self, t: float, q: Any, q_cmd: Any, pe: float, re: float) -> None:
        if self.t_down is None or t - self.last < self.REDRAW_S:
            return
        self.last = t
        done = min(self.lengths[self.k], (t - self.t_down) * self.pen_speed_mm_s)
        self._set(float(self.cum[self.k]) + done)


#: A progress display: ``(state, first_stroke) -> context`` yielding a
#: :class:`LengthProgress` (or None: nothing shown).
DrawProgress = Callable[[PlanState, int], contextlib.AbstractContextManager[LengthProgress | None]]


def write_plan_only(plan: Any, state: PlanState, out: Path, also: list[str]) -> dict[str, Any]:
    """``--plan-only``: the plan's report (``report.json``) in the run folder ``out``, which
    already holds ``plan.svg`` and ``plan.json``; ``also`` lists files written elsewhere."""
    report = {
        "task": "draw",
        "plan_only": True,
        **plan.summary(),
        "fits_workspace": True,
        "out": str(out),
    }
    write_json_atomic(out / "report.json", report)
    report["files"] = list(also) + run_files(out)
    write_json_atomic(out / "report.json", report)
    return report


def stroke_traces(log_path: Path) -> list[tuple[int, Any]]:
    """The pen traces of every stroke the log marks drawn (this and earlier runs')."""
    return [
        (int(r["stroke"]), r.get("trace_mm", []))
        for r in read_log(log_path)
        if r.get("event") == "stroke_done"
    ]


#: The plan's strokes are drawn this far above the sheet in the video (m): on it, they
#: would flicker through the paper's surface.
PLAN_LIFT_M = 0.001


def _draw_in(run: RunSession, session: DrawSession, progress: DrawProgress | None) -> Any:
    """The drawing itself, in an open run session: preview, viewer, log, video, progress."""
    robot, logger = run.robot, run.logger
    session.prepare()
    viewer = run.start_viewer()
    if viewer is not None:
        viewer.show_path(session.path_points_base())
    run.preview(session.run_on, setup=session.add_paper)
    logger.event("start", **session.start_event())
    shown = progress(session.state, session.first_stroke) if progress else None
    paths = session.strokes_base(PLAN_LIFT_M) if run.video_path else []
    with shown or contextlib.nullcontext() as bar, run.video([robot.tcp_pose()[:3, 3]], paths):

        def log(kind: str, **data: Any) -> None:
            if bar is not None:
                bar.on_event(kind, data)
            logger.event(kind, **data)

        rep = session.draw(
            log,
            observer=run.observer(bar.observe if bar else None),
            on_stroke=bar.on_stroke if bar else None,
            viewer=viewer,
        )
    logger.event(
        "end", t=robot.time, success=rep.success, message=rep.message, strokes_done=rep.strokes_done
    )
    return rep


def draw_plan(
    state: PlanState,
    opts: RunOptions,
    out: Path,
    *,
    first_stroke: int = 0,
    edges_img: Any = None,
    progress: DrawProgress | None = None,
    also: tuple[str, ...] = (),
    resumed: bool = False,
) -> tuple[dict[str, Any], UrctlError | None]:
    """Draw the strokes of ``state`` from ``first_stroke`` on in the run folder ``out``; write
    its log and report (``files`` lists ``also`` too; ``resumed``: the report says from
    which stroke it went on). Returns the report and the error of a
    drawing that stopped (a fault's, exit 3, or :class:`~urctl.errors.DrawingStoppedError`)."""
    m = get_model(state.model)
    # bad --pen-speed, --lift or --speed values fail before the backend starts
    settings, params = state.settings(), state.params()
    state.backend = opts.backend
    video = opts.video_path(out)
    replaced_video = bool(video and first_stroke > 0 and Path(video).exists())
    if replaced_video and video:  # a resumed drawing's video replaces the stopped run's
        Path(video).unlink()
    session_scene = state.scene()
    with RunSession.open(opts, out, m, m.home, tool=PEN, scene=session_scene) as run:
        session = DrawSession(
            run.robot, state, first_stroke, scene=session_scene, settings=settings, params=params
        )
        rep = _draw_in(run, session, progress)
    report = session.report(
        rep,
        out,
        previous_traces=stroke_traces(out / LOG_NAME),
        edges_img=edges_img,
        sim_tracking=run.sim_tracking,
    )
    if replaced_video:
        report["video_replaced"] = True
    if resumed:
        report["resumed_from_stroke"] = first_stroke
    report = run.finish(report, *also)
    if report["success"]:
        return report, None
    fault = fault_error(report, f"Continue the drawing with: urctl draw --resume {out}")
    return report, fault or DrawingStoppedError(report["message"], str(out))


def resume_drawing(
    out: Path,
    opts_for: Callable[[str | None], RunOptions],
    *,
    progress: DrawProgress | None = None,
) -> tuple[dict[str, Any] | None, UrctlError | None, int]:
    """``--resume``: go on with the drawing in ``out`` from its first stroke the log does not
    mark done. ``opts_for(backend)`` gives the run options (the folder's backend where none
    is asked for). Returns the report (None when every stroke is drawn), the error and the
    number of strokes. A dry run goes on in a temporary copy of the folder."""
    state = PlanState.load(out, f"--resume {out}")
    log_path = out / LOG_NAME
    first = first_undone_stroke(read_log(log_path) if log_path.exists() else [])
    n = len(state.strokes)
    if first >= n:
        return None, None, n
    opts = opts_for(state.backend)
    if opts.dry_run:
        out = dry_run_copy(out, ("plan.json", LOG_NAME), "draw")
        opts = opts.for_dry_run()
    report, err = draw_plan(state, opts, out, first_stroke=first, progress=progress, resumed=True)
    return report, err, n


@dataclass(frozen=True)
class PlanOnly:
    """Plan the drawing and write its plan into a run folder, no motion (``--plan-only``).

    Attributes:
        out: the run folder (None: a fresh ``runs/draw-<time>``).
        backend / speed: the backend and the speed fraction the plan is kept with (for a
            later ``--resume``); None: the task file's, else the defaults.
    """

    out: str | None = None
    backend: str | None = None
    speed: float | None = None


@dataclass(frozen=True)
class DrawRequest:
    """``urctl draw`` as the command line gives it: plain values (numbers, names, paths),
    merged with the task file and checked once by :func:`run`. Where a value is the command
    line's default, the task file's is used (paper, margin, pen speed, lift, method, model).

    Attributes:
        how: draw (the run options, once the task file's backend and speed are known:
            :data:`~urctl.runs.options.RunOptionsFor`; with ``resume`` always) or plan only
            (:class:`PlanOnly`).
        program: write the planned drawing as a URScript program instead of drawing it
            (:class:`~urctl.export.deliver.ProgramTarget`; its ``speed``, else the task
            file's, times it), or None; the run options of ``how`` are checked all the same.
        image: the PNG, JPEG or SVG to draw, or None (with ``resume``).
        resume: a stopped drawing's run folder to go on with, or None.
        task: the task file (corner, paper, options, obstacles), or None.
        paper: the paper's name or ``WxH`` (mm); margin: its free margin (mm).
        corner: the pen's TCP pose vector ``x,y,z,rx,ry,rz`` at the paper's corner, in base
            (m, rad), or None (the task file's, else a sheet centred in front of the base).
        trace / tone / levels / detail / threshold / fill: how an image becomes lines
            (:class:`~urctl.tasks.draw.plan.TraceOptions`).
        pen_speed: the drawing speed's upper bound (m/s); lift: the pen-up height (m).
        method / model: the control scheme's and the robot model's names.
        scene: the scene file (obstacles, cameras, margins), or None.
        margins: the safety margins asked for (1 or 3 numbers, mm), or None.
        strokes_out / svg_out: where to write the strokes JSON and the plan's SVG too.
    """

    how: RunOptionsFor | PlanOnly
    program: ProgramTarget | None = None
    image: str | None = None
    resume: str | None = None
    task: str | None = None
    paper: str = "a4"
    margin: float = 10.0
    corner: Array | None = None
    trace: str = "auto"
    tone: str = "none"
    levels: int = 5
    detail: float | None = None
    threshold: float | None = None
    fill: str = "none"
    pen_speed: float = DEFAULT_PEN_SPEED
    lift: float = DEFAULT_LIFT_M
    method: str = "ik"
    model: str = "ur5"
    scene: str | None = None
    margins: list[float] | None = None
    strokes_out: str | None = None
    svg_out: str | None = None


#: The draw options a task file may set: a task file's value is used where the request has
#: the command line's default (:class:`DrawRequest`'s).
_TASK_OPTIONS = ("paper", "margin", "pen_speed", "lift", "method", "model")


def run(
    request: DrawRequest,
    *,
    progress: DrawProgress | None = None,
    say: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], UrctlError | None]:
    """``urctl draw``: merge ``request`` with its task file and check it once (bad input
    raises before anything moves or is written), plan the drawing and check that it fits
    the workspace, then draw it (the report, and the error of a drawing that stopped), go on
    with a stopped one (``resume``), write the plan only or write it as a program (its
    summary). ``say`` hears what the user should know about the plan before it is drawn
    (how a raster was traced, what was skipped); ``progress``: the drawing's display.

    A resumed drawing whose strokes are all drawn returns ``{"already_drawn": True,
    "strokes": n, "out": folder}`` and runs nothing. Ctrl-C while drawing raises
    :class:`KeyboardInterrupt` with the ``--resume`` hint."""
    cfg = load_task_file(request.task) if request.task else TaskConfig()
    request = _with_task(request, cfg)
    if request.method not in DRAW_METHODS:
        raise InvalidInputError(
            f"unknown drawing method {request.method!r}; choose one of: {', '.join(DRAW_METHODS)}"
        )
    how = request.how
    if request.resume:
        return _resume(Path(request.resume), how, cfg, progress)
    # backend, --host, --video, --inject, --speed: checked before anything is written
    opts = how(cfg.get("backend"), cfg.get("speed")).for_dry_run() if callable(how) else None
    plan, state, scene = _planned(request, cfg, opts)
    target = request.program
    if target is not None:
        speed = cfg.get("speed") if target.speed is None else target.speed
        summary = write_strokes_program(
            plan.strokes, state.T_base_paper, request.model, target, speed, state.settings(), scene
        )
        return summary, None
    extra = _write_extra(plan, request)
    if say is not None:
        for note in plan_notes(plan):
            say(note)
    if isinstance(how, PlanOnly):
        out = run_folder(how.out, "draw")
        _write_plan(plan, state, out)
        return write_plan_only(plan, state, out, extra), None
    assert opts is not None  # a callable how made the options
    out = run_folder(opts.out, "draw", dry_run=opts.dry_run)
    _write_plan(plan, state, out)
    return _hint_on_interrupt(
        out,
        lambda: draw_plan(
            state,
            opts,
            out,
            edges_img=plan.compare_panels(4.0),
            progress=progress,
            also=tuple(extra),
        ),
    )


def _with_task(request: DrawRequest, cfg: TaskConfig) -> DrawRequest:
    """``request`` with the task file's draw options where it has the command line's
    defaults; a task file meant for another tool or scheme is refused naming its line."""
    if "tool" in cfg and cfg["tool"] != "pen":
        raise cfg.error("tool", f"draw uses the pen, not tool = {cfg['tool']!r}; drop the key")
    if "method" in cfg and cfg["method"] not in DRAW_METHODS:
        raise cfg.error(
            "method", f"draw takes method = {' | '.join(DRAW_METHODS)}, not {cfg['method']!r}"
        )
    defaults = DrawRequest(how=request.how)
    taken = {
        key: cfg[key]
        for key in _TASK_OPTIONS
        if key in cfg and getattr(request, key) == getattr(defaults, key)
    }
    return dataclasses.replace(request, **taken)


def _planned(
    request: DrawRequest, cfg: TaskConfig, opts: RunOptions | None
) -> tuple[Any, PlanState, Scene | None]:
    """The drawing's plan, its state and the obstacles: the options' ranges checked, the
    image planned on the paper at its corner, and the fit in the workspace checked, as the
    run checks it before moving (no folder for a drawing that cannot be drawn)."""
    from urctl.se3 import as_pose
    from urctl.tasks.draw import T_base_paper_from_tcp

    check_choice(request.trace, TRACE_MODES, "--trace mode")
    DrawSettings(pen_speed=request.pen_speed, lift_m=request.lift)
    plan = _plan(request)
    corner = request.corner
    if corner is None:
        corner = cfg["corner"] if "corner" in cfg else default_corner(plan.paper_mm)
    T_base_paper = T_base_paper_from_tcp(as_pose(np.asarray(corner, float), "--corner"))
    how = _draw_how(request, cfg, opts)
    scene = scene_of(request.scene, cfg.get("obstacles"))
    margins = margins_of(request.margins, request.scene, cfg.get("margins"))
    state = PlanState.from_plan(plan, T_base_paper, str(request.image), how, scene, margins)
    check_fit(state)
    return plan, state, scene


def _plan(request: DrawRequest) -> Any:
    """The :class:`~urctl.tasks.draw.DrawingPlan` of the request's image on its paper."""
    from urctl.tasks.draw import plan_drawing
    from urctl.tasks.draw.plan import TraceOptions

    if not request.image:
        raise InvalidInputError("draw needs an IMAGE (PNG, JPEG or SVG), or --resume DIR")
    return plan_drawing(
        request.image,
        paper=request.paper,
        margin_mm=request.margin,
        trace=TraceOptions(
            mode=request.trace,
            tone=request.tone,
            levels=request.levels,
            detail=request.detail,
            threshold=request.threshold,
            fill=request.fill,
        ),
    )


def _draw_how(request: DrawRequest, cfg: TaskConfig, opts: RunOptions | None) -> DrawHow:
    """How the drawing is to be drawn: the run options' backend and speed fraction, or (to
    plan only) the request's own, else the task file's."""
    backend: str | None
    if opts is not None:
        backend, speed = opts.backend, opts.speed_fraction
    else:  # plan only: no run options were made
        given = request.how if isinstance(request.how, PlanOnly) else PlanOnly()
        backend = given.backend or cfg.get("backend")
        speed = speed_fraction_for(
            backend, cfg.get("speed") if given.speed is None else given.speed
        )
    return DrawHow(request.method, request.model, backend, request.pen_speed, request.lift, speed)


def plan_notes(plan: Any) -> list[str]:
    """What the user should know about the plan: how a raster was traced, what was skipped."""
    notes = []
    if plan.tone == "hatch":
        notes.append(f"--tone hatch: {plan.levels} grey levels, {plan.stroke_count} hatch lines")
    elif plan.trace_mode:
        why = f": {plan.trace_reason}" if plan.trace_reason else ""
        notes.append(f"--trace {plan.trace_mode}{why}")
    notes.extend(f"skipped {s}" for s in plan.skipped)
    return notes


def _write_extra(plan: Any, request: DrawRequest) -> list[str]:
    """The strokes JSON and the SVG the request asks for, written; their paths."""
    if request.strokes_out:
        _write_checked(request.strokes_out, plan.write_strokes_json)
    if request.svg_out:
        _write_checked(request.svg_out, plan.write_svg)
    return [str(f) for f in (request.strokes_out, request.svg_out) if f]


def _write_checked(path: str, writer: Callable[[Path], Any]) -> None:
    p = Path(path)
    if p.parent and not p.parent.exists():
        raise InvalidInputError(f"cannot write {path!r}: folder {str(p.parent)!r} does not exist")
    try:
        writer(p)
    except OSError as exc:
        raise InvalidInputError(f"cannot write {path!r}: {exc.strerror or exc}") from None


def _write_plan(plan: Any, state: PlanState, out: Path) -> None:
    """``plan.svg`` and ``plan.json`` (what ``--resume`` goes on from) in the run folder."""
    plan.write_svg(out / "plan.svg")
    write_json_atomic(out / "plan.json", state.to_dict())


def _hint_on_interrupt(out: Path, draw: Callable[[], Any]) -> Any:
    """``draw()``; on Ctrl-C the interruption carries the ``--resume`` hint (as a fault
    gives it), which the command line prints as its one line."""
    try:
        return draw()
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            "drawing interrupted: the robot was stopped and the log kept. "
            f"Continue the drawing with: urctl draw --resume {out}"
        ) from None


def _resume(
    out: Path,
    how: RunOptionsFor | PlanOnly,
    cfg: TaskConfig,
    progress: DrawProgress | None,
) -> tuple[dict[str, Any], UrctlError | None]:
    """``--resume``: :func:`resume_drawing` with the run options ``how`` makes (the task
    file's backend, else the folder's, where the command line names none)."""
    if not callable(how):
        raise InvalidInputError("--resume draws: drop --plan-only")

    def opts_for(backend: str | None) -> RunOptions:
        return how(cfg.get("backend") or backend, cfg.get("speed"))

    report, err, n = _hint_on_interrupt(
        out, lambda: resume_drawing(out, opts_for, progress=progress)
    )
    if report is None:
        return {"already_drawn": True, "strokes": n, "out": str(out)}, None
    return report, err


def write_strokes_program(
    strokes: list[Any],
    T_base_paper: Array,
    model: str,
    target: ProgramTarget,
    speed: float | None,
    settings: DrawSettings | None = None,
    scene: Scene | None = None,
) -> dict[str, Any]:
    """The drawing of ``strokes`` (paper mm) on the sheet at ``T_base_paper`` (base, m) as a
    URScript program for ``model``, timed at the speed fraction ``speed`` (None: the
    simulated backends' default) with ``settings``' pen speed and lift (None: the defaults)
    around ``scene``'s obstacles, written (and sent) to ``target`` in parts of at most 500
    moves; returns the program's summary. What ``draw --urscript`` and ``export
    STROKES.json`` write."""
    from urctl.export.deliver import deliver
    from urctl.export.draw import export_drawing
    from urctl.export.urscript import ExportOptions

    target.check()
    fraction = speed_fraction_for("sim", speed)
    result, rep = export_drawing(
        strokes,
        T_base_paper,
        get_model(model),
        settings=settings,
        params=ControlParams(speed_fraction=fraction),
        scene=scene,
        options=ExportOptions(name="urctl_drawing"),
    )
    return deliver(result, target, rep.drawing_time_s, [], parts=True)


def export_strokes(
    path: str, corner: Array | None, model: str, target: ProgramTarget
) -> dict[str, Any]:
    """``urctl export STROKES.json``: the strokes JSON at ``path`` (``draw --strokes-out``) as
    a program on the sheet whose corner the pen's TCP pose vector ``corner`` touches (base,
    m and rad; None: a sheet centred in front of the base); see
    :func:`write_strokes_program`."""
    from urctl.se3 import pose_from_vector
    from urctl.tasks.draw import T_base_paper_from_tcp
    from urctl.tasks.draw.plan import load_strokes_json

    strokes, paper_mm = load_strokes_json(path)
    vector = default_corner(paper_mm) if corner is None else corner
    T_base_paper = T_base_paper_from_tcp(pose_from_vector(vector))
    return write_strokes_program(strokes, T_base_paper, model, target, target.speed)
