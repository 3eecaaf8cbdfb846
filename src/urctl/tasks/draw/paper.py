"""Paper sizes and the mapping from the paper frame (mm) to the robot base frame (metres).

Frames:

* ``paper``: origin at the paper's corner, x along its width, y along its height, z up out of
  the paper (right-handed). Planner coordinates are mm in this frame's xy plane.
* ``base``: the UR controller's base frame. ``T_base_paper`` is the pose of the paper frame in
  it, in metres, usually from the corner pose vector ``[x, y, z, rx, ry, rz]``.
* ``tcp``: the pen tip. Its z axis points *into* the paper while drawing, so the drawing
  orientation is ``R_paper_tcp = diag(1, -1, -1)`` (a half turn about paper x), optionally
  turned about the pen axis by a yaw angle.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import PaperSpecError
from urctl.se3 import as_pose, inverse

__all__ = [
    "PAPER_SIZES_MM",
    "R_PAPER_TCP_DOWN",
    "PenWaypoint",
    "T_base_paper_from_corner",
    "T_base_paper_from_tcp",
    "base_to_paper",
    "drawing_waypoints",
    "paper_size_mm",
    "paper_to_base",
    "stroke_tcp_poses",
]

Array = NDArray[np.float64]

#: Named paper sizes, (width, height) in mm, portrait.
PAPER_SIZES_MM: dict[str, tuple[float, float]] = {
    "a3": (297.0, 420.0),
    "a4": (210.0, 297.0),
    "a5": (148.0, 210.0),
    "letter": (215.9, 279.4),
    "legal": (215.9, 355.6),
}

#: Largest paper side accepted (mm); a UR arm reaches ~0.85-1.3 m, so 2 m is surely a typo.
MAX_PAPER_SIDE_MM = 2000.0

#: Rotation of the drawing TCP in the paper frame: tool x = paper x, tool z = -paper z.
R_PAPER_TCP_DOWN = np.diag([1.0, -1.0, -1.0])

_WXH = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*[x×X*]\s*([0-9]*\.?[0-9]+)\s*(mm)?\s*$")


def paper_size_mm(spec: str | tuple[float, float] | list[float]) -> tuple[float, float]:
    """Paper (width, height) in mm from a name (``a4``, ``letter``, ...; ``a4-landscape`` or
    ``a4-l`` swaps the sides), ``"WxH"`` or a pair.

    Raises :class:`PaperSpecError` for unknown names, non-positive, non-finite or absurd sizes.
    """
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in PAPER_SIZES_MM:
            return PAPER_SIZES_MM[key]
        for suffix in ("-landscape", " landscape", "-l"):
            base = key.removesuffix(suffix)
            if base != key and base in PAPER_SIZES_MM:
                w0, h0 = PAPER_SIZES_MM[base]
                return (h0, w0)
        m = _WXH.match(key)
        if not m:
            names = ", ".join(PAPER_SIZES_MM)
            raise PaperSpecError(
                f"unknown paper {spec!r}; use one of {names} (add -landscape to turn it) or a "
                "size in mm like 200x150"
            )
        w, h = float(m.group(1)), float(m.group(2))
    else:
        try:
            w, h = (float(v) for v in spec)
        except (TypeError, ValueError):
            raise PaperSpecError(
                f"paper size {spec!r} must be two numbers (width, height) in mm"
            ) from None
    if not (math.isfinite(w) and math.isfinite(h)) or w <= 0 or h <= 0:
        raise PaperSpecError(f"paper size {w}x{h} mm must be positive and finite")
    if max(w, h) > MAX_PAPER_SIDE_MM:
        raise PaperSpecError(
            f"paper size {w}x{h} mm is over {MAX_PAPER_SIDE_MM:.0f} mm a side; give it in mm"
        )
    return (w, h)


def check_margin(paper_mm: tuple[float, float], margin_mm: float) -> float:
    """Validate a margin (mm) against the paper; return it as float."""
    margin = float(margin_mm)
    if not math.isfinite(margin) or margin < 0:
        raise PaperSpecError(f"margin {margin_mm} mm must be a non-negative number")
    if 2 * margin >= min(paper_mm):
        raise PaperSpecError(
            f"margin {margin:g} mm leaves no room on {paper_mm[0]:g}x{paper_mm[1]:g} mm paper; "
            f"use less than {min(paper_mm) / 2:g} mm"
        )
    return margin


def T_base_paper_from_corner(corner: ArrayLike) -> Array:
    """Pose ``T_base_paper`` (4x4, metres) of the paper frame from its UR pose vector or matrix.

    ``corner`` is ``[x, y, z, rx, ry, rz]`` of the *paper* frame (z up out of the paper) in the
    base frame, or a 4x4 matrix. If you recorded the pen's TCP pose touching the corner use
    :func:`T_base_paper_from_tcp` instead.
    """
    return as_pose(corner, "paper corner pose")


def T_base_paper_from_tcp(T_base_tcp_at_corner: ArrayLike) -> Array:
    """Paper frame from the TCP pose recorded with the pen on the paper's corner.

    The recorded TCP has z into the paper and x along the paper's width; the paper frame is
    that pose turned half a turn about its x axis (so z points up out of the paper).
    """
    T = as_pose(T_base_tcp_at_corner, "TCP pose at the paper corner")
    out = T.copy()
    out[..., :3, :3] = T[..., :3, :3] @ R_PAPER_TCP_DOWN.T
    return out


def _points3_m(points_mm: ArrayLike, z_m: float | ArrayLike = 0.0) -> Array:
    p = np.asarray(points_mm, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise PaperSpecError(f"paper points must have shape (n, 2) or (n, 3) in mm, got {p.shape}")
    out = np.zeros((p.shape[0], 3))
    out[:, :2] = p[:, :2] * 1e-3
    out[:, 2] = (p[:, 2] * 1e-3 if p.shape[1] == 3 else 0.0) + np.asarray(z_m, dtype=np.float64)
    return out


def paper_to_base(points_mm: ArrayLike, T_base_paper: ArrayLike, z_m: float = 0.0) -> Array:
    """Points ``(n, 2|3)`` in mm in the paper frame -> ``(n, 3)`` metres in the base frame.

    ``z_m`` (metres) is added along paper z (up out of the paper), e.g. a lift height.
    """
    T = as_pose(T_base_paper, "T_base_paper")
    p = _points3_m(points_mm, z_m)
    return p @ T[:3, :3].T + T[:3, 3]


def base_to_paper(points_base_m: ArrayLike, T_base_paper: ArrayLike) -> Array:
    """Inverse of :func:`paper_to_base`: base-frame points (metres) -> ``(n, 3)`` paper mm."""
    T_paper_base = inverse(as_pose(T_base_paper, "T_base_paper"))
    p = np.asarray(points_base_m, dtype=np.float64).reshape(-1, 3)
    return (p @ T_paper_base[:3, :3].T + T_paper_base[:3, 3]) * 1e3


def _R_paper_tcp(yaw_rad: float) -> Array:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R_PAPER_TCP_DOWN @ Rz


def stroke_tcp_poses(
    stroke_mm: ArrayLike,
    T_base_paper: ArrayLike,
    z_m: float = 0.0,
    tool_yaw_rad: float = 0.0,
) -> Array:
    """TCP goal poses ``T_base_tcp`` ``(n, 4, 4)`` (metres) for a stroke's points (mm, paper).

    The pen tip sits at each point, ``z_m`` metres above the paper (0 = touching); the tool z
    axis points into the paper; ``tool_yaw_rad`` turns the tool about the pen axis.
    """
    T = as_pose(T_base_paper, "T_base_paper")
    p = paper_to_base(stroke_mm, T, z_m)
    out = np.zeros((p.shape[0], 4, 4))
    out[:, :3, :3] = T[:3, :3] @ _R_paper_tcp(tool_yaw_rad)
    out[:, :3, 3] = p
    out[:, 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class PenWaypoint:
    """One TCP goal of a drawing.

    ``T_base_tcp`` is the 4x4 goal pose (metres, base frame). ``kind`` is ``"travel"`` (pen up,
    ``lift`` above the paper), ``"down"`` (first contact of a stroke), ``"draw"`` (pen on the
    paper along a stroke) or ``"up"`` (the lift after a stroke). ``stroke`` indexes the stroke.
    """

    T_base_tcp: Array
    kind: Literal["travel", "down", "draw", "up"]
    stroke: int


def drawing_waypoints(
    strokes_mm: Sequence[ArrayLike],
    T_base_paper: ArrayLike,
    lift_m: float = 0.01,
    tool_yaw_rad: float = 0.0,
) -> list[PenWaypoint]:
    """TCP goals for a whole drawing: for each stroke, above its start -> down -> along -> up.

    ``strokes_mm`` are paper-frame polylines (mm) in drawing order; ``lift_m`` (metres, > 0) is
    the pen-up height above the paper. Moving between the ``up`` pose of one stroke and the
    ``travel`` pose of the next is a pen-up move at the lift height.
    """
    lift = float(lift_m)
    if not math.isfinite(lift) or lift <= 0 or lift > 0.2:
        raise PaperSpecError(f"lift {lift_m} m must be in (0, 0.2] metres, e.g. 0.01")
    T = as_pose(T_base_paper, "T_base_paper")
    out: list[PenWaypoint] = []
    for k, stroke in enumerate(strokes_mm):
        s = np.asarray(stroke, dtype=np.float64)
        if s.ndim != 2 or s.shape[0] < 1:
            raise PaperSpecError(f"stroke {k} must be an (n, 2) array of mm, got {s.shape}")
        up = stroke_tcp_poses(s[[0, -1]], T, lift, tool_yaw_rad)
        down = stroke_tcp_poses(s, T, 0.0, tool_yaw_rad)
        out.append(PenWaypoint(up[0], "travel", k))
        out.append(PenWaypoint(down[0], "down", k))
        out.extend(PenWaypoint(P, "draw", k) for P in down[1:])
        out.append(PenWaypoint(up[1], "up", k))
    return out
