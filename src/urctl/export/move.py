"""A single move as a URScript program (see :mod:`urctl.export.urscript`): ``--straight``
is one ``movel`` at the tool speed; otherwise the planner's collision-free joint path to
the goal (timed as the streamed move would be) is a ``movej`` per vertex, with the leading
joint's speed and acceleration the plan reached."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import NO_TOOL
from urctl.collision import Scene
from urctl.collision.checker import checker
from urctl.control.schemes import ControlParams
from urctl.control.timed import Leg
from urctl.export.pick_place import _plan_items
from urctl.export.urscript import ExportOptions, ExportResult, Item, export_items
from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = ["STRAIGHT_ACCEL", "export_move"]

#: Tool acceleration (m/s^2) of a straight move: URScript's movel default.
STRAIGHT_ACCEL = 1.2


def export_move(
    T_goal: Array,
    model: URModel,
    q0: Array,
    *,
    straight: bool = False,
    tool_speed: float = 0.25,
    params: ControlParams | None = None,
    scene: Scene | None = None,
    options: ExportOptions | None = None,
) -> tuple[ExportResult, float]:
    """The move from ``q0`` (rad) to the TCP (tool0) pose ``T_goal`` (base) as a program,
    and the plan's duration (s; 0 for a straight move, timed by the controller)."""
    from urctl.backends.kinematic import KinematicRobot
    from urctl.control.loop import Controller, ControllerConfig

    options = options or ExportOptions(name="urctl_move")
    q_start = np.asarray(q0, dtype=np.float64)
    T_tcp = np.eye(4)
    if straight:
        items = [Item("movel", "goal", T=np.asarray(T_goal), v=tool_speed, a=STRAIGHT_ACCEL)]
        planned = 0.0
    else:
        robot = KinematicRobot(model, q0=q_start)
        ctl = Controller(robot, "ik", params or ControlParams(), ControllerConfig(scene=scene))
        plan = ctl.timed.plan_through([Leg(np.asarray(T_goal), False, "goal")], 0.0)
        items = _plan_items(plan, model, T_tcp, lambda _name: 0.0, float(robot.control_period))
        planned = float(plan.traj.duration)
    chk = checker(model, scene or Scene(), NO_TOOL)

    def collision_free(Q: Array, held: bool) -> tuple[bool, float]:
        c = float(np.min(chk.clearance(Q)))
        return c >= 0.0, c

    header = [f"urctl move: {model.name}, {'movel' if straight else 'planned joint path'}"]
    result = export_items(
        items, model, q_start, T_tcp, collision_free, name=options.name, header=header
    )
    return result, planned
