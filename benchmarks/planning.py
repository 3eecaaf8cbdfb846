"""Planning benchmark (issues 12, 21): urctl.plan beside OMPL, pyroboplan and VAMP, on problems
drawn from the meshes.

Run with ``nice -n 10 .venv/bin/python benchmarks/planning.py [--n 30]
[--families table,wall,shelf,bin,passage] [--seed 0]
[--planners urctl,urctl0,urctlx,urctlx0,urctlc,urctlc0,ompl,pyroboplan,vamp]
[--json FILE]`` (the peers need ``pip install -e '.[bench]'``: ompl, pin, coal, pyroboplan;
VAMP is built offline, see ``shared/vamp/``, and found through ``VAMP_SITE`` = the folder its
wheel was installed in with ``pip install --target``).

Problems (``benchmarks/_planning_problems.py``): five MotionBenchMaker-like families (table,
wall, shelf, bin, narrow passage), start and goal uniform over the joint space (or IK into the
shelf, bin or window), accepted when the URDF meshes are free with 2 mm to spare (pinocchio +
coal) and by nothing else: a planner whose own model refuses a mesh-free endpoint fails that
problem, and the refusal is counted, never discarded. Each problem runs every planner back to
back, in one process, warm (one untimed problem first), so machine load hits all alike.

* urctl: ``urctl.plan(model, q_start, q_goal, scene=..., options=PlanOptions(i, 5.0))`` with its
  default margins (``urctl``) and with zero margins (``urctl0``: what the meshes are refereed
  at), on plan()'s default collision model; ``urctlx`` / ``urctlx0`` the same with
  ``CollisionChecker(..., exact=True)`` (the convex pieces near contact) and ``urctlc`` /
  ``urctlc0`` with ``exact=False`` (capsules alone), each passed as ``collision=`` and built
  before the clock starts; wall time of the call (checker from its cache, planning,
  shortcutting, clearance report).
* OMPL (pip ``ompl``): RRTConnect (default range) in a 6-D RealVectorStateSpace bounded by
  urctl's ``model.q_min/q_max`` (+-2 pi), a Python state-validity checker calling
  ``pinocchio.computeCollisions`` on the mesh model (stop at the first collision), OMPL's
  default validity resolution (1 % of the space's maximum extent: 0.31 rad), ``solve(5.0)``
  then ``simplifySolution()``; time = solve + simplify.
* pyroboplan (pip ``pyroboplan``): ``RRTPlanner`` with ``RRTPlannerOptions(rrt_connect=True,
  bidirectional_rrt=True, max_step_size=0.05, max_connection_dist=PYROBOPLAN_CONNECT,
  max_planning_time=5.0, rng_seed=i)`` on the same pinocchio models, then its
  ``shortcut_path``; time = plan + shortcut. pyroboplan 1.3.1's ``shortcut_path`` checks the
  segment between the two sampled points but keeps ``path[:idx_low] + [q_high] +
  path[idx_high:]``, so the segment it returns from ``path[idx_low - 1]`` to ``q_high`` was
  never checked: both its paths are refereed.
* VAMP (``vamp-planner`` 0.6.4, the ``build_variant.sh`` copy whose UR5 samples +-2 pi, elbow
  +-pi): ``vamp.ur5.rrtc`` with ``RRTCSettings`` (range 1.5, VAMP's UR5 default) and its
  ``simplify`` with default ``SimplifySettings``, the Halton sampler reset before each
  problem; time = plan + simplify (its own nanosecond counters, and the wall clock of the two
  calls). Its UR5 is 40 spheres with a Robotiq gripper; the table is four boxes around a
  0.2 m square hole at the base (every sphere is checked against every obstacle). Endpoints
  its model or its joint box refuses count as refusals. Its float32 path is snapped to the
  exact start and goal before refereeing.
* Referee: every returned path is checked densely, straight joint segments sampled so that
  no joint moves more than 0.01 rad between samples, with pinocchio + coal on the meshes
  (see ``MeshChecker``): count of paths that touch anything and the deepest penetration.
  Drawing and refereeing check every pair of links not joined by a joint (not the SRDF's
  shorter list): meshes that overlap are a pose the real arm cannot take (forearm - wrist 3
  overlap in 7.8 % of uniform configurations, forearm - wrist 2 in 4.3 %, both pairs the
  SRDF disables; measurements in ``_planning_problems``).

Times are medians and 95th percentiles over the solved problems (ms). A failure is a refusal
(start or goal called colliding), a timeout, or a path that does not join start and goal.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import urctl
from _planning_problems import FAMILIES, MeshChecker, Problem, generate

URCTL_TIMEOUT_S = 5.0
PEER_TIMEOUT_S = 5.0
REFEREE_STEP = 0.01  # rad, largest joint change between two referee samples
PYROBOPLAN_STEP = 0.05  # rad (joint-space norm), pyroboplan's default edge-check step
# rad, largest extension and connection (pyroboplan's default is inf). Picked from a sweep
# over 0.5, 1, 2, 3, 4, 6, 8 and inf on 10 problems per family drawn with seed 99 (not the
# benchmark's seed): 4 gave the lowest median on wall and shelf, 1 solved only half of them.
PYROBOPLAN_CONNECT = 4.0
PYROBOPLAN_SHORTCUT_ITERS = 100  # pyroboplan's default
#: VAMP's UR5 world frame: ROS base_link stands at this height, yawed VAMP_YAW (its URDF)
VAMP_BASE_Z = 0.9144
VAMP_YAW = 1.57
VAMP_TABLE_HOLE = 0.1  # m, half side of the hole around the base axis in VAMP's table
VAMP_RANGE = 1.5  # rad, vamp.constants.ROBOT_RRT_RANGES["ur5"]
VAMP_MAX_SAMPLES = 8192  # buffer VAMP sets up per call (1e6 costs ~0.1 ms; shared/vamp/README)
VAMP_MAX_ITERATIONS = 1_000_000  # vamp.constants.DEFAULT_ITERATIONS

PLANNERS = (
    "urctl",
    "urctl0",
    "urctlx",
    "urctlx0",
    "urctlc",
    "urctlc0",
    "ompl",
    "pyroboplan",
    "vamp",
)
#: urctl's runs: name -> (``exact`` of the checker, None = plan()'s default; default margins)
URCTL_RUNS: dict[str, tuple[bool | None, bool]] = {
    "urctl": (None, True),
    "urctl0": (None, False),
    "urctlx": (True, True),
    "urctlx0": (True, False),
    "urctlc": (False, True),
    "urctlc0": (False, False),
}
LABELS = {
    "urctl": "urctl.plan (default margins)",
    "urctl0": "urctl.plan (zero margins)",
    "urctlx": "urctl.plan, exact=True (default margins)",
    "urctlx0": "urctl.plan, exact=True (zero margins)",
    "urctlc": "urctl.plan, exact=False: capsules (default margins)",
    "urctlc0": "urctl.plan, exact=False: capsules (zero margins)",
    "ompl": "OMPL RRTConnect + simplify",
    "pyroboplan": "pyroboplan RRT-Connect",
    "pyroboplan_sc": "pyroboplan RRT-Connect + shortcut_path",
    "vamp": "VAMP RRTC + simplify",
}
#: record streams each planner run fills
STREAMS = {
    "urctl": ("urctl",),
    "urctl0": ("urctl0",),
    "urctlx": ("urctlx",),
    "urctlx0": ("urctlx0",),
    "urctlc": ("urctlc",),
    "urctlc0": ("urctlc0",),
    "ompl": ("ompl",),
    "pyroboplan": ("pyroboplan", "pyroboplan_sc"),
    "vamp": ("vamp",),
}


# --------------------------------------------------------------------------------------
# Planners: each returns {"ok", "time_s", "path" (N,6) or None, ...}
# --------------------------------------------------------------------------------------


def run_urctl(
    model, problem: Problem, seed: int, margins, exact: bool | None = None
) -> dict[str, Any]:
    from urctl.collision import CollisionChecker
    from urctl.errors import PlanningError
    from urctl.planning import PlanOptions

    scene = problem.scene()
    qs, qg = np.array(problem.q_start), np.array(problem.q_goal)
    # exact given: the checker is built outside the timed call, as plan() takes its default one
    # from its cache
    chk = None if exact is None else CollisionChecker(model, scene, margins=margins, exact=exact)
    t0 = time.perf_counter()
    try:
        path = urctl.plan(
            model,
            qs,
            qg,
            scene=scene,
            margins=margins,
            options=PlanOptions(seed, URCTL_TIMEOUT_S),
            collision=chk,
        )
    except PlanningError as exc:
        return {
            "ok": False,
            "time_s": time.perf_counter() - t0,
            "path": None,
            "error": str(exc),
            "refused": exc.reason in ("start", "goal"),
        }
    dt = time.perf_counter() - t0
    q = np.asarray(path.q, dtype=float)
    ok = bool(np.allclose(q[0], qs, atol=1e-9) and np.allclose(q[-1], qg, atol=1e-9))
    return {
        "ok": ok,
        "time_s": dt,
        "path": q,
        "plan_time_s": float(path.plan_time_s),
        "direct": bool(path.direct),
        "length_rad": float(path.length_rad),
        "min_clearance_m": float(path.min_clearance_m),
        "error": "" if ok else "path does not join start and goal",
    }


class VampRunner:
    """VAMP's RRTC + simplify on its own UR5 sphere model (float32)."""

    def __init__(self, T_base_link_base: np.ndarray) -> None:
        import vamp

        self.vamp = vamp
        self.lo = np.asarray(vamp.ur5.lower_bounds(), float)
        self.hi = np.asarray(vamp.ur5.upper_bounds(), float)
        c, s = math.cos(VAMP_YAW), math.sin(VAMP_YAW)
        T_vw_bl = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, VAMP_BASE_Z], [0, 0, 0, 1]])
        self.T_vw_base = T_vw_bl @ T_base_link_base
        self.settings = vamp.RRTCSettings()
        self.settings.range = VAMP_RANGE
        self.settings.max_iterations = VAMP_MAX_ITERATIONS
        self.settings.max_samples = VAMP_MAX_SAMPLES
        self.simplify = vamp.SimplifySettings()
        self.sampler = vamp.ur5.halton()

    def _cuboid(self, center, R_base: np.ndarray, half) -> Any:
        R = self.T_vw_base[:3, :3] @ R_base
        p = self.T_vw_base[:3, :3] @ np.asarray(center, float) + self.T_vw_base[:3, 3]
        # every box here turns about z only: its Euler angles are (0, 0, yaw) in any order
        if abs(R[2, 2] - 1.0) > 1e-12:
            raise ValueError("VAMP runner: only boxes turned about z are handled")
        yaw = math.atan2(R[1, 0], R[0, 0])
        return self.vamp.Cuboid(p.tolist(), [0.0, 0.0, yaw], [float(v) for v in half])

    def environment(self, problem: Problem) -> Any:
        from _planning_problems import TABLE_SIZE, rpy_matrix

        env = self.vamp.Environment()
        tx, ty, tz = TABLE_SIZE
        h = VAMP_TABLE_HOLE
        # four boxes around a square hole at the base axis, their top at z = 0 (base frame)
        for cx, cy, sx, sy in (
            ((tx / 2 + h) / 2, 0.0, (tx / 2 - h), ty),
            (-(tx / 2 + h) / 2, 0.0, (tx / 2 - h), ty),
            (0.0, (ty / 2 + h) / 2, 2 * h, (ty / 2 - h)),
            (0.0, -(ty / 2 + h) / 2, 2 * h, (ty / 2 - h)),
        ):
            env.add_cuboid(self._cuboid((cx, cy, -tz / 2), np.eye(3), (sx / 2, sy / 2, tz / 2)))
        for o in problem.obstacles:
            R = rpy_matrix(o.get("rpy", (0.0, 0.0, 0.0)))
            if o["type"] == "box":
                env.add_cuboid(self._cuboid(o["center"], R, [v / 2 for v in o["size"]]))
            else:
                raise ValueError(f"VAMP runner: obstacle type {o['type']!r} not handled")
        return env

    def run(self, problem: Problem) -> dict[str, Any]:
        vamp = self.vamp
        env = self.environment(problem)
        qs, qg = np.array(problem.q_start), np.array(problem.q_goal)
        # VAMP's elbow box is +-pi: an elbow beyond it is the same pose 2 pi back (revolute),
        # and start and goal share their elbow band, so shift both and shift the path back
        shift = np.zeros(6)
        shift[2] = 2 * math.pi * math.floor((qs[2] + math.pi) / (2 * math.pi))
        qs_v, qg_v = qs - shift, qg - shift
        out: dict[str, Any] = {"ok": False, "path": None}
        inside = all(bool(np.all(q >= self.lo) and np.all(q <= self.hi)) for q in (qs_v, qg_v))
        if not inside or not (vamp.ur5.validate(qs_v, env) and vamp.ur5.validate(qg_v, env)):
            out.update(
                time_s=0.0,
                refused=True,
                error="outside its joint box" if not inside else "endpoint colliding",
            )
            return out
        self.sampler.reset()
        t0 = time.perf_counter()
        res = vamp.ur5.rrtc(qs_v, qg_v, env, self.settings, self.sampler)
        t1 = time.perf_counter()
        if not res.solved:
            out.update(time_s=t1 - t0, plan_s=t1 - t0, error="not solved")
            return out
        simple = vamp.ur5.simplify(res.path, env, self.simplify, self.sampler)
        t2 = time.perf_counter()
        q = np.asarray(simple.path.numpy(), dtype=float) + shift
        q[0], q[-1] = qs, qg  # float32 endpoints snapped back to the exact ones
        out.update(
            ok=True,
            time_s=t2 - t0,
            plan_s=t1 - t0,
            simplify_s=t2 - t1,
            vamp_ns=int(res.nanoseconds) + int(simple.nanoseconds),
            path=q,
        )
        return out


