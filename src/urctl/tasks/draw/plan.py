"""The drawing planner: an image or SVG in, ordered pen strokes on the paper out.

Stages (each a function of its own module): load and grayscale (:mod:`.image`), fit to the
paper, edges (:mod:`.edges`), tracing into polylines, merging, filtering and simplification
(:mod:`.strokes`), ordering (:mod:`.order`). Units: strokes are mm in the ``paper`` frame
(origin at the paper corner, x along the width, y along the height, z up); robot poses are
metres in the ``base`` frame, through ``T_base_paper`` (:mod:`.paper`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import (
    DrawingInputError,
    ImageDecodeError,
    ImageTooLargeError,
    NoEdgesError,
)
from urctl.tasks.draw.edges import (
    DEFAULT_BLUR_SIGMA_PX,
    centerlines,
    choose_trace_mode,
    detect_edges,
)
from urctl.tasks.draw.hatch import DEFAULT_DETAIL, DEFAULT_LEVELS, hatch_image, hatch_spacing_mm
from urctl.tasks.draw.image import (
    DEFAULT_MAX_SIDE_PX,
    MAX_IMAGE_PIXELS,
    PaperFit,
    fit_to_paper,
    load_image,
    resize_for_drawing,
    to_grayscale,
)
from urctl.tasks.draw.order import (
    StrokeOrder,
    improve_order,
    order_strokes,
    pen_up_travel,
    reloop_closed_strokes,
)
from urctl.tasks.draw.paper import PenWaypoint, check_margin, drawing_waypoints, paper_size_mm
from urctl.tasks.draw.render import (
    edges_on_paper,
    image_on_paper,
    render_strokes,
    render_strokes_png,
)
from urctl.tasks.draw.settings import TRACE_MODES
from urctl.tasks.draw.strokes import (
    drop_short_strokes,
    merge_strokes,
    simplify_strokes,
    stroke_lengths,
    trace_edges,
)
from urctl.tasks.draw.svg import FILLS, parse_svg, write_plan_svg

__all__ = [
    "DrawingPlan",
    "StrokeOptions",
    "TraceOptions",
    "load_strokes_json",
    "plan_drawing",
    "plan_strokes",
]

Stroke = NDArray[np.float64]

#: Default Douglas-Peucker tolerance (mm): well under a pen line's width.
DEFAULT_SIMPLIFY_TOL_MM = 0.2
#: Default distance (mm) under which stroke ends are joined.
DEFAULT_MERGE_TOL_MM = 0.5
#: Default shortest stroke kept (mm); shorter ones are edge noise a pen cannot show.
DEFAULT_MIN_STROKE_MM = 1.0
#: Default margin (mm) kept free on every side of the paper.
DEFAULT_MARGIN_MM = 10.0
#: Cap on the ordering's search (s): its iterated local search stops there (the order found
#: so far is kept), so a huge drawing still plans in bounded time.
DEFAULT_ORDER_TIME_LIMIT_S = 0.5
#: Share of the ordering time limit given to the first search (the rest re-orders after the
#: closed strokes are restarted).
ORDER_FIRST_SHARE = 0.8
#: How ``plan_drawing`` draws a raster's tones: ``none`` (outlines), ``hatch``.
TONES = ("none", "hatch")
#: Flattening tolerance for SVG curves (mm on the paper).
DEFAULT_CURVE_TOL_MM = 0.05


@dataclass
class DrawingPlan:
    """A planned drawing.

    ``strokes`` are ``(n, 2)`` polylines in mm in the paper frame, in drawing order (each in
    its drawing direction). ``pen_up_travel_mm`` is the sum of the distances from each stroke's
    end to the next stroke's start; ``pen_down_length_mm`` the total stroke length.
    ``input_order_travel_mm`` is the pen-up travel of the same strokes in the order tracing
    produced them (before ordering). ``plan_time_s`` is wall-clock seconds;
    ``stage_times_s`` has each stage's wall time and ``cpu_s``, the process CPU time.
    ``edges`` and ``fit`` (raster input only) let the input edge map be drawn on the paper
    for comparison; ``input_strokes`` (SVG input only) are its flattened paths in paper mm.
    ``trace_mode`` is how a raster was traced (``edges`` or ``centerline``, None for SVG)
    and ``trace_reason`` why (``--trace auto``); ``skipped`` says what of an SVG was not
    drawn and why (one line per kind of element).
    """

    strokes: list[Stroke]
    paper_mm: tuple[float, float]
    pen_down_length_mm: float
    pen_up_travel_mm: float
    plan_time_s: float
    source: str = ""
    input_order_travel_mm: float = float("nan")
    stage_times_s: dict[str, float] = field(default_factory=dict)
    fit: PaperFit | None = None
    edges: NDArray[np.bool_] | None = None
    input_strokes: list[Stroke] | None = None
    trace_mode: str | None = None
    trace_reason: str = ""
    skipped: list[str] = field(default_factory=list)
    #: the grey image as planned (raster input; after resizing), for ``compare.png``
    gray: NDArray[np.uint8] | None = None
    #: ``"hatch"`` (tone hatched, :mod:`.hatch`) or ``"none"`` (outlines only)
    tone: str = "none"
    #: grey levels of a hatched plan
    levels: int | None = None

    @property
    def stroke_count(self) -> int:
        """Number of strokes (pen-down polylines)."""
        return len(self.strokes)

    @property
    def point_count(self) -> int:
        """Total number of polyline points over all strokes."""
        return int(sum(len(s) for s in self.strokes))

    def summary(self) -> dict[str, Any]:
        """Plain numbers for reports: counts, lengths in mm and in metres, plan time (s)."""
        return {
            "strokes": self.stroke_count,
            "points": self.point_count,
            "paper_mm": list(self.paper_mm),
            "pen_down_length_mm": self.pen_down_length_mm,
            "pen_up_travel_mm": self.pen_up_travel_mm,
            "pen_down_length_m": self.pen_down_length_mm * 1e-3,
            "pen_up_travel_m": self.pen_up_travel_mm * 1e-3,
            "input_order_travel_mm": self.input_order_travel_mm,
            "plan_time_s": self.plan_time_s,
            "stage_times_s": dict(self.stage_times_s),
            "trace": self.trace_mode,
            "tone": self.tone,
            "levels": self.levels,
            "trace_reason": self.trace_reason or None,
            "skipped": list(self.skipped),
        }

    def strokes_json(self) -> dict[str, Any]:
        """The ``--strokes-out`` document: ``{"units": "mm", "paper": [w, h], "strokes": ...}``."""
        return {
            "units": "mm",
            "paper": [float(self.paper_mm[0]), float(self.paper_mm[1])],
            "strokes": [np.round(s, 4).tolist() for s in self.strokes],
        }

    def write_strokes_json(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`strokes_json` to ``path``; return the path."""
        p = Path(path)
        p.write_text(json.dumps(self.strokes_json(), separators=(",", ":")), encoding="utf-8")
        return p

    def write_svg(self, path: str | os.PathLike[str], show_travel: bool = True) -> Path:
        """Write ``plan.svg``: strokes dark, pen-up moves light, on the paper outline."""
        return write_plan_svg(self.strokes, self.paper_mm, path, show_travel=show_travel)

    def render(self, px_per_mm: float = 4.0) -> NDArray[np.uint8]:
        """Raster (uint8, white paper) of the strokes as seen from above."""
        return render_strokes(self.strokes, self.paper_mm, px_per_mm)

    def write_png(self, path: str | os.PathLike[str], px_per_mm: float = 4.0) -> NDArray[np.uint8]:
        """Write the raster of :meth:`render` as a PNG; return it."""
        return render_strokes_png(self.strokes, self.paper_mm, path, px_per_mm)

    def edges_raster(self, px_per_mm: float = 4.0) -> NDArray[np.uint8]:
        """The input edge map on the paper (raster input) or the unsimplified input paths."""
        if self.edges is not None and self.fit is not None:
            return edges_on_paper(self.edges, self.fit, px_per_mm)
        ref = self.input_strokes if self.input_strokes is not None else self.strokes
        return render_strokes(ref, self.paper_mm, px_per_mm)

    def compare_panels(self, px_per_mm: float = 4.0) -> list[tuple[str, NDArray[np.uint8]]]:
        """What ``compare.png`` shows before the drawn result: the input (the grey image on
        the paper for a raster, the input paths for an SVG) and the plan's strokes."""
        if self.gray is not None and self.fit is not None:
            first = ("image", image_on_paper(self.gray, self.fit, px_per_mm))
        else:
            first = ("input paths", self.edges_raster(px_per_mm))
        return [first, ("plan", self.render(px_per_mm))]

    def waypoints(
        self, T_base_paper: ArrayLike, lift_m: float = 0.01, tool_yaw_rad: float = 0.0
    ) -> list[PenWaypoint]:
        """TCP goals ``T_base_tcp`` (metres, base frame) of the whole drawing with pen lifts."""
        return drawing_waypoints(self.strokes, T_base_paper, lift_m, tool_yaw_rad)


