"""Exported programs run on the controller emulator's simulated arm, against the streamed
run of the same plan (urctl's own loop on the same simulation): a pick-and-place and a
drawing (the smiley, or ``--image camera`` for scikit-image's camera).

    PYTHONPATH=src python benchmarks/urscript_export.py [--host 127.0.0.9] [--json]
        [--only pick|draw] [--image smiley|camera]

Pick-and-place: robot time of the cycle, the cube's final distance from the target (its
centre, m), the arm's contacts with anything but the cube (MuJoCo), the blends written
with the TCP's closest approach to each waypoint. Drawing: robot time, the pen's inked
trace's largest distance from the plan's strokes (m), contacts. The programs run in real
time (the controller paces its loop by the wall clock).
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time
from typing import Any

import numpy as np

START = [-0.45, 0.25, 0.02, 3.14159, 0.0, 0.0]
TARGET = [-0.40, -0.30, 0.02, 3.14159, 0.0, 0.0]


def streamed(task: Any, m: Any) -> dict[str, Any]:
    from urctl.backends.sim import SimRobot
    from urctl.tasks.pick_place import run_pick_place

    with SimRobot(m, q0=task.home, control_rate_hz=m.control_rate_hz, tool=task.tool) as robot:
        rep = run_pick_place(robot, task, "ik")
        return {
            "cycle_s": rep.total_duration_s,
            "cube_error_m": rep.object_final_error_m,
            "collisions": rep.collisions,
            "success": rep.success,
        }


def on_controller(text: str, m: Any, host: str) -> dict[str, Any]:
    from urctl.controller import Cell, Serving, build_controller

    ctl = build_controller(
        Cell(m.name, "sim", tool="gripper", cube=START), Serving(host=host, control_port=0)
    )
    ctl.start()
    try:
        with socket.create_connection((host, 30002), timeout=5.0) as s:
            s.sendall(text.encode())
        deadline = time.monotonic() + 5.0
        while ctl.script.program is None and time.monotonic() < deadline:
            time.sleep(0.01)
        prog = ctl.script.program
        if prog is None:
            raise RuntimeError("the program did not start")
        while prog.running and time.monotonic() < deadline + 60.0:
            time.sleep(0.05)
        time.sleep(0.3)  # the cube settles
        with ctl.state.lock:
            T = ctl.robot.object_pose("cube")
            coll = ctl.robot.collisions()
        err = float(np.linalg.norm(T[:3, 3] - np.array(TARGET[:3])))
        return {
            "cycle_s": prog.time,
            "cube_error_m": err,
            "collisions": int(coll["total"]),
            "collision_detail": coll,
            "error": None if prog.error is None else str(prog.error),
            "loop_slips": ctl.slips,
        }
    finally:
        ctl.close()


def _run_parts(ctl: Any, host: str, parts: list[str]) -> tuple[float, str | None]:
    """Send each part when the previous one has ended; the parts' robot time summed."""
    total = 0.0
    for text in parts:
        before = ctl.script.program
        with socket.create_connection((host, 30002), timeout=5.0) as s:
            s.sendall(text.encode())
        deadline = time.monotonic() + 10.0
        while ctl.script.program is before and time.monotonic() < deadline:
            time.sleep(0.005)
        prog = ctl.script.program
        if prog is None or prog is before:
            return total, "a part did not start"
        while prog.running:
            time.sleep(0.01)
        total += prog.time
        if prog.error is not None:
            return total, str(prog.error)
    return total, None


