"""Drawing an image with the robot: planning pen strokes on paper (mm) and their TCP goals.

Needs the ``draw`` extra (OpenCV, SciPy); importing this package alone needs only numpy.
Main entry: :func:`plan_drawing` -> :class:`DrawingPlan`.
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