def _is_svg(source: str | os.PathLike[str]) -> bool:
    p = Path(source)
    if p.suffix.lower() in (".svg", ".svgz"):
        return True
    try:
        with open(p, "rb") as f:
            head = f.read(512).lstrip()
    except OSError:
        return False
    return head.startswith(b"<?xml") or head.startswith(b"<svg")


@dataclass(frozen=True)
class StrokeOptions:
    """How strokes already in paper mm are cleaned and ordered (:func:`plan_strokes`).

    Attributes:
        simplify_tol_mm: Douglas-Peucker tolerance of each stroke (mm on the paper).
        merge_tol_mm: strokes whose ends are this close are joined (mm).
        min_stroke_mm: shorter strokes are dropped (mm).
        optimize: order the strokes (greedy + 2-opt/Or-opt + iterated local search).
        reloop: also restart closed strokes where cheapest.
        order_time_limit_s: caps the ordering search (None: no cap).
    """

    simplify_tol_mm: float = DEFAULT_SIMPLIFY_TOL_MM
    merge_tol_mm: float = DEFAULT_MERGE_TOL_MM
    min_stroke_mm: float = DEFAULT_MIN_STROKE_MM
    optimize: bool = True
    reloop: bool = True
    order_time_limit_s: float | None = DEFAULT_ORDER_TIME_LIMIT_S


