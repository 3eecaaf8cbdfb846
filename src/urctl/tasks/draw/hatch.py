"""Tone by hatching: each grey level of an image drawn as parallel pen lines whose density
follows its darkness, cross-hatched in the darks (as pen plotters draw photos).

The image is smoothed (``detail`` sets how much), quantised into ``levels`` grey levels
(level 0 the lightest, left as paper) and drawn in layers: layer ``k`` (1 .. levels-1) covers
every pixel of level ``k`` or darker with lines ``spacing`` apart at angle
``LAYER_ANGLES_DEG[(k - 1) // 2]``, the even layers offset half a spacing from the odd ones, so
a level gains density in its direction first, then a crossing direction: levels 1-2 are single
hatches (the second twice as dense), 3-4 cross-hatched, 5-6 add a third direction. A darker
region is covered by every layer of a lighter one plus its own, so the ink per unit area never
falls as the grey darkens (tested on a gradient and on photos).

Each layer's lines are sampled on the pixel grid at once (numpy): a line's runs of covered
pixels become pen strokes (paper mm, through the image's :class:`~.image.PaperFit`); runs
shorter than ``min_run_mm`` are dropped (a pen dot is not a tone). Lines on one layer are not
joined: ordering (:mod:`.order`) chains them end to end, alternating their direction.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from urctl.errors import DrawingInputError
from urctl.tasks.draw._deps import cv2 as _cv2
from urctl.tasks.draw.image import PaperFit

__all__ = [
    "DEFAULT_DETAIL",
    "DEFAULT_LEVELS",
    "LAYER_ANGLES_DEG",
    "hatch_image",
    "hatch_spacing_mm",
    "tone_levels",
]

Stroke = NDArray[np.float64]

#: Grey levels (the lightest left as paper): 5 gives single, dense, cross and dense cross hatch.
DEFAULT_LEVELS = 5
#: Default of ``--detail`` (0-1): 0 coarse (3 mm hatch, heavy smoothing), 1 fine (0.8 mm).
DEFAULT_DETAIL = 0.5
#: Hatch directions (degrees from the paper's x axis), one per pair of layers.
LAYER_ANGLES_DEG = (45.0, -45.0, 0.0, 90.0)
#: Largest number of grey levels (4 directions x 2 densities, plus paper white).
MAX_LEVELS = 1 + 2 * len(LAYER_ANGLES_DEG)
#: Line spacing of a layer at detail 0 and 1 (mm); a 0.5 mm pen's lines touch at 0.5 mm.
_SPACING_COARSE_MM, _SPACING_FINE_MM = 3.0, 0.8
#: Smoothing of the grey image at detail 0 and 1 (Gaussian sigma, in units of the spacing):
#: tones vary no faster than the hatch can show them.
_BLUR_COARSE, _BLUR_FINE = 0.8, 0.3
#: Runs shorter than this (mm) are dropped.
DEFAULT_MIN_RUN_MM = 1.0


def _check(levels: int, detail: float) -> None:
    if not (isinstance(levels, (int, np.integer)) and 2 <= int(levels) <= MAX_LEVELS):
        raise DrawingInputError(f"--levels must be an integer in 2-{MAX_LEVELS}, got {levels}")
    if not (np.isfinite(detail) and 0.0 <= detail <= 1.0):
        raise DrawingInputError(f"--detail must be in [0, 1], got {detail:g}")


def hatch_spacing_mm(detail: float = DEFAULT_DETAIL) -> float:
    """Line spacing of one hatch layer (mm) for ``detail`` in [0, 1] (geometric between
    3 mm and 0.8 mm)."""
    return float(_SPACING_COARSE_MM * (_SPACING_FINE_MM / _SPACING_COARSE_MM) ** detail)


def tone_levels(
    gray: NDArray[np.uint8],
    levels: int = DEFAULT_LEVELS,
    white: float | None = None,
) -> NDArray[np.int8]:
    """Quantise a grey image (0 black .. 255 white) into ``levels`` levels, 0 the lightest.

    ``white`` (0-255) is the grey above which the paper stays white (default: equal steps,
    ``255 * (1 - 1 / levels)``); the darker greys are split into ``levels - 1`` equal steps
    below it."""
    g = np.asarray(gray, dtype=np.float64)
    top = 255.0 * (1.0 - 1.0 / levels) if white is None else float(white)
    if not (0.0 < top <= 255.0):
        raise DrawingInputError(f"--threshold must be in (0, 255], got {top:g}")
    darkness = np.clip((top - g) / top, 0.0, 1.0)  # 0 at the white threshold, 1 at black
    lvl = np.where(g >= top, 0, 1 + np.floor(darkness * (levels - 1) * (1 - 1e-9)))
    return np.clip(lvl, 0, levels - 1).astype(np.int8)


def _layer_runs(
    mask: NDArray[np.bool_], angle_deg: float, spacing_px: float, phase: float
) -> list[NDArray[np.float64]]:
    """Runs of ``mask`` along parallel lines (pixel coordinates, x right, y down): the lines
    make ``angle_deg`` with the x axis measured upwards on the paper (image y points down),
    ``spacing_px`` apart, offset by ``phase`` spacings. Each run is a ``(2, 2)`` segment."""
    h, w = mask.shape
    a = math.radians(angle_deg)
    d = np.array([math.cos(a), -math.sin(a)])  # along the line, in pixels (y down)
    n = np.array([-d[1], d[0]])  # across
    corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], dtype=float)
    along, across = corners @ d, corners @ n
    offs = np.arange(across.min() + (phase % 1.0) * spacing_px, across.max(), spacing_px)
    step = 0.5  # samples per pixel along a line: two, so no covered pixel is skipped
    ts = np.arange(along.min(), along.max() + step, step)
    if len(offs) == 0 or len(ts) == 0:
        return []
    pts = offs[:, None, None] * n + ts[None, :, None] * d  # (lines, samples, 2)
    xi = np.floor(pts[..., 0]).astype(np.int64)
    yi = np.floor(pts[..., 1]).astype(np.int64)
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    cov = np.zeros(xi.shape, dtype=bool)
    cov[inside] = mask[yi[inside], xi[inside]]
    edge = np.diff(np.pad(cov, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    li, start = np.nonzero(edge == 1)
    _, stop = np.nonzero(edge == -1)  # same rows, in the same order
    runs = []
    for i, s, e in zip(li, start, stop, strict=True):
        p0 = pts[i, s]
        p1 = pts[i, e - 1]
        runs.append(np.array([p0, p1]))
    return runs


def hatch_image(
    gray: NDArray[np.uint8],
    fit: PaperFit,
    *,
    levels: int = DEFAULT_LEVELS,
    detail: float = DEFAULT_DETAIL,
    white: float | None = None,
    min_run_mm: float = DEFAULT_MIN_RUN_MM,
) -> tuple[list[Stroke], NDArray[np.int8]]:
    """Hatch strokes (paper mm, ``(2, 2)`` segments) of a grey image placed on the paper by
    ``fit``, and the level map they draw (``levels`` levels, 0 lightest; see the module)."""
    _check(levels, detail)
    cv2 = _cv2()
    spacing_mm = hatch_spacing_mm(detail)
    spacing_px = spacing_mm / fit.scale_mm_per_px
    sigma = spacing_px * (_BLUR_COARSE + (_BLUR_FINE - _BLUR_COARSE) * detail)
    g = np.asarray(gray, dtype=np.uint8)
    if sigma > 0.3:
        g = cv2.GaussianBlur(g, (0, 0), sigma)
    lvl = tone_levels(g, levels, white)
    strokes: list[Stroke] = []
    for k in range(1, levels):
        angle = LAYER_ANGLES_DEG[(k - 1) // 2]
        phase = 0.5 * ((k - 1) % 2)
        for run in _layer_runs(lvl >= k, angle, spacing_px, phase):
            seg = fit.to_paper(run - 0.5)  # to_paper puts pixel centres at integers
            if float(np.linalg.norm(seg[1] - seg[0])) >= min_run_mm:
                strokes.append(seg)
    return strokes, lvl