class OmplRunner:
    """OMPL RRTConnect with a Python pinocchio + coal validity checker."""

    def __init__(self, model, seed: int) -> None:
        from ompl import util as ou

        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        ou.RNG.setSeed(int(seed) + 1)  # before any OMPL sampler exists: one seeded stream
        self.q_min = np.asarray(model.q_min, float)
        self.q_max = np.asarray(model.q_max, float)
        self.resolution: float | None = None

    def run(self, checker: MeshChecker, problem: Problem) -> dict[str, Any]:
        from ompl import base as ob
        from ompl import geometric as og

        space = ob.RealVectorStateSpace(6)
        bounds = ob.RealVectorBounds(6)
        for i in range(6):
            bounds.setLow(i, float(self.q_min[i]))
            bounds.setHigh(i, float(self.q_max[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        in_collision = checker.in_collision

        def valid(s) -> bool:
            return not in_collision([s[0], s[1], s[2], s[3], s[4], s[5]])

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        start, goal = space.allocState(), space.allocState()
        for i in range(6):
            start[i] = problem.q_start[i]
            goal[i] = problem.q_goal[i]
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        ss.setup()
        self.resolution = si.getStateValidityCheckingResolution() * space.getMaximumExtent()
        checks0 = checker.checks
        t0 = time.perf_counter()
        status = ss.solve(PEER_TIMEOUT_S)
        t1 = time.perf_counter()
        exact = bool(ss.haveExactSolutionPath())
        out: dict[str, Any] = {"ok": exact, "solve_s": t1 - t0, "path": None, "status": str(status)}
        if not exact:
            out["time_s"] = t1 - t0
            out["checks"] = checker.checks - checks0
            return out
        ss.simplifySolution()
        t2 = time.perf_counter()
        path = ss.getSolutionPath()
        q = np.array([[path.getState(k)[j] for j in range(6)] for k in range(path.getStateCount())])
        out.update(time_s=t2 - t0, simplify_s=t2 - t1, path=q, checks=checker.checks - checks0)
        return out


def run_pyroboplan(checker: MeshChecker, problem: Problem, seed: int) -> dict[str, dict[str, Any]]:
    """pyroboplan's RRT-Connect, then its shortcut_path: one record for each path."""
    from pyroboplan.planning.path_shortcutting import shortcut_path
    from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions

    options = RRTPlannerOptions(
        max_step_size=PYROBOPLAN_STEP,
        max_connection_dist=PYROBOPLAN_CONNECT,
        rrt_connect=True,
        bidirectional_rrt=True,
        max_planning_time=PEER_TIMEOUT_S,
        rng_seed=seed,
        fast_return=True,
    )
    qs, qg = np.array(problem.q_start), np.array(problem.q_goal)
    sink = io.StringIO()  # pyroboplan prints progress lines
    with contextlib.redirect_stdout(sink):
        t0 = time.perf_counter()
        planner = RRTPlanner(checker.model, checker.geom_model, options=options)
        path = planner.plan(qs, qg)
        t1 = time.perf_counter()
        if not path:
            fail = {"ok": False, "time_s": t1 - t0, "plan_s": t1 - t0, "path": None}
            return {"pyroboplan": fail, "pyroboplan_sc": dict(fail)}
        raw = np.asarray(path, dtype=float)
        # shortcut_path assigns into the list it is given: hand it a copy
        short = shortcut_path(
            checker.model,
            checker.geom_model,
            list(path),
            max_iters=PYROBOPLAN_SHORTCUT_ITERS,
            max_step_size=PYROBOPLAN_STEP,
        )
        t2 = time.perf_counter()
    return {
        "pyroboplan": {"ok": True, "time_s": t1 - t0, "plan_s": t1 - t0, "path": raw},
        "pyroboplan_sc": {
            "ok": True,
            "time_s": t2 - t0,
            "plan_s": t1 - t0,
            "shortcut_s": t2 - t1,
            "path": np.asarray(short, dtype=float),
        },
    }


# --------------------------------------------------------------------------------------
# Statistics and table
# --------------------------------------------------------------------------------------


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in records if r["ok"]]
    times = [r["time_s"] for r in ok]
    touching = [r for r in ok if r.get("ref_bad", 0) > 0]
    s: dict[str, Any] = {
        "problems": len(records),
        "solved": len(ok),
        "refused": sum(bool(r.get("refused")) for r in records),
        "success": len(ok) / len(records) if records else None,
        "median_s": _pct(times, 50),
        "p95_s": _pct(times, 95),
        "max_s": max(times, default=None),
        "touching": len(touching),
        "max_depth_m": max((r["ref_depth_m"] for r in ok), default=0.0),
    }
    for key in ("solve_s", "plan_s", "simplify_s", "shortcut_s", "plan_time_s"):
        vals = [r[key] for r in ok if key in r]
        if vals:
            s[f"median_{key}"] = _pct(vals, 50)
    if any("direct" in r for r in ok):
        s["direct"] = sum(bool(r.get("direct")) for r in ok)
    return s


def _ms(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v * 1e3:.2f}" if v < 0.01 else (f"{v * 1e3:.1f}" if v < 1.0 else f"{v * 1e3:.0f}")


def paired_ratio(recs_a: list[dict], recs_b: list[dict]) -> tuple[float | None, int]:
    """Median over the problems both solved of time_b / time_a, and how many those are."""
    r = [b["time_s"] / a["time_s"] for a, b in zip(recs_a, recs_b, strict=True)]
    r = [v for v, a, b in zip(r, recs_a, recs_b, strict=True) if a["ok"] and b["ok"]]
    return (float(np.median(r)) if r else None), len(r)


def markdown(summary, records, families: list[str]) -> str:
    lines = [
        "| planner | family | solved | refused | median ms | p95 ms | max ms "
        "| paths touching meshes | deepest mm |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for planner, per_family in summary.items():
        for fam in [*families, "all"]:
            s = per_family.get(fam)
            if s is None:
                continue
            succ = (
                "-"
                if s["success"] is None
                else f"{100 * s['success']:.1f} % ({s['solved']}/{s['problems']})"
            )
            lines.append(
                f"| {LABELS[planner]} | {fam} | {succ} | {s['refused']} | {_ms(s['median_s'])} "
                f"| {_ms(s['p95_s'])} | {_ms(s['max_s'])} "
                f"| {s['touching']}/{s['solved']} | {1e3 * s['max_depth_m']:.1f} |"
            )
    peers = [k for k in ("ompl", "pyroboplan_sc", "vamp") if k in summary]
    for me in URCTL_RUNS:
        if me not in summary or not peers:
            continue
        lines += [
            "",
            f"Ratios to {LABELS[me]}: peer median / urctl median (solved problems of each), and in "
            "brackets the median of the per-problem ratios over the problems both solved (count).",
            "",
            "| family | " + " | ".join(LABELS[k] for k in peers) + " |",
            "| --- | " + " | ".join("---:" for _ in peers) + " |",
        ]
        for fam in [*families, "all"]:
            u = summary[me][fam]["median_s"]
            cells = []
            for k in peers:
                p = summary[k][fam]["median_s"]
                med = "-" if (u is None or p is None or u <= 0) else f"{p / u:.3g}x"
                pr, n = paired_ratio(records[me][fam], records[k][fam])
                cells.append(med + ("" if pr is None else f" ({pr:.3g}x, {n})"))
            lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": platform.python_version(), "urctl": urctl.__version__}
    for dist in ("ompl", "pin", "coal", "pyroboplan", "numpy", "numba", "vamp-planner"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _margins(planner: str):
    from urctl.collision import DEFAULT_MARGINS, Margins

    return DEFAULT_MARGINS if URCTL_RUNS[planner][1] else Margins(0.0, 0.0, 0.0, 0.0)


class Runners:
    """Every planner's set-up, and one call that runs them all on a problem."""

    def __init__(self, planners: list[str], model, seed: int) -> None:
        self.planners = planners
        self.model = model
        self.ompl = OmplRunner(model, seed) if "ompl" in planners else None
        self.vamp: VampRunner | None = None
        if "vamp" in planners:
            ref = MeshChecker((), model.q_min, model.q_max)
            self.vamp = VampRunner(ref.T_base_link_base)

    def run(self, prob: Problem, checker: MeshChecker, seed: int) -> dict[str, dict[str, Any]]:
        recs: dict[str, dict[str, Any]] = {}
        for p in self.planners:
            if p in URCTL_RUNS:
                recs[p] = run_urctl(self.model, prob, seed, _margins(p), URCTL_RUNS[p][0])
            elif p == "ompl":
                assert self.ompl is not None
                recs["ompl"] = self.ompl.run(checker, prob)
            elif p == "vamp":
                assert self.vamp is not None
                recs["vamp"] = self.vamp.run(prob)
            else:
                recs.update(run_pyroboplan(checker, prob, seed))
        return recs


def _warm_up(runners: Runners, model) -> None:
    """One problem per planner (numba compilation, imports) before anything is timed."""
    probs, _ = generate("table", 1, seed=12345, model=model)
    checker = MeshChecker(probs[0].obstacles, model.q_min, model.q_max)
    runners.run(probs[0], checker, 0)
    from urctl.collision import Box, CollisionChecker, Scene
    from urctl.collision import checker as make_checker
    from urctl.planning.planner import warm_up

    for p in URCTL_RUNS:  # every kernel urctl may call, with and without obstacles
        if p in runners.planners:
            for sc in (
                Scene(),
                Scene(obstacles=(Box(center=(0.5, 0, 0.1), size=(0.1, 0.1, 0.1)),)),
            ):
                exact = URCTL_RUNS[p][0]
                if exact is None:
                    warm_up(make_checker(model, sc, margins=_margins(p)))
                else:
                    warm_up(CollisionChecker(model, sc, margins=_margins(p), exact=exact))


def _referee(recs: dict[str, dict[str, Any]], checker: MeshChecker, prob: Problem, keep: bool):
    for rec in recs.values():
        if rec["ok"]:
            bad, depth, n = checker.check_path(rec["path"], REFEREE_STEP)
            rec.update(ref_bad=bad, ref_depth_m=depth, ref_samples=n, waypoints=len(rec["path"]))
        rec["problem"] = prob.name
        path = rec.pop("path")
        if rec["ok"] and keep:
            rec["q"] = np.round(path, 6).tolist()


def _line(prob: Problem, recs: dict[str, dict[str, Any]]) -> str:
    cells = []
    for k, r in recs.items():
        txt = f"{k} {'ok' if r['ok'] else ('REFUSED' if r.get('refused') else 'FAIL')} {r['time_s'] * 1e3:6.2f} ms"
        if r["ok"] and r["ref_bad"]:
            txt += f" touches {1e3 * r['ref_depth_m']:.1f} mm"
        cells.append(txt)
    return f"  {prob.name}: " + " | ".join(cells)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=30, help="problems per family (default 30)")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--json", metavar="FILE", help="write every record and the summary here")
    ap.add_argument("--quiet", action="store_true", help="no per-problem lines")
    args = ap.parse_args(argv)
    families = [f.strip() for f in args.families.split(",") if f.strip()]
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    for f in families:
        if f not in FAMILIES:
            ap.error(f"unknown family {f!r}; choose from {', '.join(FAMILIES)}")
    for p in planners:
        if p not in PLANNERS:
            ap.error(f"unknown planner {p!r}; choose from {', '.join(PLANNERS)}")
    if "vamp" in planners:
        site = os.environ.get("VAMP_SITE")
        if site:
            sys.path.insert(0, site)
        try:
            import vamp  # noqa: F401
        except ImportError:
            print("vamp is not importable (set VAMP_SITE): running without it", file=sys.stderr)
            planners.remove("vamp")

    model = urctl.model("ur5")
    runners = Runners(planners, model, args.seed)
    _warm_up(runners, model)

    streams = [k for p in planners for k in STREAMS[p]]
    records: dict[str, dict[str, list[dict[str, Any]]]] = {k: {} for k in streams}
    gen_stats = {}
    t_start = time.perf_counter()
    for fam in families:
        t_gen = time.perf_counter()
        problems, stats = generate(fam, args.n, args.seed, model=model)
        gen_stats[fam] = asdict(stats) | {"time_s": time.perf_counter() - t_gen}
        print(
            f"{fam}: {stats.made} problems ({stats.candidates} candidate configurations, "
            f"{stats.mesh_colliding} colliding on the meshes"
            + (
                f"; {stats.direct_free} pairs with a free direct line redrawn"
                if stats.direct_free
                else ""
            )
            + ")",
            file=sys.stderr,
        )
        for k in streams:
            records[k][fam] = []
        for prob in problems:
            checker = MeshChecker(prob.obstacles, model.q_min, model.q_max)
            recs = runners.run(prob, checker, args.seed * 100_000 + prob.index)
            _referee(recs, checker, prob, bool(args.json))
            for k, rec in recs.items():
                records[k][fam].append(rec)
            if not args.quiet:
                print(_line(prob, recs), file=sys.stderr)
    for k in streams:
        records[k]["all"] = [r for f in families for r in records[k][f]]
    summary = {k: {f: summarize(records[k][f]) for f in [*families, "all"]} for k in streams}
    elapsed = time.perf_counter() - t_start
    print(markdown(summary, records, families))
    from urctl.collision import DEFAULT_MARGINS

    m = DEFAULT_MARGINS
    notes = [
        f"UR5, {args.n} problems per family, seed {args.seed}; timeouts urctl {URCTL_TIMEOUT_S:g} s, "
        f"peers {PEER_TIMEOUT_S:g} s; urctl default margins: table {m.table_m * 1e3:g} mm, obstacles "
        f"{m.obstacle_m * 1e3:g} mm, self {m.self_m * 1e3:g} mm, touch {m.touch_m * 1e3:g} mm; urctl*0: all 0; urctlx*: exact=True, urctlc*: exact=False.",
        "Times: wall clock in process over the solved problems (urctl: the whole plan() call; OMPL: "
        "solve + simplifySolution; pyroboplan: plan + shortcut_path; VAMP: rrtc + simplify).",
        f"Referee: pinocchio + coal on the URDF meshes, each path sampled every {REFEREE_STEP} rad "
        "(largest joint step). Start and goal free on the meshes with 2 mm to spare.",
    ]
    if "ompl" in summary and summary["ompl"]["all"].get("median_solve_s") is not None:
        o = summary["ompl"]["all"]
        notes.append(
            f"OMPL median solve {_ms(o['median_solve_s'])} ms, simplify {_ms(o.get('median_simplify_s'))} ms; "
            f"validity resolution {runners.ompl.resolution:.3f} rad."
        )
    if "vamp" in summary and summary["vamp"]["all"].get("median_plan_s") is not None:
        v = summary["vamp"]["all"]
        notes.append(
            f"VAMP median plan {_ms(v['median_plan_s'])} ms, simplify {_ms(v.get('median_simplify_s'))} ms."
        )
    for k in URCTL_RUNS:
        if k in summary and summary[k]["all"].get("direct") is not None:
            notes.append(
                f"{k}: direct (straight line free) on {summary[k]['all']['direct']} solved problems."
            )
    print("\n" + "\n".join(notes))
    print(f"\n(total {elapsed:.0f} s on {os.cpu_count()} cores)", file=sys.stderr)
    if args.json:
        out = {
            "benchmark": "planning",
            "versions": _versions(),
            "settings": {
                "n": args.n,
                "seed": args.seed,
                "families": families,
                "planners": planners,
                "urctl_timeout_s": URCTL_TIMEOUT_S,
                "peer_timeout_s": PEER_TIMEOUT_S,
                "referee_step_rad": REFEREE_STEP,
                "ompl_validity_resolution_rad": runners.ompl.resolution if runners.ompl else None,
                "pyroboplan": {
                    "max_step_size": PYROBOPLAN_STEP,
                    "max_connection_dist": PYROBOPLAN_CONNECT,
                    "shortcut_iters": PYROBOPLAN_SHORTCUT_ITERS,
                },
                "vamp": {"range": VAMP_RANGE, "max_samples": VAMP_MAX_SAMPLES},
            },
            "generation": gen_stats,
            "summary": summary,
            "records": records,
            "elapsed_s": elapsed,
        }
        Path(args.json).write_text(json.dumps(out, indent=1, default=_json_default))
        print(f"wrote {args.json}", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    return 0


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o).__name__)


if __name__ == "__main__":
    sys.exit(main())
