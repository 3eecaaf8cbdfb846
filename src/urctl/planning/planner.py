"""Collision-free joint paths: the direct segment first, then RRT-Connect, then shortcutting.

:func:`plan` takes a start configuration and a goal (joint angles, or a TCP pose whose IK
solutions inside the limits all become goal candidates, the selection policy's choice
first), and returns a :class:`JointPath`: waypoints joined by straight joint segments, each
segment proven free by conservative advancement (every configuration on it keeps every
safety margin, see :mod:`urctl.collision.checker`).
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.collision import DEFAULT_MARGINS, CollisionChecker, Margins, Scene, checker
from urctl.errors import InvalidInputError, PlanningError, UnreachablePoseError
from urctl.kinematics.ik import ik
from urctl.kinematics.select import nearest_equivalent, select_ik
from urctl.models import URModel
from urctl.planning import _rrt
from urctl.tools import Tool
from urctl.trajectory.joint import WaypointTrajectory

Array = NDArray[np.float64]

__all__ = ["JointPath", "PlanOptions", "goal_candidates", "plan", "shortcut", "warm_up"]

#: Longest extension of a tree toward a random sample (rad, joint-space L2).
EXTEND_RAD = 1.5
#: Nodes per tree; a search that fills a tree gives up (typical tabletop problems need < 100).
MAX_NODES = 20000
#: Iterations per compiled chunk between two looks at the wall clock.
CHUNK = 64
#: Random shortcut attempts after the greedy pass.
SHORTCUTS = 8
#: A shortcut is kept only when proven within this many clearance evaluations (a long edge
#: grazing a margin is not worth the time; the path it would replace is already proven).
#: 240 rather than 60: on 30 mesh-drawn problems the paths came out 3 % shorter and the plans
#: ~4 % faster, as the greedy pass keeps a long edge instead of trying shorter ones after it.
SHORTCUT_EVALS = 240
#: Joint-space spacing (rad) at which a finished path's clearance is reported.
REPORT_STEP_RAD = 0.05
#: A start closer than this (m) to a margin first backs away along the clearance gradient:
#: conservative advancement proves little from (almost) touching configurations.
ESCAPE_CLEARANCE_M = 0.002
#: Joint step (rad) of one escape move, and the most escape moves.
ESCAPE_STEP_RAD = 0.02
ESCAPE_MAX_STEPS = 200
#: The sampling box reaches this far (rad) beyond the start and the goals on each joint.
BOX_PAD_RAD = math.pi


@dataclass
class JointPath:
    """A collision-free joint path (rad): ``q[0]`` the start, ``q[-1]`` the goal, exactly.

    Attributes:
        q: waypoints ``(N, 6)`` joined by straight joint segments, each proven free.
        plan_time_s: wall time the planner's work took: loading (the collision model's build,
            the compiled kernels' first load from numba's cache) is ``load_time_s``, apart.
        direct: True when the straight segment start -> goal was free.
        length_rad: sum of the segments' joint-space lengths (L2).
        min_clearance: the smallest robot-to-anything distance along the path (m), or the
            function that measures it: :attr:`min_clearance_m` calls it on first use, so a
            plan whose report nobody reads does not pay for it (~1 ms).
        goal_index: which goal candidate was reached (0 = the preferred one).
        iterations: RRT-Connect iterations spent (0 for a direct path).
        evaluations: clearance evaluations the search's edge proofs spent (0 for a direct path).
        shortcut_evaluations: clearance evaluations the shortcutting's edge proofs spent.
        load_time_s: wall time spent loading before the work: building the collision model
            (unless one was given) and the kernels' first calls in this process (their load
            from numba's on-disk cache; with a warm process, microseconds).
    """

    q: Array
    plan_time_s: float
    direct: bool
    length_rad: float
    min_clearance: float | Callable[[], float] = field(repr=False)
    goal_index: int = 0
    iterations: int = 0
    closest: tuple[str, str] = field(default=("", ""))
    evaluations: int = 0
    shortcut_evaluations: int = 0
    load_time_s: float = 0.0

    @property
    def min_clearance_m(self) -> float:
        """Smallest robot-to-anything distance along the path (m; sampled every
        ``REPORT_STEP_RAD``: the margins hold everywhere by proof), measured on first use."""
        if callable(self.min_clearance):
            self.min_clearance = float(self.min_clearance())
        return self.min_clearance

    def trajectory(
        self, model: URModel, speed: float = 1.0, accel: float = 1.0
    ) -> WaypointTrajectory:
        """The path timed within the joint speed and acceleration limits (fractions), stopping
        at each waypoint so the motion stays on the proven segments."""
        return WaypointTrajectory(model, self.q, speed=speed, accel=accel)

    def to_dict(self) -> dict[str, object]:
        return {
            "success": True,
            "plan_time_s": self.plan_time_s,
            "direct": self.direct,
            "waypoints": self.q.tolist(),
            "path_length_rad": self.length_rad,
            "min_clearance_m": self.min_clearance_m,
            "goal_index": self.goal_index,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "shortcut_evaluations": self.shortcut_evaluations,
            "load_time_s": self.load_time_s,
        }


def _length(q: Array) -> float:
    return float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=-1))) if len(q) > 1 else 0.0


def goal_candidates(
    model: URModel,
    T_base_tcp: ArrayLike,
    q_start: ArrayLike,
    T_tool0_tcp: ArrayLike | None = None,
    collision: CollisionChecker | None = None,
) -> Array:
    """Joint configurations reaching a TCP pose, ``(K, 6)``: the selection policy's choice
    first (one that ``collision`` calls free, when given and one is), then every other IK
    solution inside the limits (its 2 pi equivalent nearest the start), nearest the start
    first. Raises UnreachablePoseError when there is none."""
    T = se3.validate_pose(T_base_tcp, "goal")
    if T_tool0_tcp is not None:
        T = T @ se3.inverse(se3.validate_pose(T_tool0_tcp, "T_tool0_tcp"))
    q0 = np.asarray(q_start, dtype=float)
    admissible = None if collision is None else (lambda Q: collision.clearance(Q) >= 0.0)
    first = select_ik(model, T, q0, admissible=admissible)
    sols = nearest_equivalent(ik(model, T, q0), q0, model.q_min, model.q_max)
    ok = np.all(np.isfinite(sols), axis=-1)
    rest = sols[ok]
    rest = rest[np.argsort(np.linalg.norm(rest - q0, axis=-1), kind="stable")]
    out = [first]
    for q in rest:
        if not any(np.allclose(q, o, atol=1e-9) for o in out):
            out.append(q)
    return np.array(out)


def shortcut(
    chk: CollisionChecker, q: Array, tries: int = SHORTCUTS, stats: NDArray[np.int64] | None = None
) -> Array:
    """Shorten a free path (compiled): a greedy pass (from each waypoint jump to the farthest
    one in proven straight reach), then ``tries`` random shortcuts between points on two
    segments, each kept only when proven free and shorter. Random choices come from numba's
    generator, which :func:`plan` seeds. ``stats`` (int64, 2), when given, gains the
    clearance evaluations of the greedy pass and of the random shortcuts."""
    q = np.ascontiguousarray(q, dtype=float)
    buf = np.empty((len(q) + tries + 2, 6))
    st = np.zeros(2, dtype=np.int64) if stats is None else stats
    k = int(_rrt.shortcut(q, len(q), chk.kernel_args(), tries, SHORTCUT_EVALS, buf, st))
    return buf[:k].copy()


def _report_clearance(chk: CollisionChecker, q: Array) -> float:
    samples = [q[:1]]
    for a, b in itertools.pairwise(q):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / REPORT_STEP_RAD))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        samples.append(a + t * (b - a))
    return float(np.min(chk.distance(np.vstack(samples))))


def escape(chk: CollisionChecker, q: Array, target_m: float = ESCAPE_CLEARANCE_M) -> Array:
    """Proven-free joint waypoints ``(n, 6)`` from ``q`` (first row) that back away from the
    nearest margin until the clearance reaches ``target_m``: steps along the clearance's
    gradient (finite differences), each shortened to its proven fraction. Just ``q`` when it
    is clear enough already or no direction increases the clearance."""
    pts = [np.asarray(q, dtype=float).copy()]
    cur = pts[0].copy()
    c = chk.clearance1(cur)
    h = 1e-6
    for _ in range(ESCAPE_MAX_STEPS):
        if c >= target_m or c < 0.0:
            break
        g = np.array([(chk.clearance1(cur + h * e) - c) / h for e in np.eye(6)])
        n = float(np.linalg.norm(g))
        if not (n > 0.0 and np.isfinite(n)):
            break
        step = ESCAPE_STEP_RAD * g / n
        _, frac = chk.step_fraction(cur, step)
        if frac <= 0.0:
            break
        nxt = cur + frac * step
        if np.any(nxt < chk.model.q_min) or np.any(nxt > chk.model.q_max):
            break
        c_next = chk.clearance1(nxt)
        if c_next <= c:
            break
        cur, c = nxt, c_next
        pts.append(cur.copy())
    return np.array(pts)


_WARM: set[int] = set()


def warm_up(chk: CollisionChecker) -> None:
    """Compile (or load from numba's cache) every collision and planning kernel for this
    checker's argument types now, so no motion stalls for it later (a first compilation takes
    seconds: a servo stream would starve, and a Ctrl-C could land inside the compiler)."""
    key = int(len(chk.scene.obstacles) > 0)
    if key in _WARM:
        return
    q = np.zeros(6)
    chk.clearance1(q)
    chk.distance1(q)
    chk.penetration1(q)
    chk.step_fraction(q, np.full(6, 1e-3))
    chk.edge(q, q + 1e-3)
    chk.distance(np.zeros((2, 6)))
    # a long path's clearance report (>= 4096 samples) takes the threaded batch kernel: compile
    # it here too (its first compilation, inside a timed plan() on a loaded machine, took 318 s)
    chk.distance(np.zeros((4096, 6)))
    T = np.zeros((2, 8, 6))
    P = np.full((2, 8), -1, dtype=np.int64)
    cnt = np.array([1, 1], dtype=np.int64)
    link = np.zeros(2, dtype=np.int64)
    lo = np.full(6, -1.0)
    _rrt.iterate(T, P, cnt, lo, -lo, EXTEND_RAD, 0, chk.kernel_args(), link)
    buf = np.empty((4, 6))
    _rrt.shortcut(
        np.zeros((2, 6)), 2, chk.kernel_args(), 0, SHORTCUT_EVALS, buf, np.zeros(2, np.int64)
    )
    _WARM.add(key)


def _load_kernels(chk: CollisionChecker, q: Array) -> None:
    """The first call of each kernel a direct plan takes, on ``q`` itself (microseconds once
    loaded): in a new process this loads them from numba's cache (tens of milliseconds), which
    plan() reports as loading, not as planning."""
    chk.clearance1(q)
    chk.clearance(q[None])
    chk.edge_free(q, q)
    chk.distance(q[None])


def _describe(chk: CollisionChecker, q: Array) -> tuple[str, str, float]:
    return chk.closest(q, with_margins=True)


@dataclass(frozen=True)
class PlanOptions:
    """The search's knobs (as pyroboplan's ``RRTPlannerOptions`` or VAMP's ``RRTCSettings``).

    Attributes:
        seed: the random samples' seed: the same call with the same seed gives the same path.
        timeout_s: how long RRT-Connect may search (s) before :func:`plan` gives up.
    """

    seed: int = 0
    timeout_s: float = 1.0

    def __post_init__(self) -> None:
        t = self.timeout_s
        if (
            isinstance(t, bool)
            or not isinstance(t, (int, float))
            or not (math.isfinite(t) and t > 0)
        ):
            raise InvalidInputError(f"timeout must be a positive number of seconds, got {t!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise InvalidInputError(f"seed must be an integer, got {self.seed!r}")


def plan(
    model: URModel,
    q_start: ArrayLike,
    goal: ArrayLike,
    *,
    scene: Scene | None = None,
    tool: Tool | None = None,
    margins: Margins = DEFAULT_MARGINS,
    collision: CollisionChecker | None = None,
    options: PlanOptions = PlanOptions(),
) -> JointPath:
    """A collision-free joint path from ``q_start`` (rad, ``(6,)``) to ``goal``.

    ``goal`` is joint angles ``(6,)``, a set of goal configurations ``(K, 6)`` (any one will
    do, the first preferred), or a TCP pose ``T_base_tcp`` ``(4, 4)`` (the tool's TCP offset
    from ``tool``); for a pose every IK solution inside the limits is a goal candidate.
    The straight segment is tried first, then RRT-Connect (seeded: the same call gives the
    same path) within ``options.timeout_s`` seconds, then shortcutting. Raises
    :class:`~urctl.errors.PlanningError` naming the colliding parts when the start or every
    goal candidate is in collision, or when no path was found in time.

    The body checked is the arm with ``tool`` in ``scene`` within ``margins``; ``collision``,
    a :func:`urctl.collision.checker` built beforehand, replaces those three (and is how a held
    object, ``checker(model, scene, tool, held, margins)``, comes along).

    >>> import numpy as np, urctl
    >>> q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    >>> path = urctl.plan(urctl.model("ur5"), q0, np.array([1.2, -1.3, 1.4, -1.6, -1.57, 0.0]))
    >>> path.direct, bool(np.allclose(path.q[-1], [1.2, -1.3, 1.4, -1.6, -1.57, 0.0]))
    (True, True)
    """
    t_load = time.perf_counter()
    if not isinstance(options, PlanOptions):
        raise InvalidInputError("options must be a urctl.planning.PlanOptions")
    # a writable copy: a read-only start (a model's home) would load the kernels for read-only
    # arrays, and the writable goals then load them again inside the timed work (~70 ms)
    qs = np.array(q_start, dtype=float)
    if qs.shape != (6,) or not np.all(np.isfinite(qs)):
        raise InvalidInputError(
            f"q_start must be 6 finite joint angles (rad), got {np.asarray(q_start).tolist()}"
        )
    if np.any(qs < model.q_min) or np.any(qs > model.q_max):
        raise InvalidInputError("q_start is outside the joint limits")
    chk = collision if collision is not None else checker(model, scene, tool, None, margins)
    _load_kernels(chk, qs)
    load_s = time.perf_counter() - t_load
    t0 = time.perf_counter()
    goals = _goal_configurations(model, goal, qs, tool, chk)
    c_start, free_index, goals = _free_endpoints(chk, qs, goals)
    # 1. direct segments, preferred goal first
    for k, qg in enumerate(goals):
        if chk.edge_free(qs, qg):
            q = np.array([qs, qg])
            return JointPath(
                q,
                time.perf_counter() - t0,
                True,
                _length(q),
                functools.partial(_report_clearance, chk, q),
                int(free_index[k]),
                load_time_s=load_s,
            )
        if k >= 1:  # beyond the two preferred candidates, let the search pick
            break
    # 2. RRT-Connect, then shortcutting
    q, goal_index, counts, rrt_load_s = _search(chk, qs, goals, c_start, options)
    sc = np.zeros(2, dtype=np.int64)
    q = shortcut(chk, q, stats=sc)
    return JointPath(
        q,
        time.perf_counter() - t0 - rrt_load_s,
        False,
        _length(q),
        functools.partial(_report_clearance, chk, q),
        int(free_index[goal_index]),
        counts[0],
        evaluations=counts[1],
        shortcut_evaluations=int(sc[0] + sc[1]),
        load_time_s=load_s + rrt_load_s,
    )


def _goal_configurations(
    model: URModel, goal: ArrayLike, qs: Array, tool: Tool | None, chk: CollisionChecker
) -> Array:
    """The goal candidates ``(K, 6)``: joint angles as given, or a TCP pose's IK solutions."""
    g = np.asarray(goal, dtype=float)
    if g.shape == (4, 4):
        try:
            return goal_candidates(
                model, g, qs, None if tool is None else tool.T_tool0_tcp, collision=chk
            )
        except UnreachablePoseError as exc:
            raise PlanningError(f"the goal pose is unreachable: {exc}", "goal") from None
    if g.shape == (6,) or (g.ndim == 2 and g.shape[1] == 6 and g.shape[0] >= 1):
        if not np.all(np.isfinite(g)):
            raise InvalidInputError("goal joint angles must be finite (rad)")
        if np.any(g < model.q_min) or np.any(g > model.q_max):
            raise InvalidInputError("the goal joint angles are outside the joint limits")
        return g.reshape(-1, 6).copy()
    raise InvalidInputError(f"goal must be 6 joint angles or a 4x4 TCP pose, got shape {g.shape}")


