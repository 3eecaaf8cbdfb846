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

Needs the ``draw`` extra (OpenCV, SciPy); ``import urctl`` alone stays numpy-only.
"""

from __future__ import annotations

from urctl.tasks.draw.errors import (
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
