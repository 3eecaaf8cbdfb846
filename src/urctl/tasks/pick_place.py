"""Pick-and-place: carry an object from a start frame to a target frame with a gripper
(fingers that really grip in simulation).

The user gives a start and a target frame: TCP (gripper) goal poses in the robot ``base``
frame. The sequence: home, above the pick, down, grip, up, above the place, down, release,
up:

====  ==========  =============================================  ==================
 #    name        frame                                          motion
====  ==========  =============================================  ==================
 0    home        ``fk(home) @ T_tool0_tcp``                      scheme
 1    above_pick  start raised by ``z_offset`` along world z     scheme (transfer)
 2    at_pick     start                                          straight line
 -    grip        close the gripper, dwell                       hold
 3    above_pick  start + z_offset                               straight line
 4    above_place target + z_offset                              scheme (transfer)
 5    at_place    target                                         straight line
 -    release     open the gripper, dwell                        hold
 6    above_place target + z_offset                              straight line
====  ==========  =============================================  ==================

The approach height is ``z_offset`` (0.15 m), on each side, unless that raised frame or
the straight line down from it is blocked (a shelf board over the pick, a post beside
it): then the side takes the highest of :data:`APPROACH_HEIGHTS_M` below ``z_offset`` whose
frame and line are clear, the planned transfer brings the tool there, and the report says
so. When no height is clear the task is refused before anything moves
(:func:`choose_approach`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.backends.base import GRIPPER, Cube, Robot, SupportsContacts, SupportsObjects, Tool
from urctl.collision import DEFAULT_MARGINS, HeldObject, Margins, Scene
from urctl.control.carry import sim_grip_creep_s
from urctl.control.loop import Controller, ControllerConfig, MoveResult, Observer
from urctl.control.params import ControlParams
from urctl.control.results import EventCallback, fault_report
from urctl.control.timed import CarryLimit, Leg
from urctl.errors import (
    CollisionError,
    ControlError,
    SafetyError,
    UnreachablePoseError,
    UrctlError,
)
from urctl.kinematics.fk import fk

Array = NDArray[np.float64]

__all__ = [
    "CUBE_SIZE",
    "DEFAULT_Z_OFFSET_M",
    "PickPlaceOptions",
    "PickPlaceReport",
    "PickPlaceTask",
    "Waypoint",
    "approach_on_ideal_arm",
    "blend_radius",
    "choose_approach",
    "plan_waypoints",
    "run_pick_place",
]

#: Approach height above the pick and place frames (m), along world z.
DEFAULT_Z_OFFSET_M = 0.15
#: Edge of the simulated cube (m); the grasp frame is its centre.
CUBE_SIZE = Cube().size
#: Gripper dwell after closing/opening (s) in the step-by-step sequence (``blend=False``).
GRIP_DWELL_S = 0.4
#: Time the gripper gets to close / open in the blended sequence (s), counting the backend's
#: own wait for its fingers: what the simulated gripper needs on the demo's 4 cm cube
#: (measured: closing from 85 mm to a firm grip 0.254 s, pads 3 mm clear of the cube
#: 0.034 s after opening), so a backend without a physical gripper waits as long.
GRIP_TIME_S = {"grip": 0.26, "release": 0.04}
#: The last (first) part of every approach (retreat) that stays a straight line (m): the
#: blend radius is ``z_offset`` minus this, so the fingers go straight down around the cube.
STRAIGHT_APPROACH_M = 0.02
#: Waypoints that are passed through (blended) in the blended sequence, unless last.
PASS_THROUGH = ("above_pick", "above_place")
#: The tool's z axis must point at least this much downwards (cosine with world -z).
MIN_DOWNWARD_COS = 0.0
#: Lower approach heights (m) tried, highest first, when the one asked (``z_offset``) is
#: blocked. The lowest keeps the open fingertips (``tip_beyond_tcp`` 10 mm past the TCP)
#: 20 mm above the cube's top at the raised frame, and the straight last
#: ``STRAIGHT_APPROACH_M`` of the approach.
APPROACH_HEIGHTS_M = (0.12, 0.10, 0.08, 0.06, 0.05)
#: Mass of the simulated cube (kg).
CUBE_MASS_KG = Cube().mass
#: Friction coefficient of the gripper's pads on the object (the simulation's pad geoms,
#: ``backends/sim/scene.py``: 1.2; MuJoCo takes the larger of the pad's and the cube's 1.0).
PAD_FRICTION = 1.2
#: Safety factor on the Coulomb (friction-cone) bound of the carried object's acceleration.
GRIP_SAFETY_FACTOR = 2.0
#: Along the fingers' closing axis the simulated gripper holds the object by force alone:
#: both fingers press with the (saturated) grip force, so the fingers and the object
#: slide together against the finger joints' damping (``grip_force / 0.1 s``, 300 N s/m,
#: ``backends/sim/arm.py``), at ``m a / (2 * 300 N s/m)`` under a force ``m a`` along it:
#: the object's weight and inertia (``m`` = the object) and the fingers' inertia (2 x
#: 0.07 kg; their weight is compensated). Seconds per (m/s^2) of specific force:
FINGER_DAMPING_S = 0.1
FINGER_MASS_KG = 0.07
#: Slip (m) a carrying motion may cause by that creep (the cube must land within 5 mm;
#: placing and releasing add up to ~1 mm).
SLIP_BUDGET_M = 3e-3


@dataclass(frozen=True)
class Waypoint:
    """One step of the sequence: a TCP goal pose or a gripper event."""

    name: str
    kind: str  # "scheme", "straight", "grip", "release"
    T_base_tcp: Array | None = None


@dataclass
class PickPlaceTask:
    """Start and target are TCP poses in ``base`` (4x4, m); ``home`` joint angles (rad)."""

    start: Array
    target: Array
    home: Array
    z_offset: float = DEFAULT_Z_OFFSET_M
    tool: Tool = GRIPPER
    T_world_base: Array = field(default_factory=lambda: np.eye(4))
    #: The approach heights (m) above the start and the target the run takes (None:
    #: ``z_offset`` at both); :func:`choose_approach` sets them.
    approach: tuple[float, float] | None = None

    def heights(self) -> tuple[float, float]:
        """The approach heights (m) above the start and above the target."""
        return self.approach if self.approach is not None else (self.z_offset, self.z_offset)


@dataclass
class PickPlaceReport:
    method: str
    model: str
    backend: str
    success: bool
    total_duration_s: float
    wall_time_s: float
    max_joint_speed_ratio: float
    min_table_clearance_m: float
    collisions: int | None  # None: the backend has no contact model (not measured)
    object_final_error_m: float | None
    waypoints: list[dict[str, Any]]
    message: str = ""
    collision_detail: dict[str, int] | None = None
    fault: dict[str, Any] | None = None
    moves: list[MoveResult] = field(default_factory=list, repr=False)
    #: Robot time split (s): moving, blending, dwelling, settling (see ``_time_split``).
    time_split: dict[str, float] = field(default_factory=dict)
    #: Time-optimal duration of the same legs with a stop at every waypoint, plus the
    #: dwells (s): the planner's bound for the unblended sequence (None: nothing planned).
    lower_bound_s: float | None = None
    #: The planned (blended, time-optimal) motions' duration plus the dwells (s).
    planned_s: float | None = None
    #: What each blended motion planned (:class:`~urctl.control.timed.TimedPlan`).
    plans: list[Any] = field(default_factory=list, repr=False)
    #: The approach heights (m) above the start and the target that the run took.
    approach: tuple[float, float] | None = None
    #: Why an approach was lowered below ``z_offset``, one line a side.
    approach_notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "task": "pick-place",
            "method": self.method,
            "model": self.model,
            "backend": self.backend,
            "success": self.success,
            "total_duration_s": self.total_duration_s,
            "wall_time_s": self.wall_time_s,
            "max_joint_speed_ratio": self.max_joint_speed_ratio,
            "min_table_clearance_m": self.min_table_clearance_m,
            "collisions": self.collisions,
            "collision_detail": self.collision_detail,
            "object_final_error_m": self.object_final_error_m,
            "waypoints": self.waypoints,
            "message": self.message,
            "fault": self.fault,
            "min_clearance_m": _nan_min(m.min_clearance_m for m in self.moves),
            "closest_pair": _closest_pair(self.moves),
            "planned_moves": sum(1 for m in self.moves if m.planned),
            "plan_time_s": sum(m.plan_time_s for m in self.moves),
            "time_split": self.time_split,
            "lower_bound_s": self.lower_bound_s,
            "planned_s": self.planned_s,
            "approach_m": (
                {"pick": self.approach[0], "place": self.approach[1]} if self.approach else None
            ),
            "approach_notes": self.approach_notes,
        }


def _closest_pair(moves: Any) -> list[str] | None:
    """The two parts at the smallest ``min_clearance_m`` of the moves (None if unmeasured)."""
    measured = [m for m in moves if m.min_clearance_m == m.min_clearance_m and m.closest_pair]
    if not measured:
        return None
    return list(min(measured, key=lambda m: m.min_clearance_m).closest_pair)


def _nan_min(values: Any) -> float | None:
    vals = [v for v in values if v == v]
    return min(vals) if vals else None


def _raised(T: Array, dz: float, T_world_base: Array) -> Array:
    """``T`` moved by ``dz`` along world z (expressed in base)."""
    up_base = T_world_base[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    out = T.copy()
    out[:3, 3] = T[:3, 3] + dz * up_base
    return out


def plan_waypoints(task: PickPlaceTask, model: Any) -> list[Waypoint]:
    """The waypoint sequence of the module docstring."""
    T_home = fk(model, task.home) @ task.tool.T_tool0_tcp
    up_pick, up_place = task.heights()
    above_pick = _raised(task.start, up_pick, task.T_world_base)
    above_place = _raised(task.target, up_place, task.T_world_base)
    return [
        Waypoint("home", "scheme", T_home),
        Waypoint("above_pick", "scheme", above_pick),
        Waypoint("at_pick", "straight", task.start),
        Waypoint("grip", "grip"),
        Waypoint("above_pick", "straight", above_pick),
        Waypoint("above_place", "scheme", above_place),
        Waypoint("at_place", "straight", task.target),
        Waypoint("release", "release"),
        Waypoint("above_place", "straight", above_place),
    ]


def blend_radius(task: PickPlaceTask, name: str) -> float:
    """The blend radius (m) at pass-through waypoint ``name``: its side's approach height
    minus the straight ``STRAIGHT_APPROACH_M`` (0 at any other waypoint)."""
    up_pick, up_place = task.heights()
    dz = {"above_pick": up_pick, "above_place": up_place}.get(name)
    return 0.0 if dz is None else max(0.0, dz - STRAIGHT_APPROACH_M)


def carry_limit(tool: Tool, mass_kg: float, gravity: float = 9.81) -> CarryLimit:
    """What ``tool`` carrying an object of ``mass_kg`` (centred between its fingers, at the
    TCP) allows the motion (:class:`~urctl.control.timed.CarryLimit`):

    * the TCP's linear acceleration within the friction cone with a safety factor: both
      pads press with the grip force ``F`` (``tools.gripper_geometry``: ``grip_force``,
      30 N) and hold up to ``2 mu F`` against the object's weight and inertia, so
      ``(2 mu F / m - g) / GRIP_SAFETY_FACTOR`` (``mu`` :data:`PAD_FRICTION`, ``g``
      gravity): 595 m/s^2 for the 60 g cube; or the tool's ``params["carry_accel_max"]``;
    * the grip's creep within :data:`SLIP_BUDGET_M`: across the pads the simulated
      contact's :func:`~urctl.control.carry.sim_grip_creep_s` (or the tool's
      ``params["creep_s"]``, 0 for a grip that does not creep), along the closing axis
      the object's and the fingers' mass over the fingers' damping (or
      ``params["axial_creep_s"]`` / ``["finger_creep_s"]``).

    Raises :class:`~urctl.errors.SafetyError` when the grip cannot even hold the weight."""
    from urctl.tools import gripper_geometry

    if not mass_kg > 0:
        raise UrctlError(f"the carried object's mass must be > 0 kg, got {mass_kg}")
    force = gripper_geometry(tool)["force"]
    damping = 2.0 * force / FINGER_DAMPING_S  # both fingers' joint damping (N s/m)
    creep = float(tool.params.get("creep_s", sim_grip_creep_s()))
    axial = float(tool.params.get("axial_creep_s", mass_kg / damping))
    finger = float(tool.params.get("finger_creep_s", 2.0 * FINGER_MASS_KG / damping))
    for key, v in (("creep_s", creep), ("axial_creep_s", axial), ("finger_creep_s", finger)):
        if not (v >= 0 and np.isfinite(v)):
            raise UrctlError(f"tool {tool.name}: {key} must be >= 0 s, got {v}")
    if "carry_accel_max" in tool.params:
        a = float(tool.params["carry_accel_max"])
        if not (a > 0 and np.isfinite(a)):
            raise UrctlError(f"tool {tool.name}: carry_accel_max must be > 0 m/s^2, got {a}")
        return CarryLimit(a, creep, axial, finger, SLIP_BUDGET_M)
    cone = 2.0 * PAD_FRICTION * force / mass_kg - gravity
    if cone <= 0:
        raise SafetyError(
            f"the grip ({force:g} N per finger, friction {PAD_FRICTION}) cannot hold "
            f"{mass_kg:g} kg against gravity; raise grip_force or lighten the object"
        )
    return CarryLimit(float(cone / GRIP_SAFETY_FACTOR), creep, axial, finger, SLIP_BUDGET_M)


def check_frames(task: PickPlaceTask, controller: Controller) -> None:
    """Refuse a start or target frame that is invalid, points the tool away from the table,
    or is unreachable or colliding with the tool."""
    down_world = np.array([0.0, 0.0, -1.0])
    for label, T in (("start", task.start), ("target", task.target)):
        se3.validate_pose(T, f"{label} frame")
        z_world = (task.T_world_base[:3, :3] @ T[:3, 2]) @ down_world
        if z_world <= MIN_DOWNWARD_COS:
            raise SafetyError(
                f"{label} frame: the tool's z axis points away from the table "
                f"(cosine with down = {z_world:.2f}); rotate it so the tool approaches from above, "
                "e.g. rx=3.14159 for straight down"
            )
        try:
            controller.check_goal(T, f"{label} frame")
        except UnreachablePoseError as exc:
            raise UnreachablePoseError(str(exc), exc.distance_out_of_reach_m) from None


def choose_approach(task: PickPlaceTask, controller: Controller) -> tuple[PickPlaceTask, list[str]]:
    """Check the frames (:func:`check_frames`) and pick each side's approach height before
    anything moves: ``task.approach`` when given, else ``z_offset`` when its raised frame
    and the straight line down from it are clear (the held cube counted on the target's
    side), else the highest clear one of :data:`APPROACH_HEIGHTS_M` below it. Returns the
    task with ``approach`` set and a note for each side that was lowered. Raises the
    reason at the asked height, with what to change, when no height is clear."""
    check_frames(task, controller)
    asked = task.heights()
    chosen: list[float] = []
    notes: list[str] = []
    sides = (("start", task.start, None), ("target", task.target, CUBE_SIZE))
    for (label, T, held), want in zip(sides, asked, strict=True):
        tries = [want] if task.approach is not None else _heights_below(want)
        if held is not None:
            controller.set_held(HeldObject(task.tool.T_tool0_tcp, held))
        try:
            why = [_approach_blocked(task, controller, T, tries[0], label)]
            while why[-1] is not None and len(why) < len(tries):
                why.append(_approach_blocked(task, controller, T, tries[len(why)], label))
        finally:
            if held is not None:
                controller.set_held(None)
        first, dz = why[0], tries[len(why) - 1]
        if first is not None and why[-1] is not None:
            raise _no_approach(first, why[-1], label, want, tries[-1])
        if first is not None:
            notes.append(
                f"approach above the {label} lowered to {dz:.2f} m: at {want:.2f} m "
                f"{_reason(first)}"
            )
        chosen.append(dz)
    return replace(task, approach=(chosen[0], chosen[1])), notes


def approach_on_ideal_arm(
    task: PickPlaceTask, model: Any, method: str, options: PickPlaceOptions
) -> tuple[PickPlaceTask, list[str]]:
    """:func:`choose_approach` on the ideal (kinematic) arm at ``task.home``, before a run:
    the frames the run will take, for its viewer, video and program."""
    from urctl.backends.kinematic import KinematicRobot

    robot = KinematicRobot(model, q0=task.home, tool=task.tool, T_world_base=task.T_world_base)
    return choose_approach(task, _controller(robot, task, method, ControlParams(), options))


def _controller(
    robot: Robot, task: PickPlaceTask, method: str, params: ControlParams, opt: PickPlaceOptions
) -> Controller:
    """The controller a pick-and-place runs on: the task's tool and base, the options'
    observer, scene and margins."""
    config = ControllerConfig(
        tool=task.tool,
        T_world_base=task.T_world_base,
        observer=opt.observer,
        scene=opt.scene,
        margins=opt.margins,
    )
    return Controller(robot, method, params, config=config)


def _heights_below(z_offset: float) -> list[float]:
    return [z_offset] + [h for h in APPROACH_HEIGHTS_M if h < z_offset - 1e-9]


def _approach_blocked(
    task: PickPlaceTask, ctl: Controller, T: Array, dz: float, label: str
) -> UrctlError | None:
    """Why the approach ``dz`` above ``T`` cannot be taken (None: its raised frame is
    reachable and clear, and so is the straight line from there down to ``T``)."""
    T_up = _raised(T, dz, task.T_world_base)
    try:
        q_up = ctl.check_goal(T_up, f"{label} + z_offset frame")
        with ctl.timed.planning_from(q_up):
            ctl.router.check_straight(T, f"the approach to the {label}")
    except (SafetyError, UnreachablePoseError, ControlError) as exc:
        return exc
    return None


def _no_approach(
    first: UrctlError, last: UrctlError, label: str, want: float, lowest: float
) -> UrctlError:
    """The refusal when no approach height above the ``label`` frame is clear: the reason
    at the asked height ``want`` and at the ``lowest`` tried, and the options that change
    them."""
    if lowest < want:
        text = (
            f"{label} frame: no straight approach from above is clear at any height from "
            f"{want:.2f} m down to {lowest:.2f} m (at {want:.2f} m {_reason(first)}; at "
            f"{lowest:.2f} m {_reason(last)}); move the {label} frame (--{label}) or the "
            "obstacle (--scene)"
        )
    else:
        text = (
            f"{label} frame: the straight approach from {want:.2f} m above is not clear "
            f"({_reason(first)}); move the {label} frame (--{label}) or the obstacle "
            "(--scene), or set another approach height with --z-offset"
        )
    if isinstance(first, CollisionError):
        return CollisionError(text, first.pair, first.distance_m)
    if isinstance(first, UnreachablePoseError):
        return UnreachablePoseError(text, first.distance_out_of_reach_m)
    return type(first)(text)


def _reason(exc: UrctlError) -> str:
    """The short reason of a refused approach: the pair and its distance, or the message's
    first clause."""
    if isinstance(exc, CollisionError) and exc.pair is not None and exc.distance_m is not None:
        a, b = exc.pair
        d = exc.distance_m * 1000
        return f"{a} is {-d:.1f} mm into {b}" if d < 0 else f"{a} comes within {d:.1f} mm of {b}"
    if isinstance(exc, CollisionError) and exc.pair is not None:
        return f"{exc.pair[0]} is inside its margin from {exc.pair[1]}"
    return str(exc).split(";")[0]


@dataclass(frozen=True)
class PickPlaceOptions:
    """How :func:`run_pick_place` runs, besides the task.

    Attributes:
        observer: gets every control period's state (viewer, log).
        on_waypoint: ``on_waypoint(i, n, name)`` before waypoint ``i`` of ``n``.
        on_event: ``on_event(kind, data)`` for grip, release, waypoint and fault.
        spawn_object: put the cube at the start frame on a backend with objects.
        scene: obstacles to keep clear of (None: the table only).
        blend: pass through the raised waypoints (see :func:`run_pick_place`).
        margins: the safety margins the controller and its planner keep.
    """

    observer: Observer | None = None
    on_waypoint: Callable[[int, int, str], None] | None = None
    on_event: EventCallback | None = None
    spawn_object: bool = True
    scene: Scene | None = None
    blend: bool = True
    margins: Margins = DEFAULT_MARGINS


def run_pick_place(
    robot: Robot,
    task: PickPlaceTask,
    method: str,
    params: ControlParams | None = None,
    options: PickPlaceOptions | None = None,
) -> PickPlaceReport:
    """Run the sequence on ``robot`` with ``method``; returns the report (never half-run
    silently: a failed waypoint stops the task and the report says which).

    ``options.blend`` (default): the raised waypoints are passed through, not stopped at: each run
    of moves up to an exact waypoint (at_pick, at_place, the last) is one time-optimal
    motion (:meth:`~urctl.control.timed.TimedPlanner.move_through`) that keeps the last
    ``STRAIGHT_APPROACH_M`` of every approach and retreat straight; the gripper gets
    ``GRIP_TIME_S`` (its own wait included); while the gripper holds the object, the TCP's
    motion stays within :func:`carry_limit` (the grip's acceleration bound, and slowed
    until the grip's predicted creep is within :data:`SLIP_BUDGET_M`). ``blend=False``: the step-by-step sequence, a
    stop at every waypoint, straight moves at ``params.cart_speed``, ``GRIP_DWELL_S``
    dwells. ``options.margins``: the safety margins the controller and its planner keep."""
    opt = options or PickPlaceOptions()
    robot.set_tool(task.tool)
    ctl = _controller(robot, task, method, params or ControlParams(), opt)
    task, notes = choose_approach(task, ctl)
    run = _PickPlaceRun(ctl, task, opt)
    run.run(plan_waypoints(task, robot.model))
    rep = run.report(method)
    rep.approach_notes = notes
    return rep


class _PickPlaceRun:
    """One pick-and-place in progress on a controller: the moves' results, the waypoint
    rows, the timed plans and the time spent dwelling."""

    def __init__(self, ctl: Controller, task: PickPlaceTask, opt: PickPlaceOptions) -> None:
        self.ctl, self.robot, self.task, self.opt = ctl, ctl.robot, task, opt
        robot = self.robot
        self.has_object = (
            opt.spawn_object and isinstance(robot, SupportsObjects) and task.tool.kind == "gripper"
        )
        if self.has_object:
            cube = task.start.copy()
            robot.add_cube(cube)  # type: ignore[attr-defined]
        self.results: list[MoveResult] = []
        self.rows: list[dict[str, Any]] = []
        self.wall0 = time.perf_counter()
        self.t0 = robot.time
        self.message = ""
        self.success = True
        self.fault: dict[str, Any] | None = None
        self.plans: list[Any] = []
        self.dwell_s = 0.0
        self.holding = False
        self.carry = carry_limit(task.tool, CUBE_MASS_KG) if opt.blend else None

    def run(self, wps: list[Waypoint]) -> None:
        """The waypoints in order, a group at a time; stops at the first failure."""
        i = 0
        while i < len(wps):
            group = self.group(wps, i)
            for k, g in enumerate(group):
                if self.opt.on_waypoint:
                    self.opt.on_waypoint(i + k, len(wps), g.name)
            try:
                res_list = self.execute(group)
            except UrctlError as exc:
                self.failed(group[0], exc)
                return
            if not self.record(group, res_list):
                return
            i += len(group)

    def group(self, wps: list[Waypoint], i: int) -> list[Waypoint]:
        """Waypoint ``i`` and, when blending, the pass-through ones after it up to an
        exact one."""
        wp = wps[i]
        group = [wp]
        if self.opt.blend and wp.kind in ("scheme", "straight") and wp.name != "home":
            while group[-1].name in PASS_THROUGH and i + len(group) < len(wps):
                nxt = wps[i + len(group)]
                if nxt.kind not in ("scheme", "straight"):
                    break
                group.append(nxt)
        return group

    def execute(self, group: list[Waypoint]) -> list[MoveResult]:
        """Run one group: the gripper, one blended motion, or one move."""
        wp, ctl = group[0], self.ctl
        if wp.kind in ("grip", "release"):
            return [self.grip(wp.kind)]
        if len(group) > 1 or (self.opt.blend and wp.name != "home"):
            legs = [
                Leg(
                    g.T_base_tcp if g.T_base_tcp is not None else np.eye(4),
                    g.kind == "straight",
                    g.name,
                )
                for g in group
            ]
            radii = [(r, r) for r in (blend_radius(self.task, g.name) for g in group[:-1])]
            res_list, plan = ctl.timed.move_through(
                legs, blend_radius_m=radii, carry=self.carry if self.holding else None
            )
            self.plans.append(plan)
            return res_list
        T_wp = wp.T_base_tcp if wp.T_base_tcp is not None else np.eye(4)
        return [ctl.move_to(T_wp, straight=wp.kind == "straight", name=wp.name)]

    def grip(self, kind: str) -> MoveResult:
        """Close (``"grip"``) or open the gripper and dwell; the backend's own wait counts
        as dwelling."""
        robot, task = self.robot, self.task
        t_grip = robot.time
        robot.set_gripper(kind == "grip")
        self.holding = kind == "grip"
        # while held, the cube is part of the arm for the collision model (its centre at
        # the TCP, as gripped)
        self.ctl.set_held(HeldObject(task.tool.T_tool0_tcp, CUBE_SIZE) if self.holding else None)
        if self.opt.on_event:
            self.opt.on_event(kind, {"t": robot.time})
        waited = robot.time - t_grip
        dwell = GRIP_DWELL_S if not self.opt.blend else max(0.0, GRIP_TIME_S[kind] - waited)
        res = self.ctl.hold(dwell, name=kind)
        res.duration_s = robot.time - t_grip
        self.dwell_s += robot.time - t_grip
        return res

    def failed(self, wp: Waypoint, exc: UrctlError) -> None:
        self.success = False
        self.message = f"{wp.name}: {exc}"
        self.fault = fault_report(exc, self.robot, self.opt.on_event)

    def record(self, group: list[Waypoint], res_list: list[MoveResult]) -> bool:
        """Keep the group's results and rows; False when a waypoint was not reached."""
        robot = self.robot
        for g, res in zip(group, res_list, strict=True):
            self.results.append(res)
            self.rows.append(
                {
                    "name": g.name,
                    "kind": g.kind,
                    "converged": res.converged,
                    "position_error_m": res.position_error_m,
                    "rotation_error": res.rotation_error,
                    "duration_s": res.duration_s,
                    "steps": res.steps,
                    "t_start_s": res.log.t[0] if res.log.t else robot.time,
                    "planned": res.planned,
                    "min_clearance_m": res.min_clearance_m,
                    "pass_through": g is not group[-1],
                }
            )
            if self.opt.on_event:
                self.opt.on_event(
                    "waypoint", {"name": g.name, "t": robot.time, "converged": res.converged}
                )
            if not res.converged:
                self.success = False
                self.message = res.message
                return False
        return True

    def report(self, method: str) -> PickPlaceReport:
        robot, results, plans, dwell_s = self.robot, self.results, self.plans, self.dwell_s
        collisions = robot.collisions() if isinstance(robot, SupportsContacts) else None
        obj_err = None
        if self.has_object:
            T_obj = robot.object_pose("cube")  # type: ignore[attr-defined]
            obj_err = float(np.linalg.norm(T_obj[:3, 3] - self.task.target[:3, 3]))
        return PickPlaceReport(
            method=method,
            model=robot.model.name,
            backend=robot.name,
            success=self.success,
            total_duration_s=robot.time - self.t0,
            wall_time_s=time.perf_counter() - self.wall0,
            max_joint_speed_ratio=max((r.max_joint_speed_ratio for r in results), default=0.0),
            min_table_clearance_m=min(
                (r.min_table_clearance_m for r in results), default=float("nan")
            ),
            collisions=int(collisions["total"]) if collisions else None,
            collision_detail=collisions,
            object_final_error_m=obj_err,
            waypoints=self.rows,
            message=self.message,
            moves=results,
            fault=self.fault,
            time_split=_time_split(robot.time - self.t0, dwell_s, plans),
            lower_bound_s=(sum(p.lower_bound_s for p in plans) + dwell_s) if plans else None,
            planned_s=(sum(p.traj.duration for p in plans) + dwell_s) if plans else None,
            plans=plans,
            approach=self.task.heights(),
        )


def _time_split(total: float, dwell: float, plans: list[Any]) -> dict[str, float]:
    """Robot time (s) spent moving on the legs' own paths, on blends, dwelling at the
    gripper, and settling (the law converging at exact waypoints after the trajectories,
    and any move outside them)."""
    blending = sum(p.blending_s for p in plans)
    moving = sum(p.traj.duration for p in plans) - blending
    return {
        "moving_s": moving,
        "blending_s": blending,
        "dwelling_s": dwell,
        "settling_s": max(0.0, total - moving - blending - dwell),
    }
