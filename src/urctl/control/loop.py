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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.backends.base import Robot
from urctl.control.fastkin import StepKinematics
from urctl.control.safety import SafetyConfig, SafetyFilter, check_goal
from urctl.control.schemes import STEPS, ControlParams, check_method
from urctl.errors import ControlError, SafetyError, UnreachablePoseError
from urctl.kinematics.ik import ik
from urctl.kinematics.select import branch_of, nearest_equivalent
from urctl.trajectory.cartesian import CartesianPath
from urctl.trajectory.joint import JointTrajectory

Array = NDArray[np.float64]

__all__ = ["Controller", "MoveLog", "MoveResult"]

#: Joint acceleration bound (rad/s^2) on streamed steps of rr/tj/dls: removes the velocity
#: jump of a saturated twist at the start of a move, yet lets pen strokes turn corners with
#: ~0.1 mm of lag (UR arms accept far more; ur_rtde caps moveJ at 40 rad/s^2).
STREAM_ACCEL_LIMIT = 20.0

#: Observer signature: (robot_time_s, q_measured, q_commanded, position_error_m, rotation_error).
Observer = Callable[[float, Array, Array, float, float], None]


@dataclass
class MoveLog:
    """Per-step samples of one move (robot time in s, joints in rad, errors in m / metric)."""

    t: list[float] = field(default_factory=list)
    q_cmd: list[Array] = field(default_factory=list)
    q_meas: list[Array] = field(default_factory=list)
    position_error: list[float] = field(default_factory=list)
    rotation_error: list[float] = field(default_factory=list)

    def arrays(self) -> dict[str, Array]:
        return {
            "t": np.asarray(self.t),
            "q_cmd": np.asarray(self.q_cmd).reshape(-1, 6),
            "q_meas": np.asarray(self.q_meas).reshape(-1, 6),
            "position_error": np.asarray(self.position_error),
            "rotation_error": np.asarray(self.rotation_error),
        }


@dataclass
class MoveResult:
    """Outcome of one move. Errors use DESIGN.md metrics at the last measured pose."""

    name: str
    method: str
    converged: bool
    position_error_m: float
    rotation_error: float
    duration_s: float
    steps: int
    max_joint_speed_ratio: float
    min_table_clearance_m: float
    min_manipulability: float
    min_singularity: float
    wall_time_s: float
    message: str = ""
    log: MoveLog = field(default_factory=MoveLog, repr=False)
    #: Largest TCP distance (m) from the moving goal while a path was being followed.
    max_tracking_error_m: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "method": self.method,
            "converged": self.converged,
            "position_error_m": self.position_error_m,
            "rotation_error": self.rotation_error,
            "duration_s": self.duration_s,
            "steps": self.steps,
            "max_joint_speed_ratio": self.max_joint_speed_ratio,
            "min_table_clearance_m": self.min_table_clearance_m,
            "min_manipulability": self.min_manipulability,
            "min_singularity": self.min_singularity,
            "wall_time_s": self.wall_time_s,
            "message": self.message,
            "max_tracking_error_m": self.max_tracking_error_m,
        }


