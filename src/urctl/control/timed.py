"""Blended, time-optimal moves through several goals (:class:`TimedPlanner`, a part of
:class:`urctl.control.loop.Controller`): pass-through goals are blended within a radius,
the last goal is reached exactly, and the whole motion is one time-optimal trajectory
(:mod:`urctl.trajectory.timing`) streamed with the scheme's law correcting around it.

The geometric path is built leg by leg from the configuration the previous leg ends in:
a straight leg is the TCP's straight line (the body-frame screw the streaming laws follow,
sampled every :data:`STRAIGHT_STEP_M` through the nearest IK solution, checked like any
straight move); any other leg is a planned collision-free joint path to an IK solution of
its goal (``ik``: the selection policy's; rr/tj/dls: the current arm branch's when it has
one). Corners are blended only where the blend is collision-free (else a smaller radius,
else a stop).

While the gripper carries an object, ``tcp_accel_max`` bounds the TCP's linear acceleration
(m/s^2) along the whole motion: every leg and blend is then timed by
:func:`~urctl.trajectory.timing.time_optimal` under that Cartesian limit too (the
synchronised joint motion between straight legs, which follows no fixed path, is not used).
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.control.carry import (
    GRAVITY,
    VP_AXES,
    CarryLimit,
    max_tcp_accel,
    predicted_slip,
    samples_of,
    search_level,
    vp_across,
)
from urctl.control.results import MoveLog, MoveResult
from urctl.errors import InvalidInputError
from urctl.kinematics.fk import fk
from urctl.planning.planner import goal_candidates
from urctl.trajectory.blend import blend_paths, densify
from urctl.trajectory.sync import SyncedMotion
from urctl.trajectory.timing import TcpLimits, TimedPath, concatenate, time_optimal

if TYPE_CHECKING:
    from urctl.control.loop import Controller
    from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = [
    "LIMIT_MARGIN",
    "STRAIGHT_STEP_M",
    "CarryLimit",
    "Leg",
    "TimedPlan",
    "TimedPlanner",
    "predicted_slip",
]

#: Sample spacing (m, rad) of a straight leg's TCP line.
STRAIGHT_STEP_M = 0.002
STRAIGHT_STEP_RAD = 0.01
#: Planned joint legs are resampled to steps of at most this (rad) before timing.
JOINT_STEP_RAD = 0.01
#: The trajectories use this fraction of the joint speed and acceleration limits: the law's
#: corrections ride on top, and the streamed (measured) motion must stay within the limits.
LIMIT_MARGIN = 0.98
#: Speeds (fractions of the fastest possible) tried where a straight leg meets a joint leg.
VIA_SPEED_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 0.999)
#: How far (m) a joint motion between straight legs may dip below its lower end.
VIA_BELOW_M = 0.001
#: Joint step (rad) between the checked samples of a synchronised joint motion.
VIA_CHECK_STEP_RAD = 0.01


@dataclass(frozen=True)
class Leg:
    """One goal of a blended move: the TCP pose in ``base``, whether the TCP goes there on
    a straight line, and its name (for the report)."""

    T_base_tcp: Array
    straight: bool
    name: str


@dataclass
class TimedPlan:
    """What a blended move planned (for reports and benchmarks).

    Attributes:
        pieces: the legs' geometric joint paths ``(M_k, 6)`` (rad), before blending.
        traj: the timed motion (``duration``, ``sample(t) -> (q, qd, qdd)``).
        blending_s: time spent off the legs' own paths, on blends (s).
        lower_bound_s: the unblended path's time-optimal duration (a stop at every goal), s.
        kind: ``"via"`` (straight legs joined through a synchronised joint motion),
            ``"blend"`` (corners rounded on the path) or ``"single"`` (one leg).
        q: the planned joint path sampled ``(M, 6)`` (rad), for checks and pictures.
    """

    pieces: list[Array]
    traj: Any
    blending_s: float
    lower_bound_s: float
    kind: str
    q: Array
    legs: list[Leg] = field(default_factory=list)
    #: Slip (m) of a held object the creep model predicts for this motion (0: not held).
    predicted_slip_m: float = 0.0
    #: The bound (m/s^2) put on the velocity-dependent TCP acceleration across the fingers
    #: to keep a held object's creep within its budget (None: not needed).
    vp_accel_max: float | None = None


class TimedPlanner:
    """Blended, time-optimal moves of a :class:`~urctl.control.loop.Controller` (``ctl``):
    :meth:`plan_through` plans from its current command with its router
    (:class:`~urctl.control.routes.Router`), :meth:`move_through` streams the plan with its
    move runner (``Controller._run``)."""

    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl
        self.router = ctl.router
        #: TCP acceleration limit (m/s^2) of the motion being planned (None: no limit).
        self._tcp_accel_max: float | None = None
        #: Bound (m/s^2) on the velocity-dependent TCP acceleration across the fingers of
        #: the motion being planned (None: none).
        self._vp_accel_max: float | None = None
        #: Plan joint legs to the current arm branch's solution (as rr/tj/dls do) also for
        #: ik.
        self._stay_in_branch = False

    @contextlib.contextmanager
    def planning_from(self, q: Array) -> Iterator[None]:
        """Plan and check as if the command were ``q`` (nothing is streamed meanwhile; the
        command is put back on leaving)."""
        saved = self.ctl.q_cmd
        self.ctl.q_cmd = np.asarray(q, float).copy()
        try:
            yield
        finally:
            self.ctl.q_cmd = saved

    def _straight_piece(self, q_from: Array, T_goal: Array, name: str) -> Array:
        T_from = self.ctl.kin.tcp(q_from)
        self.router.check_straight(T_goal, name)
        xi = se3.se3_log(se3.inverse(T_from) @ T_goal)
        n = int(
            max(
                2,
                np.ceil(np.linalg.norm(xi[:3]) / STRAIGHT_STEP_M),
                np.ceil(np.linalg.norm(xi[3:]) / STRAIGHT_STEP_RAD),
            )
        )
        qs = [q_from]
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            qs.append(
                self.router.nearest_ik(
                    T_from @ se3.se3_exp(s * xi) @ self.ctl.kin.T_tcp_tool0, qs[-1]
                )
            )
        return np.array(qs)

    def _transfer_piece(self, T_goal: Array, name: str) -> Array:
        q_pol = self.ctl.check_goal(T_goal, name)
        goals = goal_candidates(self.ctl.model, T_goal, self.ctl.q_cmd, self.ctl.T_tool0_tcp)
        first = [q_pol] if self.ctl.method == "ik" else []
        if self.ctl.method != "ik" or self._stay_in_branch:
            qb = self.router.branch_goal(T_goal, name)
            first = [qb] if qb is not None else [q_pol]
        goals = np.vstack([np.array(first), goals])
        if self.ctl.collision is not None:
            goals = goals[self.ctl.collision.clearance(goals) >= 0.0]
        jpath = self.router.joint_path(goals, name)
        return densify(jpath.q, JOINT_STEP_RAD)

    def _blend_ok(self, Q: Array) -> bool:
        """A blend curve is acceptable when its samples are above the table plane and the
        joint segments between them are collision-free."""
        if min(self.ctl.kin.clearance(q) for q in Q) < 0.0:
            return False
        chk = self.ctl.collision
        if chk is None:
            return True
        if float(np.min(chk.clearance(Q))) < 0.0:
            return False
        return all(chk.edge_free(a, b) for a, b in itertools.pairwise(Q))

    def plan_through(
        self,
        legs: list[Leg],
        blend_radius_m: Any,
        *,
        tcp_accel_max: float | None = None,
        carry: CarryLimit | None = None,
    ) -> TimedPlan:
        """The blended, timed joint path from the current command through ``legs`` (see
        :meth:`move_through`), without moving."""
        if carry is not None:
            tcp_accel_max = (
                carry.accel_max if tcp_accel_max is None else min(tcp_accel_max, carry.accel_max)
            )
            if not (
                min(carry.creep_s, carry.axial_creep_s, carry.finger_creep_s) >= 0
                and carry.slip_budget_m > 0
            ):
                raise InvalidInputError(
                    "a carry limit needs creep times >= 0 s and slip_budget_m > 0 m"
                )
        if tcp_accel_max is not None and not (np.isfinite(tcp_accel_max) and tcp_accel_max > 0):
            raise InvalidInputError(
                f"tcp_accel_max must be a positive number of m/s^2, got {tcp_accel_max}"
            )
        self._tcp_accel_max = tcp_accel_max
        try:
            pieces = self._pieces(legs)
            radii = np.asarray(blend_radius_m, dtype=float)
            if radii.ndim == 0:
                radii = np.full(len(pieces) - 1, float(radii))
            cache: dict[str, Any] = {}
            plan = self._time_pieces(pieces, legs, radii, cache)
            if carry is None:
                return plan
            plan = self._within_slip_budget(plan, pieces, legs, radii, cache, carry)
            if self.ctl.method == "ik" and plan.vp_accel_max is not None:
                # slowed for the creep: the policy's goal may change the arm's branch (an
                # elbow flip through a stretched arm creeps far more than a turn of the
                # base); the current branch's goal, as the streaming schemes take, may be
                # faster within the same budget
                self._stay_in_branch, self._vp_accel_max = True, None
                try:
                    alt_pieces = self._pieces(legs)
                finally:
                    self._stay_in_branch = False
                if any(
                    not np.allclose(a[-1], b[-1]) for a, b in zip(alt_pieces, pieces, strict=True)
                ):
                    alt_cache: dict[str, Any] = {}
                    alt = self._time_pieces(alt_pieces, legs, radii, alt_cache)
                    alt = self._within_slip_budget(alt, alt_pieces, legs, radii, alt_cache, carry)
                    ok = alt.predicted_slip_m <= carry.slip_budget_m
                    if (ok or alt.predicted_slip_m < plan.predicted_slip_m) and (
                        alt.traj.duration < plan.traj.duration
                        or plan.predicted_slip_m > carry.slip_budget_m
                    ):
                        plan = alt
            return plan
        finally:
            self._tcp_accel_max = None
            self._vp_accel_max = None

    def _within_slip_budget(
        self,
        plan: TimedPlan,
        pieces: list[Array],
        legs: list[Leg],
        radii: Array,
        cache: dict[str, Any],
        carry: CarryLimit,
    ) -> TimedPlan:
        """``plan`` when its predicted slip is within the budget, else the same path timed
        with the velocity-dependent TCP acceleration across the fingers bounded (the
        time-optimal way to spend a creep budget: a constant level of it), at the highest
        level (halving from the plan's peak, then bisecting) whose slip is within the
        budget; the least slip found when none is."""
        g = self._gravity_base()

        def slip_of(pl: TimedPlan) -> float:
            pl.predicted_slip_m = predicted_slip(
                self.ctl.model, self.ctl.T_tool0_tcp, pl.traj, carry, gravity_base=g
            )
            return pl.predicted_slip_m

        if slip_of(plan) <= carry.slip_budget_m:
            return plan
        q, qd, _ = samples_of(plan.traj)
        top = float(np.max(vp_across(self.ctl.model, self.ctl.T_tool0_tcp, q, qd)))

        def time_at(level: float) -> TimedPlan:
            self._vp_accel_max = level
            cand = self._time_pieces(pieces, legs, radii, cache)
            cand.vp_accel_max = level
            return cand

        return cast(TimedPlan, search_level(plan, top, time_at, slip_of, carry.slip_budget_m))

    def _gravity_base(self) -> Array:
        Tw = self.ctl.scene.T_world_base if self.ctl.scene is not None else np.eye(4)
        return np.asarray(Tw[:3, :3].T @ np.array([0.0, 0.0, -GRAVITY]))

    def _pieces(self, legs: list[Leg]) -> list[Array]:
        pieces: list[Array] = []
        q = self.ctl.q_cmd.copy()
        for leg in legs:
            T = se3.validate_pose(leg.T_base_tcp, leg.name)
            with self.planning_from(q):
                piece = (
                    self._straight_piece(q, T, leg.name)
                    if leg.straight
                    else self._transfer_piece(T, leg.name)
                )
            pieces.append(piece)
            q = piece[-1]
        return pieces

    def _time_pieces(
        self, pieces: list[Array], legs: list[Leg], radii: Array, cache: dict[str, Any]
    ) -> TimedPlan:
        """Time the legs' paths: one leg alone, else straight legs through a synchronised
        joint motion (``via``; not under a velocity-dependent acceleration bound, which needs
        a fixed path), else the blended path. ``cache`` keeps what does not depend on the
        limits (the lower bound, the blended path) between calls on the same pieces."""
        p = self.ctl.params
        vm, am = self._limits()
        if "lower" not in cache:
            cache["lower"] = sum(
                self._time(pc, leg.straight).duration for pc, leg in zip(pieces, legs, strict=True)
            )
        lower = cache["lower"]
        if len(pieces) == 1:
            traj = self._time(pieces[0], legs[0].straight)
            return TimedPlan(pieces, traj, 0.0, lower, "single", pieces[0], legs)
        via = None
        if self._vp_accel_max is None:
            via = self._via(pieces, legs, radii, vm, am)
        if via is not None and self._tcp_accel_max is not None:
            # the synchronised motion follows no fixed path: keep it only within the limit
            if max_tcp_accel(self.ctl.model, self.ctl.T_tool0_tcp, via[0]) > self._tcp_accel_max:
                via = None
        if via is not None:
            traj, blending, q = via
            return TimedPlan(pieces, traj, blending, lower, "via", q, legs)
        if "blend" not in cache:
            cache["blend"] = blend_paths(
                pieces,
                radii,
                model=self.ctl.model,
                T_tool0_tcp=self.ctl.T_tool0_tcp,
                check=self._blend_ok,
            )
        bp = cache["blend"]
        # a carrying motion: the grip's limits, not the straight moves' speed cap
        traj = time_optimal(
            bp.q, vm, am, tcp=self._tcp_limits(p.max_speed if self._tcp_accel_max is None else None)
        )
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(bp.q, axis=0), axis=1))])
        blending = 0.0
        for i0, i1 in bp.blend_ranges:
            blending += float(np.interp(s[i1], traj.s_grid, traj.t_grid))
            blending -= float(np.interp(s[i0], traj.s_grid, traj.t_grid))
        return TimedPlan(pieces, traj, blending, lower, "blend", bp.q, legs)

    def _limits(self) -> tuple[Array, Array]:
        vm = LIMIT_MARGIN * self.ctl.params.speed_fraction * self.ctl.model.qd_max
        return vm, LIMIT_MARGIN * self.ctl.model.qdd_max

    def _time(
        self, piece: Array, straight: bool, v_start: float = 0.0, v_end: float | None = 0.0
    ) -> TimedPath:
        """Time-optimal timing of one leg's path (a straight leg also under the TCP speed
        cap ``params.max_speed``; joint legs only under the joint limits, like UR's moveJ;
        both under the TCP acceleration limit of a carrying motion)."""
        vm, am = self._limits()
        tcp = self._tcp_limits(self.ctl.params.max_speed if straight else None)
        return time_optimal(piece, vm, am, tcp=tcp, v_start=v_start, v_end=v_end)

    def _tcp_limits(self, tool_speed_max: float | None) -> TcpLimits:
        """The tool's limits of this plan: the speed cap given (straight legs), and a
        carrying motion's TCP acceleration limits."""
        return TcpLimits(
            self.ctl.model,
            self.ctl.T_tool0_tcp,
            tool_speed_max=tool_speed_max,
            tcp_accel_max=self._tcp_accel_max,
            tcp_vp_accel_max=self._vp_accel_max,
            vp_axes=VP_AXES,
        )

    def _via(
        self, pieces: list[Array], legs: list[Leg], radii: Array, vm: Array, am: Array
    ) -> tuple[Any, float, Array] | None:
        """Straight legs joined through one joint leg, the joint leg replaced by the fastest
        synchronised joint motion (:class:`~urctl.trajectory.sync.SyncedMotion`) from the
        point ``radii[k][0]`` (m) before the corner on the incoming straight leg to the
        point ``radii[k][1]`` after it on the outgoing one, leaving and arriving at speed
        along the lines; None when the legs are not of that shape (at most one joint leg,
        straight legs only around it) or no such motion is collision-free."""
        kinds = [leg.straight for leg in legs]
        joint = [i for i, st in enumerate(kinds) if not st]
        if len(joint) != 1 or len(legs) > 3:
            return None
        j = joint[0]
        if (j > 1) or (len(legs) - j > 2):
            return None
        R = radii.reshape(len(pieces) - 1, -1)
        R = np.broadcast_to(R, (len(pieces) - 1, 2))
        Tt = self.ctl.T_tool0_tcp
        line_in = line_out = None
        if j == 1:  # a straight leg before: cut it r before its end
            line_in = _cut_line(pieces[0], float(R[0, 0]), self.ctl.model, Tt, from_end=True)
        if j + 1 < len(legs):
            line_out = _cut_line(pieces[j + 1], float(R[j, 1]), self.ctl.model, Tt, from_end=False)
        ins = self._line_options(line_in, at_end=True)
        outs = self._line_options(line_out, at_end=False)
        q0 = pieces[j][0] if line_in is None else line_in[-1]
        q1 = pieces[j][-1] if line_out is None else line_out[0]
        cands = []
        for a in ins:
            for b in outs:
                va = np.zeros(6) if a is None else np.clip(a.sample(a.duration)[1], -vm, vm)
                vb = np.zeros(6) if b is None else np.clip(b.sample(0.0)[1], -vm, vm)
                try:
                    mid = SyncedMotion(q0, va, q1, vb, vm, am)
                except InvalidInputError:
                    continue
                total = mid.duration + (a.duration if a else 0.0) + (b.duration if b else 0.0)
                cands.append((total, a, mid, b))
        cands.sort(key=lambda c: c[0])
        for _, a, mid, b in cands[:6]:
            Q = _samples(mid)
            if not self._above_ends(Q) or not self._blend_ok(Q):
                continue
            parts = [x for x in (a, mid, b) if x is not None and x.duration > 0.0]
            qs = [x.sample(np.linspace(0, x.duration, 50))[0] for x in (a, b) if x is not None]
            return concatenate(parts), mid.duration, np.vstack([*qs[:1], Q, *qs[1:]])
        return None

    def _above_ends(self, Q: Array) -> bool:
        """True when the TCP stays no lower (world z, within ``VIA_BELOW_M``) than the lower
        of the motion's two ends: a joint motion into a straight approach comes down only
        on the straight line (where the tool meets what it picks or places)."""
        Tw = self.ctl.scene.T_world_base
        z = (Tw[2, :3] @ (fk(self.ctl.model, Q) @ self.ctl.T_tool0_tcp)[:, :3, 3].T) + Tw[2, 3]
        return bool(np.min(z) >= min(z[0], z[-1]) - VIA_BELOW_M)

    def _line_options(self, line: Array | None, *, at_end: bool) -> list[Any]:
        """Timings of a cut straight line at a few speeds at its cut end (from stopped to
        the fastest the limits allow), or ``[None]`` without a line."""
        if line is None:
            return [None]
        if at_end:
            fastest = self._time(line, True, v_end=None).sd_grid[-1]
        else:
            fastest = self._time(line[::-1], True, v_end=None).sd_grid[-1]
        out = []
        for f in VIA_SPEED_FRACTIONS:
            sd = float(f * fastest)
            try:
                if at_end:
                    out.append(self._time(line, True, v_end=sd))
                else:
                    out.append(self._time(line, True, v_start=sd))
            except InvalidInputError:
                continue
        return out

    def move_through(
        self,
        legs: list[Leg],
        *,
        blend_radius_m: Any = 0.05,
        settle: bool = True,
        tcp_accel_max: float | None = None,
        carry: CarryLimit | None = None,
    ) -> tuple[list[MoveResult], TimedPlan]:
        """Move the TCP through ``legs`` in one time-optimal motion: every leg's goal but the
        last is passed through on a blend of at most ``blend_radius_m`` (m, TCP distance
        from the goal), the last is reached exactly (the scheme's law settles there when
        ``settle``); or one radius per corner, or ``(corners, 2)`` cut distances on the
        incoming and outgoing side of each (:func:`urctl.trajectory.blend.blend_paths`).
        ``tcp_accel_max`` (m/s^2): the planned TCP linear acceleration stays within it (a
        carried object's grip; None: only the joint limits and the straight legs' speed);
        ``carry``: a held object's limits (:class:`CarryLimit`: its acceleration limit, and
        the motion slowed until its predicted creep is within the slip budget).
        Returns one result per leg (the motion split where it came closest to
        each pass-through goal; their errors are those closest distances) and the plan."""
        plan = self.plan_through(legs, blend_radius_m, tcp_accel_max=tcp_accel_max, carry=carry)
        T_end = se3.validate_pose(legs[-1].T_base_tcp, legs[-1].name)
        res = self.ctl._run(
            T_end,
            legs[-1].name,
            path=None,
            traj=plan.traj,
            planned=plan.traj.duration,
            settle=settle,
        )
        res.planned = any(not leg.straight for leg in legs)
        return split_result(res, legs, self.ctl.model, self.ctl.T_tool0_tcp), plan


