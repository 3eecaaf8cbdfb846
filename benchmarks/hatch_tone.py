"""Tone by hatching (``draw --tone hatch``) against outlines (``--tone none``), issue 24.

On scikit-image's ``camera``, a synthetic horizontal grey gradient and the logo, each planned
on A4 with both tones, this reports:

* ink per grey level: pen-down length (mm) per mm^2 of paper in five equal grey bands of the
  image (0-50 darkest ... 204-255 lightest), the same measure as
  ``tests/test_draw_hatch.py::ink_per_band``; for hatching it must not fall as the grey
  darkens (bands the image hardly uses, under 1 % of its pixels, are left out), outlines
  follow edges, not tone;
* the plan time (s; budget 2 s for a hatched image);
* pen-up travel (mm) of urctl's order against ``vpype linesort --two-opt`` on the same strokes
  (``benchmarks/drawing.py``'s comparison);
* with ``--sim``: each plan drawn on the MuJoCo simulator (``urctl draw ... --backend sim``),
  the pen's contact trace's largest distance from the planned strokes
  (``max_path_deviation_m``; bound 0.5 mm), the strokes done and the collisions.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/hatch_tone.py [--sim] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from drawing import gradient, vpype_linesort
from urctl.errors import NoEdgesError
from urctl.tasks.draw import demo_images
from urctl.tasks.draw.order import pen_up_travel
from urctl.tasks.draw.plan import StrokeOptions, TraceOptions, plan_drawing

#: Five equal grey bands, darkest first.
BANDS = np.array([0, 51, 102, 153, 204, 256], dtype=float)
#: Spacing (mm) of the samples along a stroke that find its grey band.
STEP_MM = 0.25
HATCH_BUDGET_S = 2.0
SIM_BOUND_M = 0.5e-3


def pictures() -> dict[str, np.ndarray]:
    out = {"gradient": gradient(), "logo": demo_images.logo(512)}
    try:
        from skimage import data

        out["camera"] = data.camera()
    except ImportError:  # pragma: no cover - scikit-image is a dev dependency
        print("scikit-image missing: camera left out", file=sys.stderr)
    return out


def ink_per_band(strokes: list[np.ndarray], gray: np.ndarray, fit) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Pen-down mm per mm^2 of paper in each grey band of :data:`BANDS`."""
    ink = np.zeros(len(BANDS) - 1)
    h, w = gray.shape
    for s in strokes:
        for p, d in zip(s[:-1], np.diff(s, axis=0), strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(d) / STEP_MM)))
            pts = p + (np.arange(n)[:, None] + 0.5) / n * d
            px = np.floor(fit.to_pixels(pts) + 0.5).astype(int)
            ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            band = np.clip(np.searchsorted(BANDS, gray[px[ok, 1], px[ok, 0]], "right") - 1, 0, 4)
            np.add.at(ink, band, np.linalg.norm(d) / n)
    area = np.histogram(gray, bins=BANDS)[0] * fit.scale_mm_per_px**2
    return ink / np.maximum(area, 1e-12)


def plan_row(name: str, img: np.ndarray, tone: str) -> dict:
    try:
        plan_drawing(img, paper="a4", trace=TraceOptions(tone=tone))
    except NoEdgesError as exc:  # a smooth gradient has no outline to draw
        return {"image": name, "tone": tone, "strokes": 0, "no_plan": str(exc)}
    best = None
    for _ in range(3):
        plan = plan_drawing(img, paper="a4", trace=TraceOptions(tone=tone))
        if best is None or plan.plan_time_s < best.plan_time_s:
            best = plan
    plan = best
    gray = img if img.ndim == 2 else np.asarray(img.mean(axis=2), dtype=np.uint8)
    density = ink_per_band(plan.strokes, gray, plan.fit)
    used = np.histogram(gray, bins=BANDS)[0] > 0.01 * gray.size
    d = density[used]
    unordered = plan_drawing(
        img, paper="a4", trace=TraceOptions(tone=tone), strokes=StrokeOptions(optimize=False)
    )
    vp, _ = vpype_linesort(unordered.strokes)
    return {
        "image": name,
        "tone": tone,
        "strokes": len(plan.strokes),
        "plan_time_s": plan.plan_time_s,
        "ink_mm_per_mm2_dark_to_light": [round(float(x), 4) for x in density],
        "bands_used": used.tolist(),
        "ink_monotonic": bool(np.all(d[1:] <= d[:-1] * 1.10)),
        "pen_down_mm": plan.pen_down_length_mm,
        "pen_up_urctl_mm": pen_up_travel(plan.strokes),
        "pen_up_vpype_mm": pen_up_travel(vp),
    }


