"""Safety checks applied to every joint command of every scheme (never bypassed).

:class:`SafetyFilter.filter` takes the previous command and a proposed one and returns the
command actually sent:

1. joint position limits: the target is clipped into ``[q_min, q_max]``;
2. joint speeds: the step is scaled (direction kept) so no joint exceeds
   ``speed_fraction * qd_max`` over the control period;
3. collisions: with a collision model (:class:`~urctl.collision.CollisionChecker`, the
   default of every :class:`~urctl.control.loop.Controller`), the whole arm, its tool and a
   held object keep their margins from each other, the table and the obstacles over the
   *whole* step: the step is shortened to the fraction that conservative advancement proves
   free, or dropped (hold position). Already inside a margin (a start that touches), only
   steps that increase the clearance pass;
4. the TCP height: the TCP stays above ``tcp_margin_m`` over the table (a pen may press into
   the paper by a set amount); without a collision model, also the robot points (elbow,
   wrist 1-3 origins, tool0) above ``table_margin_m``. A step that would cross is shortened
   to the largest safe fraction (bisection), or dropped.

Singularity handling lives in the schemes (gain reduction, damping); the speed scaling here
keeps every command bounded whatever a scheme proposes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.collision import CollisionChecker
from urctl.control import _kernels
from urctl.control.params import check_speed_fraction
from urctl.errors import CollisionError, SafetyError, UnreachablePoseError
from urctl.kinematics.fk import fk_all
from urctl.kinematics.select import reach_report, select_ik
from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = ["SafetyConfig", "SafetyFilter", "check_goal", "table_clearance"]

#: Indices into fk_all's frames of the robot points kept above the table:
#: 2 = elbow, 3 = wrist 1, 4 = wrist 2, 5 = wrist 3 origin, 6 = tool0.
_ROBOT_POINTS = (2, 3, 4, 5, 6)
_BISECTIONS = 12


#: Height (m) the robot points (elbow, wrist origins, tool0) keep above the table when no
#: collision model runs; with one, its own table margin (``collision.Margins.table_m``)
#: rules instead (:class:`~urctl.control.fastkin.StepKinematics` drops this one).
POINTS_TABLE_MARGIN_M = 0.02


@dataclass(frozen=True)
class SafetyConfig:
    """Safety parameters (SI units).

    Attributes:
        speed_fraction: fraction of each joint's speed limit usable, in (0, 1].
        T_world_base: pose of the robot base in the table (world) frame; the table top is z = 0.
        table_margin_m: minimum height of the elbow, wrist origins and tool0 above the table.
        tcp_margin_m: minimum height of the TCP (0: it may touch the table, e.g. a pen).
        T_tool0_tcp: the mounted tool's offset, for the TCP check.
        collision: the collision model every command is checked against (None: only the
            robot points above the table, the behaviour before collision models).
    """

    speed_fraction: float = 1.0
    T_world_base: Array = field(default_factory=lambda: np.eye(4))
    table_margin_m: float = POINTS_TABLE_MARGIN_M
    tcp_margin_m: float = 0.0
    T_tool0_tcp: Array = field(default_factory=lambda: np.eye(4))
    collision: CollisionChecker | None = None

    def __post_init__(self) -> None:
        check_speed_fraction(self.speed_fraction)
        se3.validate_pose(self.T_world_base, "T_world_base")
        se3.validate_pose(self.T_tool0_tcp, "T_tool0_tcp")


def table_clearance(model: URModel, q: ArrayLike, config: SafetyConfig) -> Array:
    """Smallest height margin (m) over the checked points, ``(...)``; negative means below.

    For robot points it is ``z_world - table_margin_m`` (only without a collision model,
    whose capsules contain those points); for the TCP ``z_world - tcp_margin_m``.
    """
    frames = fk_all(model, q)
    Tw = config.T_world_base
    # Index the frames first, then the positions: mixing the list with the trailing scalar
    # index would move the points axis in front of the batch axes.
    pts = frames[..., list(_ROBOT_POINTS), :, :][..., :3, 3]
    z = pts @ Tw[2, :3] + Tw[2, 3]
    robot = np.min(z, axis=-1) - config.table_margin_m
    if config.collision is not None:
        robot = np.full_like(robot, np.inf)
    tcp = (frames[..., 6, :, :] @ config.T_tool0_tcp)[..., :3, 3]
    tcp_z = tcp @ Tw[2, :3] + Tw[2, 3] - config.tcp_margin_m
    return np.minimum(robot, tcp_z)


@dataclass
class FilterInfo:
    """What the filter changed in the last command."""

    clipped_position: bool = False
    speed_scale: float = 1.0
    table_scale: float = 1.0
    collision_scale: float = 1.0


class SafetyFilter:
    """Stateless checks with counters; one per move or task."""

    def __init__(self, model: URModel, config: SafetyConfig, control_period: float) -> None:
        self.model = model
        self.config = config
        self.dt = float(control_period)
        self.qd_limit = config.speed_fraction * model.qd_max
        self._step_lim = np.ascontiguousarray(self.qd_limit * self.dt)
        self.interventions = 0
        self.last = FilterInfo()
        #: Clearance function of one configuration (m); the control loop swaps in a compiled one.
        self.clearance: Callable[[Array], float] = lambda q: float(
            table_clearance(self.model, q, self.config)
        )

    def filter(self, q_prev: Array, q_cmd: Array) -> Array:
        """The command to send instead of ``q_cmd`` given the previous command ``q_prev``."""
        info = FilterInfo()
        q_cmd = np.asarray(q_cmd, dtype=np.float64)
        if q_cmd.shape != (6,):
            self.interventions += 1
            self.last = FilterInfo(speed_scale=0.0)
            return q_prev.copy()
        if _kernels.HAVE_NUMBA:
            q, clipped, scale = _kernels.clip_scale(
                np.ascontiguousarray(q_prev, dtype=np.float64),
                q_cmd,
                self.model.q_min,
                self.model.q_max,
                self._step_lim,
            )
            if scale < 0.0:  # non-finite command (NaN near a singularity): hold position
                self.interventions += 1
                self.last = FilterInfo(speed_scale=0.0)
                return q_prev.copy()
            info.clipped_position = bool(clipped)
            info.speed_scale = float(scale)
        else:
            if not np.all(np.isfinite(q_cmd)):
                # A scheme produced garbage (NaN near a singularity): hold position.
                self.interventions += 1
                self.last = FilterInfo(speed_scale=0.0)
                return q_prev.copy()
            q = np.clip(q_cmd, self.model.q_min, self.model.q_max)
            info.clipped_position = bool(np.any(q != q_cmd))
            step = q - q_prev
            ratio = float(np.max(np.abs(step) / self._step_lim))
            if ratio > 1.0:
                info.speed_scale = 1.0 / ratio
                step = step / ratio * (1.0 - 1e-12)
            q = q_prev + step
        step = q - q_prev
        coll = self.config.collision
        if coll is not None and np.any(step != 0.0):
            c0, s = coll.step_fraction(q_prev, step)
            if c0 >= 0.0:
                frac = min(1.0, s)
            else:
                # inside a margin already: only a step that moves out of it passes
                frac = 1.0 if coll.clearance1(q) > c0 else 0.0
            if frac < 1.0:
                info.collision_scale = frac
                q = q_prev + frac * step
                step = q - q_prev
        if self.clearance(q) < 0.0:
            # Largest safe fraction of the step; below the table already: allow steps that
            # increase clearance only.
            c0 = self.clearance(q_prev)
            lo, hi = 0.0, 1.0
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                c = self.clearance(q_prev + mid * step)
                if c >= 0.0 or (c0 < 0.0 and c > c0):
                    lo = mid
                else:
                    hi = mid
            info.table_scale = lo
            q = q_prev + lo * step
        if (
            info.clipped_position
            or info.speed_scale < 1.0
            or info.table_scale < 1.0
            or info.collision_scale < 1.0
        ):
            self.interventions += 1
        self.last = info
        return q

    def speed_ratio(self, qd: Array) -> float:
        """``max_i |qd_i| / qd_max_i`` (against the full limit, not the fraction)."""
        lim = self.model.qd_max.tolist()
        return max(abs(v) / m for v, m in zip(qd.tolist(), lim, strict=True))


def check_goal(
    model: URModel,
    T_base_tcp: ArrayLike,
    config: SafetyConfig,
    q_ref: ArrayLike,
    name: str = "goal",
) -> Array:
    """Refuse a goal before any motion: it must be a valid pose, above the table (TCP and the
    robot points at the chosen IK solution) and reachable. Returns the IK solution the
    selection policy picks (rad)."""
    T = se3.validate_pose(T_base_tcp, name)
    Tw = config.T_world_base
    z = float((Tw @ T)[2, 3])
    if z < config.tcp_margin_m - 1e-9:
        raise SafetyError(
            f"{name} is {config.tcp_margin_m - z:.3f} m below the table (z = {z:.3f} m in world); "
            "raise its z"
        )
    T_flange = T @ se3.inverse(config.T_tool0_tcp)
    coll = config.collision

    def admissible(Q: Array) -> NDArray[np.bool_]:
        # the body, as the checks below judge it: the table margin and the collision model
        ok = np.asarray(table_clearance(model, Q, config)) >= -1e-9
        if coll is not None:
            ok &= coll.clearance(Q) >= 0.0
        return ok

    try:
        q = select_ik(model, T_flange, q_ref, admissible=admissible)
    except UnreachablePoseError as exc:
        why, dist = reach_report(model, T_flange)
        raise UnreachablePoseError(f"{name} is out of reach: {why}", dist) from exc
    clearance = float(table_clearance(model, q, config))
    if clearance < -1e-9:
        raise SafetyError(
            f"{name} would put the arm {-clearance:.3f} m into the table margin; "
            "raise the goal or move it closer to the base"
        )
    if coll is not None and coll.clearance1(q) < 0.0:
        # another arm configuration may be clear: the planner tries every IK solution
        from urctl.planning.planner import goal_candidates

        cands = goal_candidates(model, T_flange, q_ref)
        free = cands[admissible(cands)]
        if len(free) == 0:
            a, b, where, d0 = coll.margin_breach(q)
            mg = coll.margins
            raise CollisionError(
                f"{name} is in collision at every arm configuration that reaches it: {a} is "
                f"{where} {b} (margins {mg.table_m * 1000:g} mm to the table, "
                f"{mg.obstacle_m * 1000:g} mm to obstacles, {mg.self_m * 1000:g} mm between "
                "links); move the goal (raise it) or the obstacle",
                (a, b),
                d0,
            )
        return free[0]
    return q