def split_result(
    res: MoveResult, legs: list[Leg], model: URModel, T_tool0_tcp: Array
) -> list[MoveResult]:
    """One result per leg: the log cut where the measured TCP came closest to each
    pass-through goal (in order); a pass-through leg's errors are those at that moment."""
    if len(legs) == 1 or not res.log.t:
        return [res]
    Q = np.asarray(res.log.q_meas)
    T = fk(model, Q) @ T_tool0_tcp
    cuts = [0]
    errs: list[tuple[float, float]] = []
    for leg in legs[:-1]:
        d = np.linalg.norm(T[cuts[-1] :, :3, 3] - leg.T_base_tcp[:3, 3], axis=1)
        k = cuts[-1] + int(np.argmin(d))
        errs.append(
            (
                float(d[k - cuts[-1]]),
                float(np.linalg.norm(T[k, :3, :3] - leg.T_base_tcp[:3, :3])),
            )
        )
        cuts.append(k)
    cuts.append(len(Q))
    t = np.asarray(res.log.t)
    t_end = t[0] + res.duration_s
    out = []
    for i, leg in enumerate(legs):
        a, b = cuts[i], cuts[i + 1]
        t0 = float(t[a]) if a < len(t) else t_end
        t1 = float(t[b]) if b < len(t) else t_end
        log = MoveLog(
            res.log.t[a:b],
            res.log.q_cmd[a:b],
            res.log.q_meas[a:b],
            res.log.position_error[a:b],
            res.log.rotation_error[a:b],
        )
        last = i == len(legs) - 1
        out.append(
            dataclasses.replace(
                res,
                name=leg.name,
                duration_s=t1 - t0,
                steps=b - a,
                log=log,
                position_error_m=res.position_error_m if last else errs[i][0],
                rotation_error=res.rotation_error if last else errs[i][1],
                message=res.message if last else "",
            )
        )
    return out


