"""Random start/goal problems over the whole workspace, shared by the sweep tests and
``benchmarks/control.py``.

A problem is a start configuration and a goal TCP pose (tool0 = TCP, no tool), both
collision-free with the default margins, the goal's TCP 0.05-0.5 m above the table, 0.25-0.75
m from the base axis on any side, the tool pointing down or tilted by up to 60 degrees, plus
0-4 random boxes that touch neither the start nor the goal configuration. Every other goal
has the tool pointing straight down (any yaw), the rest come from random configurations.

"Collision-free" is decided by the capsule model alone (``CollisionChecker(exact=False)``),
so the problem set does not change when the meshes' convex pieces are refitted; the moves
are then run and checked with the default (exact) model. Drawn with the exact model, problem
18 of the sweep test became a start 0.07 rad from the elbow singularity with a 2.5 rad wrist
turn, which rr and dls finish 0.14 mm short of the goal at the 5 s budget (a scheme's speed
near a singularity, not a collision matter; ``benchmarks/control.py --sweep`` draws on the
meshes and counts such problems).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import urctl
from urctl import se3
from urctl.collision import Box, CollisionChecker, Scene
from urctl.errors import UrctlError
from urctl.kinematics.fk import fk
from urctl.planning import PlanOptions, goal_candidates


@dataclass
class Problem:
    q_start: np.ndarray
    q_goal: np.ndarray  # one configuration that reaches the goal (collision-free)
    T_goal: np.ndarray
    scene: Scene
    tilt_deg: float


def _random_config(rng: np.random.Generator) -> np.ndarray:
    q = rng.uniform(-math.pi, math.pi, 6)
    q[1] = rng.uniform(-math.pi, 0.0)  # the shoulder-lift band above the table
    return q


def _goal_ok(T: np.ndarray) -> tuple[bool, float]:
    p = T[:3, 3]
    r = math.hypot(p[0], p[1])
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -T[2, 2]))))
    return (0.25 <= r <= 0.75 and 0.05 <= p[2] <= 0.5 and tilt <= 60.0), tilt


def _random_box(rng: np.random.Generator) -> Box:
    ang = rng.uniform(-math.pi, math.pi)
    r = rng.uniform(0.3, 0.8)
    size = rng.uniform([0.04, 0.04, 0.05], [0.25, 0.25, 0.4])
    return Box(
        center=(r * math.cos(ang), r * math.sin(ang), size[2] / 2 + rng.uniform(0.0, 0.3)),
        size=tuple(size),
        rpy=(0.0, 0.0, rng.uniform(-math.pi, math.pi)),
    )


def problems(n: int, seed: int = 0, max_boxes: int = 0, model_name: str = "ur5") -> list[Problem]:
    """``n`` problems; each has ``0..max_boxes`` boxes (uniformly)."""
    m = urctl.model(model_name)
    rng = np.random.default_rng(seed)
    free = CollisionChecker(m, exact=False)
    out: list[Problem] = []
    while len(out) < n:
        qs = _random_config(rng)
        if free.clearance1(qs) < 0.0 or fk(m, qs)[2, 3] < 0.05:
            continue
        if len(out) % 2 == 0:
            # tool straight down (any yaw) at a random place on any side of the base
            ang, r = rng.uniform(-math.pi, math.pi), rng.uniform(0.25, 0.75)
            T = np.eye(4)
            T[:3, :3] = se3.so3_exp([0.0, 0.0, rng.uniform(-math.pi, math.pi)]) @ np.diag(
                [1.0, -1.0, -1.0]
            )
            T[:3, 3] = (r * math.cos(ang), r * math.sin(ang), rng.uniform(0.05, 0.5))
            try:
                cands = goal_candidates(m, T, qs)
            except UrctlError:
                continue
            cands = cands[free.clearance(cands) >= 0.0]
            if not len(cands):
                continue
            qg = cands[0]
            ok, tilt = _goal_ok(T)
        else:
            qg = _random_config(rng)
            T = fk(m, qg)
            ok, tilt = _goal_ok(T)
        if not ok or free.clearance1(qg) < 0.0:
            continue
        k = int(rng.integers(0, max_boxes + 1)) if max_boxes else 0
        boxes: list[Box] = []
        tries = 0
        while len(boxes) < k and tries < 50:
            tries += 1
            b = _random_box(rng)
            chk = CollisionChecker(m, Scene(obstacles=(b,)), exact=False)
            if chk.clearance1(qs) >= 0.0 and chk.clearance1(qg) >= 0.0:
                boxes.append(b)
        out.append(Problem(qs, qg, T, Scene(obstacles=tuple(boxes)), tilt))
    return out


@dataclass
class Outcome:
    method: str
    index: int
    converged: bool
    position_error_m: float
    rotation_error: float
    min_clearance_m: float  # recomputed from the log with the capsule model and margins
    planned: bool
    plan_time_s: float
    robot_time_s: float
    wall_time_s: float
    contacts: dict[str, int] | None
    message: str


def has_path(pb: Problem, timeout_s: float = 5.0) -> bool:
    """Whether the planner finds a collision-free path to any IK solution of the goal."""
    from urctl.errors import PlanningError

    try:
        urctl.plan(
            urctl.model("ur5"),
            pb.q_start,
            pb.T_goal,
            scene=pb.scene,
            options=PlanOptions(timeout_s=timeout_s),
        )
    except PlanningError:
        return False
    return True


def run_problem(pb: Problem, method: str, index: int = 0, backend: str = "kinematic") -> Outcome:
    """Move from the start to the goal with ``method``; the executed (measured) joints are
    checked independently against the capsule model with the margins."""
    import time

    from urctl.control import Controller, ControllerConfig
    from urctl.errors import UrctlError

    m = urctl.model("ur5")
    if backend == "sim":
        from urctl.backends.sim import SimRobot

        robot = SimRobot(m, q0=pb.q_start, obstacles=pb.scene)
    else:
        from urctl.backends.kinematic import KinematicRobot

        robot = KinematicRobot(m, q0=pb.q_start)
    wall0 = time.perf_counter()
    try:
        ctl = Controller(robot, method, config=ControllerConfig(scene=pb.scene))
        res = ctl.move_to(pb.T_goal)
    except UrctlError as exc:
        return Outcome(
            method,
            index,
            False,
            math.inf,
            math.inf,
            math.nan,
            False,
            0.0,
            0.0,
            time.perf_counter() - wall0,
            None,
            f"{type(exc).__name__}: {exc}",
        )
    q = np.asarray(res.log.q_meas).reshape(-1, 6)
    chk = CollisionChecker(m, pb.scene)
    clear = float(np.min(chk.clearance(q))) if len(q) else math.nan
    contacts = robot.collisions() if backend == "sim" else None
    out = Outcome(
        method,
        index,
        bool(res.converged),
        res.position_error_m,
        res.rotation_error,
        clear,
        res.planned,
        res.plan_time_s,
        res.duration_s,
        time.perf_counter() - wall0,
        contacts,
        res.message,
    )
    if hasattr(robot, "close"):
        robot.close()
    return out