def drawing(image: str, host: str) -> dict[str, Any]:
    from urctl.backends.sim import SimRobot
    from urctl.controller import Cell, Serving, build_controller
    from urctl.export.draw import export_drawing, trace_to_plan_m
    from urctl.models import model
    from urctl.se3 import pose_to_vector
    from urctl.tasks.draw import T_base_paper_from_tcp, plan_drawing
    from urctl.tasks.draw.run import run_drawing
    from urctl.tasks.draw.session import default_corner
    from urctl.tools import PEN

    m = model("ur5e")
    if image == "camera":
        import skimage.data

        source: Any = skimage.data.camera()
    else:
        source = "src/urctl/tasks/draw/assets/smiley.png"
    plan = plan_drawing(source, paper="a4", margin_mm=10.0)
    T = T_base_paper_from_tcp(default_corner(plan.paper_mm))
    w, h = plan.paper_mm[0] / 1000.0, plan.paper_mm[1] / 1000.0
    result, ideal = export_drawing(plan.strokes, T, m)
    with SimRobot(m, q0=m.home, control_rate_hz=m.control_rate_hz, tool=PEN) as robot:
        robot.add_paper(T, w, h)
        rep = run_drawing(robot, plan.strokes, T, "ik")
        d = trace_to_plan_m(robot.pen_trace().points, plan.strokes)
        ref = {
            "cycle_s": rep.drawing_time_s,
            "pen_from_plan_max_m": float(d.max()) if len(d) else None,
            "collisions": rep.collisions,
            "success": rep.success,
        }
    ctl = build_controller(
        Cell(m.name, "sim", tool="pen", paper=(pose_to_vector(T).tolist(), w, h)),
        Serving(host=host, control_port=0),
    )
    ctl.start()
    try:
        cycle, error = _run_parts(ctl, host, result.parts)
        with ctl.state.lock:
            tr = ctl.robot.pen_trace()
            coll = ctl.robot.collisions()
    finally:
        ctl.close()
    d = trace_to_plan_m(tr.points, plan.strokes)
    ran = {
        "cycle_s": cycle,
        "pen_from_plan_max_m": float(d.max()) if len(d) else None,
        "pen_from_plan_p99_m": float(np.percentile(d, 99)) if len(d) else None,
        "collisions": int(coll["total"]),
        "collision_detail": coll,
        "error": error,
        "parts": len(result.parts),
        "moves": sum(1 for it in result.items if it.kind.startswith("move")),
        "loop_slips": ctl.slips,
    }
    return {
        "image": image,
        "plan_ideal_arm_s": ideal.drawing_time_s,
        "program_interpreter_s": result.duration_s,
        "streamed_sim": ref,
        "program_on_controller_sim": ran,
        "cycle_ratio": cycle / ref["cycle_s"],
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", default="127.0.0.9")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--only", choices=("pick", "draw"), default=None)
    ap.add_argument("--image", choices=("smiley", "camera"), default="smiley")
    args = ap.parse_args()
    if args.only == "draw":
        out_d = drawing(args.image, args.host)
        print(json.dumps(out_d, indent=1, default=str))
        return 0
    from urctl.export.pick_place import export_pick_place
    from urctl.models import model
    from urctl.se3 import pose_from_vector
    from urctl.tasks.pick_place import PickPlaceTask

    m = model("ur5e")
    task = PickPlaceTask(
        start=pose_from_vector(START), target=pose_from_vector(TARGET), home=m.home.copy()
    )
    result, plan = export_pick_place(task, m, "ik")
    ref = streamed(task, m)
    ran = on_controller(result.text, m, args.host)
    out = {
        "plan_ideal_arm_s": plan.total_duration_s,
        "program_interpreter_s": result.duration_s,
        "streamed_sim": ref,
        "program_on_controller_sim": ran,
        "cycle_ratio": ran["cycle_s"] / ref["cycle_s"],
        "blends": result.blends,
        "min_clearance_m": result.min_clearance_m,
    }
    if args.json:
        print(json.dumps(out, indent=1, default=str))
    else:
        print(f"streamed on sim: {ref}")
        print(f"program on controller (sim): {ran}")
        print(f"cycle ratio program/streamed: {out['cycle_ratio']:.3f}")
        for b in result.blends:
            print(b)
    return 0


if __name__ == "__main__":
    sys.exit(main())
