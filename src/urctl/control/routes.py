"""How a move gets to its goal without touching anything: whether a streaming scheme's own law
may go straight there, the pre-goal it otherwise plans to, the planned joint path, and the
check of a straight-line move (:class:`Router`, a part of :class:`urctl.control.loop.Controller`)."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.errors import CollisionError, ControlError, PlanningError
from urctl.kinematics.ik import ik
from urctl.kinematics.jacobian import singularity_measure
from urctl.kinematics.select import DEFAULT_MIN_SINGULARITY, branch_of, nearest_equivalent
from urctl.planning.planner import JointPath, PlanOptions, goal_candidates, plan

if TYPE_CHECKING:
    from urctl.backends.base import SupportsNativeJointMoves
    from urctl.control.loop import Controller
    from urctl.control.results import MoveResult

Array = NDArray[np.float64]

__all__ = ["Router"]

#: Pre-goal of a planned gross motion for rr/tj/dls: the goal backed off along the tool's z
#: by this much (m), from where the scheme's own law finishes with a short straight approach.
PRE_GOAL_BACKOFF_M = 0.05
#: Spacing (m, rad) of the checks along the path a streaming scheme's law would take.
LINE_CHECK_STEP_M = 0.01
LINE_CHECK_STEP_RAD = 0.05
#: tj's transpose law has local minima on big tool rotations: beyond this rotation angle
#: (rad) the gross motion is planned in joint space and tj finishes from the pre-goal.
TJ_MAX_DIRECT_ROTATION_RAD = 2.0
#: ... and its steps shrink with the Jacobian's column norms: a long move (beyond this, m)
#: takes longer than its budget, so its gross motion is planned too (tj finishes the last
#: 5 cm with its own law).
TJ_MAX_DIRECT_M = 0.4


class Router:
    """How a :class:`~urctl.control.loop.Controller`'s moves get to their goals: the nearest
    IK solution along a path, the goal in the current arm branch, whether a law's own path is
    clear, the planned joint path and the pre-goal, the straight-line check, and the
    backend's own joint move. It reads the controller's model, current command, step
    kinematics, collision model and planning settings (``ctl``), and changes only its
    command after a native joint move."""

    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl

    def nearest_ik(self, T_base_tool0: Array, q_prev: Array) -> Array:
        """The IK solution (any branch) nearest ``q_prev``, for continuous path following.

        Each solution is taken at its 2 pi equivalent inside the joint limits nearest
        ``q_prev`` (:func:`~urctl.kinematics.select.nearest_equivalent`) and distances are
        measured there, so a solution that could only be reached by a 2 pi turn of a joint
        near its limit does not win over a truly nearer one.
        """
        sols = ik(self.ctl.model, T_base_tool0, q_prev)
        cand = nearest_equivalent(sols, q_prev, self.ctl.model.q_min, self.ctl.model.q_max)
        dist = np.sum((cand - q_prev) ** 2, axis=-1)
        dist = np.where(np.isfinite(dist), dist, np.inf)
        k = int(np.argmin(dist))
        if not np.isfinite(dist[k]):
            raise ControlError("the Cartesian path leaves the reachable workspace")
        return cand[k]

    def branch_goal(self, T_base_tcp: Array, name: str) -> Array | None:
        """The goal's IK solution in the current arm branch nearest the current joints, or
        None when that branch cannot reach it (within the limits, clear of collisions)."""
        q_now = self.ctl.q_cmd
        slot = branch_of(self.ctl.model, q_now)
        T_flange = se3.validate_pose(T_base_tcp, name) @ self.ctl.kin.T_tcp_tool0
        sols = ik(self.ctl.model, T_flange, q_now)
        if not np.all(np.isfinite(sols[slot])):
            return None
        q_end = nearest_equivalent(sols[slot], q_now, self.ctl.model.q_min, self.ctl.model.q_max)
        if not np.all(np.isfinite(q_end)) or self.ctl.kin.clearance(q_end) < -1e-9:
            return None
        if self.ctl.collision is not None and self.ctl.collision.clearance1(q_end) < 0.0:
            return None
        return q_end

    def law_path_clear(self, q_from: Array, T_from: Array, T_to: Array, q_to: Array) -> bool:
        """True when the path a streaming scheme's law takes from ``T_from`` to ``T_to`` (the
        body-frame screw ``T_from exp(s log(T_from^-1 T_to))``, which rr and dls follow) stays
        in one arm branch, away from singularities and collision-free: sampled every
        ``LINE_CHECK_STEP_M`` / ``LINE_CHECK_STEP_RAD``, with the joint segments between the
        samples proven free."""
        xi = se3.se3_log(se3.inverse(T_from) @ T_to)
        n = int(
            max(
                2,
                np.ceil(np.linalg.norm(xi[:3]) / LINE_CHECK_STEP_M),
                np.ceil(np.linalg.norm(xi[3:]) / LINE_CHECK_STEP_RAD),
            )
        )
        q_prev = q_from
        chk = self.ctl.collision
        qs = [q_from]
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            T = T_from @ se3.se3_exp(s * xi)
            try:
                q = self.nearest_ik(T @ self.ctl.kin.T_tcp_tool0, q_prev)
            except ControlError:
                return False
            if float(np.max(np.abs(q - q_prev))) > 0.5:  # a branch jump (or a wrist flip)
                return False
            q_prev = q
            qs.append(q)
        if float(np.max(np.abs(q_prev - q_to))) > 1e-3:
            return False
        Q = np.array(qs)
        if float(np.min(singularity_measure(self.ctl.model, Q))) < DEFAULT_MIN_SINGULARITY:
            return False
        if chk is not None:
            if float(np.min(chk.clearance(Q))) < 0.0:
                return False
            for a, b in itertools.pairwise(Q):
                if not chk.edge_free(a, b):
                    return False
        return True

    def planned_joint_path(self, T_base_goal: ArrayLike, name: str = "goal") -> JointPath:
        """The joint path the controller's ``move_to`` follows with ``ik`` (not straight)
        from its current command to ``T_base_goal`` (TCP in ``base``): planned the same way
        (the planner is seeded, so the move plans this path again); nothing moves. For
        pictures of the plan (a video draws it)."""
        T_goal = se3.validate_pose(T_base_goal, name)
        return self.ik_joint_path(T_goal, self.ctl.check_goal(T_goal, name), name)

    def ik_joint_path(self, T_goal: Array, q_goal: Array, name: str) -> JointPath:
        """The joint path ``ik`` follows to ``T_goal`` (its checked solution ``q_goal`` first,
        then the goal's other candidates)."""
        c = self.ctl
        goals = goal_candidates(c.model, T_goal, c.q_cmd, c.T_tool0_tcp)
        return self.joint_path(np.vstack([q_goal[None], goals]), name)

    def joint_path(self, goals: Array, name: str) -> JointPath:
        """A collision-free joint path from the current command to one of ``goals`` (K, 6)."""
        if self.ctl.collision is None:
            q = np.array([self.ctl.q_cmd, goals[0]])
            return JointPath(q, 0.0, True, float(np.linalg.norm(q[1] - q[0])), float("nan"))
        try:
            return plan(
                self.ctl.model,
                self.ctl.q_cmd,
                goals,
                collision=self.ctl.collision,
                options=PlanOptions(self.ctl.seed, self.ctl.plan_timeout_s),
            )
        except PlanningError as exc:
            raise PlanningError(f"{name}: {exc}", exc.reason) from None

    def pre_goals(self, T_goal: Array, name: str) -> Array:
        """Joint configurations of the pre-goal (``T_goal`` backed off along the tool's z by
        ``PRE_GOAL_BACKOFF_M``) from which the straight approach to the goal is clear, one per
        usable arm configuration of the goal, the policy's first; the goal's own
        configurations when no pre-goal works."""
        cands = goal_candidates(self.ctl.model, T_goal, self.ctl.q_cmd, self.ctl.T_tool0_tcp)
        T_pre = T_goal.copy()
        T_pre[:3, 3] -= PRE_GOAL_BACKOFF_M * T_goal[:3, 2]
        chk = self.ctl.collision
        out = []
        for q_g in cands:
            if chk is not None and chk.clearance1(q_g) < 0.0:
                continue
            try:
                q_pre = self.nearest_ik(T_pre @ self.ctl.kin.T_tcp_tool0, q_g)
            except ControlError:
                continue
            if self.ctl.kin.clearance(q_pre) < 0.0:
                continue
            if chk is not None and chk.clearance1(q_pre) < 0.0:
                continue
            if self.law_path_clear(q_pre, T_pre, T_goal, q_g):
                out.append(q_pre)
        free = [q for q in cands if chk is None or chk.clearance1(q) >= 0.0]
        if not out and not free:
            raise CollisionError(
                f"{name} is in collision at every arm configuration that reaches it"
            )
        # the goal's own configurations stay candidates: when no pre-goal can be reached, the
        # law only settles at the goal
        return np.array(out + free)

    def check_straight(self, T_goal: Array, name: str) -> None:
        """Refuse a straight-line move whose line would collide, before any motion."""
        if self.ctl.collision is None:
            return
        T_from = self.ctl.tcp_pose(self.ctl.q_cmd)
        q_end = self.branch_goal(T_goal, name)
        if q_end is None or not self.law_path_clear(self.ctl.q_cmd, T_from, T_goal, q_end):
            # name the first colliding pair for the message when there is one
            xi = se3.se3_log(se3.inverse(T_from) @ T_goal)
            q_prev = self.ctl.q_cmd
            for s in np.linspace(0.0, 1.0, 51)[1:]:
                try:
                    q_prev = self.nearest_ik(
                        T_from @ se3.se3_exp(s * xi) @ self.ctl.kin.T_tcp_tool0, q_prev
                    )
                except ControlError:
                    break
                if self.ctl.collision.clearance1(q_prev) < 0.0:
                    a, b, where, d = self.ctl.collision.margin_breach(q_prev)
                    raise CollisionError(
                        f"{name}: on the straight line {a} would be {where} {b} (below the "
                        "margin); move the goal or use a planned move",
                        (a, b),
                        d,
                    )

    def native_joint_move(
        self,
        robot: SupportsNativeJointMoves,
        traj: Any,
        q_goal: Array,
    ) -> tuple[float, float]:
        """Hand an ``ik`` joint move to the backend's own joint motion (RTDE ``moveJ``)
        after checking every sample of the equivalent trajectory against the safety filter.
        Returns the robot time it took (s) and the measured peak joint speed as a fraction
        of the limit."""
        n = max(2, int(np.ceil(traj.duration / self.ctl.dt))) + 1
        q_prev = self.ctl.q_cmd
        for t in np.linspace(0.0, traj.duration, n):
            q_t = traj.sample(float(t))[0]
            q_safe = self.ctl.filter.filter(q_prev, q_t)
            if not np.allclose(q_safe, q_t, atol=1e-9):
                raise ControlError(
                    "the joint move to the goal would break a safety limit (table plane or speed); "
                    "use a straight-line move or another goal"
                )
            q_prev = q_safe
        speed = float(np.max(traj.qd_max))
        accel = float(np.max(traj.qdd_max))
        t0, seen = self.ctl.robot.time, len(self.ctl.robot.events())
        robot.move_joints(np.asarray(q_goal, dtype=float).reshape(-1, 6), speed, accel)
        self.ctl.q_cmd = np.asarray(self.ctl.robot.q(), float).copy()
        self.ctl.dq_prev = np.zeros(6)
        # what the arm did (the report's robot time and joint speeds): the robot's clock and
        # the measured speed peaks its move_joints events carry (none: not measured, 0)
        peaks = [
            np.asarray(e.data["max_qd"], dtype=float)
            for e in self.ctl.robot.events()[seen:]
            if e.kind == "move_joints" and "max_qd" in e.data
        ]
        ratio = max((float(np.max(pk / self.ctl.model.qd_max)) for pk in peaks), default=0.0)
        return self.ctl.robot.time - t0, ratio

    @staticmethod
    def with_native_move(res: MoveResult, native: tuple[float, float] | None) -> MoveResult:
        """``res`` (the settling run after a backend's own joint move) with that move's robot
        time (s) and measured peak joint-speed ratio added (``native``; ``None``: no such move)."""
        if native is not None:
            res.duration_s += native[0]
            res.max_joint_speed_ratio = max(res.max_joint_speed_ratio, native[1])
        return res
