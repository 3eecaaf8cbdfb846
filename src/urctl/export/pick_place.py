"""A pick-and-place plan as a URScript program (see :mod:`urctl.export.urscript`).

The plan is urctl's own: the task runs on the kinematic backend (ideal tracking, robot time,
nothing moves), and each blended motion's :class:`~urctl.control.timed.TimedPlan` gives the
legs, their joint paths and timing. Per leg: a straight leg is a ``movel`` to its goal, a
joint leg a ``movej`` to each vertex of its planned (collision-free) joint path; a
pass-through waypoint keeps the plan's blend radius (its approach height minus the
straight approach), cut to half of the adjacent moves and refereed by the collision model. The
gripper closes on a tool output, the program then waits the plan's grip time and sets the
payload (the cube's mass at the TCP); opening clears it again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.collision import HeldObject, Scene
from urctl.collision.checker import checker
from urctl.control.schemes import ControlParams
from urctl.export.urscript import ExportOptions, ExportResult, Item, export_items
from urctl.kinematics.fk import fk
from urctl.models import URModel
from urctl.tasks.pick_place import (
    CUBE_MASS_KG,
    CUBE_SIZE,
    GRIP_TIME_S,
    PASS_THROUGH,
    PickPlaceOptions,
    PickPlaceTask,
    blend_radius,
    plan_waypoints,
    run_pick_place,
)

Array = NDArray[np.float64]

__all__ = ["export_pick_place", "joint_vertices", "leg_limits"]

#: Direction change (rad) between two steps of a densified joint path that marks a vertex.
VERTEX_ANGLE_RAD = 1e-3
#: Blend radii are written this much inside UR's overlap limit (half the adjacent moves).
OVERLAP_MARGIN = 0.99


def joint_vertices(path: Array) -> Array:
    """The vertices of a (densified) joint polyline ``(M, 6)``: its ends and every point where
    its direction turns by more than :data:`VERTEX_ANGLE_RAD`."""
    P = np.asarray(path, dtype=np.float64)
    if len(P) <= 2:
        return P
    d = np.diff(P, axis=0)
    n = np.linalg.norm(d, axis=1)
    keep_steps = n > 1e-12
    d, idx = d[keep_steps], np.flatnonzero(keep_steps)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    cos = np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0)
    turns = idx[1:][np.arccos(cos) > VERTEX_ANGLE_RAD]
    return P[[0, *turns.tolist(), len(P) - 1]]


def leg_limits(
    Q: Array, QD: Array, QDD: Array, model: Any, T_tool0_tcp: Array, dt: float, straight: bool
) -> tuple[float, float]:
    """``(v, a)`` the plan reached on one leg's samples: the leading joint's speed and
    acceleration (rad/s, rad/s^2) for a joint leg, the TCP's (m/s, m/s^2) for a straight one."""
    if not straight:
        return float(np.max(np.abs(QD))), float(np.max(np.abs(QDD)))
    P = np.asarray(fk(model, Q) @ T_tool0_tcp)[:, :3, 3]
    if len(P) < 3:
        return 0.01, 0.1
    V = np.diff(P, axis=0) / dt
    A = np.diff(V, axis=0) / dt
    return float(np.max(np.linalg.norm(V, axis=1))), float(np.max(np.linalg.norm(A, axis=1)))


def _plan_items(
    plan: Any, model: Any, T_tool0_tcp: Array, radius_at: Callable[[str], float], dt: float
) -> list[Item]:
    """The plan's legs as moves; ``radius_at(name)``: the blend radius (m) at a pass-through
    waypoint of that name."""
    ts = np.arange(0.0, plan.traj.duration + dt, dt)
    S = [plan.traj.sample(float(t)) for t in ts]
    Q = np.array([s[0] for s in S])
    QD = np.array([s[1] for s in S])
    QDD = np.array([s[2] for s in S])
    items: list[Item] = []
    i0 = 0
    for k, (leg, piece) in enumerate(zip(plan.legs, plan.pieces, strict=True)):
        i1 = i0 + int(np.argmin(np.linalg.norm(Q[i0:] - piece[-1], axis=1)))
        span = slice(i0, max(i1 + 1, i0 + 3))
        v, a = leg_limits(Q[span], QD[span], QDD[span], model, T_tool0_tcp, dt, leg.straight)
        last = k == len(plan.legs) - 1
        r_plan = 0.0 if last or leg.name not in PASS_THROUGH else radius_at(leg.name)
        if leg.straight:
            items.append(
                Item("movel", leg.name, T=np.asarray(leg.T_base_tcp), v=v, a=a, r_plan=r_plan)
            )
        else:
            verts = joint_vertices(piece)[1:]
            for j, q in enumerate(verts):
                end = j == len(verts) - 1
                items.append(
                    Item(
                        "movej",
                        leg.name if end else f"{leg.name} (path vertex {j + 1})",
                        q=np.asarray(q),
                        v=v,
                        a=a,
                        r_plan=r_plan if end else 0.0,
                    )
                )
        i0 = i1
    return items


