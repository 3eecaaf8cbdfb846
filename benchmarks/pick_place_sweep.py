"""Pick-and-place on the whole workspace (issue 15's follow-up): N random start/target pairs
on every side of the base, in the MuJoCo simulation, per scheme and speed; the rate of
runs that place the cube within 5 mm, the distribution of the cube's error, cycle times,
collisions, exact-waypoint errors and joint-limit use, and the worst failures.

Run with ``MUJOCO_GL=egl nice -n 10 .venv/bin/python benchmarks/pick_place_sweep.py
[--pairs 24] [--seed 0] [--methods ik,dls] [--speeds 1.0,0.5] [--json FILE]
[--video DIR] [--src DIR]``. ``--video`` records the worst failure (or, with none, the worst run) of the
first scheme and speed as an MP4 plus PNG frames at the grip, mid-carry and the release.

The pairs: positions at 0.30-0.70 m from the base axis (the UR5's comfortable reach with
the 0.15 m gripper and a 0.15 m approach height), at any angle around the base, cube centre
0.02 m above the table (a 4 cm cube resting on it), tool straight down with a random yaw
(the cube lies on the table: a tilted tool would grasp it by its edges), start and target at
least 0.15 m apart; a pair is kept when both frames and their raised approach frames have
an IK solution with the gripper. Seeded: the same arguments give the same pairs.

Measured (24 pairs, seed 0; cube within 5 mm / median cube error / median/max cycle;
the carry limit's 1.0 rows re-measured on 97344d2 gave the same):

=========  ==========================  ==========================  ==========================
run        joint limits (2843374)      carry limit (fb7b634)       cube on pads' 3 ms
=========  ==========================  ==========================  ==========================
ik  1.0    10/24, 9.1 mm, 3.43/11.5 s  24/24, 2.4 mm, 4.66/31.7 s  24/24, 1.2 mm, 3.30/10.9 s
ik  0.5    11/24, 5.9 mm, 4.56/14.9 s  24/24, 2.3 mm, 5.09/33.3 s  24/24, 0.7 mm, 4.23/11.7 s
dls 1.0    12/24, 5.1 mm, 3.24/3.75 s  24/24, 2.5 mm, 4.41/15.6 s  24/24, 1.2 mm, 3.31/5.82 s
dls 0.5    15/24, 3.3 mm, 4.23/5.26 s  24/24, 2.3 mm, 4.90/16.3 s  24/24, 0.7 mm, 4.23/6.56 s
=========  ==========================  ==========================  ==========================

With the joint limits only, 9 of the 96 runs (all ik) dropped the cube (0.26-2.1 m off: it
slid out of the fingers mid-carry); none collided in any column. The slip is MuJoCo's soft
contact creeping under the carry's velocity-dependent (centripetal) acceleration, far inside
the friction cone, so the carry is slowed until the predicted creep
(``urctl.control.carry.sim_grip_creep_s``) is within 3 mm: the long cycles are those carries.
The cube had MuJoCo's default 0.02 s contact time constant, the pad-cube contact 0.0115 s
(creep 5.6 ms x the acceleration); with the pads' 0.003 s on the cube
(``urctl.backends.sim.scene.OBJECT_SOLREF``) it creeps 5.5 times less (measured in a pan
turn at 4.5 m/s^2: 23.8 -> 4.3 mm/s; the model predicts 1.46 ms, measured 0.96 ms) and the
carries need far less slowing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
#: ``--src DIR`` runs another tree's urctl (e.g. the commit before a change), else this one's.
SRC = next(
    (sys.argv[i + 1] for i, a in enumerate(sys.argv[:-1]) if a == "--src"),
    str(HERE.parent / "src"),
)
sys.path.insert(0, SRC)

from urctl import se3  # noqa: E402
from urctl.backends.base import GRIPPER  # noqa: E402
from urctl.kinematics.ik import ik  # noqa: E402
from urctl.models import model as get_model  # noqa: E402

#: The issue's bound on the cube's final error (m).
CUBE_TOL_M = 5e-3
#: Radii (m) from the base axis and cube-centre height (m) of the random frames.
R_MIN, R_MAX, Z_CUBE = 0.30, 0.70, 0.02
#: Smallest start-target distance (m).
MIN_SEPARATION_M = 0.15
Z_OFFSET = 0.15


def frame(x: float, y: float, yaw: float) -> np.ndarray:
    """TCP frame in base: at (x, y, Z_CUBE), z straight down, turned by ``yaw`` about it."""
    T = np.eye(4)
    T[:3, :3] = se3.so3_exp([0.0, 0.0, yaw]) @ se3.so3_exp([np.pi, 0.0, 0.0])
    T[:3, 3] = [x, y, Z_CUBE]
    return T


def _reachable(m: Any, T: np.ndarray) -> bool:
    T_tool0 = T @ np.linalg.inv(GRIPPER.T_tool0_tcp)
    for dz in (0.0, Z_OFFSET):
        Tz = T_tool0.copy()
        Tz[2, 3] += dz
        if len(np.asarray(ik(m, Tz)).reshape(-1, 6)) == 0:
            return False
    return True


def random_pairs(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` reachable (start, target) TCP frames, spread over every side of the base."""
    m = get_model("ur5")
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        fr = []
        for _ in range(2):
            r = math.sqrt(rng.uniform(R_MIN**2, R_MAX**2))  # uniform over the annulus
            a = rng.uniform(-np.pi, np.pi)
            fr.append(frame(r * math.cos(a), r * math.sin(a), rng.uniform(-np.pi, np.pi)))
        if np.linalg.norm(fr[0][:3, 3] - fr[1][:3, 3]) < MIN_SEPARATION_M:
            continue
        if all(_reachable(m, T) for T in fr):
            out.append((fr[0], fr[1]))
    return out


