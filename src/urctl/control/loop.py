"""The one control loop all schemes share, talking to a backend only through the Robot protocol.

Per control period: read the measured joints, compute the TCP pose and the error to the
(possibly moving) goal, stop when within tolerance, otherwise let the scheme propose a joint
step, pass it through the safety filter, and stream it with ``robot.servo``. The commanded
configuration is integrated (as UR's servoJ expects a smooth target stream) while the error
is measured on the robot, so steady tracking offsets (gravity sag in simulation) are
integrated away.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.backends.base import Robot, SupportsNativeJointMoves, SupportsServoFeedForward
from urctl.collision import DEFAULT_MARGINS, HeldObject, Margins, Scene, checker
from urctl.control.fastkin import StepKinematics
from urctl.control.params import STREAM_ACCEL_LIMIT
from urctl.control.results import MoveLog, MoveResult, merge_results
from urctl.control.routes import TJ_MAX_DIRECT_M, TJ_MAX_DIRECT_ROTATION_RAD, Router
from urctl.control.safety import POINTS_TABLE_MARGIN_M, SafetyConfig, SafetyFilter, check_goal
from urctl.control.schemes import STEPS, ControlParams, check_method
from urctl.control.timed import TimedPlanner
from urctl.errors import (
    CollisionError,
    ControlError,
)
from urctl.planning.planner import JointPath, goal_candidates, warm_up
from urctl.tools import Tool
from urctl.trajectory.cartesian import CartesianPath
from urctl.trajectory.joint import JointTrajectory, WaypointTrajectory
from urctl.trajectory.timing import TimedPath

Array = NDArray[np.float64]

__all__ = ["Controller", "ControllerConfig", "MoveLog", "MoveResult"]

#: A direct law move that comes closer than this (m) to a margin the goal does not need
#: (less than half the goal's own clearance) stops and continues along a planned path.
STALL_CLEARANCE_M = 0.005


#: Observer signature: (robot_time_s, q_measured, q_commanded, position_error_m, rotation_error).
Observer = Callable[[float, Array, Array, float, float], None]


#: The step law that finishes a move (settles at the goal, follows a path's end) for a
#: method without one of its own: ``ik`` streams trajectories and finishes with ``rr``.
FINISH_LAW = {"ik": "rr"}


def _law_of(method: str) -> Callable[..., Array]:
    """The step law of ``method`` (or the one that finishes its moves)."""
    law = STEPS.get(method) or STEPS.get(FINISH_LAW.get(method, ""))
    if law is None:
        raise ControlError(f"method {method!r} has no step law; choose one of ik, rr, tj, dls")
    return law


@dataclass(frozen=True)
class ControllerConfig:
    """How a :class:`Controller` runs, beside its scheme and gains (one home for each
    default).

    Attributes:
        tool: the mounted tool (its capsules join the collision model; its TCP offset is
            ``T_tool0_tcp`` unless that is given).
        T_tool0_tcp: the TCP offset (4x4); goals are TCP poses in ``base``.
        T_world_base: the base in the table (world) frame (default: the scene's).
        scene: the obstacles (None: the table and self-collision only).
        table_margin_m: minimum height of the robot points above the table without a
            collision model (m).
        tcp_margin_m: minimum height of the TCP above the table (m; 0: it may touch, a pen).
        collisions: check every command against the collision model.
        margins: the collision model's margins.
        observer: called every control period (see :data:`Observer`).
        log: keep a per-period log in each result.
        plan_timeout_s: the planner's time budget per planned move (s).
        seed: the planner's random seed.
        abort: called every period; a non-empty string stops the move with that message.
    """

    tool: Tool | None = None
    T_tool0_tcp: ArrayLike | None = None
    T_world_base: ArrayLike | None = None
    scene: Scene | None = None
    table_margin_m: float = POINTS_TABLE_MARGIN_M
    tcp_margin_m: float = 0.0
    collisions: bool = True
    margins: Margins = DEFAULT_MARGINS
    observer: Observer | None = None
    log: bool = True
    plan_timeout_s: float = 1.0
    seed: int = 0
    abort: Callable[[], str | None] | None = None


@dataclass
class _MoveWatch:
    """What one move's control loop measured so far, and how it ended."""

    log: MoveLog
    wall0: float
    t0: float
    pe: float = np.inf
    re: float = np.inf
    max_ratio: float = 0.0
    min_clear: float = np.inf
    min_manip: float = np.inf
    min_sing: float = np.inf
    max_track: float = 0.0
    #: the smallest penetration distance measured (m) and where
    min_dist: float = np.inf
    q_closest: Array | None = None
    steps: int = 0
    converged: bool = False
    stalled: bool = False
    msg: str = ""


class Controller:
    """Drives a robot's TCP to goal frames with one scheme under the shared safety checks.

    It holds the run's state (the command streamed, the safety filter, the step kinematics)
    and runs moves (the move runner: :meth:`move_to`, :meth:`follow`, :meth:`hold`); a
    :class:`~urctl.control.routes.Router` (:attr:`router`) chooses how a move gets to its
    goal, a :class:`~urctl.control.timed.TimedPlanner` (:attr:`timed`) plans blended
    time-optimal moves through several goals (:meth:`TimedPlanner.move_through
    <urctl.control.timed.TimedPlanner.move_through>` of :attr:`timed`).

    Args:
        robot: any backend implementing :class:`~urctl.backends.base.Robot`.
        method: ``"ik"``, ``"rr"``, ``"tj"`` or ``"dls"``.
        params: gains, tolerances and the speed fraction.
        config: tool, scene, margins, observer, planner settings (:class:`ControllerConfig`).
    """

    def __init__(
        self,
        robot: Robot,
        method: str = "rr",
        params: ControlParams | None = None,
        config: ControllerConfig | None = None,
    ) -> None:
        cfg = config or ControllerConfig()
        self.robot = robot
        self.model = robot.model
        self.method = check_method(method)
        self.params = params or ControlParams()
        T_tool0_tcp = cfg.T_tool0_tcp
        if T_tool0_tcp is None and cfg.tool is not None:
            T_tool0_tcp = cfg.tool.T_tool0_tcp
        self.T_tool0_tcp = (
            np.eye(4) if T_tool0_tcp is None else se3.validate_pose(T_tool0_tcp, "T_tool0_tcp")
        )
        Tw = np.eye(4) if cfg.T_world_base is None else np.asarray(cfg.T_world_base, float)
        scene = cfg.scene
        if scene is None:
            scene = Scene(T_world_base=Tw)
        elif cfg.T_world_base is not None:
            scene = Scene(scene.obstacles, Tw, scene.names)
        #: Obstacles and the table; the collision model checks self, table and these.
        self.scene = scene
        self.tool = cfg.tool
        self.held: HeldObject | None = None
        self.margins = cfg.margins
        self.collisions = bool(cfg.collisions)
        self.plan_timeout_s = float(cfg.plan_timeout_s)
        self.seed = int(cfg.seed)
        self._table_margin_m = cfg.table_margin_m
        self._tcp_margin_m = cfg.tcp_margin_m
        self.dt = float(robot.control_period)
        self.observer = cfg.observer
        self.keep_log = cfg.log
        self._build_safety()
        self.q_cmd = np.asarray(robot.q(), float).copy()
        #: The last streamed joint step (rad), for the acceleration bound.
        self.dq_prev = np.zeros(6)
        #: Called every period; a non-empty string stops the move with that message.
        self.abort: Callable[[], str | None] | None = cfg.abort
        self.router = Router(self)
        self.timed = TimedPlanner(self)

    def _build_safety(self) -> None:
        self.collision = (
            checker(self.model, self.scene, self.tool, self.held, self.margins)
            if self.collisions
            else None
        )
        if self.collision is not None:
            warm_up(self.collision)  # compile before any motion, not in the middle of one
        self.safety = SafetyConfig(
            speed_fraction=self.params.speed_fraction,
            T_world_base=self.scene.T_world_base,
            table_margin_m=self._table_margin_m,
            tcp_margin_m=self._tcp_margin_m,
            T_tool0_tcp=self.T_tool0_tcp,
            collision=self.collision,
        )
        self.filter = SafetyFilter(self.model, self.safety, self.dt)
        self.kin = StepKinematics(self.model, self.T_tool0_tcp, self.safety)
        self.filter.clearance = self.kin.clearance

    # -- helpers -------------------------------------------------------------------------
    def tcp_pose(self, q: ArrayLike | None = None) -> Array:
        """``T_base_tcp`` at ``q`` (default: the measured joints)."""
        qq = self.robot.q() if q is None else np.asarray(q, float)
        return self.kin.tcp(qq)

    def set_tool(self, T_tool0_tcp: ArrayLike | Tool) -> None:
        """Change the mounted tool (its capsules join the collision model) or only the TCP
        offset (a 4x4 pose: the tool's volume is then unknown)."""
        if isinstance(T_tool0_tcp, Tool):
            self.tool = T_tool0_tcp
            T_tool0_tcp = T_tool0_tcp.T_tool0_tcp
        self.T_tool0_tcp = se3.validate_pose(T_tool0_tcp, "T_tool0_tcp")
        self._build_safety()

    def set_held(self, held: HeldObject | None) -> None:
        """A grasped object joins the collision model (None: released)."""
        self.held = held
        self._build_safety()

    def check_start(self) -> None:
        """Refuse to move from a configuration that is in collision (two parts overlapping:
        nothing can be proven free from there). Inside a margin but not touching is allowed:
        the filter then passes only steps that move out of it."""
        chk = self.collision
        if chk is None:
            return
        d = chk.penetration1(self.q_cmd)
        if d < 0.0:
            a, b, dist = chk.closest(self.q_cmd)
            raise CollisionError(
                f"the start configuration is in collision: {a} is {-dist * 1000:.1f} mm into {b}; "
                "move the robot clear (or the obstacle) first",
                (a, b),
                dist,
            )

    def check_goal(self, T_base_tcp: ArrayLike, name: str = "goal") -> Array:
        """Refuse an unsafe, unreachable or colliding goal (or a start in collision) before
        motion; returns the IK solution the selection policy picks (another one when that one
        collides)."""
        self.check_start()
        return check_goal(self.model, T_base_tcp, self.safety, self.q_cmd, name)

    # -- moves -----------------------------------------------------------------------------
    def move_to(
        self,
        T_base_goal: ArrayLike,
        *,
        straight: bool = False,
        name: str = "goal",
        speed: float | None = None,
        settle: bool = True,
    ) -> MoveResult:
        """Move the TCP to ``T_base_goal`` (4x4, TCP in ``base``) without touching anything.

        ``straight=True`` makes the goal itself travel on a Cartesian straight line at
        ``speed`` (m/s, default ``params.cart_speed``) and the scheme follows it (refused up
        front when the line collides). Otherwise ``ik`` follows a planned collision-free
        joint path to an IK solution of the goal (the policy's first; the next when it has
        no path), and ``rr``/``tj``/``dls`` run their own law straight to the goal when that
        path is clear, in one arm branch and away from singularities, else track a planned
        joint path to a pre-goal backed off along the tool's z and finish with their law.
        ``settle=False`` returns as soon as the (moving) goal arrives, without waiting for
        convergence, for chaining path segments.
        """
        T_goal = se3.validate_pose(T_base_goal, name)
        q_goal = self.check_goal(T_goal, name)
        path = None
        traj: JointTrajectory | WaypointTrajectory | None = None
        jpath: JointPath | None = None
        native: tuple[float, float] | None = None
        if straight:
            self.router.check_straight(T_goal, name)
            path = CartesianPath(
                self.tcp_pose(self.q_cmd),
                T_goal,
                speed=speed or self.params.cart_speed,
                angular_speed=min(1.0, self.params.max_angular_speed),
            )
            planned = path.duration
        elif self.method == "ik":
            jpath = self.router.ik_joint_path(T_goal, q_goal, name)
            traj = jpath.trajectory(self.model, speed=self.params.speed_fraction)
            planned = traj.duration
            # a real controller runs its own joint move (UR moveJ); the simulated ones stream
            if isinstance(self.robot, SupportsNativeJointMoves):
                native, traj = self.router.native_joint_move(self.robot, traj, jpath.q[1:]), None
        else:
            return self._stream_move(T_goal, name, settle)
        res = self._run(T_goal, name, path=path, traj=traj, planned=planned, settle=settle)
        res = self.router.with_native_move(res, native)
        if jpath is not None:
            res.planned = True
            res.plan_time_s = jpath.plan_time_s
            res.path_length_rad = jpath.length_rad
        return res

    def _stall_clearance(self, qs: Array) -> float | None:
        """How close (m) a law may come to a margin on its way to the goal configurations
        ``qs (K, 6)`` before it is stopped and the rest planned: ``STALL_CLEARANCE_M``, or
        half the best goal's own clearance when that is smaller."""
        if self.collision is None or len(qs) == 0:
            return None
        best = float(np.max(self.collision.clearance(np.asarray(qs).reshape(-1, 6))))
        return min(STALL_CLEARANCE_M, 0.5 * best)

    def _stream_move(self, T_goal: Array, name: str, settle: bool) -> MoveResult:
        """rr/tj/dls to a fixed goal: their law straight there when its path is clear (in one
        branch, away from singularities); else, or when the law runs into a margin anyway,
        a planned joint path to a pre-goal tracked by the scheme, from where the law finishes;
        if that approach runs into a margin too, a planned path to the goal's own
        configuration, where the law only settles."""
        T_now = self.tcp_pose(self.q_cmd)
        q_end = self.router.branch_goal(T_goal, name)
        rot = float(np.linalg.norm(se3.so3_log(T_now[:3, :3].T @ T_goal[:3, :3])))
        direct = q_end is not None and self.router.law_path_clear(self.q_cmd, T_now, T_goal, q_end)
        if direct and self.method == "tj":
            dist = float(np.linalg.norm(T_now[:3, 3] - T_goal[:3, 3]))
            if rot > TJ_MAX_DIRECT_ROTATION_RAD or dist > TJ_MAX_DIRECT_M:
                direct = False
        parts: list[MoveResult] = []
        paths: list[JointPath] = []
        if direct and q_end is not None:
            # the law's real path bends where it saturates its speeds: if it runs into a
            # margin anyway, stop it there and plan the rest
            first = self._run(
                T_goal,
                name,
                path=None,
                traj=None,
                planned=0.0,
                settle=settle,
                stall_clearance_m=self._stall_clearance(q_end[None]),
            )
            if not first.stalled:
                return first
            parts.append(first)
        goals = goal_candidates(self.model, T_goal, self.q_cmd, self.T_tool0_tcp)
        if self.collision is not None:
            goals = goals[self.collision.clearance(goals) >= 0.0]
        for attempt in ("pre-goal", "goal"):
            targets = self.router.pre_goals(T_goal, name) if attempt == "pre-goal" else goals
            jpath = self.router.joint_path(targets, name)
            paths.append(jpath)
            traj = jpath.trajectory(self.model, speed=self.params.speed_fraction)
            res = self._run(
                T_goal,
                name,
                path=None,
                traj=traj,
                planned=traj.duration,
                settle=settle,
                stall_clearance_m=self._stall_clearance(goals) if attempt == "pre-goal" else None,
                stall_after_s=traj.duration,
            )
            parts.append(res)
            if not res.stalled:
                break
        out = parts[0]
        for nxt in parts[1:]:
            out = merge_results(out, nxt)
        out.planned = True
        out.plan_time_s = sum(jp.plan_time_s for jp in paths)
        out.path_length_rad = sum(jp.length_rad for jp in paths)
        return out

    def follow(self, path: Any, *, name: str = "path", settle: bool = True) -> MoveResult:
        """Follow a time-parametrised TCP path (anything with ``duration``, ``T_end`` and
        ``sample(t) -> (T_base_tcp, body twist)``, e.g. a pen stroke), then converge at its
        end when ``settle``. The path should start at the current TCP pose."""
        T_end = se3.validate_pose(path.T_end, f"{name} end")
        self.check_goal(T_end, f"{name} end")
        return self._run(T_end, name, path=path, traj=None, planned=path.duration, settle=settle)

    def hold(self, duration_s: float, name: str = "hold") -> MoveResult:
        """Keep streaming the current command for ``duration_s`` (e.g. while a gripper closes)."""
        T_goal = self.tcp_pose(self.q_cmd)
        n = max(0, round(duration_s / self.dt))
        log = MoveLog()
        wall0 = time.perf_counter()
        t0 = self.robot.time
        pe = re = 0.0
        for _ in range(n):
            q_meas = self.robot.q()
            st = self.kin.state(q_meas)
            pe, re = self.kin.errors(st, T_goal)
            if self.keep_log:
                log.t.append(self.robot.time)
                log.q_cmd.append(self.q_cmd.copy())
                log.q_meas.append(q_meas)
                log.position_error.append(pe)
                log.rotation_error.append(re)
            if self.observer is not None:
                self.observer(self.robot.time, q_meas, self.q_cmd, pe, re)
            self.dq_prev = np.zeros(6)
            try:
                self.robot.servo(self.q_cmd)
            except BaseException:
                self.robot.stop()
                raise
        return MoveResult(
            name=name,
            method=self.method,
            converged=True,
            position_error_m=float(pe),
            rotation_error=float(re),
            duration_s=self.robot.time - t0,
            steps=n,
            max_joint_speed_ratio=0.0,
            min_table_clearance_m=float(self.kin.state(self.q_cmd).height),
            min_manipulability=float(self.kin.state(self.q_cmd).manipulability),
            min_singularity=float(self.kin.state(self.q_cmd).singularity),
            wall_time_s=time.perf_counter() - wall0,
            log=log,
        )

    def _run(
        self,
        T_goal: Array,
        name: str,
        *,
        path: Any,
        traj: JointTrajectory | WaypointTrajectory | TimedPath | None,
        planned: float,
        settle: bool,
        stall_clearance_m: float | None = None,
        stall_after_s: float = 0.0,
    ) -> MoveResult:
        p = self.params
        robot = self.robot
        dt = self.dt
        # Default budget: 5 s at the default speed fraction (longer when slowed down) plus
        # three times the planned duration of a trajectory or path.
        slow = max(1.0, 0.5 / p.speed_fraction)
        budget = p.time_budget_s if p.time_budget_s is not None else 5.0 * slow + 3.0 * planned
        n_max = int(np.ceil(budget / dt))
        step_law = STEPS.get(self.method)
        law_step = _law_of(self.method)
        propose = self._mode(path, traj, step_law is not None, law_step)
        servo_ff = robot.servo_ff if isinstance(robot, SupportsServoFeedForward) else None
        self._ff: tuple[Array, Array | None] | None = None
        chk = self.collision
        # a direct law move stops when it comes closer to a margin than stall_clearance_m
        # (the goal needs no such closeness): the rest is planned from there, with room left
        # to plan in
        w = _MoveWatch(log=MoveLog(), wall0=time.perf_counter(), t0=robot.time)
        try:
            for k in range(n_max + 1):
                t_rel = k * dt
                q_meas = robot.q()
                st = self.kin.state(q_meas)
                # Goal at this instant (moving along a path, or fixed).
                if path is not None:
                    Tg, _ = path.sample(t_rel)
                    moving = t_rel < path.duration
                else:
                    Tg = T_goal
                    moving = traj is not None and t_rel < traj.duration
                self._observe(w, st, q_meas, T_goal, Tg if path is not None and moving else None)
                if self.abort is not None:
                    why = self.abort()
                    if why:
                        w.msg = why
                        break
                if not moving and (not settle or (w.pe <= p.tol_p and w.re <= p.tol_r)):
                    w.converged = w.pe <= p.tol_p and w.re <= p.tol_r
                    break
                if k == n_max:
                    break
                q_safe = self.filter.filter(self.q_cmd, propose(t_rel, st, Tg))
                if (
                    stall_clearance_m is not None
                    and chk is not None
                    and t_rel >= stall_after_s
                    and chk.clearance1(q_safe) < stall_clearance_m
                ):
                    w.stalled = True
                    w.msg = f"{name}: the scheme's path runs into a safety margin"
                    break
                self._command(w, q_safe, servo_ff)
        except BaseException:
            robot.stop()
            raise
        return self._result(name, w, settle, budget)

    def _observe(
        self, w: _MoveWatch, st: Any, q_meas: Array, T_goal: Array, T_track: Array | None
    ) -> None:
        """One period's measurement: the errors to ``T_goal``, the tracking error to the
        path's goal ``T_track`` (None: not moving along a path), the extremes, the closest
        approach, the log and the observer."""
        robot = self.robot
        w.pe, w.re = pe, re = self.kin.errors(st, T_goal)
        if T_track is not None:
            dx = st.T_tcp[:3, 3] - T_track[:3, 3]
            w.max_track = max(w.max_track, float(np.sqrt(dx @ dx)))
        w.min_manip = min(w.min_manip, st.manipulability)
        w.min_sing = min(w.min_sing, st.singularity)
        w.min_clear = min(w.min_clear, st.height)
        chk = self.collision
        if chk is not None:
            d_now = chk.penetration1(q_meas)
            if d_now < w.min_dist:
                w.min_dist, w.q_closest = d_now, q_meas
        if self.keep_log:
            log = w.log
            log.t.append(robot.time)
            log.q_cmd.append(self.q_cmd.copy())
            log.q_meas.append(q_meas)
            log.position_error.append(pe)
            log.rotation_error.append(re)
        if self.observer is not None:
            self.observer(robot.time, q_meas, self.q_cmd, pe, re)

    def _command(self, w: _MoveWatch, q_safe: Array, servo_ff: Any) -> None:
        """Send the filtered command ``q_safe`` (with the feed-forward a timed path left,
        when the backend takes one)."""
        w.max_ratio = max(w.max_ratio, self.filter.speed_ratio((q_safe - self.q_cmd) / self.dt))
        self.dq_prev = q_safe - self.q_cmd
        self.q_cmd = q_safe
        if self._ff is not None and servo_ff is not None:
            servo_ff(q_safe, *self._ff)
            self._ff = None
        else:
            self.robot.servo(q_safe)
        w.steps += 1

    def _result(self, name: str, w: _MoveWatch, settle: bool, budget: float) -> MoveResult:
        """The move's result from what its loop measured."""
        dur = self.robot.time - w.t0
        chk = self.collision
        if not w.converged and not w.msg:
            if settle:
                w.msg = (
                    f"{name}: not converged within the {budget:.1f} s budget "
                    f"(error {w.pe * 1000:.3f} mm, rotation {w.re:.2e})"
                )
            else:
                w.converged = True
        return MoveResult(
            name=name,
            method=self.method,
            converged=w.converged,
            position_error_m=float(w.pe),
            rotation_error=float(w.re),
            duration_s=float(dur),
            steps=w.steps,
            max_joint_speed_ratio=float(w.max_ratio),
            min_table_clearance_m=float(w.min_clear),
            min_manipulability=float(w.min_manip),
            min_singularity=float(w.min_sing),
            wall_time_s=time.perf_counter() - w.wall0,
            message=w.msg,
            log=w.log,
            max_tracking_error_m=w.max_track,
            min_clearance_m=float(w.min_dist) if chk is not None else float("nan"),
            closest_pair=(
                chk.penetration_pair1(w.q_closest)[:2]
                if chk is not None and w.q_closest is not None
                else None
            ),
            stalled=w.stalled,
        )

    def _mode(
        self,
        path: Any,
        traj: JointTrajectory | WaypointTrajectory | TimedPath | None,
        streaming: bool,
        law: Callable[..., Array],
    ) -> Callable[[float, Any, Array], Array]:
        """The function that proposes the next joint command in this move's mode:
        a joint trajectory (streamed; a streaming scheme's law corrects the TCP error around
        it), ``ik`` along a Cartesian path (the nearest IK solution of each sample), or a step
        law toward a fixed goal or along a path. After a trajectory or an ``ik`` path ends,
        the law finishes at the goal."""
        dt, p = self.dt, self.params
        q_ik_prev = [self.q_cmd.copy()]
        ik_ahead: list[Array | None] = [None]  # the IK of the next period's sample
        ff_wanted = isinstance(self.robot, SupportsServoFeedForward)

        def by_law(t_rel: float, st: Any, Tg: Array) -> Array:
            if path is not None:
                Tg_next, ff = path.sample(t_rel + dt)
                ff_cur = self.kin.adjoint_ff(st, Tg_next, ff)
                xi = self.kin.error_twist(st, Tg_next)
            else:
                ff_cur = np.zeros(6)
                xi = self.kin.error_twist(st, Tg)
            dq = self._accel_limited(law(st.J_body, xi, ff_cur, st.singularity, dt, p))
            if ff_wanted and path is not None and t_rel < path.duration:
                # along a path: the step's velocity (extrapolated to the period's end) and
                # acceleration as the servo's feed-forward
                acc = (dq - self.dq_prev) / (dt * dt)
                self._ff = (dq / dt + 0.5 * dt * acc, acc)
            return self.q_cmd + dq

        def along(
            tr: JointTrajectory | WaypointTrajectory | TimedPath,
        ) -> Callable[[float, Any, Array], Array]:
            def along_trajectory(t_rel: float, st: Any, Tg: Array) -> Array:
                if t_rel >= tr.duration:
                    return by_law(t_rel, st, Tg)
                q_next, qd_n = tr.sample(t_rel + dt)[:2]
                q_path, qd_p = tr.sample(t_rel)[:2]
                # the trajectory's velocity at the period's end and its mean acceleration
                # over the period: the servo's feed-forward on backends taking one (servo_ff)
                self._ff = (qd_n, (qd_n - qd_p) / dt)
                if streaming:
                    # the path's joint step is the feed-forward; the scheme's law corrects
                    # the measured TCP error against the path's pose at this instant
                    xi = self.kin.error_twist(st, self.kin.tcp(q_path))
                    q_next = q_next + law(st.J_body, xi, np.zeros(6), st.singularity, dt, p)
                    # the correction never takes a joint past its acceleration limit
                    lim = self.model.qdd_max * (dt * dt)
                    ddq = np.clip(q_next - self.q_cmd - self.dq_prev, -lim, lim)
                    q_next = self.q_cmd + self.dq_prev + ddq
                return q_next

            return along_trajectory

        def ik_along_path(t_rel: float, st: Any, Tg: Array) -> Array:
            if t_rel >= path.duration:
                return by_law(t_rel, st, Tg)
            q_now, q_next = q_ik_prev[0], ik_ahead[0]
            if q_next is None:
                Tn, _ = path.sample(t_rel + dt)
                q_next = self.router.nearest_ik(Tn @ self.kin.T_tcp_tool0, q_now)
            q_ik_prev[0] = q_next
            if ff_wanted:
                # the path's joint velocity at the period's end and its acceleration over
                # the period, from the IK of the next sample too (kept for the next period)
                T2, _ = path.sample(t_rel + 2.0 * dt)  # the path's end once past it
                q2 = self.router.nearest_ik(T2 @ self.kin.T_tcp_tool0, q_next)
                ik_ahead[0] = q2
                self._ff = ((q2 - q_now) / (2.0 * dt), (q2 - 2.0 * q_next + q_now) / (dt * dt))
            return q_next

        if traj is not None:
            return along(traj)
        if self.method == "ik" and path is not None:
            return ik_along_path
        return by_law

    def _accel_limited(self, dq: Array) -> Array:
        """Limit the change of the joint step to the joint acceleration limits (scaled
        uniformly, direction of the change kept), so streamed commands are smooth."""
        ddq = dq - self.dq_prev
        lim = STREAM_ACCEL_LIMIT * (self.dt * self.dt)
        r = float(np.max(np.abs(ddq) / lim))
        if r <= 1.0:
            return dq
        return self.dq_prev + ddq / r

    def require(self, result: MoveResult) -> MoveResult:
        """Raise :class:`ControlError` when ``result`` did not converge."""
        if not result.converged:
            raise ControlError(result.message or f"{result.name}: did not converge")
        return result