def sim_row(name: str, img: np.ndarray, tone: str, workdir: Path) -> dict:
    import imageio.v2 as imageio

    path = workdir / f"{name}.png"
    gray = img if img.ndim == 2 else np.asarray(img.mean(axis=2), dtype=np.uint8)
    imageio.imwrite(path, gray)
    out = workdir / f"{name}-{tone}"
    argv = ["draw", str(path), "--paper", "a4", "--tone", tone, "--backend", "sim"]
    t = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "urctl", *argv, "--out", str(out), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t
    if res.returncode != 0:
        return {"sim_error": (res.stderr or res.stdout).strip()[-300:], "sim_wall_s": wall}
    rep = json.loads((out / "report.json").read_text())
    return {
        "sim_success": rep["success"],
        "sim_strokes_done": rep["strokes_done"],
        "sim_max_path_deviation_mm": rep["max_path_deviation_m"] * 1000,
        "sim_collisions": rep["collisions"],
        "sim_robot_time_s": rep.get("total_duration_s"),
        "sim_wall_s": wall,
        "sim_compare": str(out / "compare.png"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim", action="store_true", help="also draw every plan on the simulator")
    ap.add_argument("--keep", default=None, help="folder for the sim runs (default: temporary)")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args()
    plan_drawing(demo_images.smiley(64))  # warm-up: first-call costs are not planning
    rows = []
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="hatch-tone-"))
    work.mkdir(parents=True, exist_ok=True)
    for name, img in pictures().items():
        for tone in ("none", "hatch"):
            row = plan_row(name, img, tone)
            if args.sim and "no_plan" not in row:
                row.update(sim_row(name, img, tone, work))
            rows.append(row)
            print(json.dumps(row), flush=True)
    print()
    head = f"{'image':9} {'tone':5} {'strokes':>7} {'plan s':>6} {'ink dark..light (mm/mm^2)':36}"
    head += f" {'mono':4} {'up/vpype':>8}"
    if args.sim:
        head += f" {'sim dev mm':>10} {'coll':>4}"
    print(head)
    bad = []
    for r in rows:
        if "no_plan" in r:
            print(f"{r['image']:9} {r['tone']:5} {0:7d}  nothing to draw: {r['no_plan']}")
            continue
        ink = " ".join(f"{x:.3f}" for x in r["ink_mm_per_mm2_dark_to_light"])
        ratio = r["pen_up_urctl_mm"] / max(r["pen_up_vpype_mm"], 1e-9)
        line = f"{r['image']:9} {r['tone']:5} {r['strokes']:7d} {r['plan_time_s']:6.2f} {ink:36}"
        line += f" {'yes' if r['ink_monotonic'] else 'no':4} {ratio:8.2f}"
        if args.sim:
            dev = r.get("sim_max_path_deviation_mm")
            line += f" {dev:10.2f} {r.get('sim_collisions')!s:>4}" if dev is not None else " error"
        print(line)
        if r["tone"] == "hatch":
            if not r["ink_monotonic"]:
                bad.append(f"{r['image']}: ink not monotonic")
            if r["plan_time_s"] > HATCH_BUDGET_S:
                bad.append(f"{r['image']}: plan {r['plan_time_s']:.2f} s")
            if ratio > 1.0:
                bad.append(f"{r['image']}: pen-up {ratio:.2f}x vpype")
            if args.sim and not (r.get("sim_max_path_deviation_mm", 1e9) <= SIM_BOUND_M * 1000):
                bad.append(f"{r['image']}: sim {r.get('sim_max_path_deviation_mm')} mm")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if bad:
        print("\nFAIL: " + "; ".join(bad))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
