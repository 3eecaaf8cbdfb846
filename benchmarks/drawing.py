"""Drawing planner benchmark: pen-up travel and planning time per image.

Compares, on the same strokes (after tracing, merging, filtering and simplification):

* ``input``: the order tracing produced (no ordering);
* ``urctl``: greedy nearest-end (k-d tree) + 2-opt/Or-opt local search + iterated local
  search (this project's ``order_strokes``), on exactly the strokes vpype gets;
* ``+reloop``: the full plan's travel, which also restarts closed strokes where cheapest
  (a freedom vpype's linesort does not use, so it is reported apart);
* ``vpype``: ``vpype linesort --two-opt`` through vpype's Python API (vpype_cli.execute);
* ``orig``: the original course project's approach on a small image: every edge pixel a
  point, greedy nearest pixel by comparing with all remaining pixels (O(n^2)), a pen lift
  wherever consecutive pixels are more than 3 px apart.

Hatched tone (``--tone hatch``, rows ``*_hatch``): the same comparison on the hatch lines of
scikit-image's camera, a synthetic gradient, the logo and the synthetic photo; their plan time
budget is 2 s (``HATCH_BUDGET_S``).

Pen-up travel is computed by one function for all (sum of distances from each stroke's end
to the next stroke's start, mm). Images: the generated assets (synthetic photo, logo, line
art, smiley) plus scikit-image's bundled CC0/public-domain photos (camera, astronaut,
coffee) when scikit-image is installed (nothing is downloaded).

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/drawing.py [--json] [--only hatch]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from urctl.tasks.draw import demo_images
from urctl.tasks.draw._deps import cv2 as _cv2
from urctl.tasks.draw.order import order_strokes, pen_up_travel
from urctl.tasks.draw.plan import StrokeOptions, TraceOptions, plan_drawing

ORIGINAL_JUMP_PX = 3.0  # the original project's pen-lift threshold
ORIGINAL_ON = ("smiley_256", "photo_synth_512")  # O(n^2): small edge maps only
#: Plan-time budget of a hatched 512 px image (s): the issue's bound.
HATCH_BUDGET_S = 2.0


def gradient(width: int = 512, height: int = 256) -> np.ndarray:
    """A left-to-right grey ramp, black to white (uint8)."""
    return np.tile(np.linspace(0, 255, width).astype(np.uint8), (height, 1))


def images() -> dict[str, tuple[np.ndarray, dict]]:
    """Benchmark images (grayscale uint8) and extra plan_drawing options, by name."""
    cv2 = _cv2()
    out = {
        "photo_synth_512": (demo_images.photo(512), {}),
        "logo_512": (demo_images.logo(512), {}),
        "line_art_512": (demo_images.line_art(512), {}),
        "line_art_ctr_512": (demo_images.line_art(512), {"mode": "centerline"}),
        "smiley_256": (demo_images.smiley(256), {}),
        "gradient_hatch": (gradient(), {"tone": "hatch"}),
        "logo_hatch": (demo_images.logo(512), {"tone": "hatch"}),
        "photo_hatch": (demo_images.photo(512), {"tone": "hatch"}),
    }
    try:
        import skimage.data

        d = Path(os.path.dirname(skimage.data.__file__))
        for name, fname, opts in (
            ("camera_512", "camera.png", {}),
            ("camera_dense_512", "camera.png", {"canny_high": 60.0}),  # low threshold: detail
            ("astronaut_512", "astronaut.png", {}),
            ("coffee_400x600", "coffee.png", {}),
            ("camera_hatch", "camera.png", {"tone": "hatch"}),
        ):
            if (d / fname).is_file():
                out[name] = (cv2.imread(str(d / fname), cv2.IMREAD_GRAYSCALE), opts)
    except ImportError:
        print("(scikit-image not installed: skipping its sample photos)", file=sys.stderr)
    return out


def vpype_linesort(strokes: list[np.ndarray]) -> tuple[list[np.ndarray], float]:
    """Order strokes with ``vpype linesort --two-opt``; returns (strokes, seconds)."""
    import vpype as vp
    import vpype_cli

    lc = vp.LineCollection([s[:, 0] + 1j * s[:, 1] for s in strokes])
    doc = vp.Document()
    doc.add(lc, 1)
    t = time.perf_counter()
    doc = vpype_cli.execute("linesort --two-opt", doc)
    dt = time.perf_counter() - t
    lines = doc.layers[1]
    return [np.column_stack([ln.real, ln.imag]) for ln in lines], dt


def original_order(edges: np.ndarray, mm_per_px: float) -> tuple[float, int, float, float]:
    """Original project's ordering of edge pixels.

    Returns (pen-up travel mm, pen lifts, seconds, off-edge pen-down mm): jumps of more than
    one pixel step (sqrt 2) but at most 3 px are drawn with the pen down although no edge is
    there; their length is the last number.
    """
    rows, cols = np.nonzero(edges)
    pts = np.column_stack([cols, rows]).astype(np.float64)
    n = len(pts)
    t = time.perf_counter()
    remaining = np.ones(n, dtype=bool)
    order = np.empty(n, dtype=np.int64)
    cur = 0
    remaining[0] = False
    order[0] = 0
    for k in range(1, n):
        d = np.linalg.norm(pts - pts[cur], axis=1)  # compare with every pixel, as it did
        d[~remaining] = np.inf
        cur = int(np.argmin(d))
        remaining[cur] = False
        order[k] = cur
    dt = time.perf_counter() - t
    jumps = np.linalg.norm(np.diff(pts[order], axis=0), axis=1)
    lift = jumps > ORIGINAL_JUMP_PX
    false_down = (jumps > np.sqrt(2) + 1e-9) & ~lift
    return (
        float(jumps[lift].sum() * mm_per_px),
        int(lift.sum()),
        dt,
        float(jumps[false_down].sum() * mm_per_px),
    )


def run(repeats: int = 3, only: str | None = None) -> list[dict]:
    rows = []
    plan_drawing(demo_images.smiley(64))  # warm-up (first-call costs)
    for name, (img, opts) in images().items():
        if only and only not in name:
            continue
        best_plan = None
        for _ in range(repeats):
            plan = plan_drawing(img, paper="a4", trace=TraceOptions(**opts))
            if best_plan is None or plan.plan_time_s < best_plan.plan_time_s:
                best_plan = plan
        plan = best_plan
        unordered = plan_drawing(
            img, paper="a4", trace=TraceOptions(**opts), strokes=StrokeOptions(optimize=False)
        )
        strokes = unordered.strokes
        t = time.perf_counter()
        ours = order_strokes(strokes).apply(strokes)
        t_ours = time.perf_counter() - t
        vp_strokes, t_vp = vpype_linesort(strokes)
        assert len(vp_strokes) == len(strokes)
        row = {
            "image": name,
            "default_options": not opts,
            "size_px": [int(img.shape[1]), int(img.shape[0])],
            "strokes": len(strokes),
            "points": int(sum(len(s) for s in strokes)),
            "plan_time_s": plan.plan_time_s,
            "stage_times_s": plan.stage_times_s,
            "travel_input_mm": pen_up_travel(strokes),
            "travel_urctl_mm": pen_up_travel(ours),
            "travel_vpype_mm": pen_up_travel(vp_strokes),
            "order_time_urctl_s": t_ours,
            "order_time_vpype_s": t_vp,
            "plan_travel_mm": plan.pen_up_travel_mm,
        }
        if name in ORIGINAL_ON and plan.edges is not None and plan.fit is not None:
            travel, lifts, t_orig, false_mm = original_order(plan.edges, plan.fit.scale_mm_per_px)
            row.update(
                travel_orig_mm=travel,
                lifts_orig=lifts,
                order_time_orig_s=t_orig,
                edge_pixels=int(plan.edges.sum()),
                off_edge_orig_mm=false_mm,
            )
        rows.append(row)
    return rows


def print_table(rows: list[dict]) -> None:
    hdr = (
        f"{'image':<16} {'strokes':>7} {'points':>7} {'input mm':>10} {'vpype mm':>10} "
        f"{'urctl mm':>10} {'+reloop':>9} {'urctl/vpype':>11} {'urctl/input':>11} "
        f"{'t_vpype s':>9} "
        f"{'t_order s':>9} {'t_plan s':>8} {'cpu s':>6}"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(
            f"{r['image']:<16} {r['strokes']:>7} {r['points']:>7} {r['travel_input_mm']:>10.1f} "
            f"{r['travel_vpype_mm']:>10.1f} {r['travel_urctl_mm']:>10.1f} "
            f"{r['plan_travel_mm']:>9.1f} "
            f"{r['travel_urctl_mm'] / max(r['travel_vpype_mm'], 1e-9):>11.3f} "
            f"{r['travel_urctl_mm'] / max(r['travel_input_mm'], 1e-9):>11.3f} "
            f"{r['order_time_vpype_s']:>9.3f} {r['order_time_urctl_s']:>9.3f} "
            f"{r['plan_time_s']:>8.3f} {r['stage_times_s']['cpu_s']:>6.3f}"
        )
    for r in rows:
        if "travel_orig_mm" in r:
            print(
                f"\noriginal project's per-pixel greedy on {r['image']} ({r['edge_pixels']} edge "
                f"px = waypoints): pen-up travel {r['travel_orig_mm']:.1f} mm over "
                f"{r['lifts_orig']} lifts, {r['off_edge_orig_mm']:.1f} mm drawn pen-down off "
                f"the edges, ordering {r['order_time_orig_s']:.3f} s\n  urctl: "
                f"{r['travel_urctl_mm']:.1f} mm over {r['strokes'] - 1} lifts "
                f"({r['plan_travel_mm']:.1f} mm with reloop), {r['points']} waypoints, "
                f"pen-down joins only over gaps <= 0.5 mm, whole plan {r['plan_time_s']:.3f} s"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--repeats", type=int, default=3, help="plans per image (best time kept)")
    ap.add_argument("--only", default=None, help="only the images whose name contains this")
    args = ap.parse_args()
    if hasattr(os, "getloadavg"):
        print(
            f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs "
            "(wall times inflate when the machine is busy; 'cpu s' is process CPU time)"
        )
    rows = run(args.repeats, args.only)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print_table(rows)
    worse = [
        r["image"]
        for r in rows
        if max(r["travel_urctl_mm"], r["plan_travel_mm"]) > r["travel_vpype_mm"] + 1e-6
    ]
    # The 1 s budget is for 512x512 photos at default settings; the dense variant is a stress
    # case (5-7x the strokes) reported for scaling only.
    slow = [
        r["image"]
        for r in rows
        if r["image"].startswith(("photo", "camera_512", "astro"))
        and r["size_px"] == [512, 512]
        and r["default_options"]
        and r["plan_time_s"] > 1.0
    ]
    slow_hatch = [
        r["image"]
        for r in rows
        if r["image"].endswith("_hatch") and r["plan_time_s"] > HATCH_BUDGET_S
    ]
    if slow_hatch:
        print(f"\nFAIL: hatched planning over {HATCH_BUDGET_S:g} s on {slow_hatch}")
    if worse:
        print(f"\nFAIL: pen-up travel worse than vpype on {worse}")
    if slow:
        print(f"\nFAIL: 512x512 planning over 1 s on {slow}")
    return 1 if worse or slow or slow_hatch else 0


if __name__ == "__main__":
    sys.exit(main())
