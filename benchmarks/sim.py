"""Speed of the MuJoCo simulation backend: real-time factor without video, video cost.

Run: ``python benchmarks/sim.py`` (add ``--json`` for machine-readable output,
``--repeat N`` for more runs; the best of N is reported, as machine noise only slows down).

Each case streams a 3 s quintic joint move (every joint turns 0.3-1.2 rad, up to ~0.9
rad/s) through ``SimRobot.servo`` at the control rate, as the controller does, and
compares robot time with wall time ("x real"; "x (cpu)" uses the process's CPU time,
which stays meaningful when other jobs share the machine). The issue's goal is >= 20x real
time for a single move without video on the 2-core machine. Video cases record the same
move to MP4 at 30 fps; their cost is reported per rendered frame and per robot second.

Measured on the 2-core dev machine (MuJoCo 4.0.1, EGL on Mesa's software renderer):
UR5 with meshes, 500 Hz x 2 x 1 ms: ~66x real time (30 us per servo call); with the
gripper and a cube ~43x; pen and paper ~50x; 2 ms physics ~95x. Video at 640x480 and
30 fps: ~1.3 s of wall time per robot second (36 ms to render and encode a frame).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from urctl.backends.base import GRIPPER, NO_TOOL, PEN, Video
from urctl.backends.sim import SimRobot
from urctl.backends.sim._testing import quintic_path
from urctl.models import DEFAULT_HOME as DEFAULT_Q0
from urctl.models import model

MOVE_S = 3.0
DELTA = np.array([1.0, 0.6, -0.8, 0.8, 1.0, 1.2])


def _robot(case: dict) -> SimRobot:
    robot = SimRobot(
        model(case.get("model", "ur5")),
        tool=case.get("tool", NO_TOOL),
        control_rate_hz=case.get("rate", 500.0),
        physics_dt=case.get("dt", 0.001),
    )
    if case.get("cube"):
        T = np.eye(4)
        T[:3, 3] = (-0.5, -0.1, 0.02)
        robot.add_cube(T)
    if case.get("paper"):
        T = np.eye(4)
        T[:3, 3] = (-0.65, -0.2, 0.0)
        robot.add_paper(T, 0.297, 0.21)
    return robot


def run_case(case: dict, repeat: int) -> dict:
    """Best-of-``repeat`` wall time of one 3 s move; scene building is not timed."""
    best = None
    for _ in range(repeat):
        robot = _robot(case)
        path = quintic_path(DEFAULT_Q0, DEFAULT_Q0 + DELTA, MOVE_S, robot.control_period)
        video = None
        if case.get("video"):
            tmp = Path(tempfile.mkdtemp()) / "bench.mp4"
            w, h = case["video"]
            t0, c0 = time.perf_counter(), time.process_time()
            robot.start_video(tmp, Video(fps=30, width=w, height=h))
        else:
            t0, c0 = time.perf_counter(), time.process_time()
        for q in path:
            robot.servo(q)
        if case.get("video"):
            video = robot._video
            frames, render_s = video.frames, video.render_seconds
            robot.stop_video()
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        log = robot.tracking_log()
        err = float(np.abs(log.error).max())
        row = {
            "case": case["name"],
            "robot_s": robot.time,
            "wall_s": wall,
            "rtf": robot.time / wall,
            "cpu_s": cpu,
            "rtf_cpu": robot.time / cpu,
            "us_per_servo": 1e6 * wall / len(path),
            "max_track_err_rad": err,
            "collisions": robot.collisions()["total"],
        }
        if video is not None:
            row["frames"] = frames
            row["ms_per_frame"] = 1e3 * wall / frames  # whole run cost attributed to frames
            row["render_encode_ms_per_frame"] = 1e3 * render_s / frames
            row["wall_per_robot_s"] = wall / robot.time
        robot.close()
        if best is None or row["wall_s"] < best["wall_s"]:
            best = row
    assert best is not None
    return best


CASES = [
    {"name": "ur5 meshes, no tool, 500 Hz x 2 x 1 ms"},
    {"name": "ur5, 500 Hz x 1 x 2 ms physics", "dt": 0.002},
    {"name": "ur5, CB3 125 Hz x 8 x 1 ms", "rate": 125.0},
    {"name": "ur5 + gripper + cube on table", "tool": GRIPPER, "cube": True},
    {"name": "ur5 + pen + paper", "tool": PEN, "paper": True},
    {"name": "ur10e capsules, no tool", "model": "ur10e"},
    {"name": "video 640x480 @ 30 fps", "video": (640, 480)},
    {"name": "video 320x240 @ 30 fps", "video": (320, 240)},
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    args = ap.parse_args(argv)
    rows = [run_case(c, args.repeat if not c.get("video") else 1) for c in CASES]
    meta = {
        "python": sys.version.split()[0],
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "move_s": MOVE_S,
    }
    if args.json:
        print(json.dumps({"meta": meta, "results": rows}, indent=2))
        return 0
    print(f"SimRobot speed: {MOVE_S:.0f} s joint move streamed with servo(); best of {args.repeat}")
    head = ("case", "wall s", "x real", "x (cpu)", "us/servo", "err mrad", "video")
    print(
        f"{head[0]:42s} {head[1]:>7s} {head[2]:>7s} {head[3]:>7s} {head[4]:>9s} {head[5]:>9s} "
        f"{head[6]:>22s}"
    )
    for r in rows:
        vid = ""
        if "frames" in r:
            vid = f"{r['frames']} fr, {r['ms_per_frame']:.0f} ms/fr"
        print(
            f"{r['case']:42s} {r['wall_s']:7.3f} {r['rtf']:7.1f} {r['rtf_cpu']:7.1f} "
            f"{r['us_per_servo']:9.1f} "
            f"{1e3 * r['max_track_err_rad']:9.2f} {vid:>22s}"
        )
    goal = rows[0]["rtf"]
    print(
        f"\nsingle move without video: {goal:.1f}x real time (goal >= 20x): "
        f"{'OK' if goal >= 20 else 'BELOW GOAL'}"
    )
    for r in rows:
        if "frames" in r:
            print(
                f"{r['case']}: {r['wall_per_robot_s']:.2f} s wall per robot second "
                f"(render+encode {r['render_encode_ms_per_frame']:.0f} ms/frame)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
