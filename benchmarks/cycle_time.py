"""Cycle-time benchmark (issue 15): urctl's pick-and-place (and drawing, from
``benchmarks/_cycle_draw.py`` when it exists) against a lower bound computed by toppra on
the same geometric path with the same limits, and against today's times, in one run.

Run with ``.venv/bin/python benchmarks/cycle_time.py [--quick] [--json]
[--today /work/main/src] [--backends sim,kinematic]``.

Per scheme (ik, rr, tj, dls; ik also at ``--speed 0.5``), the demo's frames
(``urctl.cli.demo``), gripper dwells included:

* ``urctl``: robot time of this tree's pick-and-place, its time split (moving, blending,
  dwelling, settling), worst error at the exact waypoints (at_pick, at_place, the last), the
  cube's final error (sim), collisions, and the largest commanded joint speed and
  acceleration over the run as a fraction of the limits (finite differences of the
  controller's logged commands; on the sim also the measured joint speeds);
* ``toppra``: the lower bound: toppra (``TOPPRA``, 1000 grid points, constant-acceleration
  parametrisation) on each leg's geometric path (the straight lines' IK samples, the planned
  joint paths), stopping at every waypoint (no blending), under the full joint limits
  (``speed x qd_max``, ``qdd_max``, no margin), plus the same dwells;
* ``today``: the same task run by the tree at ``--today`` (default ``/work/main/src``) in a
  subprocess, so "today" is measured in the same run, not quoted.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
sys.path.insert(0, str(SRC))

from urctl.cli.demo import DEMO_START, DEMO_TARGET  # noqa: E402
from urctl.models import model as get_model  # noqa: E402

#: The runs: (method, speed fraction).
RUNS = [("ik", 1.0), ("rr", 1.0), ("tj", 1.0), ("dls", 1.0), ("ik", 0.5)]
QUICK_RUNS = [("ik", 1.0), ("rr", 1.0)]

#: The task run by the tree under test or by today's tree (a subprocess prints one JSON line).
CHILD = r"""
import json, sys, time
import numpy as np
from urctl.models import model as get_model
from urctl.se3 import pose_from_vector
from urctl.tasks.pick_place import PickPlaceTask, run_pick_place
from urctl.control.schemes import ControlParams
from urctl.backends import make_backend
from urctl.backends.base import GRIPPER
backend, method, speed = sys.argv[1], sys.argv[2], float(sys.argv[3])
start, target = json.loads(sys.argv[4]), json.loads(sys.argv[5])
m = get_model("ur5")
robot = make_backend(backend, m, q0=m.home, tool=GRIPPER)
task = PickPlaceTask(pose_from_vector(start), pose_from_vector(target), m.home.copy())
w = time.perf_counter()
rep = run_pick_place(robot, task, method, ControlParams(speed_fraction=speed))
print(json.dumps({"success": rep.success, "robot_time_s": rep.total_duration_s,
                  "wall_s": time.perf_counter() - w, "message": rep.message}))
"""


def _today(src: str, backend: str, method: str, speed: float) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            CHILD,
            backend,
            method,
            str(speed),
            json.dumps(DEMO_START.tolist()),
            json.dumps(DEMO_TARGET.tolist()),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
        check=False,
    )
    if out.returncode != 0:
        return {"success": False, "robot_time_s": float("nan"), "message": out.stderr[-300:]}
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def _toppra_duration(path: np.ndarray, vm: np.ndarray, am: np.ndarray) -> float:
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    path = path[keep]
    if len(path) < 2:
        return 0.0
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    inst = algo.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.vstack([-vm, vm]).T),
            constraint.JointAccelerationConstraint(np.vstack([-am, am]).T),
        ],
        ta.SplineInterpolator(s, path),
        gridpoints=np.linspace(0.0, s[-1], 1001),
        parametrizer="ParametrizeConstAccel",
    )
    traj = inst.compute_trajectory()
    if traj is None:
        return float("nan")
    return float(traj.duration)


def _command_ratios(moves: list[Any], model: Any, dt: float) -> tuple[float, float]:
    """Largest commanded joint speed and acceleration over the run, as fractions of the
    model's limits (finite differences of the logged commands, one control period apart)."""
    q = np.concatenate([np.asarray(m.log.q_cmd).reshape(-1, 6) for m in moves if m.log.q_cmd])
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return float(np.max(np.abs(v) / model.qd_max)), float(np.max(np.abs(a) / model.qdd_max))


