"""One ``move`` run: drive the TCP to one goal frame (or by an offset) with one scheme."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import SupportsContacts
from urctl.collision import DEFAULT_MARGINS, Margins
from urctl.control import Controller, ControllerConfig, ControlParams
from urctl.control.params import check_method
from urctl.errors import InvalidInputError, MoveFailedError, UrctlError
from urctl.export.deliver import ProgramTarget
from urctl.kinematics.fk import fk
from urctl.models import URModel, check_joint_values
from urctl.models import model as get_model
from urctl.runs.folder import run_folder
from urctl.runs.options import RunOptions, check_choice, speed_fraction_for
from urctl.runs.robot import read_robot_joints
from urctl.runs.session import RunSession
from urctl.se3 import pose_from_vector, pose_to_vector, so3_exp
from urctl.tasks.scenefile import margins_mm, margins_of, scene_of

if TYPE_CHECKING:
    from urctl.collision import Scene
    from urctl.control.loop import MoveResult

__all__ = ["FRAMES", "MoveJob", "MoveRequest", "relative_goal", "run", "run_move"]

Array = NDArray[np.float64]

#: The axes a relative move (``by``) may be given in.
FRAMES = ("base", "tool")


@dataclass(frozen=True)
class MoveJob:
    """What to move (the how is :class:`~urctl.runs.options.RunOptions`).

    Attributes:
        model: the robot model.
        method: the control scheme.
        goal: the goal TCP pose in base (4x4, m), or None with ``by``.
        by: a relative move ``dx,dy,dz[,rx,ry,rz]`` (m, rad) in the axes of ``frame``.
        frame: ``base`` or ``tool`` (see :func:`relative_goal`).
        q0: start joints (rad) on the simulated backends (None: the model's home; a dry run
            for the real robot starts where the robot is).
        straight: a Cartesian straight line at ``tool_speed`` (m/s).
        tol_p / tol_r: the position (m) and rotation (Frobenius norm) tolerances.
        scene: the obstacles, or None.
        goal_text: the goal as the user typed it (None: written from the pose).
        margins: the safety margins every command and planned path keeps.
    """

    model: URModel
    method: str
    goal: Array | None = None
    by: Array | None = None
    frame: str = "base"
    q0: Array | None = None
    straight: bool = False
    tool_speed: float = 0.25
    tol_p: float = 1e-4
    tol_r: float = 1e-3
    scene: Scene | None = None
    goal_text: str | None = None
    margins: Margins = DEFAULT_MARGINS

    @property
    def what(self) -> str:
        """The flag that gave the goal (for error messages)."""
        return "--to" if self.by is None else "--by"

    def params(self, opts: RunOptions) -> ControlParams:
        return ControlParams(
            speed_fraction=opts.speed_fraction,
            cart_speed=self.tool_speed,
            tol_p=self.tol_p,
            tol_r=self.tol_r,
        )

    def goal_from(self, T_now: Array) -> Array:
        """The goal pose (base, 4x4, m): ``goal``, or ``by`` away from the TCP pose ``T_now``."""
        if self.goal is not None:
            return self.goal
        if self.by is None:
            raise InvalidInputError("move needs a goal: --to or --by")
        return relative_goal(T_now, self.by, self.frame)


@dataclass(frozen=True)
class MoveRequest:
    """``urctl move`` as the command line gives it: plain values (numbers in m and rad, names,
    file paths), checked and converted once by :func:`run`. Every field is given (the
    defaults are the command line's and :class:`MoveJob`'s).

    Attributes:
        model: the robot model's name.
        method: the control scheme's name.
        how: run the move (:class:`~urctl.runs.options.RunOptions`) or write it as a
            URScript program (:class:`~urctl.export.deliver.ProgramTarget`).
        to: the goal TCP pose vector ``x,y,z,rx,ry,rz`` in base (m, rad), or None with ``by``.
        by: a relative move ``dx,dy,dz[,rx,ry,rz]`` (m, rad) in the axes of ``frame``.
        frame: ``base`` or ``tool``.
        from_q: start joints (rad), not yet checked against the model's limits, or None.
        straight / tool_speed / tol_p / tol_r: as in :class:`MoveJob`.
        scene: the scene file (obstacles, cameras, margins), or None.
        margins: the safety margins asked for (1 or 3 numbers, mm), or None.
        goal_text: the goal as the user typed it (None: written from the pose).
    """

    model: str
    method: str
    how: RunOptions | ProgramTarget
    to: Array | None
    by: Array | None
    frame: str
    from_q: Array | None
    straight: bool
    tool_speed: float
    tol_p: float
    tol_r: float
    scene: str | None
    margins: list[float] | None
    goal_text: str | None


def run(request: MoveRequest) -> tuple[dict[str, Any], UrctlError | None]:
    """``urctl move``: check ``request`` once (bad input raises before anything moves or is
    written), then run the move (:func:`run_move`: its report and the error of a move that
    did not converge) or write it as a program (the program's summary, no error)."""
    job = _job(request)
    if isinstance(request.how, RunOptions):
        return run_move(job, request.how)
    return _write_program(job, request.how), None


def _job(request: MoveRequest) -> MoveJob:
    """The :class:`MoveJob` of ``request``: the world (scene, margins), the scheme, the
    robot and its start, the goal, each checked."""
    frame = check_choice(request.frame, FRAMES, "--frame")
    if request.by is None and frame != "base":
        raise InvalidInputError("--frame applies to --by only; --to is always in base")
    scene = scene_of(request.scene)
    margins = margins_of(request.margins, request.scene)
    method = check_method(request.method)
    m = get_model(request.model)
    if request.from_q is not None:
        check_joint_values(request.from_q, m, "--from-q")
    return MoveJob(
        model=m,
        method=method,
        goal=pose_from_vector(request.to) if request.to is not None else None,
        by=request.by,
        frame=frame,
        q0=request.from_q,
        straight=request.straight,
        tool_speed=request.tool_speed,
        tol_p=request.tol_p,
        tol_r=request.tol_r,
        scene=scene,
        goal_text=request.goal_text,
        margins=margins,
    )


def _write_program(job: MoveJob, target: ProgramTarget) -> dict[str, Any]:
    """The move of ``job`` from its start joints as a URScript program, written (and sent)
    to ``target``; returns the program's summary."""
    from urctl.export.deliver import deliver
    from urctl.export.move import export_move

    target.check()
    q0 = job.model.home if job.q0 is None else job.q0
    fraction = speed_fraction_for("sim", target.speed)
    result, planned = export_move(
        job.goal_from(fk(job.model, q0)),
        job.model,
        q0,
        straight=job.straight,
        tool_speed=job.tool_speed,
        params=ControlParams(speed_fraction=fraction),
        scene=job.scene,
    )
    return deliver(result, target, planned, [])


def relative_goal(T_now: Array, by: Array, frame: str) -> Array:
    """The goal ``by`` (``dx,dy,dz[,rx,ry,rz]``, m and rad) away from the TCP pose ``T_now``:
    in ``base`` axes (translation added, rotation applied about the TCP) or in the ``tool``'s
    own axes (``T_now @ T(by)``)."""
    d = np.asarray(by[:3], float)
    R = so3_exp(np.asarray(by[3:], float)) if len(by) == 6 else np.eye(3)
    T = np.array(T_now, dtype=float)
    if frame == "tool":
        step = np.eye(4)
        step[:3, :3] = R
        step[:3, 3] = d
        return T @ step
    out = T.copy()
    out[:3, :3] = R @ T[:3, :3]
    out[:3, 3] = T[:3, 3] + d
    return out


def _check_before_the_folder(
    job: MoveJob, opts: RunOptions, params: ControlParams, q0: Array
) -> Array | None:
    """Every check the run makes before it moves, on the kinematic model; returns the goal
    (None on the real robot: its joints are known only once it is connected)."""
    if opts.backend == "rtde":
        return None
    from urctl.backends.kinematic import KinematicRobot

    goal = job.goal_from(fk(job.model, q0))
    robot = KinematicRobot(job.model, q0=q0)
    Controller(
        robot,
        job.method,
        params,
        config=ControllerConfig(scene=job.scene, margins=job.margins),
    ).check_goal(goal, job.what)
    return goal


def _show_plan(run: RunSession, job: MoveJob, goal: Array, q0: Array) -> None:
    """The goal, the obstacles and the path the planner will take, in the live viewer."""
    viewer = run.start_viewer()
    if viewer is None:
        return
    viewer.show_waypoints([goal])
    if job.scene is not None:
        viewer.show_obstacles(job.scene)
    if job.method == "ik" and not job.straight:
        from urctl.planning import plan  # deterministic: the path the controller will plan

        try:
            viewer.show_joint_path(
                plan(job.model, q0, goal, scene=job.scene, margins=job.margins).q
            )
        except UrctlError:
            pass


def _report(res: MoveResult, job: MoveJob, run: RunSession, goal_text: str) -> dict[str, Any]:
    report: dict[str, Any] = res.to_dict()
    report.update({"model": job.model.name, "backend": run.opts.backend, "goal": goal_text})
    report["margins"] = margins_mm(job.margins)
    if not report.get("planned"):  # a direct move: no planner ran, no planned path
        report["plan_time_s"] = None
        report["path_length_rad"] = None
    if job.by is not None:
        report["by"] = [float(v) for v in job.by]
        report["frame"] = job.frame
    collisions = run.robot.collisions() if isinstance(run.robot, SupportsContacts) else None
    report["collisions"] = collisions["total"] if collisions else None
    report["collision_detail"] = collisions
    return report


def run_move(job: MoveJob, opts: RunOptions) -> tuple[dict[str, Any], UrctlError | None]:
    """Run ``job`` as ``opts`` say; write the run folder (``log.jsonl``, ``report.json``).

    Bad input raises before any folder exists. Returns the report and the error of a move
    that did not converge (None when it did); a fault raises."""
    dry = opts.for_dry_run()
    params = job.params(dry)  # bad tolerances or speeds: no folder, no connection
    q0 = job.q0
    if q0 is None and opts.dry_run and opts.backend == "rtde":
        q0 = read_robot_joints(opts, job.model)  # the real run starts where the robot is
    q0 = job.model.home if q0 is None else q0
    opts = dry
    checked = _check_before_the_folder(job, opts, params, q0)
    out = run_folder(opts.out, "move", dry_run=opts.dry_run)
    with RunSession.open(opts, out, job.model, q0, scene=job.scene) as run:
        robot = run.robot
        # --by on the real robot: from where it is now
        goal = checked if checked is not None else job.goal_from(robot.tcp_pose())
        goal_text = job.goal_text or ",".join(f"{v:.6f}" for v in pose_to_vector(goal))
        run.preview(
            lambda r: Controller(
                r, job.method, params, config=ControllerConfig(scene=job.scene, margins=job.margins)
            ).move_to(goal, straight=job.straight, name="goal")
        )
        _show_plan(run, job, goal, q0)
        run.logger.event(
            "start",
            t=robot.time,
            task="move",
            method=job.method,
            goal=goal_text,
            model=job.model.name,
            tool="none",
        )
        ctl = Controller(
            robot,
            job.method,
            params,
            config=ControllerConfig(observer=run.observer(), scene=job.scene, margins=job.margins),
        )
        ctl.check_goal(goal, job.what)
        framed = (robot.tcp_pose()[:3, 3], goal[:3, 3])
        paths = planned_tcp_path(ctl, goal, job.method, job.straight) if run.video_path else []
        with run.logged_errors(), run.video(framed, paths, [goal]):
            res = ctl.move_to(goal, straight=job.straight, name="goal")
        run.logger.event("end", t=robot.time, converged=res.converged)
        report = _report(res, job, run, goal_text)
    report = run.finish(report)
    return report, None if res.converged else MoveFailedError(res.message)


def planned_tcp_path(ctl: Any, goal: Any, method: str, straight: bool) -> list[NDArray[np.float64]]:
    """The TCP path a move will take, for its video (base, m): the straight line with
    ``straight``, the controller's planned joint path through forward kinematics with
    ``ik``; none for the step laws (rr, tj, dls: their path is what they do, the video's
    trail shows it)."""
    if straight:
        return [np.array([ctl.tcp_pose(ctl.q_cmd)[:3, 3], goal[:3, 3]])]
    if method != "ik":
        return []
    try:
        q = np.asarray(ctl.router.planned_joint_path(goal).q)
    except UrctlError:
        return []
    s = np.linspace(0.0, 1.0, 20)[:, None]
    dense = np.concatenate([a + s * (b - a) for a, b in itertools.pairwise(q)])
    return [(fk(ctl.model, dense) @ ctl.T_tool0_tcp)[:, :3, 3]]