def run_one(
    start: np.ndarray,
    target: np.ndarray,
    method: str,
    speed: float,
    video: Path | None = None,
    frames_at: dict[str, float] | None = None,
) -> dict[str, Any]:
    """One pick-and-place in the sim; the numbers the sweep reports."""
    from urctl.backends import make_backend
    from urctl.control.schemes import ControlParams
    from urctl.tasks.pick_place import PickPlaceOptions, PickPlaceTask, run_pick_place

    m = get_model("ur5")
    robot = make_backend("sim", m, q0=m.home, tool=GRIPPER)
    pngs: list[str] = []
    try:
        if video is not None:
            robot.start_video(video)  # type: ignore[attr-defined]
        snaps = dict(frames_at or {})

        def observer(t: float, *_: Any) -> None:
            for name, ts in list(snaps.items()):
                if robot.time >= ts and video is not None:
                    p = video.with_name(f"{video.stem}_{name}.png")
                    robot.render_png(p)  # type: ignore[attr-defined]
                    pngs.append(str(p))
                    del snaps[name]

        task = PickPlaceTask(start=start, target=target, home=m.home.copy(), z_offset=Z_OFFSET)
        wall = time.perf_counter()
        params = ControlParams(speed_fraction=speed, tol_p=1e-4, tol_r=1e-3)
        rep = run_pick_place(
            robot, task, method, params, options=PickPlaceOptions(observer=observer)
        )
        wall = time.perf_counter() - wall
        events = robot.events()
        pairs = robot.collision_pairs()  # type: ignore[attr-defined]
        if video is not None:
            robot.stop_video()  # type: ignore[attr-defined]
    finally:
        robot.close()
    dt = 0.002
    q = [np.asarray(mv.log.q_cmd).reshape(-1, 6) for mv in rep.moves if mv.log.q_cmd]
    qc = np.concatenate(q) if q else np.zeros((0, 6))
    v = np.diff(qc, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    exact = [w["position_error_m"] for w in rep.waypoints if not w["pass_through"]]
    t_grip = next((e.time_s for e in events if e.kind == "grip"), None)
    t_release = next((e.time_s for e in events if e.kind == "release"), None)
    return {
        "method": method,
        "speed": speed,
        "start": se3.pose_to_vector(start).tolist(),
        "target": se3.pose_to_vector(target).tolist(),
        "success": rep.success,
        "message": rep.message,
        "cycle_s": rep.total_duration_s,
        "cube_error_m": rep.object_final_error_m,
        "collisions": rep.collisions,
        "collision_pairs": {k: [list(p) for p in v] for k, v in pairs.items() if v},
        "exact_error_m": max(exact) if exact else None,
        "max_speed_ratio": float(np.max(np.abs(v) / m.qd_max)) if len(v) else 0.0,
        "max_accel_ratio": float(np.max(np.abs(a) / m.qdd_max)) if len(a) else 0.0,
        "gripped": next((e.data.get("object") for e in events if e.kind == "grip"), None),
        "t_grip_s": t_grip,
        "t_release_s": t_release,
        "wall_s": wall,
        "pngs": pngs,
    }


def _pct(x: list[float], p: float) -> float:
    return float(np.percentile(x, p)) if x else float("nan")


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    err = [r["cube_error_m"] for r in rows if r["cube_error_m"] is not None]
    ok = [r for r in rows if r["success"] and (r["cube_error_m"] or 1.0) <= CUBE_TOL_M]
    return {
        "runs": len(rows),
        "placed_within_5mm": len(ok),
        "rate": len(ok) / len(rows) if rows else float("nan"),
        "task_success": sum(r["success"] for r in rows),
        "cube_error_mm": {
            "median": 1e3 * _pct(err, 50),
            "p90": 1e3 * _pct(err, 90),
            "max": 1e3 * max(err, default=float("nan")),
        },
        "cycle_s": {
            "median": _pct([r["cycle_s"] for r in rows], 50),
            "max": max((r["cycle_s"] for r in rows), default=float("nan")),
        },
        "runs_with_collisions": sum(1 for r in rows if r["collisions"]),
        "max_exact_error_mm": 1e3 * max((r["exact_error_m"] or 0.0 for r in rows), default=0.0),
        "max_speed_ratio": max((r["max_speed_ratio"] for r in rows), default=0.0),
        "max_accel_ratio": max((r["max_accel_ratio"] for r in rows), default=0.0),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=24)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", default="ik,dls")
    ap.add_argument("--speeds", default="1.0,0.5")
    ap.add_argument("--json", default=None, metavar="FILE", help="write every run and summary")
    ap.add_argument("--video", default=None, metavar="DIR", help="record the worst failure")
    ap.add_argument("--src", default=None, metavar="DIR", help="urctl sources to run")
    args = ap.parse_args(argv)
    methods = args.methods.split(",")
    speeds = [float(s) for s in args.speeds.split(",")]
    pairs = random_pairs(args.pairs, args.seed)
    rows: list[dict[str, Any]] = []
    summary: dict[str, Any] = {}
    import urctl

    print(f"{len(pairs)} pairs (seed {args.seed}), methods {methods}, speeds {speeds}")
    print(f"urctl from {Path(urctl.__file__).parent}")
    for method in methods:
        for speed in speeds:
            block = []
            for k, (S, G) in enumerate(pairs):
                r = run_one(S, G, method, speed)
                r["pair"] = k
                block.append(r)
                e = r["cube_error_m"]
                flag = "" if r["success"] and e is not None and e <= CUBE_TOL_M else "  <-- FAIL"
                print(
                    f"{method:>3} {speed:.1f} pair {k:2d}: cycle {r['cycle_s']:.2f} s, cube "
                    f"{1e3 * (e if e is not None else float('nan')):8.2f} mm, collisions "
                    f"{r['collisions']}, exact {1e3 * (r['exact_error_m'] or 0):.2f} mm{flag}",
                    flush=True,
                )
            rows.extend(block)
            s = summarise(block)
            summary[f"{method}@{speed}"] = s
            print(
                f"== {method} at speed {speed}: {s['placed_within_5mm']}/{s['runs']} within 5 mm "
                f"({100 * s['rate']:.0f} %), cube error median {s['cube_error_mm']['median']:.2f}"
                f" / p90 {s['cube_error_mm']['p90']:.2f} / max {s['cube_error_mm']['max']:.1f} mm, "
                f"cycle median {s['cycle_s']['median']:.2f} s (max {s['cycle_s']['max']:.2f}), "
                f"runs with collisions {s['runs_with_collisions']}, exact waypoints <= "
                f"{s['max_exact_error_mm']:.2f} mm, joint speed/accel use "
                f"{s['max_speed_ratio']:.3f}/{s['max_accel_ratio']:.3f}",
                flush=True,
            )
    if args.video:
        first = [r for r in rows if r["method"] == methods[0] and r["speed"] == speeds[0]]
        worst = max(first, key=lambda r: r["cube_error_m"] or 0.0)
        out = Path(args.video)
        out.mkdir(parents=True, exist_ok=True)
        S, G = pairs[worst["pair"]]
        tg, tr = worst["t_grip_s"] or 0.0, worst["t_release_s"] or worst["cycle_s"]
        at = {"grip": tg, "carry": 0.5 * (tg + tr), "release": tr}
        vid = out / f"pair{worst['pair']}_{worst['method']}_{worst['speed']}.mp4"
        again = run_one(S, G, worst["method"], worst["speed"], video=vid, frames_at=at)
        print(f"worst run (pair {worst['pair']}) recorded: {vid} {again['pngs']}")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "runs": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