def _cut_radii(items: list[Item], model: Any, T_tool0_tcp: Array, q0: Array) -> None:
    """UR's overlap rule: each move's radius at most half of its own and the next move's TCP
    travel."""
    pos: dict[int, Array] = {}
    for i, it in enumerate(items):
        if it.kind == "movej" and it.q is not None:
            pos[i] = np.asarray(fk(model, it.q) @ T_tool0_tcp)[:3, 3]
        elif it.kind in ("movel", "movep") and it.T is not None:
            pos[i] = it.T[:3, 3]
    moves = sorted(pos)
    start = np.asarray(fk(model, q0) @ T_tool0_tcp)[:3, 3]
    for n, i in enumerate(moves):
        it = items[i]
        if it.r_plan <= 0 or n + 1 >= len(moves):
            it.r = 0.0
            continue
        prev_p = start if n == 0 else pos[moves[n - 1]]
        own = float(np.linalg.norm(pos[i] - prev_p))
        nxt = float(np.linalg.norm(pos[moves[n + 1]] - pos[i]))
        it.r = OVERLAP_MARGIN * min(it.r_plan, 0.5 * own, 0.5 * nxt)


def export_pick_place(
    task: PickPlaceTask,
    model: URModel,
    method: str = "ik",
    params: ControlParams | None = None,
    scene: Scene | None = None,
    options: ExportOptions | None = None,
) -> tuple[ExportResult, Any]:
    """The task as a program, and the plan run's report (its ``total_duration_s`` is the
    streamed run's robot time on the ideal arm)."""
    from urctl.backends.kinematic import KinematicRobot

    options = options or ExportOptions(name="urctl_pick_place")
    robot = KinematicRobot(model, q0=task.home, tool=task.tool, T_world_base=task.T_world_base)
    m = model
    rep = run_pick_place(
        robot, task, method, params, options=PickPlaceOptions(scene=scene, spawn_object=False)
    )
    if not rep.success:
        raise _failed(rep.message)
    dt = float(robot.control_period)
    T_tcp = np.asarray(task.tool.T_tool0_tcp)
    task = replace(task, approach=rep.approach)  # the heights the plan took
    items: list[Item] = [Item("movej", "home", q=np.asarray(task.home), v=1.0, a=1.4)]
    plans = iter(rep.plans)
    wps = plan_waypoints(task, m)
    i = 1 if wps and wps[0].name == "home" else 0
    while i < len(wps):
        wp = wps[i]
        if wp.kind in ("grip", "release"):
            grip = wp.kind == "grip"
            items.append(Item("out", wp.kind, n=options.gripper_output, value=grip, held=grip))
            items.append(Item("sleep", f"{wp.kind} dwell", t=GRIP_TIME_S[wp.kind]))
            mass = CUBE_MASS_KG if grip else 0.0
            items.append(Item("payload", "payload", mass=mass, cog=(0.0, 0.0, float(T_tcp[2, 3]))))
            i += 1
            continue
        plan = next(plans)
        items += _plan_items(plan, m, T_tcp, lambda name: blend_radius(task, name), dt)
        i += len(plan.legs)
    _cut_radii(items, m, T_tcp, np.asarray(task.home))
    scn = scene if scene is not None else Scene(T_world_base=task.T_world_base)
    free = checker(m, scn, task.tool)
    held = checker(m, scn, task.tool, HeldObject(T_tcp, CUBE_SIZE))

    def collision_free(Q: Array, holding: bool) -> tuple[bool, float]:
        chk = held if holding else free
        c = float(np.min(chk.clearance(Q)))
        if c < 0:
            return False, c
        step = max(1, len(Q) // 2000)
        ok = all(
            chk.edge_free(Q[j], Q[min(j + step, len(Q) - 1)]) for j in range(0, len(Q) - 1, step)
        )
        return ok, c

    header = [
        f"urctl pick-and-place: {m.name}, method {method}, gripper on tool output "
        f"{options.gripper_output} (high = closed)",
        f"plan: {rep.total_duration_s:.3f} s streamed on the ideal arm",
    ]
    result = export_items(
        items,
        m,
        np.asarray(task.home),
        T_tcp,
        collision_free,
        name=options.name,
        header=header,
    )
    _plan_deviations(result.blends, rep.plans, m, T_tcp, dt)
    return result, rep


def _plan_deviations(
    blends: list[dict[str, Any]], plans: list[Any], model: Any, T_tcp: Array, dt: float
) -> None:
    """Add to each blend the streamed plan's own closest approach (m) to the waypoint, for
    comparison with the program's (the plans' pass-through legs, in program order)."""
    corners = []
    for plan in plans:
        ts = np.arange(0.0, plan.traj.duration + dt, dt)
        Q = np.array([plan.traj.sample(float(t))[0] for t in ts])
        P = np.asarray(fk(model, Q) @ T_tcp)[:, :3, 3]
        for leg in plan.legs[:-1]:
            if leg.name in PASS_THROUGH:
                d = np.linalg.norm(P - np.asarray(leg.T_base_tcp)[:3, 3], axis=1)
                corners.append(float(d.min()))
    for b, d in zip(blends, corners, strict=False):
        b["plan_deviation_m"] = d


def _failed(message: str) -> Exception:
    from urctl.errors import UrctlError

    return UrctlError(f"the pick-and-place plan failed: {message}")