class Controller:
    """Drives a robot's TCP to goal frames with one scheme under the shared safety checks.

    Args:
        robot: any backend implementing :class:`~urctl.backends.base.Robot`.
        method: ``"ik"``, ``"rr"``, ``"tj"`` or ``"dls"``.
        params: gains and tolerances.
        safety: safety configuration (its ``speed_fraction`` is taken from ``params``).
        T_tool0_tcp: the tool offset; goals are TCP poses in ``base``.
        observer: called every control period (see :data:`Observer`).
    """

    def __init__(
        self,
        robot: Robot,
        method: str = "rr",
        params: ControlParams | None = None,
        *,
        T_tool0_tcp: ArrayLike | None = None,
        T_world_base: ArrayLike | None = None,
        table_margin_m: float = 0.02,
        tcp_margin_m: float = 0.0,
        observer: Observer | None = None,
        log: bool = True,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.method = check_method(method)
        self.params = params or ControlParams()
        self.T_tool0_tcp = (
            np.eye(4) if T_tool0_tcp is None else se3.validate_pose(T_tool0_tcp, "T_tool0_tcp")
        )
        self.safety = SafetyConfig(
            speed_fraction=self.params.speed_fraction,
            T_world_base=np.eye(4) if T_world_base is None else np.asarray(T_world_base, float),
            table_margin_m=table_margin_m,
            tcp_margin_m=tcp_margin_m,
            T_tool0_tcp=self.T_tool0_tcp,
        )
        self.dt = float(robot.control_period)
        self.filter = SafetyFilter(self.model, self.safety, self.dt)
        self.kin = StepKinematics(self.model, self.T_tool0_tcp, self.safety)
        self.filter.clearance = self.kin.clearance
        self.observer = observer
        self.keep_log = log
        self.q_cmd = np.asarray(robot.q(), float).copy()
        self._dq_prev = np.zeros(6)
        self.abort: Callable[[], str | None] | None = None

    # -- helpers -------------------------------------------------------------------------
    def tcp_pose(self, q: ArrayLike | None = None) -> Array:
        """``T_base_tcp`` at ``q`` (default: the measured joints)."""
        qq = self.robot.q() if q is None else np.asarray(q, float)
        return self.kin.tcp(qq)

    def set_tool(self, T_tool0_tcp: ArrayLike) -> None:
        """Change the TCP offset (e.g. after mounting a tool)."""
        self.T_tool0_tcp = se3.validate_pose(T_tool0_tcp, "T_tool0_tcp")
        self.safety = SafetyConfig(
            speed_fraction=self.safety.speed_fraction,
            T_world_base=self.safety.T_world_base,
            table_margin_m=self.safety.table_margin_m,
            tcp_margin_m=self.safety.tcp_margin_m,
            T_tool0_tcp=self.T_tool0_tcp,
        )
        self.filter = SafetyFilter(self.model, self.safety, self.dt)
        self.kin = StepKinematics(self.model, self.T_tool0_tcp, self.safety)
        self.filter.clearance = self.kin.clearance

    def check_goal(self, T_base_tcp: ArrayLike, name: str = "goal") -> Array:
        """Refuse an unsafe or unreachable goal before motion; returns the IK solution the
        move will end at: the policy's for ``ik``; for the streaming schemes (which cannot
        change arm branch) the solution in the current configuration's branch."""
        q_pol = check_goal(self.model, T_base_tcp, self.safety, self.robot.q(), name)
        if self.method == "ik":
            return q_pol
        q_now = self.q_cmd
        slot = branch_of(self.model, q_now)
        T_flange = se3.validate_pose(T_base_tcp, name) @ self.kin.T_tcp_tool0
        sols = ik(self.model, T_flange, q_now)
        if not np.all(np.isfinite(sols[slot])):
            raise UnreachablePoseError(
                f"{name} needs another arm configuration (shoulder/elbow/wrist branch) than the "
                f"current one, and {self.method} cannot change branch; use --method ik for this goal"
            )
        q_end = nearest_equivalent(sols[slot], q_now, self.model.q_min, self.model.q_max)
        if not np.all(np.isfinite(q_end)):
            raise UnreachablePoseError(
                f"{name} is outside the joint limits in the current arm branch"
            )
        if self.kin.clearance(q_end) < -1e-9:
            raise SafetyError(
                f"{name} would put the arm into the table margin in the current arm branch; "
                "use --method ik or raise the goal"
            )
        return q_end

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
        """Move the TCP to ``T_base_goal`` (4x4, TCP in ``base``).

        ``straight=True`` makes the goal itself travel on a Cartesian straight line at
        ``speed`` (m/s, default ``params.cart_speed``) and the scheme follows it; otherwise
        the scheme decides the path (``ik``: a joint-space trajectory). ``settle=False``
        returns as soon as the (moving) goal arrives, without waiting for convergence,
        for chaining path segments.
        """
        T_goal = se3.validate_pose(T_base_goal, name)
        q_goal = self.check_goal(T_goal, name)
        path = None
        traj = None
        if straight:
            path = CartesianPath(
                self.tcp_pose(self.q_cmd),
                T_goal,
                speed=speed or self.params.cart_speed,
                angular_speed=min(1.0, self.params.max_angular_speed),
            )
            planned = path.duration
        elif self.method == "ik":
            traj = JointTrajectory(self.model, self.q_cmd, q_goal, speed=self.params.speed_fraction)
            planned = traj.duration
            # A real controller runs its own joint move (UR moveJ) with the same limits; the
            # simulated backends raise NotImplementedError and the trajectory is streamed.
            if self.robot.native_joint_moves and self._native_joint_move(traj, q_goal):
                traj = None
        else:
            planned = 0.0
        return self._run(T_goal, name, path=path, traj=traj, planned=planned, settle=settle)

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
            self._dq_prev = np.zeros(6)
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
        traj: JointTrajectory | None,
        planned: float,
        settle: bool,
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
        log = MoveLog()
        wall0 = time.perf_counter()
        t0 = robot.time
        max_ratio = 0.0
        min_clear = np.inf
        min_manip = np.inf
        min_sing = np.inf
        converged = False
        max_track = 0.0
        pe = re = np.inf
        steps = 0
        q_ik_prev = self.q_cmd.copy()
        msg = ""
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
                pe, re = self.kin.errors(st, T_goal)
                if path is not None and moving:
                    dx = st.T_tcp[:3, 3] - Tg[:3, 3]
                    max_track = max(max_track, float(np.sqrt(dx @ dx)))
                min_manip = min(min_manip, st.manipulability)
                min_sing = min(min_sing, st.singularity)
                min_clear = min(min_clear, st.height)
                if self.keep_log:
                    log.t.append(robot.time)
                    log.q_cmd.append(self.q_cmd.copy())
                    log.q_meas.append(q_meas)
                    log.position_error.append(pe)
                    log.rotation_error.append(re)
                if self.observer is not None:
                    self.observer(robot.time, q_meas, self.q_cmd, pe, re)
                if self.abort is not None:
                    why = self.abort()
                    if why:
                        msg = why
                        break
                if not moving and (not settle or (pe <= p.tol_p and re <= p.tol_r)):
                    converged = pe <= p.tol_p and re <= p.tol_r
                    break
                if k == n_max:
                    break
                # Propose the next command.
                if traj is not None and t_rel < traj.duration:
                    q_next, _ = traj.sample(t_rel + dt)
                elif self.method == "ik" and path is not None and t_rel < path.duration:
                    Tn, _ = path.sample(t_rel + dt)
                    q_next = self._nearest_ik(Tn @ self.kin.T_tcp_tool0, q_ik_prev)
                    q_ik_prev = q_next
                else:
                    if path is not None:
                        Tg_next, ff = path.sample(t_rel + dt)
                        ff_cur = self.kin.adjoint_ff(st, Tg_next, ff)
                        xi = self.kin.error_twist(st, Tg_next)
                    else:
                        ff_cur = np.zeros(6)
                        xi = self.kin.error_twist(st, Tg)
                    law = step_law if step_law is not None else STEPS["rr"]
                    dq = law(st.J_body, xi, ff_cur, st.singularity, dt, p)
                    q_next = self.q_cmd + self._accel_limited(dq)
                q_safe = self.filter.filter(self.q_cmd, q_next)
                max_ratio = max(max_ratio, self.filter.speed_ratio((q_safe - self.q_cmd) / dt))
                self._dq_prev = q_safe - self.q_cmd
                self.q_cmd = q_safe
                robot.servo(q_safe)
                steps += 1
        except BaseException:
            robot.stop()
            raise
        dur = robot.time - t0
        if not converged and not msg:
            if settle:
                msg = (
                    f"{name}: not converged within the {budget:.1f} s budget "
                    f"(error {pe * 1000:.3f} mm, rotation {re:.2e})"
                )
            else:
                converged = True
        return MoveResult(
            name=name,
            method=self.method,
            converged=converged,
            position_error_m=float(pe),
            rotation_error=float(re),
            duration_s=float(dur),
            steps=steps,
            max_joint_speed_ratio=float(max_ratio),
            min_table_clearance_m=float(min_clear),
            min_manipulability=float(min_manip),
            min_singularity=float(min_sing),
            wall_time_s=time.perf_counter() - wall0,
            message=msg,
            log=log,
            max_tracking_error_m=max_track,
        )

    def _native_joint_move(self, traj: JointTrajectory, q_goal: Array) -> bool:
        """Hand an ``ik`` joint move to the backend's own joint motion (RTDE ``moveJ``)
        after checking every sample of the equivalent trajectory against the safety filter.
        Returns False when the backend has none (``NotImplementedError``)."""
        n = max(2, int(np.ceil(traj.duration / self.dt))) + 1
        q_prev = self.q_cmd
        for t in np.linspace(0.0, traj.duration, n):
            q_t, _ = traj.sample(float(t))
            q_safe = self.filter.filter(q_prev, q_t)
            if not np.allclose(q_safe, q_t, atol=1e-9):
                raise ControlError(
                    "the joint move to the goal would break a safety limit (table plane or speed); "
                    "use a straight-line move or another goal"
                )
            q_prev = q_safe
        speed = float(np.max(traj.qd_max))
        accel = float(np.max(traj.qdd_max))
        try:
            self.robot.move_joints(np.asarray([q_goal]), speed, accel)
        except NotImplementedError:
            return False
        self.q_cmd = np.asarray(self.robot.q(), float).copy()
        self._dq_prev = np.zeros(6)
        return True

    def _accel_limited(self, dq: Array) -> Array:
        """Limit the change of the joint step to the joint acceleration limits (scaled
        uniformly, direction of the change kept), so streamed commands are smooth."""
        ddq = dq - self._dq_prev
        lim = STREAM_ACCEL_LIMIT * (self.dt * self.dt)
        r = float(np.max(np.abs(ddq) / lim))
        if r <= 1.0:
            return dq
        return self._dq_prev + ddq / r

    def _nearest_ik(self, T_base_tool0: Array, q_prev: Array) -> Array:
        """The IK solution (any branch) nearest ``q_prev``, for continuous path following."""
        sols = ik(self.model, T_base_tool0, q_prev)
        d = np.mod(sols - q_prev + np.pi, 2.0 * np.pi) - np.pi
        cand = q_prev + d
        lo, hi = self.model.q_min, self.model.q_max
        cand = np.where(
            cand > hi, cand - 2.0 * np.pi, np.where(cand < lo, cand + 2.0 * np.pi, cand)
        )
        dist = np.sum(d * d, axis=-1)
        dist = np.where(np.isfinite(dist), dist, np.inf)
        k = int(np.argmin(dist))
        if not np.isfinite(dist[k]):
            raise ControlError("the Cartesian path leaves the reachable workspace")
        return cand[k]

    def require(self, result: MoveResult) -> MoveResult:
        """Raise :class:`ControlError` when ``result`` did not converge."""
        if not result.converged:
            raise ControlError(result.message or f"{result.name}: did not converge")
        return result