@dataclass(frozen=True)
class TraceOptions:
    """How an image becomes strokes (:func:`plan_drawing`).

    Attributes:
        mode: ``"edges"`` (Canny outlines, for photos and silhouettes), ``"centerline"``
            (skeletons of dark lines, for line art: each line drawn once) or ``"auto"``
            (centre lines for line art, else edges:
            :func:`~urctl.tasks.draw.edges.choose_trace_mode`).
        canny_low, canny_high: override the automatic edge thresholds.
        blur_sigma_px: the blur before edge detection (px).
        max_side_px: the image is resized to at most this many pixels a side.
        max_pixels: larger inputs are refused.
        curve_tol_mm: an SVG's curves are flattened within this (mm on the paper).
        tone: ``"hatch"`` draws a raster's tones instead of its outlines: each of
            ``levels`` grey levels hatched at a density that follows its darkness,
            cross-hatched in the darks (:mod:`~urctl.tasks.draw.hatch`); ``"none"``
            traces outlines (``mode``).
        levels: grey levels of ``tone="hatch"``.
        detail: 0-1 (default 0.5), how fine: the hatch spacing and smoothing, or for
            outlines the blur before edge detection (0.5 keeps ``blur_sigma_px``).
        threshold: 0-255, the grey above which the paper stays white (hatch), the edge
            detector's upper threshold (``edges``; ``canny_high`` wins) or the darkness
            cut of ``centerline``.
        fill: an SVG's fills: ``"hatch"`` hatches every visible fill (at the spacing of
            ``detail``, by the shape's fill rule) and draws a fill-only shape's outline;
            ``"none"`` draws strokes only.
    """

    mode: str = "edges"
    canny_low: float | None = None
    canny_high: float | None = None
    blur_sigma_px: float = DEFAULT_BLUR_SIGMA_PX
    max_side_px: int = DEFAULT_MAX_SIDE_PX
    max_pixels: int = MAX_IMAGE_PIXELS
    curve_tol_mm: float = DEFAULT_CURVE_TOL_MM
    tone: str = "none"
    levels: int = DEFAULT_LEVELS
    detail: float | None = None
    threshold: float | None = None
    fill: str = "none"

    def __post_init__(self) -> None:
        if self.mode not in TRACE_MODES:
            raise DrawingInputError(
                f"unknown trace mode {self.mode!r}; use {', '.join(TRACE_MODES)}"
            )
        if self.tone not in TONES:
            raise DrawingInputError(f"unknown tone {self.tone!r}; use {', '.join(TONES)}")
        if self.fill not in FILLS:
            raise DrawingInputError(f"unknown fill {self.fill!r}; use {', '.join(FILLS)}")
        d, g = self.detail, self.threshold
        if d is not None and not (np.isfinite(d) and 0.0 <= d <= 1.0):
            raise DrawingInputError(f"--detail must be in [0, 1], got {d:g}")
        if g is not None and not (np.isfinite(g) and 0.0 < g <= 255.0):
            raise DrawingInputError(f"--threshold must be a grey level in (0, 255], got {g:g}")


