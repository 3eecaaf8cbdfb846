"""``urctl demo``: the main job in one command.

Pick-and-place with each of the four schemes in the MuJoCo simulation (a real cube moved by a
real gripper), then drawings with the pen, each with its report, plots and video under
``runs/demo/``, and a comparison table at the end. Falls back to the kinematic backend (no
object, no video) when the ``sim`` extra is not installed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from urctl.cli.common import default_backend
from urctl.cli.output import console, print_json
from urctl.control.schemes import METHODS
from urctl.errors import DemoFailedError

#: The demo's frames (TCP in base, m / rad): a cube 45 cm in front-left, placed front-right,
#: gripper pointing straight down.
DEMO_START = np.array([-0.45, 0.25, 0.02, np.pi, 0.0, 0.0])
DEMO_TARGET = np.array([-0.40, -0.30, 0.02, np.pi, 0.0, 0.0])


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("demo", help="run the demo: pick-and-place with every scheme, and drawings")
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument(
        "--backend",
        default=None,
        metavar="sim|kinematic",
        help="default sim when installed, else kinematic",
    )
    p.add_argument("--no-video", action="store_true", help="skip the videos (faster)")
    p.add_argument("--no-draw", action="store_true", help="skip the drawings")
    p.add_argument("--methods", default=",".join(METHODS), help="schemes to run (default all four)")
    p.add_argument("--json", action="store_true", help="print only the JSON summary on stdout")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from urctl.cli.pick_place import run_one
    from urctl.control.schemes import check_method
    from urctl.models import model as get_model
    from urctl.reports.rundir import make_run_dir, write_json_atomic
    from urctl.se3 import pose_from_vector

    backend = args.backend or default_backend()
    from urctl.cli.common import check_choice

    check_choice(backend, ("sim", "kinematic"), "demo backend")
    methods = [check_method(m.strip()) for m in args.methods.split(",") if m.strip()]
    root = make_run_dir(args.out, "demo")
    video_ok = backend == "sim" and not args.no_video
    c = console(stderr=args.json)
    rows: list[dict[str, Any]] = []
    cfg = {
        "start": pose_from_vector(DEMO_START),
        "target": pose_from_vector(DEMO_TARGET),
        "tool": "gripper",
        "z_offset": 0.15,
        "home": get_model("ur5").home.copy(),
        "model": get_model("ur5"),
    }
    c.print(
        f"[bold]urctl demo[/]: pick-and-place with {', '.join(methods)} on the {backend} backend; "
        f"output in {root}/"
    )
    for method in methods:
        out = make_run_dir(str(root / f"pick-place-{method}"), "pick-place")
        ns = argparse.Namespace(backend=backend, host=None, speed=0.5, json=False, model="ur5")
        wall0 = time.perf_counter()
        rep = run_one(
            {**cfg, "method": method},
            ns,
            out,
            show_progress=not args.json,
            video=str(out / "video.mp4") if video_ok else None,
        )
        wall = time.perf_counter() - wall0
        # the exact waypoints (the raised ones are passed through on a blend)
        exact = [w for w in rep["waypoints"] if not w.get("pass_through")]
        worst_p = max(w["position_error_m"] for w in exact) if exact else np.nan
        worst_r = max(w["rotation_error"] for w in exact) if exact else np.nan
        rows.append(
            {
                "task": "pick-place",
                "method": method,
                "success": rep["success"],
                "max_position_error_m": worst_p,
                "max_rotation_error": worst_r,
                "object_final_error_m": rep["object_final_error_m"],
                "collisions": rep["collisions"],
                "robot_time_s": rep["total_duration_s"],
                "wall_time_s": wall,
                "max_joint_speed_ratio": rep["max_joint_speed_ratio"],
                "out": str(out),
                "message": rep["message"],
            }
        )
        c.print(
            f"  pick-place {method}: {'ok' if rep['success'] else 'FAILED ' + rep['message']} "
            f"({rep['total_duration_s']:.1f} s robot time, {wall:.1f} s wall)"
        )
    if not args.no_draw:
        rows.extend(_drawings(root, backend, video_ok, args.json, c))
    summary = {
        "backend": backend,
        "out": str(root),
        "runs": rows,
        "success": all(r["success"] for r in rows),
    }
    write_json_atomic(Path(root) / "summary.json", summary)
    if args.json:
        print_json(summary)
    else:
        _table(rows, backend)
    if not summary["success"]:
        raise DemoFailedError(str(root))
    return 0


def _drawings(root: Path, backend: str, video: bool, quiet: bool, c: Any) -> list[dict[str, Any]]:
    try:
        from urctl.cli.draw import demo_drawings
    except ImportError:
        return []
    return demo_drawings(root, backend, video, quiet, c)


def _table(rows: list[dict[str, Any]], backend: str) -> None:
    from rich.table import Table

    t = Table(
        title=f"urctl demo on the {backend} backend (original project: 2-15 min per pick-and-place)"
    )
    for col in (
        "task",
        "scheme",
        "ok",
        "worst pos. err",
        "worst rot. err",
        "object err",
        "collisions",
        "robot time",
        "wall time",
    ):
        t.add_column(col, justify="right" if col not in ("task", "scheme") else "left")
    for r in rows:
        obj = r.get("object_final_error_m")
        t.add_row(
            r["task"],
            r["method"],
            "[green]yes[/]" if r["success"] else "[red]no[/]",
            f"{r['max_position_error_m'] * 1000:.3f} mm"
            if np.isfinite(r["max_position_error_m"])
            else "-",
            f"{r['max_rotation_error']:.1e}" if np.isfinite(r["max_rotation_error"]) else "-",
            f"{obj * 1000:.1f} mm" if obj is not None else "-",
            str(r["collisions"]),
            f"{r['robot_time_s']:.1f} s",
            f"{r['wall_time_s']:.1f} s",
        )
    console().print(t)
