"""One ``pick-place`` run: the task of :mod:`urctl.tasks.pick_place` in a run session, with
its run folder (log, report, plots, video)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import GRIPPER, NO_TOOL, Tool
from urctl.collision import DEFAULT_MARGINS, Margins
from urctl.control.params import ControlParams, check_method
from urctl.errors import InvalidInputError, PickPlaceFailedError, UrctlError
from urctl.export.deliver import ProgramTarget
from urctl.models import URModel, check_joint_values
from urctl.models import model as get_model
from urctl.runs.folder import is_temporary, run_folder
from urctl.runs.options import RunOptions, RunOptionsFor, check_choice, speed_fraction_for
from urctl.runs.robot import read_robot_joints
from urctl.runs.session import RunSession, fault_error
from urctl.se3 import pose_from_vector
from urctl.tasks.pick_place import (
    DEFAULT_Z_OFFSET_M,
    PickPlaceOptions,
    PickPlaceReport,
    PickPlaceTask,
    approach_on_ideal_arm,
    plan_waypoints,
    run_pick_place,
)
from urctl.tasks.scenefile import margins_mm, margins_of, scene_of
from urctl.tasks.taskfile import TaskConfig, load_task_file

if TYPE_CHECKING:
    from urctl.collision import Scene

__all__ = [
    "TOOLS",
    "PickPlaceJob",
    "PickPlaceRequest",
    "WaypointProgress",
    "approach_for",
    "pick_place_once",
    "run",
    "run_pick_place_job",
]

Array = NDArray[np.float64]

#: A progress display: ``(total, label) -> context`` yielding ``(i, n, name) -> None`` (or
#: None: nothing shown).
WaypointProgress = Callable[
    [int, str], contextlib.AbstractContextManager[Callable[[int, int, str], None] | None]
]
#: The tolerances a pick-and-place run reaches its waypoints to (m; Frobenius norm).
TOL_P_M = 1e-4
TOL_R = 1e-3
#: The tools a pick-and-place may carry.
TOOLS = ("gripper", "none")


@dataclass(frozen=True)
class PickPlaceJob:
    """What to pick and place (the how is :class:`~urctl.runs.options.RunOptions`).

    Attributes:
        start / target: TCP poses in base at the pick and the place (4x4, m).
        method: the control scheme.
        model: the robot model.
        home: home joints (rad; None: the model's).
        tool: ``gripper`` or ``none``.
        z_offset: approach height above the frames (m).
        scene: the obstacles, or None.
        margins: the safety margins every command and planned path keeps.
    """

    start: Array
    target: Array
    method: str
    model: URModel
    home: Array | None = None
    tool: str = "gripper"
    z_offset: float = DEFAULT_Z_OFFSET_M
    scene: Scene | None = field(default=None)
    margins: Margins = DEFAULT_MARGINS

    @property
    def tool_spec(self) -> Tool:
        return GRIPPER if self.tool == "gripper" else NO_TOOL

    @property
    def q_home(self) -> Array:
        return self.model.home.copy() if self.home is None else self.home

    def task(self) -> PickPlaceTask:
        return PickPlaceTask(
            start=self.start,
            target=self.target,
            home=self.q_home,
            z_offset=self.z_offset,
            tool=self.tool_spec,
        )


@dataclass(frozen=True)
class PickPlaceRequest:
    """``urctl pick-place`` (and ``urctl export TASK.toml``) as the command line gives it:
    plain values (numbers in m and rad, names, file paths), merged with the task file and
    checked once by :func:`run`. None: not given (the task file's value, else the default).

    Attributes:
        how: run the task (the run options, once the task file's backend and speed are
            known: :data:`~urctl.runs.options.RunOptionsFor`) or write it as a URScript
            program (:class:`~urctl.export.deliver.ProgramTarget`; its ``speed``, else the
            task file's, times it).
        task: the task file (start, target, options), or None.
        start / target: the TCP pose vectors ``x,y,z,rx,ry,rz`` in base at the pick and the
            place (m, rad).
        method: the control scheme's name.
        model: the robot model's name (``ur5``: the task file's model, if it names one).
        tool: ``gripper`` or ``none``.
        z_offset: approach height above the frames (m).
        home: home joints (rad), not yet checked against the model's limits.
        scene: the scene file (obstacles, cameras, margins), or None.
        margins: the safety margins asked for (1 or 3 numbers, mm), or None.
        gripper_tool_output: the tool digital output that closes the gripper in a program.
    """

    how: RunOptionsFor | ProgramTarget
    task: str | None = None
    start: Array | None = None
    target: Array | None = None
    method: str | None = None
    model: str = "ur5"
    tool: str | None = None
    z_offset: float | None = None
    home: Array | None = None
    scene: str | None = None
    margins: list[float] | None = None
    gripper_tool_output: int = 0


def run(
    request: PickPlaceRequest, *, progress: WaypointProgress | None = None
) -> tuple[dict[str, Any], UrctlError | None]:
    """``urctl pick-place``: merge ``request`` with its task file and check it once (bad
    input raises before anything moves or is written), then run the task
    (:func:`run_pick_place_job`: its report and the error of a run that failed) or write it
    as a program (the program's summary, no error). ``progress``: the waypoints' display."""
    job, cfg = _job(request)
    if isinstance(request.how, ProgramTarget):
        speed = cfg.get("speed") if request.how.speed is None else request.how.speed
        return _write_program(job, request.how, speed, request.gripper_tool_output), None
    opts = request.how(cfg.get("backend"), cfg.get("speed"))
    return run_pick_place_job(job, opts, progress=progress)


def _job(request: PickPlaceRequest) -> tuple[PickPlaceJob, TaskConfig]:
    """The :class:`PickPlaceJob` of ``request`` and its task file (the command line wins),
    each value checked. Errors about a value from the task file name the file, the line and
    its key; errors about a command-line value name the flag."""
    cfg = load_task_file(request.task) if request.task else TaskConfig()
    start, target = _frames(request, cfg)
    method = check_method(request.method) if request.method else cfg.get("method", "ik")
    tool = _tool(request.tool, cfg)
    z_offset = _z_offset(request.z_offset, cfg)
    model_name = request.model if request.model != "ur5" or "model" not in cfg else cfg["model"]
    m = get_model(model_name)
    job = PickPlaceJob(
        start=start,
        target=target,
        method=method,
        model=m,
        home=_home(request.home, cfg, m),
        tool=tool,
        z_offset=z_offset,
        scene=scene_of(request.scene, cfg.get("obstacles")),
        margins=margins_of(request.margins, request.scene, cfg.get("margins")),
    )
    return job, cfg


def _frames(request: PickPlaceRequest, cfg: TaskConfig) -> tuple[Array, Array]:
    """The start and target TCP poses in base (4x4, m): the command line's, else the task
    file's; refuses a missing one saying where to add it."""
    start = request.start if request.start is not None else cfg.get("start")
    target = request.target if request.target is not None else cfg.get("target")
    if start is None or target is None:
        names = [n for n, v in (("start", start), ("target", target)) if v is None]
        if request.task:
            keys = " and ".join(f"{n} = [x, y, z, rx, ry, rz]" for n in names)
            raise InvalidInputError(
                f"task file {request.task} has no {' or '.join(names)}: add {keys} (m, rad) "
                f"to it, or pass {' and '.join('--' + n for n in names)}"
            )
        raise InvalidInputError(
            f"pick-place needs {' and '.join('--' + n for n in names)} "
            "(or a --task file that has them)"
        )
    return pose_from_vector(start), pose_from_vector(target)


def _tool(tool: str | None, cfg: TaskConfig) -> str:
    """``--tool`` (checked), else the task file's (checked naming its line), else gripper."""
    if tool:
        return check_choice(tool, TOOLS, "tool")
    tool = cfg.get("tool", "gripper")
    if tool not in TOOLS:
        raise cfg.error(
            "tool", f"tool must be one of {', '.join(TOOLS)} for pick-place, got {tool!r}"
        )
    return str(tool)


def _z_offset(z_offset: float | None, cfg: TaskConfig) -> float:
    """``--z-offset`` (m, checked), else the task file's (checked by its loader), else
    :data:`~urctl.tasks.pick_place.DEFAULT_Z_OFFSET_M`."""
    if z_offset is None:
        return float(cfg.get("z_offset", DEFAULT_Z_OFFSET_M))
    if not (0.0 < z_offset <= 0.5):
        raise InvalidInputError(f"--z-offset must be in (0, 0.5] m, got {z_offset}")
    return float(z_offset)


def _home(home: Array | None, cfg: TaskConfig, m: URModel) -> Array:
    """``--home`` (rad, checked against ``m``'s limits), else the task file's (checked
    against ``m``, which ``--model`` may have changed, naming its line), else ``m``'s."""
    if home is not None:
        check_joint_values(home, m, "--home")
        return home
    if "home" not in cfg:
        return m.home.copy()
    q = np.array(cfg["home"], float)
    bad = [j for j in range(6) if not (m.q_min[j] <= q[j] <= m.q_max[j])]
    if bad:  # the file's own model was checked by the loader; --model may differ
        j = bad[0]
        raise cfg.error(
            "home",
            f"home joint {j + 1} = {q[j]:g} rad is outside the {m.name}'s limits "
            f"[{m.q_min[j]:.4g}, {m.q_max[j]:.4g}]",
        )
    return q


def _write_program(
    job: PickPlaceJob, target: ProgramTarget, speed: float | None, gripper_output: int
) -> dict[str, Any]:
    """The task of ``job`` as a URScript program timed at the speed fraction ``speed``
    (None: the simulated backends' default), the gripper on tool output ``gripper_output``,
    written (and sent) to ``target``; returns the program's summary."""
    from urctl.export.deliver import deliver
    from urctl.export.pick_place import export_pick_place
    from urctl.export.urscript import ExportOptions

    target.check()
    options = ExportOptions(gripper_output=gripper_output, name="urctl_pick_place")
    params = _params(speed_fraction_for("sim", speed))
    result, rep = export_pick_place(
        job.task(), job.model, job.method, params, scene=job.scene, options=options
    )
    return deliver(result, target, rep.total_duration_s, result.blends)


def _plots(rep: PickPlaceReport, run: RunSession, params: ControlParams) -> dict[str, Any]:
    """``errors.png`` and ``joints.png`` in the run folder (or why they were skipped)."""
    out: dict[str, Any] = {"plots": []}
    try:
        from urctl.reports.plots import plot_errors, plot_joints

        title = f"pick-place, {rep.method}, {run.model.name}, {run.opts.backend}"
        errors = plot_errors(rep.moves, run.out / "errors.png", title, params.tol_p, params.tol_r)
        joints = plot_joints(
            rep.moves, run.out / "joints.png", title, run.model.qd_max, params.speed_fraction
        )
        out["plots"] = [str(errors), str(joints)]
    except UrctlError as exc:
        out["plots_skipped"] = str(exc)
    return out


def _params(speed_fraction: float) -> ControlParams:
    return ControlParams(speed_fraction=speed_fraction, tol_p=TOL_P_M, tol_r=TOL_R)


def approach_for(job: PickPlaceJob) -> tuple[PickPlaceTask, list[str]]:
    """The job's task with the approach heights its run takes, and why a side was lowered
    (:func:`~urctl.tasks.pick_place.approach_on_ideal_arm`); raises when no approach is
    clear, before any folder or robot exists."""
    options = PickPlaceOptions(scene=job.scene, margins=job.margins)
    return approach_on_ideal_arm(job.task(), job.model, job.method, options)


def pick_place_once(
    job: PickPlaceJob,
    opts: RunOptions,
    out: Path,
    *,
    progress: WaypointProgress | None = None,
    q_start: Array | None = None,
    approach: tuple[PickPlaceTask, list[str]] | None = None,
) -> dict[str, Any]:
    """Run one pick-and-place in the run folder ``out`` and write it (``log.jsonl``,
    ``report.json``, plots, video); a simulated arm starts at ``q_start`` (default home).
    ``approach``: the task with its approach heights and their notes
    (:func:`approach_for`; None: chosen here)."""
    tool = job.tool_spec
    params = _params(opts.speed_fraction)
    q0 = job.q_home if q_start is None else q_start
    # the frames every part of the run shows and takes
    task, notes = approach or approach_for(job)
    with RunSession.open(opts, out, job.model, q0, tool=tool, scene=job.scene) as run:
        robot, logger = run.robot, run.logger
        run.preview(
            lambda r: run_pick_place(
                r,
                task,
                job.method,
                params,
                options=PickPlaceOptions(scene=job.scene, margins=job.margins),
            )
        )
        viewer = run.start_viewer()
        wps = plan_waypoints(task, job.model)
        if viewer is not None:
            viewer.show_waypoints([w.T_base_tcp for w in wps if w.T_base_tcp is not None])
        logger.event(
            "start",
            t=robot.time,
            task="pick-place",
            method=job.method,
            model=job.model.name,
            backend=opts.backend,
            tool=job.tool,
            T_tool0_tcp=tool.T_tool0_tcp,
        )
        shown = progress(len(wps), f"pick-place {job.method}") if progress else None
        goals = [w.T_base_tcp for w in wps if w.T_base_tcp is not None]  # every waypoint
        framed = (task.start[:3, 3], task.target[:3, 3], robot.tcp_pose()[:3, 3])
        with shown or contextlib.nullcontext() as on_waypoint, run.video(framed, (), goals):
            rep = run_pick_place(
                robot,
                task,
                job.method,
                params,
                options=PickPlaceOptions(
                    observer=run.observer(),
                    on_waypoint=on_waypoint,
                    on_event=lambda kind, data: logger.event(kind, **data),
                    scene=job.scene,
                    margins=job.margins,
                ),
            )
        logger.event("end", t=robot.time, success=rep.success, message=rep.message)
    report = rep.to_dict()
    report["approach_notes"] = notes
    report.update({"tol_p": params.tol_p, "tol_r": params.tol_r})
    report["speed_fraction"] = params.speed_fraction
    report["margins"] = margins_mm(job.margins)
    if opts.plots or (opts.plots is None and rep.success):
        report.update(_plots(rep, run, params))
    else:
        why = "--no-plots" if opts.plots is False else "the run failed; --plots writes them"
        report.update({"plots": [], "plots_skipped": why})
    return run.finish(report)


def run_pick_place_job(
    job: PickPlaceJob, opts: RunOptions, *, progress: WaypointProgress | None = None
) -> tuple[dict[str, Any], UrctlError | None]:
    """``urctl pick-place``: the dry run (on the real robot: from its joints), the run
    folder, the run. Returns the report and the error of a run that failed (None)."""
    q_start = None
    if opts.dry_run and opts.backend == "rtde":  # the real run starts where the robot is
        q_start = read_robot_joints(opts, job.model)
    opts = opts.for_dry_run()
    chosen = approach_for(job)  # bad frames leave no folder behind
    out = run_folder(opts.out, "pick-place", dry_run=opts.dry_run)
    report = pick_place_once(job, opts, out, progress=progress, q_start=q_start, approach=chosen)
    if report["success"]:
        return report, None
    where = (
        "no folder kept: a dry run; pass --out DIR to keep it" if is_temporary(out) else str(out)
    )
    fault = fault_error(report, f"Check the robot, then run the task again (report in {where}).")
    return report, fault or PickPlaceFailedError(report["message"], where)