def plan_strokes(
    strokes_mm: Sequence[ArrayLike],
    paper: str | tuple[float, float] = "a4",
    *,
    options: StrokeOptions | None = None,
    source: str = "<strokes>",
    _t0: float | None = None,
    _cpu0: float | None = None,
    _times: dict[str, float] | None = None,
) -> DrawingPlan:
    """Merge, filter, simplify and order strokes already in paper mm; return the plan
    (``options``: default :class:`StrokeOptions` without a time limit on the ordering)."""
    opt = options or StrokeOptions(order_time_limit_s=None)
    t0 = time.perf_counter() if _t0 is None else _t0
    cpu0 = time.process_time() if _cpu0 is None else _cpu0
    times = {} if _times is None else _times
    paper_mm = paper_size_mm(paper)
    for name, v in (
        ("simplify_tol_mm", opt.simplify_tol_mm),
        ("merge_tol_mm", opt.merge_tol_mm),
        ("min_stroke_mm", opt.min_stroke_mm),
    ):
        if not (np.isfinite(v) and v >= 0):
            raise DrawingInputError(f"{name}={v} must be a non-negative number of mm")
    strokes = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in strokes_mm]
    strokes = [s for s in strokes if len(s)]
    n_in = len(strokes)
    t = time.perf_counter()
    strokes = merge_strokes(strokes, opt.merge_tol_mm)
    strokes = drop_short_strokes(strokes, opt.min_stroke_mm)
    times["merge_s"] = time.perf_counter() - t
    if not strokes:
        raise NoEdgesError(
            f"all {n_in} strokes are shorter than {opt.min_stroke_mm:g} mm; lower min_stroke_mm "
            "or use a larger, higher-contrast image"
        )
    t = time.perf_counter()
    strokes = simplify_strokes(strokes, opt.simplify_tol_mm)
    times["simplify_s"] = time.perf_counter() - t
    input_travel = pen_up_travel(strokes)
    t = time.perf_counter()
    if opt.optimize:
        strokes = _ordered(strokes, opt.reloop, opt.order_time_limit_s)
    times["order_s"] = time.perf_counter() - t
    plan_time = time.perf_counter() - t0
    times["cpu_s"] = time.process_time() - cpu0
    return DrawingPlan(
        strokes=strokes,
        paper_mm=paper_mm,
        pen_down_length_mm=float(stroke_lengths(strokes).sum()),
        pen_up_travel_mm=pen_up_travel(strokes),
        plan_time_s=plan_time,
        source=source,
        input_order_travel_mm=input_travel,
        stage_times_s=times,
    )


