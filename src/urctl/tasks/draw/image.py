"""Loading raster images, grayscale conversion and fitting an image onto the paper.

Pixel coordinates are ``(x, y) = (column, row)`` with y down, pixel centres at integers.
Paper coordinates are mm in the ``paper`` frame (origin at the corner, x along the width,
y along the height, z up), so the image's top edge maps to the largest paper y.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import (
    ImageDecodeError,
    ImageNotFoundError,
    ImageTooLargeError,
    NoEdgesError,
)
from urctl.tasks.draw._deps import cv2 as _cv2
from urctl.tasks.draw.paper import check_margin, paper_size_mm

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_IMAGE_PIXELS",
    "PaperFit",
    "fit_to_paper",
    "image_size_from_header",
    "load_image",
    "resize_for_drawing",
    "to_grayscale",
]

#: Largest image accepted, in pixels (checked from the file header before decoding).
MAX_IMAGE_PIXELS = 40_000_000
#: Largest image file accepted, in bytes.
MAX_FILE_BYTES = 200 * 1024 * 1024
#: Default longest side (px) the image is reduced to before edge detection; on A4 this is
#: ~0.2-0.3 mm a pixel, finer than a pen line.
DEFAULT_MAX_SIDE_PX = 1024


def image_size_from_header(data: bytes) -> tuple[int, int] | None:
    """(width, height) in pixels read from a PNG, JPEG, GIF, BMP or WebP header, else None.

    Reads only the first bytes (JPEG: walks the markers to the first SOF), so a huge image is
    refused without being decoded.
    """
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        w, h = struct.unpack(">II", data[16:24])
        return int(w), int(h)
    if data[:6] in (b"GIF87a", b"GIF89a") and len(data) >= 10:
        w, h = struct.unpack("<HH", data[6:10])
        return int(w), int(h)
    if data[:2] == b"BM" and len(data) >= 26:
        w, h = struct.unpack("<ii", data[18:26])
        return abs(int(w)), abs(int(h))
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP" and len(data) >= 30:
        chunk = data[12:16]
        if chunk == b"VP8X":
            w = 1 + int.from_bytes(data[24:27], "little")
            h = 1 + int.from_bytes(data[27:30], "little")
            return w, h
        if chunk == b"VP8 ":
            w, h = struct.unpack("<HH", data[26:30])
            return w & 0x3FFF, h & 0x3FFF
        if chunk == b"VP8L" and len(data) >= 25:
            b = data[21:25]
            w = 1 + (((b[1] & 0x3F) << 8) | b[0])
            h = 1 + (((b[3] & 0xF) << 10) | (b[2] << 2) | ((b[1] & 0xC0) >> 6))
            return w, h
        return None
    if data[:2] == b"\xff\xd8":
        i = 2
        n = len(data)
        while i + 4 <= n:
            if data[i] != 0xFF:
                return None
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            seg_len = struct.unpack(">H", data[i + 2 : i + 4])[0]
            if marker in (
                0xC0,
                0xC1,
                0xC2,
                0xC3,
                0xC5,
                0xC6,
                0xC7,
                0xC9,
                0xCA,
                0xCB,
                0xCD,
                0xCE,
                0xCF,
            ):
                if i + 9 > n:
                    return None
                h, w = struct.unpack(">HH", data[i + 5 : i + 9])
                return int(w), int(h)
            i += 2 + seg_len
        return None
    return None


def load_image(
    path: str | os.PathLike[str],
    max_pixels: int = MAX_IMAGE_PIXELS,
) -> NDArray[np.uint8]:
    """Read a PNG/JPEG (any format OpenCV decodes) as a grayscale ``(h, w)`` uint8 image.

    Transparent pixels are composited over white paper. Raises :class:`ImageNotFoundError`,
    :class:`ImageTooLargeError` (over ``max_pixels`` or :data:`MAX_FILE_BYTES`, checked before
    decoding) or :class:`ImageDecodeError` (corrupt or unsupported bytes).
    """
    p = Path(path)
    if p.exists() and not p.is_file():
        raise ImageDecodeError(str(path), "it is a folder or a special file, not an image file")
    if not p.is_file():
        raise ImageNotFoundError(str(path))
    size = p.stat().st_size
    if size == 0:
        raise ImageDecodeError(str(path), "the file is empty")
    if size > MAX_FILE_BYTES:
        raise ImageDecodeError(
            str(path), f"{size / 2**20:.0f} MiB is over {MAX_FILE_BYTES / 2**20:.0f} MiB"
        )
    data = p.read_bytes()
    return decode_image(data, str(path), max_pixels)


def decode_image(
    data: bytes, name: str = "<bytes>", max_pixels: int = MAX_IMAGE_PIXELS
) -> NDArray[np.uint8]:
    """Decode encoded image bytes to grayscale uint8; same checks as :func:`load_image`."""
    cv2 = _cv2()
    dims = image_size_from_header(data)
    if dims is not None:
        w, h = dims
        if w <= 0 or h <= 0:
            raise ImageDecodeError(name, f"header says {w}x{h} pixels")
        if w * h > max_pixels:
            raise ImageTooLargeError(name, w, h, max_pixels)
    buf = np.frombuffer(data, dtype=np.uint8)
    # Formats that can carry alpha are decoded unchanged (alpha composited over white below);
    # others as grayscale, which also applies a JPEG's EXIF orientation.
    has_alpha = data[:8] == b"\x89PNG\r\n\x1a\n" or data[8:12] == b"WEBP" or data[:3] == b"GIF"
    flags = cv2.IMREAD_UNCHANGED if has_alpha else cv2.IMREAD_GRAYSCALE
    try:
        img = cv2.imdecode(buf, flags)
    except cv2.error as exc:  # OpenCV refuses some malformed headers by raising
        raise ImageDecodeError(name, str(exc).strip().splitlines()[-1][:80]) from None
    if img is None or img.size == 0:
        raise ImageDecodeError(name, "not an image OpenCV can read, or truncated")
    if img.shape[0] * img.shape[1] > max_pixels:
        raise ImageTooLargeError(name, img.shape[1], img.shape[0], max_pixels)
    return to_grayscale(img)


def to_grayscale(img: ArrayLike) -> NDArray[np.uint8]:
    """Grayscale uint8 ``(h, w)`` from gray, BGR or BGRA (alpha over white) uint8/uint16/float.

    Float images are taken as 0..1. Raises :class:`ImageDecodeError` for other shapes.
    """
    cv2 = _cv2()
    a = np.asarray(img)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)) or a.size == 0:
        raise ImageDecodeError("<array>", f"shape {a.shape} is not (h, w), (h, w, 3) or (h, w, 4)")
    if a.dtype == np.uint16:
        a = (a / 257.0).round().astype(np.uint8)
    elif a.dtype.kind == "f":
        if not np.all(np.isfinite(a)):
            raise ImageDecodeError("<array>", "contains NaN or infinity")
        a = (np.clip(a, 0.0, 1.0) * 255.0).round().astype(np.uint8)
    elif a.dtype == np.bool_:
        a = a.astype(np.uint8) * 255
    elif a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.ndim == 2:
        return np.ascontiguousarray(a)
    if a.shape[2] == 1:
        return np.ascontiguousarray(a[:, :, 0])
    if a.shape[2] == 4:
        alpha = a[:, :, 3:4].astype(np.float32) / 255.0
        rgb = a[:, :, :3].astype(np.float32) * alpha + 255.0 * (1.0 - alpha)
        a = rgb.round().astype(np.uint8)
    return cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_BGR2GRAY)


def resize_for_drawing(
    gray: NDArray[np.uint8], max_side_px: int = DEFAULT_MAX_SIDE_PX
) -> NDArray[np.uint8]:
    """Shrink (never enlarge) an image so its longest side is at most ``max_side_px`` pixels."""
    cv2 = _cv2()
    h, w = gray.shape[:2]
    side = max(h, w)
    if side <= max_side_px:
        return gray
    s = max_side_px / side
    size = (max(1, round(w * s)), max(1, round(h * s)))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class PaperFit:
    """Affine map from pixel coordinates ``(x=col, y=row)`` to paper mm (y flipped up).

    ``x_mm = offset_x_mm + scale_mm_per_px * (x + 0.5)`` and
    ``y_mm = offset_y_mm + scale_mm_per_px * (height_px - 0.5 - y)``: the image rectangle
    ``[0, w] x [0, h]`` (pixel edges) lands on the centred, aspect-preserving box inside the
    margins.
    """

    paper_mm: tuple[float, float]
    scale_mm_per_px: float
    offset_x_mm: float
    offset_y_mm: float
    width_px: float
    height_px: float

    def to_paper(self, points_px: ArrayLike) -> NDArray[np.float64]:
        """``(n, 2)`` pixel ``(x, y)`` -> ``(n, 2)`` paper mm."""
        p = np.asarray(points_px, dtype=np.float64)
        out = np.empty_like(p)
        out[:, 0] = self.offset_x_mm + self.scale_mm_per_px * (p[:, 0] + 0.5)
        out[:, 1] = self.offset_y_mm + self.scale_mm_per_px * (self.height_px - 0.5 - p[:, 1])
        return out

    def to_pixels(self, points_mm: ArrayLike) -> NDArray[np.float64]:
        """Inverse of :meth:`to_paper`: ``(n, 2)`` paper mm -> pixel ``(x, y)``."""
        p = np.asarray(points_mm, dtype=np.float64)
        out = np.empty_like(p)
        out[:, 0] = (p[:, 0] - self.offset_x_mm) / self.scale_mm_per_px - 0.5
        out[:, 1] = self.height_px - 0.5 - (p[:, 1] - self.offset_y_mm) / self.scale_mm_per_px
        return out


def fit_to_paper(
    size_px: tuple[float, float],
    paper: str | tuple[float, float] = "a4",
    margin_mm: float = 10.0,
) -> PaperFit:
    """Largest aspect-preserving placement of a ``(width, height)`` px image inside the margins.

    The image is centred in the drawable area ``(W - 2 margin) x (H - 2 margin)`` mm.
    """
    paper_mm = paper_size_mm(paper)
    margin = check_margin(paper_mm, margin_mm)
    w_px, h_px = float(size_px[0]), float(size_px[1])
    if not (w_px > 0 and h_px > 0):
        raise NoEdgesError(f"image of {w_px}x{h_px} px has no area; give a non-empty image")
    avail_w = paper_mm[0] - 2 * margin
    avail_h = paper_mm[1] - 2 * margin
    s = min(avail_w / w_px, avail_h / h_px)
    ox = margin + 0.5 * (avail_w - s * w_px)
    oy = margin + 0.5 * (avail_h - s * h_px)
    return PaperFit(paper_mm, s, ox, oy, w_px, h_px)