def run_ours(backend: str, method: str, speed: float) -> dict[str, Any]:
    from urctl.backends import make_backend
    from urctl.backends.base import GRIPPER, SupportsTracking
    from urctl.control.schemes import ControlParams
    from urctl.se3 import pose_from_vector
    from urctl.tasks.pick_place import PickPlaceTask, run_pick_place

    m = get_model("ur5")
    robot = make_backend(backend, m, q0=m.home, tool=GRIPPER)
    task = PickPlaceTask(pose_from_vector(DEMO_START), pose_from_vector(DEMO_TARGET), m.home.copy())
    w = time.perf_counter()
    rep = run_pick_place(robot, task, method, ControlParams(speed_fraction=speed))
    wall = time.perf_counter() - w
    exact = [r for r in rep.waypoints if not r.get("pass_through")]
    v_cmd, a_cmd = _command_ratios(rep.moves, m, robot.control_period)
    v_meas = None
    if isinstance(robot, SupportsTracking):
        v_meas = float(np.max(np.abs(robot.tracking_log().qd) / m.qd_max))
    vm, am = speed * m.qd_max, m.qdd_max
    bound = sum(_toppra_duration(p, vm, am) for plan in rep.plans for p in plan.pieces)
    bound += rep.time_split.get("dwelling_s", 0.0)
    if hasattr(robot, "close"):
        robot.close()
    return {
        "success": rep.success,
        "robot_time_s": rep.total_duration_s,
        "wall_s": wall,
        "split": rep.time_split,
        "planned_s": rep.planned_s,
        "urctl_unblended_bound_s": rep.lower_bound_s,
        "toppra_bound_s": bound,
        "worst_exact_error_m": max(r["position_error_m"] for r in exact),
        "object_error_m": rep.object_final_error_m,
        "collisions": rep.collisions,
        "cmd_speed_ratio": v_cmd,
        "cmd_accel_ratio": a_cmd,
        "meas_speed_ratio": v_meas,
        "message": rep.message,
    }


def _drawing_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    path = HERE / "_cycle_draw.py"
    if not path.exists():
        return []
    spec = importlib.util.spec_from_file_location("_cycle_draw", path)
    if spec is None or spec.loader is None:
        return []
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return list(mod.run(quick=args.quick, today_src=args.today))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="ik and rr only, sim only")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--today", default="/work/main/src", help="source tree of today's urctl")
    ap.add_argument("--backends", default="sim,kinematic")
    ap.add_argument("--no-draw", action="store_true")
    args = ap.parse_args()
    backends = [b for b in args.backends.split(",") if b]
    if args.quick:
        backends = backends[:1]
    rows: list[dict[str, Any]] = []
    for backend in backends:
        for method, speed in QUICK_RUNS if args.quick else RUNS:
            ours = run_ours(backend, method, speed)
            today = _today(args.today, backend, method, speed)
            rows.append(
                {
                    "task": "pick-place",
                    "backend": backend,
                    "method": method,
                    "speed": speed,
                    **ours,
                    "today_s": today["robot_time_s"],
                    "today_ok": today["success"],
                }
            )
            _print_row(rows[-1], args.json)
    if not args.no_draw:
        for r in _drawing_rows(args):
            rows.append(r)
            _print_row(r, args.json)
    if args.json:
        print(json.dumps(rows, indent=2, default=float))
    return 0


def _fmt(v: Any, unit: str = "s", scale: float = 1.0, nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return f"{v * scale:.{nd}f} {unit}".strip()


def _print_row(r: dict[str, Any], quiet: bool) -> None:
    if quiet:
        return
    sp = r.get("split") or {}
    print(
        f"{r.get('task', '?'):10s} {r.get('backend', '?'):9s} {r.get('method', ''):4s} "
        f"speed {r.get('speed', float('nan')):.1f}: urctl {_fmt(r.get('robot_time_s'))} "
        f"(ok={r.get('success')}), toppra bound {_fmt(r.get('toppra_bound_s'))}, "
        f"today {_fmt(r.get('today_s'))}"
        + (
            f" | moving {_fmt(sp.get('moving_s'))}, blending {_fmt(sp.get('blending_s'))}, "
            f"dwelling {_fmt(sp.get('dwelling_s'))}, settling {_fmt(sp.get('settling_s'))}"
            if sp
            else ""
        )
        + (
            f" | worst exact err {_fmt(r.get('worst_exact_error_m'), 'mm', 1e3, 3)}, "
            f"cube {_fmt(r.get('object_error_m'), 'mm', 1e3, 2)}, collisions "
            f"{r.get('collisions')}, cmd speed/accel {_fmt(r.get('cmd_speed_ratio'), '', 1, 3)}"
            f"/{_fmt(r.get('cmd_accel_ratio'), '', 1, 3)}, meas speed "
            f"{_fmt(r.get('meas_speed_ratio'), '', 1, 3)}"
            if "worst_exact_error_m" in r
            else ""
        ),
        flush=True,
    )


if __name__ == "__main__":
    raise SystemExit(main())