def _ordered(strokes: list[Stroke], reloop: bool, limit: float | None) -> list[Stroke]:
    """The strokes in a short pen-up order within ``limit`` s (None: no cap); with
    ``reloop`` closed loops restart where cheapest, re-ordered with the new ends, once."""
    t = time.perf_counter()
    first_share = None if limit is None else ORDER_FIRST_SHARE * limit
    order = order_strokes(strokes, time_limit_s=first_share)
    strokes = order.apply(strokes)
    if reloop:
        strokes = reloop_closed_strokes(strokes)
        left = None if limit is None else limit - (time.perf_counter() - t)
        if left is None or left > 0:
            ident = StrokeOrder(np.arange(len(strokes)), np.zeros(len(strokes), dtype=bool))
            strokes = improve_order(strokes, ident, kicks=0, time_limit_s=left).apply(strokes)
            strokes = reloop_closed_strokes(strokes)
    return strokes


def plan_drawing(
    source: str | os.PathLike[str] | ArrayLike,
    *,
    paper: str | tuple[float, float] = "a4",
    margin_mm: float = DEFAULT_MARGIN_MM,
    trace: TraceOptions | None = None,
    strokes: StrokeOptions | None = None,
) -> DrawingPlan:
    """Plan a pen drawing of an image file (PNG/JPEG: its edges), an SVG file (its paths) or
    an image array, fitted inside ``margin_mm`` of the paper keeping the aspect ratio.

    ``paper`` is a name (``a4``, ``letter``, ...), ``"WxH"`` in mm or a (w, h) pair in mm.
    ``trace`` says how an image becomes strokes (:class:`TraceOptions`: outlines by
    ``mode``, or hatched tones), ``strokes`` how they are cleaned and ordered
    (:class:`StrokeOptions`). Lengths ``*_mm`` are on the paper.
    Raises a
    :class:`~urctl.errors.DrawingInputError` subclass for a missing, corrupt,
    blank, edge-less or huge input or a bad paper spec.
    """
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    times: dict[str, float] = {}
    paper_mm = paper_size_mm(paper)
    check_margin(paper_mm, margin_mm)
    tr = trace or TraceOptions()
    st = strokes or StrokeOptions()

    def finish(strokes: list[Stroke], name: str) -> DrawingPlan:
        return plan_strokes(
            strokes, paper_mm, options=st, source=name, _t0=t0, _cpu0=cpu0, _times=times
        )

    if isinstance(source, (str, os.PathLike)) and _is_svg(source):
        t = time.perf_counter()
        skipped: list[str] = []
        svg_strokes = _svg_strokes(source, paper_mm, margin_mm, tr, skipped)
        times["load_s"] = time.perf_counter() - t
        plan = finish(svg_strokes, str(source))
        plan.fit = None
        plan.input_strokes = svg_strokes
        plan.skipped = skipped
        return plan
    t = time.perf_counter()
    gray, name = _gray_image(source, tr)
    times["load_s"] = time.perf_counter() - t
    fit = fit_to_paper((gray.shape[1], gray.shape[0]), paper_mm, margin_mm)
    if tr.tone == "hatch":
        t = time.perf_counter()
        detail = DEFAULT_DETAIL if tr.detail is None else tr.detail
        hatched, _ = hatch_image(gray, fit, levels=tr.levels, detail=detail, white=tr.threshold)
        times["hatch_s"] = time.perf_counter() - t
        if not hatched:
            raise NoEdgesError(
                f"{name}: no grey darker than the white threshold to hatch; raise --threshold "
                "or use a darker image"
            )
        plan = finish(hatched, name)
        plan.fit, plan.gray, plan.tone, plan.levels = fit, gray, "hatch", int(tr.levels)
        plan.trace_mode = "hatch"
        return plan
    t = time.perf_counter()
    edges, mode, reason = _outlines(gray, tr)
    times["edges_s"] = time.perf_counter() - t
    t = time.perf_counter()
    outlined = [fit.to_paper(s) for s in trace_edges(edges)]
    times["trace_s"] = time.perf_counter() - t
    plan = finish(outlined, name)
    plan.fit = fit
    plan.edges = edges
    plan.gray = gray
    plan.trace_mode = mode
    plan.trace_reason = reason
    return plan


