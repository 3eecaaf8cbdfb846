"""Drawing an image with the robot: planning pen strokes on paper (mm) and their TCP goals.

Pipeline (each stage a function of its own module)::

    image.load_image / to_grayscale -> image.fit_to_paper -> edges.detect_edges (Canny) or
    edges.centerlines -> strokes.trace_edges -> strokes.merge_strokes -> drop_short_strokes
    -> strokes.simplify_strokes (Douglas-Peucker) -> order.order_strokes (k-d tree greedy,
    2-opt, Or-opt, iterated local search) -> order.reloop_closed_strokes
    svg.parse_svg replaces the first four stages for SVG input.

:func:`plan_drawing` runs it and returns a :class:`DrawingPlan` (strokes in mm in the paper
frame, in drawing order; writers for ``--strokes-out`` JSON, ``plan.svg`` and PNG renders).
:mod:`.paper` maps paper mm to ``T_base_tcp`` goals in metres through ``T_base_paper``.

Needs the ``draw`` extra (OpenCV, SciPy), loaded with the planner; ``import urctl`` alone
stays numpy-only.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from urctl.errors import (
        DrawingInputError,
        ImageDecodeError,
        ImageNotFoundError,
        ImageTooLargeError,
        NoEdgesError,
        PaperSpecError,
        SvgParseError,
    )
    from urctl.tasks.draw.paper import (
        PenWaypoint,
        T_base_paper_from_corner,
        T_base_paper_from_tcp,
        drawing_waypoints,
        paper_size_mm,
        paper_to_base,
        stroke_tcp_poses,
    )
    from urctl.tasks.draw.plan import DrawingPlan, load_strokes_json, plan_drawing, plan_strokes
    from urctl.tasks.draw.render import render_strokes_png, side_by_side
    from urctl.tasks.draw.strokes import distance_to_strokes

#: Where each name of the package lives; loaded on first use, so a light module of the
#: package (:mod:`.settings`, :mod:`.paper`) does not load OpenCV with it.
_HOMES = {
    "DrawingInputError": "urctl.errors",
    "DrawingPlan": "urctl.tasks.draw.plan",
    "ImageDecodeError": "urctl.errors",
    "ImageNotFoundError": "urctl.errors",
    "ImageTooLargeError": "urctl.errors",
    "NoEdgesError": "urctl.errors",
    "PaperSpecError": "urctl.errors",
    "PenWaypoint": "urctl.tasks.draw.paper",
    "SvgParseError": "urctl.errors",
    "T_base_paper_from_corner": "urctl.tasks.draw.paper",
    "T_base_paper_from_tcp": "urctl.tasks.draw.paper",
    "distance_to_strokes": "urctl.tasks.draw.strokes",
    "drawing_waypoints": "urctl.tasks.draw.paper",
    "load_strokes_json": "urctl.tasks.draw.plan",
    "paper_size_mm": "urctl.tasks.draw.paper",
    "paper_to_base": "urctl.tasks.draw.paper",
    "plan_drawing": "urctl.tasks.draw.plan",
    "plan_strokes": "urctl.tasks.draw.plan",
    "render_strokes_png": "urctl.tasks.draw.render",
    "side_by_side": "urctl.tasks.draw.render",
    "stroke_tcp_poses": "urctl.tasks.draw.paper",
}

__all__ = [
    "DrawingInputError",
    "DrawingPlan",
    "ImageDecodeError",
    "ImageNotFoundError",
    "ImageTooLargeError",
    "NoEdgesError",
    "PaperSpecError",
    "PenWaypoint",
    "SvgParseError",
    "T_base_paper_from_corner",
    "T_base_paper_from_tcp",
    "distance_to_strokes",
    "drawing_waypoints",
    "load_strokes_json",
    "paper_size_mm",
    "paper_to_base",
    "plan_drawing",
    "plan_strokes",
    "render_strokes_png",
    "side_by_side",
    "stroke_tcp_poses",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'urctl.tasks.draw' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)