def _free_endpoints(
    chk: CollisionChecker, qs: Array, goals: Array
) -> tuple[float, NDArray[np.intp], Array]:
    """The start's clearance, which goal candidates are free (their indices) and those
    candidates; a :class:`~urctl.errors.PlanningError` naming the colliding parts when the
    start, or every candidate, is in collision."""
    c_start = chk.clearance1(qs)
    if c_start < 0:
        a, b, d = _describe(chk, qs)
        raise PlanningError(
            f"the start configuration is in collision: {a} is {d * 1000:.1f} mm from {b} "
            f"(below the margin); move the robot clear first",
            "start",
        )
    clear = chk.clearance(goals)
    if not np.any(clear >= 0):
        a, b, d = _describe(chk, goals[0])
        raise PlanningError(
            f"the goal is in collision: {a} is {d * 1000:.1f} mm from {b} "
            f"(below the margin) at {'every IK solution' if len(goals) > 1 else 'the goal'}; "
            "move the goal or the obstacle",
            "goal",
        )
    free_index = np.flatnonzero(clear >= 0)  # goal_index refers to the candidates given
    return float(c_start), free_index, goals[free_index]


def _search(
    chk: CollisionChecker,
    qs: Array,
    goals: Array,
    c_start: float,
    options: PlanOptions,
) -> tuple[Array, int, tuple[int, int], float]:
    """RRT-Connect from ``qs`` to any of ``goals`` (a start or goal that almost touches a
    margin backs away first): the joint path (start to the goal reached, exactly), the
    goal's index among ``goals``, ``(iterations, evaluations)`` and the kernels' first-call
    load time (s), which is not planning."""
    model = chk.model
    lead = escape(chk, qs) if c_start < ESCAPE_CLEARANCE_M else qs[None]
    lo = np.maximum(model.q_min, np.minimum(qs, goals.min(axis=0)) - BOX_PAD_RAD)
    hi = np.minimum(model.q_max, np.maximum(qs, goals.max(axis=0)) + BOX_PAD_RAD)
    T = np.zeros((2, MAX_NODES, 6))
    P = np.full((2, MAX_NODES), -1, dtype=np.int64)
    T[0, 0] = lead[-1]
    # goals that (almost) touch a margin back away too; the tree grows from where they end
    goal_leads = [
        escape(chk, g) if chk.clearance1(g) < ESCAPE_CLEARANCE_M else g[None] for g in goals
    ]
    T[1, : len(goals)] = np.array([gl[-1] for gl in goal_leads])
    cnt = np.array([1, len(goals)], dtype=np.int64)
    # [node in tree 0, node in tree 1, extensions, their evaluations, connections, theirs]
    link = np.zeros(6, dtype=np.int64)
    args = chk.kernel_args()
    # the first call in a process may compile the kernels (seconds, once per install) or
    # load them from the cache: do it with zero iterations, apart from the work's clock
    t_rrt = time.perf_counter()
    _rrt.iterate(T, P, cnt, lo, hi, EXTEND_RAD, 0, args, link)
    rrt_load_s = time.perf_counter() - t_rrt
    _rrt.seed(int(options.seed) & 0x7FFFFFFF)
    timeout_s = options.timeout_s
    t_search = time.perf_counter()
    iters = 0
    status = 0
    while True:
        status = int(_rrt.iterate(T, P, cnt, lo, hi, EXTEND_RAD, CHUNK, args, link))
        iters += CHUNK
        if status != 0 or time.perf_counter() - t_search > timeout_s:
            break
    if status != 1:
        why = "a search tree filled up" if status == -1 else f"no path within {timeout_s:g} s"
        raise PlanningError(
            f"no collision-free path found ({why}, {iters} RRT-Connect iterations); "
            "move the goal, remove an obstacle or raise --timeout",
            "timeout",
        )
    half = []
    for t, node in ((0, int(link[0])), (1, int(link[1]))):
        chain = []
        while node >= 0:
            chain.append(T[t, node].copy())
            node = int(P[t, node])
        half.append(chain)
    # the goal tree's root the path ends at (roots have no parent: nodes 0..len(goals)-1)
    node = int(link[1])
    while int(P[1, node]) >= 0:
        node = int(P[1, node])
    goal_index = node
    tail = list(goal_leads[goal_index][::-1][1:])  # back from the escaped root to the goal
    q = np.array(list(lead[:-1]) + half[0][::-1] + half[1] + tail)
    q[-1] = goals[goal_index]
    return q, goal_index, (iters, int(link[3] + link[5])), rrt_load_s