def _svg_strokes(
    source: str | os.PathLike[str],
    paper_mm: tuple[float, float],
    margin_mm: float,
    tr: TraceOptions,
    skipped: list[str],
) -> list[Stroke]:
    """An SVG file's paths (and with ``tr.fill`` its hatched fills) as strokes in paper mm,
    fitted inside the margin (what could not be drawn is appended to ``skipped``)."""
    raw = parse_svg(source, None, skipped=skipped, fill=tr.fill)
    if not raw:
        why = f" (skipped: {'; '.join(skipped)})" if skipped else ""
        raise NoEdgesError(
            f"SVG {str(source)!r} has no drawable shapes{why}; add stroked paths or lines"
        )
    allp = np.concatenate(raw, axis=0)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    size = np.maximum(hi - lo, 1e-9)
    fit = fit_to_paper((float(size[0]), float(size[1])), paper_mm, margin_mm)
    # parse again with the curve tolerance and the hatch spacing expressed in user units
    spacing_mm = hatch_spacing_mm(DEFAULT_DETAIL if tr.detail is None else tr.detail)
    raw = parse_svg(
        source,
        tr.curve_tol_mm / fit.scale_mm_per_px,
        fill=tr.fill,
        hatch_spacing=spacing_mm / fit.scale_mm_per_px,
    )
    s = fit.scale_mm_per_px
    return [
        np.column_stack(
            [fit.offset_x_mm + s * (r[:, 0] - lo[0]), fit.offset_y_mm + s * (hi[1] - r[:, 1])]
        )
        for r in raw
    ]


def _gray_image(source: str | os.PathLike[str] | ArrayLike, tr: TraceOptions) -> tuple[Any, str]:
    """The input as a grayscale image resized for drawing, and its name."""
    if isinstance(source, (str, os.PathLike)):
        gray = load_image(source, max_pixels=tr.max_pixels)
        name = str(source)
    else:
        arr = np.asarray(source)
        if arr.dtype == object:
            raise ImageDecodeError("<array>", "not a numeric image array")
        if arr.ndim >= 2 and arr.shape[0] * arr.shape[1] > tr.max_pixels:
            raise ImageTooLargeError("<array>", arr.shape[1], arr.shape[0], tr.max_pixels)
        gray = to_grayscale(arr)
        name = "<array>"
    return resize_for_drawing(gray, tr.max_side_px), name


def _outlines(gray: Any, tr: TraceOptions) -> tuple[Any, str, str]:
    """The image's lines to trace (an edge or skeleton raster), the trace mode used and why
    it was chosen (``auto``)."""
    mode, reason = tr.mode, ""
    if mode == "auto":
        mode, reason = choose_trace_mode(gray)
    blur = tr.blur_sigma_px
    if tr.detail is not None:  # 0.5 keeps the default blur; each 0.5 halves or doubles it
        blur = blur * 4.0 ** (0.5 - tr.detail)
    if mode == "centerline":
        return centerlines(gray, tr.threshold), mode, reason
    high = tr.canny_high if tr.canny_high is not None else tr.threshold
    return detect_edges(gray, tr.canny_low, high, blur), mode, reason


def load_strokes_json(path: str | os.PathLike[str]) -> tuple[list[Stroke], tuple[float, float]]:
    """Read a ``--strokes-out`` file back: (strokes in mm, paper (w, h) mm)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        if doc.get("units") != "mm":
            raise ValueError("units must be 'mm'")
        strokes = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in doc["strokes"]]
        paper = (float(doc["paper"][0]), float(doc["paper"][1]))
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise DrawingInputError(
            f"cannot read strokes file {str(path)!r} ({exc}); write it with --strokes-out"
        ) from None
    return strokes, paper
