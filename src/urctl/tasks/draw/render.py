"""Raster pictures of drawings: strokes on paper, edge maps placed on paper, side by side.

Rasters are grayscale uint8 (white paper, dark ink), ``px_per_mm`` pixels per paper mm, and
oriented as seen from above: paper x to the right, paper y up.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import DrawingInputError
from urctl.tasks.draw._deps import cv2 as _cv2
from urctl.tasks.draw.image import PaperFit

__all__ = ["edges_on_paper", "render_strokes", "render_strokes_png", "side_by_side"]

Image = NDArray[np.uint8]
#: Largest raster side rendered (px), so a typo in px_per_mm cannot allocate gigabytes.
MAX_RENDER_SIDE_PX = 8000


def _canvas(paper_mm: tuple[float, float], px_per_mm: float) -> Image:
    w = round(paper_mm[0] * px_per_mm)
    h = round(paper_mm[1] * px_per_mm)
    if not (0 < px_per_mm) or max(w, h) > MAX_RENDER_SIDE_PX or min(w, h) < 1:
        raise DrawingInputError(
            f"px_per_mm={px_per_mm} gives a {w}x{h} px raster; choose 1-20 px per mm"
        )
    return np.full((h, w), 255, np.uint8)


def render_strokes(
    strokes_mm: Sequence[ArrayLike],
    paper_mm: tuple[float, float],
    px_per_mm: float = 4.0,
    line_width_mm: float = 0.4,
) -> Image:
    """Raster of strokes (paper mm) drawn in black on white paper, anti-aliased."""
    cv2 = _cv2()
    img = _canvas(paper_mm, px_per_mm)
    h = img.shape[0]
    shift = 4
    scale = px_per_mm * (1 << shift)
    thick = max(1, round(line_width_mm * px_per_mm))
    polys = []
    for s in strokes_mm:
        a = np.asarray(s, dtype=np.float64)
        pts = np.empty_like(a)
        pts[:, 0] = a[:, 0] * scale
        pts[:, 1] = (h / px_per_mm - a[:, 1]) * scale
        polys.append(pts.round().astype(np.int32).reshape(-1, 1, 2))
    if polys:
        cv2.polylines(img, polys, False, 0, thick, cv2.LINE_AA, shift)
    return img


def render_strokes_png(
    strokes: Sequence[ArrayLike],
    paper: tuple[float, float],
    path: str | os.PathLike[str],
    px_per_mm: float = 4.0,
) -> Image:
    """Render strokes (paper mm) with :func:`render_strokes` and write a PNG; return the raster."""
    cv2 = _cv2()
    img = render_strokes(strokes, paper, px_per_mm)
    if not cv2.imwrite(str(Path(path)), img):
        raise DrawingInputError(f"cannot write PNG {str(path)!r}; check the folder exists")
    return img


def edges_on_paper(edges: NDArray[np.bool_], fit: PaperFit, px_per_mm: float = 4.0) -> Image:
    """An edge map (pixel coordinates of the fitted image) placed on a paper raster.

    Edge pixels are black on white; the placement is the :class:`PaperFit` used for the
    strokes, so this raster overlays :func:`render_strokes` of the same plan.
    """
    cv2 = _cv2()
    canvas, A, s = _placed(fit, px_per_mm)
    src = np.where(np.asarray(edges, dtype=bool), 255, 0).astype(np.uint8)
    warped = cv2.warpAffine(
        src,
        A,
        (canvas.shape[1], canvas.shape[0]),
        flags=cv2.INTER_AREA if s < 1 else cv2.INTER_NEAREST,
        borderValue=0,
    )
    if s < 1:
        warped = np.where(warped > 0, 255, 0).astype(np.uint8)
    return np.minimum(canvas, 255 - warped)


def _placed(fit: PaperFit, px_per_mm: float) -> tuple[Image, NDArray[np.float64], float]:
    """A blank paper raster, the affine map from the fitted image's pixels onto it and its
    scale (raster px per image px): col = (ox + s_mm (x + 0.5)) ppm, row = H - (oy + s_mm
    (h - 0.5 - y)) ppm (pixel edges)."""
    canvas = _canvas(fit.paper_mm, px_per_mm)
    H = canvas.shape[0]
    s = fit.scale_mm_per_px * px_per_mm
    A = np.array(
        [
            [s, 0.0, fit.offset_x_mm * px_per_mm],
            [0.0, s, H - (fit.offset_y_mm + fit.scale_mm_per_px * fit.height_px) * px_per_mm],
        ]
    )
    return canvas, A, s


def image_on_paper(gray: ArrayLike, fit: PaperFit, px_per_mm: float = 4.0) -> Image:
    """A grey image (pixel coordinates of the fitted image) placed on a paper raster, where
    :func:`edges_on_paper` puts its edges (the input as the drawing's plan sees it)."""
    cv2 = _cv2()
    canvas, A, s = _placed(fit, px_per_mm)
    src = np.asarray(gray, dtype=np.uint8)
    warped = cv2.warpAffine(
        src,
        A,
        (canvas.shape[1], canvas.shape[0]),
        flags=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR,
        borderValue=255,
    )
    return np.minimum(canvas, warped)


def side_by_side(
    edges_img: ArrayLike,
    drawn_img: ArrayLike,
    path: str | os.PathLike[str] | None = None,
    labels: tuple[str, str] = ("input edges", "drawn"),
) -> Image:
    """Two grayscale rasters next to each other (same height), labelled; written if ``path``."""
    return panels([edges_img, drawn_img], labels, path)


def panels(
    images: Sequence[ArrayLike],
    labels: Sequence[str],
    path: str | os.PathLike[str] | None = None,
) -> Image:
    """Grayscale rasters next to each other (same height), each labelled above; written to
    ``path`` if given."""
    cv2 = _cv2()
    imgs = []
    for a in images:
        x = np.asarray(a)
        if x.dtype == np.bool_:
            x = np.where(x, 0, 255).astype(np.uint8)
        if x.ndim == 3:
            x = cv2.cvtColor(x, cv2.COLOR_BGR2GRAY)
        imgs.append(x.astype(np.uint8))
    h = max(i.shape[0] for i in imgs)
    scaled = [
        cv2.resize(i, (round(i.shape[1] * h / i.shape[0]), h), interpolation=cv2.INTER_AREA)
        if i.shape[0] != h
        else i
        for i in imgs
    ]
    gap = np.full((h, max(4, h // 100)), 128, np.uint8)
    parts = [scaled[0]]
    for img in scaled[1:]:
        parts += [gap, img]
    out = np.hstack(parts)
    band = max(24, h // 25)
    out = np.vstack([np.full((band, out.shape[1]), 255, np.uint8), out])
    scale = band / 40.0
    x0 = 0
    for img, text in zip(scaled, labels, strict=True):
        cv2.putText(
            out,
            text,
            (x0 + 8, int(band * 0.75)),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            0,
            max(1, round(scale * 2)),
            cv2.LINE_AA,
        )
        x0 += img.shape[1] + gap.shape[1]
    if path is not None and not cv2.imwrite(str(Path(path)), out):
        raise DrawingInputError(f"cannot write PNG {str(path)!r}; check the folder exists")
    return out
