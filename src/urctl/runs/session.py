"""One run session: the robot, the run folder and its log, the viewer, the video, the
simulator preview, faults, and the report, opened and closed in one place.

``move``, ``pick-place``, ``draw`` and the demo all run as::

    opts = RunOptions(...)                  # checked once
    out = run_folder(opts.out, "move", dry_run=opts.dry_run)
    with RunSession.open(opts, out, model, q0, tool, scene) as run:
        run.preview(lambda robot: job(robot))   # real robot only: the simulator first
        viewer = run.start_viewer()
        with run.video():
            result = job(run.robot, observer=run.observer())
    report = run.finish(result.to_dict())   # final state, tracking, files -> report.json

On Ctrl-C the log gets an ``interrupted`` event; on the way out the simulated tracking
summary and the final joints are read, an injected fault that never fired is reported, and
the robot, the log and the viewer are closed, whatever happened.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import NO_TOOL, VIEWS, Framing, Robot, Tool
from urctl.errors import RobotFaultError, UrctlError
from urctl.models import URModel
from urctl.reports.runlog import LOG_NAME, RunLogger
from urctl.runs.folder import write_report
from urctl.runs.live import (
    chain_observers,
    maybe_video,
    release_run_viewer,
    start_run_viewer,
    viewer_observer,
)
from urctl.runs.options import RunOptions
from urctl.runs.robot import (
    add_obstacles,
    final_state,
    make_robot,
    tracking_summary,
    warn_unfired_fault,
)

if TYPE_CHECKING:
    from urctl.collision import Scene
    from urctl.control.loop import Observer

__all__ = ["RunSession", "fault_error"]


class RunSession:
    """What one run opens (robot, log, viewer, video), used as a context manager.

    Attributes:
        opts: the run's options (after :meth:`RunOptions.for_dry_run`).
        out: the run folder.
        model: the robot model.
        tool: the tool on the flange.
        scene: the obstacles (None: the table and self-collision only).
        robot: the backend.
        logger: the run log (``log.jsonl``).
        viewer: the live viewer, once :meth:`start_viewer` started one.
        sim_tracking / final: read from the robot when the session closes.
    """

    def __init__(
        self,
        opts: RunOptions,
        out: Path,
        model: URModel,
        robot: Robot,
        *,
        tool: Tool = NO_TOOL,
        scene: Scene | None = None,
    ) -> None:
        self.opts = opts
        self.out = out
        self.model = model
        self.tool = tool
        self.scene = scene
        self.robot = robot
        add_obstacles(robot, scene)
        self.logger = RunLogger(out / LOG_NAME)
        self.viewer: Any = None
        self.video_path = opts.video_path(out)
        self.sim_tracking: dict[str, Any] | None = None
        #: ``final_q`` and ``final_tcp_pose`` read from the robot before it is closed
        self.final: dict[str, Any] = {"final_q": None, "final_tcp_pose": None}

    @classmethod
    def open(
        cls,
        opts: RunOptions,
        out: Path,
        model: URModel,
        q0: NDArray[np.float64],
        *,
        tool: Tool = NO_TOOL,
        scene: Scene | None = None,
    ) -> RunSession:
        """Build the backend at ``q0`` (rad) with ``tool``, put the scene in it, open the log."""
        robot = make_robot(opts, model, q0, tool)
        return cls(opts, out, model, robot, tool=tool, scene=scene)

    def __enter__(self) -> RunSession:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is KeyboardInterrupt:
            self.logger.event(
                "interrupted", t=self.robot.time, message="Ctrl-C: the robot was stopped"
            )
        self.sim_tracking = tracking_summary(self.robot)
        self.final = final_state(self.robot)
        warn_unfired_fault(self.robot)
        self.robot.close()
        self.logger.close()
        release_run_viewer(self.viewer, interrupted=exc_type is KeyboardInterrupt)

    def preview(
        self, run: Callable[[Robot], Any], setup: Callable[[Robot], None] | None = None
    ) -> None:
        """On the real robot (unless ``--no-preview``): run ``run`` on the simulator from the
        robot's joints first, with the same scene (and ``setup``, e.g. the paper); refuse
        (:class:`~urctl.errors.PreviewRefused`, nothing sent) or ask (``opts.ask``;
        ``opts.yes`` skips the question). A no-op on the simulated backends."""
        if not self.opts.wants_preview:
            return
        from urctl.runs.preview import PreviewOptions, preview_then_confirm

        def prepare(sim: Robot) -> None:
            add_obstacles(sim, self.scene)
            if setup is not None:
                setup(sim)

        options = PreviewOptions(self.tool, self.opts.yes, prepare, ask=self.opts.ask)
        preview_then_confirm(run, self.robot, options)

    def start_viewer(self) -> Any:
        """The live viewer when the options ask for it (else None), closed with the session."""
        self.viewer = start_run_viewer(self.opts, self.model, self.tool.T_tool0_tcp)
        return self.viewer

    def observer(self, *extra: Observer | None) -> Observer:
        """The control-loop observer of the run: the log, the viewer, then ``extra``."""
        return chain_observers(self.logger, viewer_observer(self.viewer), *extra)

    def video(
        self, points: Any = (), paths: Any = (), goals: Any = ()
    ) -> contextlib.AbstractContextManager[str | None]:
        """Records the video while open when the options ask for one, from ``--camera``
        framing the task's ``points`` and the planned TCP ``paths`` (base, m), the ``goals``
        drawn as frames (base 4x4): :class:`~urctl.backends.base.Framing`."""
        camera: str | Framing = self.opts.camera  # a fixed camera, by its name
        if self.video_path is not None and camera in VIEWS:
            camera = Framing.of(self.opts.camera, points, paths, goals)
        return maybe_video(self.robot, self.video_path, camera)

    @contextlib.contextmanager
    def logged_errors(self) -> Iterator[None]:
        """Logs a robot fault (``fault``) or another urctl error (``error``), then re-raises."""
        try:
            yield
        except UrctlError as exc:
            kind = "fault" if isinstance(exc, RobotFaultError) else "error"
            self.logger.event(kind, t=self.robot.time, message=str(exc))
            raise

    def finish(self, report: dict[str, Any], *also: str | Path) -> dict[str, Any]:
        """Complete ``report`` with what the session knows (final joints and TCP, simulated
        tracking, folder, video, dry run) and write it as ``report.json`` with its ``files``
        (the run folder's and ``also``). Call after the session closed."""
        report.update(self.final)
        report["sim_tracking"] = self.sim_tracking
        report["out"] = str(self.out)
        video = self.video_path
        if video:
            report["video"] = video
        if self.opts.dry_run:
            report["dry_run"] = True
            report["dry_run_for"] = self.opts.dry_run_for
        files = [*also, *([video] if video and Path(video).exists() else [])]
        return write_report(self.out, report, *files)


def fault_error(report: dict[str, Any], resume_hint: str) -> RobotFaultError | None:
    """The error (exit 3) of a run stopped by a robot fault, saying how to go on; None when
    the report has no fault."""
    f = report.get("fault")
    if not f:
        return None
    return RobotFaultError(
        f["kind"],
        f"{f['message']}; the robot was stopped and the log kept. {resume_hint}",
        f.get("time_s"),
    )