def _cut_line(
    piece: Array, r: float, model: URModel, T_tool0_tcp: Array, *, from_end: bool
) -> Array | None:
    """The part of a straight leg's samples farther than ``r`` (m, TCP) from its corner end
    (its last sample when ``from_end``, else its first); None when nothing is left."""
    T = fk(model, piece) @ T_tool0_tcp
    corner = T[-1 if from_end else 0, :3, 3]
    far = np.linalg.norm(T[:, :3, 3] - corner, axis=1) >= r
    if from_end:
        k = len(piece) - int(np.argmax(far[::-1]))  # keep [0, k)
        out = piece[:k] if far.any() else None
    else:
        k = int(np.argmax(far))
        out = piece[k:] if far.any() else None
    return out if out is not None and len(out) >= 2 else None


def _samples(motion: Any) -> Array:
    """Samples of a timed joint motion no more than ``VIA_CHECK_STEP_RAD`` apart (at most
    every 1 ms): for the collision checks of a motion that follows no given path."""
    q = np.array([motion.sample(t)[0] for t in np.linspace(0.0, motion.duration, 200)])
    step = float(np.max(np.abs(np.diff(q, axis=0)))) if len(q) > 1 else 0.0
    n = int(
        min(max(200, np.ceil(200 * step / VIA_CHECK_STEP_RAD)), max(200, motion.duration / 1e-3))
    )
    if n > 200:
        q = np.array([motion.sample(t)[0] for t in np.linspace(0.0, motion.duration, n)])
    return q
