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
        worst_p = max(w["position_error_m"] for w in exact) if exact else None
        worst_r = max(w["rotation_error"] for w in exact) if exact else None
        rows.append(
            {
                "task": "pick-place",
                "method": method,
                "success": rep["success"],
                "max_position_error_m": worst_p,
                "max_rotation_error": worst_r,
                "max_pen_deviation_m": None,  # no pen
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
    """The demo's drawings: the smiley and the logo silhouette shipped with urctl."""
    try:
        import urctl.tasks.draw as draw_pkg
        from urctl.cli.draw import execute
        from urctl.tasks.draw import T_base_paper_from_tcp, plan_drawing
        from urctl.tasks.draw.run import DEFAULT_LIFT_M, DEFAULT_PEN_SPEED
        from urctl.tasks.draw.session import PlanState, default_corner
    except ImportError:  # without the draw extra the demo has no drawings
        return []
    from urctl.cli.common import RunOptions
    from urctl.reports.rundir import make_run_dir, write_json_atomic

    asset_dir = Path(draw_pkg.__file__).parent / "assets"
    assets = {name: asset_dir / f"{name}.png" for name in ("smiley", "logo")}
    if not all(p.is_file() for p in assets.values()):
        from urctl.tasks.draw.demo_images import write_assets

        assets = {p.stem: p for p in write_assets(root / "images")}
    rows = []
    for name, paper, method in (("smiley", "120x120", "ik"), ("logo", "150x150", "rr")):
        out = make_run_dir(str(root / f"draw-{name}"), "draw")
        wall0 = time.perf_counter()
        plan = plan_drawing(str(assets[name]), paper=paper, margin_mm=10.0, mode="auto")
        plan.write_svg(out / "plan.svg")
        T = T_base_paper_from_tcp(default_corner(plan.paper_mm))
        state = PlanState.from_plan(
            plan,
            T,
            str(assets[name]),
            method=method,
            model="ur5",
            backend=backend,
            pen_speed=DEFAULT_PEN_SPEED,
            lift=DEFAULT_LIFT_M,
            speed=0.5,
        )
        write_json_atomic(out / "plan.json", state.to_dict())
        opts = RunOptions(
            backend=backend, json=quiet, video=(str(out / "video.mp4") if video else None)
        )
        rep = execute(
            state,
            opts,
            out,
            first_stroke=0,
            edges_img=plan.edges_raster(4.0),
            show_progress=not quiet,
        )
        wall = time.perf_counter() - wall0
        dev = rep.get("max_path_deviation_m")
        rows.append(
            {
                "task": f"draw {name}",
                "method": method,
                "success": rep["success"],
                # a drawing has no waypoint errors: its accuracy is the pen's deviation
                "max_position_error_m": None,
                "max_rotation_error": None,
                "max_pen_deviation_m": dev,
                "object_final_error_m": None,
                "trace": plan.trace_mode,
                "collisions": rep["collisions"],
                "robot_time_s": rep["drawing_time_s"],
                "wall_time_s": wall,
                "max_joint_speed_ratio": rep["max_joint_speed_ratio"],
                "out": str(out),
                "message": rep["message"],
                "strokes": rep["strokes"],
            }
        )
        c.print(
            f"  draw {name} ({method}): {'ok' if rep['success'] else 'FAILED ' + rep['message']} "
            f"({rep['strokes']} strokes, {rep['drawing_time_s']:.1f} s robot time, {wall:.1f} s wall)"
        )
    return rows


def _finite(x: Any) -> bool:
    return x is not None and bool(np.isfinite(x))


def _table(rows: list[dict[str, Any]], backend: str) -> None:
    """The comparison table; a column that does not apply to a row (waypoint errors of a
    drawing, the pen of a pick-and-place) shows "-"."""
    from rich.table import Table

    t = Table(
        title=f"urctl demo on the {backend} backend (original project: 2-15 min per pick-and-place)",
        caption="worst pos./rot. err: at the pick-and-place waypoints; pen dev.: the drawn line's "
        "largest distance from the planned stroke",
    )
    for col in (
        "task",
        "scheme",
        "ok",
        "worst pos. err",
        "worst rot. err",
        "pen dev.",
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
            if _finite(r.get("max_position_error_m"))
            else "-",
            f"{r['max_rotation_error']:.1e}" if _finite(r.get("max_rotation_error")) else "-",
            f"{r['max_pen_deviation_m'] * 1000:.3f} mm"
            if _finite(r.get("max_pen_deviation_m"))
            else "-",
            f"{obj * 1000:.1f} mm" if obj is not None else "-",
            "-" if r["collisions"] is None else str(r["collisions"]),
            f"{r['robot_time_s']:.1f} s",
            f"{r['wall_time_s']:.1f} s",
        )
    console().print(t)
