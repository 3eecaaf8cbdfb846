"""Edge detection for drawing: light blur, Canny with thresholds from the image, thinning.

Works on grayscale uint8 images in pixel coordinates; the output is a boolean edge map of
the same shape, one pixel wide (8-connected), ready to be traced into strokes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from urctl.errors import NoEdgesError
from urctl.tasks.draw._deps import cv2 as _cv2
from urctl.tasks.draw.settings import TRACE_MODES

__all__ = [
    "TRACE_MODES",
    "auto_canny_thresholds",
    "centerlines",
    "choose_trace_mode",
    "detect_edges",
    "thin_edges",
]

#: Gaussian blur sigma (px) before Canny: removes pixel noise and JPEG blocking.
DEFAULT_BLUR_SIGMA_PX = 1.0
#: The low Canny threshold as a fraction of the high one (Canny's recommended 1:2 - 1:3).
LOW_HIGH_RATIO = 0.5
#: Floor for the automatic high threshold (gradient units of cv2.Canny with a 3x3 Sobel):
#: below it, sensor noise and JPEG artefacts on a flat image turn into edges.
MIN_AUTO_HIGH = 30.0
#: An image whose gray levels span less than this is treated as blank.
BLANK_RANGE = 8
#: Line art has at most this share of mid-gray pixels (gray 64-191 after the light blur):
#: anti-aliased line borders stay well under it, a photograph's shading is far above it.
LINE_ART_MAX_MIDTONE_SHARE = 0.12
#: ... at most this share of ink (pixels darker than Otsu's level): dark lines on light ground.
LINE_ART_MAX_INK_SHARE = 0.3
#: ... and lines at most this thick (90th percentile along their centre lines), as a share
#: of the image's larger side (3 %: 15 px on a 512 px image; filled shapes are far thicker).
LINE_ART_MAX_WIDTH_SHARE = 0.03


def auto_canny_thresholds(gray: NDArray[np.uint8]) -> tuple[float, float]:
    """(low, high) Canny thresholds from the image: Otsu's split of its gradient magnitudes.

    The Sobel gradient magnitudes (L2, the units of ``cv2.Canny(..., L2gradient=True)``) are
    split by Otsu's method into "flat" and "edge" classes; the split is the high threshold and
    half of it the low one. For line art this lands between the paper's flat white and the
    ink's edges; for photos between texture and object outlines. The high threshold is floored
    at :data:`MIN_AUTO_HIGH` so noise on nearly flat images does not become edges.
    """
    cv2 = _cv2()
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    mag = cv2.magnitude(gx, gy)
    top = float(mag.max())
    if top <= 0:
        return LOW_HIGH_RATIO * MIN_AUTO_HIGH, MIN_AUTO_HIGH
    m8 = np.clip(mag * (255.0 / top), 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(m8, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    high = max(float(t) * top / 255.0, MIN_AUTO_HIGH)
    return LOW_HIGH_RATIO * high, high


def _removable_lut() -> NDArray[np.bool_]:
    """For each 8-bit neighbourhood (bit k = neighbour k of E, NE, N, NW, W, SW, S, SE): can
    the centre be removed without changing 8-connectivity (Yokoi number 1) or ending a curve
    (at least two neighbours)?"""
    lut = np.zeros(256, dtype=bool)
    for code in range(256):
        x = [(code >> k) & 1 for k in range(8)]
        xb = [1 - v for v in x]
        c8 = sum(xb[k] - xb[k] * xb[(k + 1) % 8] * xb[(k + 2) % 8] for k in (0, 2, 4, 6))
        lut[code] = c8 == 1 and sum(x) >= 2
    return lut


_REMOVABLE = _removable_lut()


def thin_edges(edges: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Thin a binary edge map to a minimal 8-connected one-pixel-wide set of curves.

    Removes "simple" pixels (whose removal keeps every curve 8-connected and has at least two
    neighbours, so curve ends stay) in four interleaved sub-fields (pixels of one sub-field
    are never neighbours, so they can be removed together), until none is left. After it,
    a pixel with two neighbours has them on opposite sides: the curve is one pixel wide with
    no staircase corners, and pixels with three or more neighbours are true junctions.
    """
    img = np.pad(np.asarray(edges, dtype=bool), 1).astype(np.uint8)
    h, w = img.shape[0] - 2, img.shape[1] - 2
    rr, cc = np.mgrid[0:h, 0:w]
    sub = (rr & 1) * 2 + (cc & 1)
    changed = True
    while changed:
        changed = False
        for field_id in range(4):
            nb = (
                img[1:-1, 2:],
                img[:-2, 2:],
                img[:-2, 1:-1],
                img[:-2, :-2],
                img[1:-1, :-2],
                img[2:, :-2],
                img[2:, 1:-1],
                img[2:, 2:],
            )
            code = np.zeros((h, w), dtype=np.uint8)
            for k, v in enumerate(nb):
                code |= v << k
            c = img[1:-1, 1:-1]
            remove = (c == 1) & (sub == field_id) & _REMOVABLE[code]
            if remove.any():
                c[remove] = 0
                changed = True
    return img[1:-1, 1:-1].astype(bool)


