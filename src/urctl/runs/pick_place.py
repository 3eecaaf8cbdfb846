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
from urctl.control.params import ControlParams
from urctl.errors import PickPlaceFailedError, UrctlError
from urctl.models import URModel
from urctl.runs.folder import is_temporary, run_folder
from urctl.runs.options import RunOptions
from urctl.runs.robot import read_robot_joints
from urctl.runs.session import RunSession, fault_error
from urctl.tasks.pick_place import (
    DEFAULT_Z_OFFSET_M,
    PickPlaceOptions,
    PickPlaceReport,
    PickPlaceTask,
    approach_on_ideal_arm,
    plan_waypoints,
    run_pick_place,
)
from urctl.tasks.scenefile import margins_mm

if TYPE_CHECKING:
    from urctl.collision import Scene

__all__ = [
    "PickPlaceJob",
    "WaypointProgress",
    "approach_for",
    "pick_place_once",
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


def _params(opts: RunOptions) -> ControlParams:
    return ControlParams(speed_fraction=opts.speed_fraction, tol_p=TOL_P_M, tol_r=TOL_R)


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
    params = _params(opts)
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