def zhang_suen_thin(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Zhang-Suen thinning of a binary mask (thick shapes -> roughly one-pixel skeletons).

    Its two alternating sub-iterations peel the boundary evenly from all sides, so thick
    strokes thin to their middle with few spurs; :func:`thin_edges` then removes the
    staircase pixels it leaves.
    """
    img = np.pad(np.asarray(mask, dtype=bool), 1).astype(np.uint8)
    changed = True
    while changed:
        changed = False
        for step in (0, 1):
            # P2..P9: N, NE, E, SE, S, SW, W, NW (clockwise from north)
            P = [
                img[:-2, 1:-1],
                img[:-2, 2:],
                img[1:-1, 2:],
                img[2:, 2:],
                img[2:, 1:-1],
                img[2:, :-2],
                img[1:-1, :-2],
                img[:-2, :-2],
            ]
            c = img[1:-1, 1:-1]
            B = sum(p.astype(np.int16) for p in P)
            A = sum(((P[i] == 0) & (P[(i + 1) % 8] == 1)).astype(np.int16) for i in range(8))
            if step == 0:
                m = (P[0] * P[2] * P[4] == 0) & (P[2] * P[4] * P[6] == 0)
            else:
                m = (P[0] * P[2] * P[6] == 0) & (P[0] * P[4] * P[6] == 0)
            remove = (c == 1) & (B >= 2) & (B <= 6) & (A == 1) & m
            if remove.any():
                c[remove] = 0
                changed = True
    return img[1:-1, 1:-1].astype(bool)


def detect_edges(
    gray: NDArray[np.uint8],
    low: float | None = None,
    high: float | None = None,
    blur_sigma_px: float = DEFAULT_BLUR_SIGMA_PX,
) -> NDArray[np.bool_]:
    """One-pixel-wide boolean edge map of a grayscale image (Canny after a Gaussian blur).

    ``low``/``high`` are cv2.Canny hysteresis thresholds (gradient units); missing ones come
    from :func:`auto_canny_thresholds`. Raises :class:`NoEdgesError` when the image is blank
    (gray range below :data:`BLANK_RANGE`) or no edge passes the thresholds.
    """
    cv2 = _cv2()
    g = np.asarray(gray)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise NoEdgesError(f"edges need a 2-D uint8 grayscale image, got {g.dtype} {g.shape}")
    if int(g.max()) - int(g.min()) < BLANK_RANGE:
        raise NoEdgesError(
            "the image is blank (one flat gray level); give an image with visible lines or shapes"
        )
    if blur_sigma_px > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma_px)
    auto_low, auto_high = auto_canny_thresholds(g)
    hi = auto_high if high is None else float(high)
    lo = (LOW_HIGH_RATIO * hi if high is not None else auto_low) if low is None else float(low)
    if not (0 <= lo <= hi):
        raise NoEdgesError(f"Canny thresholds low={lo} high={hi} must satisfy 0 <= low <= high")
    e = cv2.Canny(g, lo, hi, L2gradient=True) > 0
    e = thin_edges(e)
    if not e.any():
        raise NoEdgesError(
            f"no edges found (Canny thresholds {lo:.0f}/{hi:.0f}); lower the thresholds or use a "
            "higher-contrast image"
        )
    return e


def centerlines(gray: NDArray[np.uint8], threshold: float | None = None) -> NDArray[np.bool_]:
    """One-pixel-wide centre lines of the dark strokes of line art (instead of their edges).

    Pixels darker than ``threshold`` (default: Otsu's level, after a light blur) are ink; the
    ink is thinned to its 8-connected skeleton (:func:`zhang_suen_thin`, then
    :func:`thin_edges`), so a pen line in the image is drawn once rather than as the two Canny
    edges along its sides. Filled areas become their medial
    lines, so use this mode for line art, not silhouettes. Raises :class:`NoEdgesError` for a
    blank image or one with no ink.
    """
    cv2 = _cv2()
    g = np.asarray(gray)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise NoEdgesError(
            f"centre lines need a 2-D uint8 grayscale image, got {g.dtype} {g.shape}"
        )
    if int(g.max()) - int(g.min()) < BLANK_RANGE:
        raise NoEdgesError(
            "the image is blank (one flat gray level); give an image with visible lines or shapes"
        )
    # A light blur first: the thresholded outline of anti-aliased lines is then smooth, so its
    # skeleton has no one-pixel spurs along diagonal lines.
    g = cv2.GaussianBlur(g, (0, 0), DEFAULT_BLUR_SIGMA_PX)
    if threshold is None:
        threshold, _ = cv2.threshold(g, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    ink = g < float(threshold)
    lines = thin_edges(zhang_suen_thin(ink))
    if not lines.any():
        raise NoEdgesError(
            f"no ink darker than {float(threshold):.0f} found; give a darker threshold or image"
        )
    return lines


def choose_trace_mode(gray: NDArray[np.uint8]) -> tuple[str, str]:
    """``("centerline" | "edges", why)`` for ``--trace auto``: centre lines for line art
    (dark thin lines on a light ground: few mid-grays, little ink, thin lines; see the
    ``LINE_ART_*`` limits), edges for everything else (photos, filled silhouettes)."""
    cv2 = _cv2()
    g = np.asarray(gray)
    if g.ndim != 2 or g.dtype != np.uint8 or int(g.max()) - int(g.min()) < BLANK_RANGE:
        return "edges", "not line art (blank or not a grayscale image)"
    b = cv2.GaussianBlur(g, (0, 0), DEFAULT_BLUR_SIGMA_PX)
    mid = float(np.mean((b >= 64) & (b < 192)))
    if mid > LINE_ART_MAX_MIDTONE_SHARE:
        return "edges", f"a photo-like image ({mid:.0%} mid-gray pixels)"
    t, _ = cv2.threshold(b, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    ink = b < float(t)
    share = float(np.mean(ink))
    if share > LINE_ART_MAX_INK_SHARE:
        return "edges", f"not dark lines on a light ground ({share:.0%} of it is dark)"
    skel = thin_edges(zhang_suen_thin(ink))
    if not skel.any():
        return "edges", "no dark lines found"
    dist = cv2.distanceTransform(ink.astype(np.uint8), cv2.DIST_L2, 3)
    width = 2.0 * float(np.percentile(dist[skel], 90))
    limit = max(3.0, LINE_ART_MAX_WIDTH_SHARE * max(g.shape))
    if width > limit:
        return "edges", f"filled shapes, not thin lines (ink {width:.0f} px wide)"
    return "centerline", f"line art (dark lines about {width:.0f} px wide on a light ground)"
