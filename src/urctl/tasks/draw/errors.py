"""Errors raised by the drawing planner.

All derive from :class:`urctl.errors.InvalidInputError` (hence :class:`~urctl.errors.UrctlError`),
so the CLI prints them on one line. Each message says what to change in the input.
"""

from __future__ import annotations

from urctl.errors import InvalidInputError


class DrawingInputError(InvalidInputError):
    """Base class of the drawing planner's input errors."""


class ImageNotFoundError(DrawingInputError):
    """The image file does not exist or is not a regular file."""

    def __init__(self, path: str):
        self.path = path
        super().__init__(f"image file {path!r} not found; check the path")


class ImageDecodeError(DrawingInputError):
    """The file exists but is not a readable PNG/JPEG/SVG image (corrupt or other format)."""

    def __init__(self, path: str, detail: str = ""):
        self.path = path
        extra = f" ({detail})" if detail else ""
        super().__init__(f"cannot decode image {path!r}{extra}; give a valid PNG, JPEG or SVG file")


class ImageTooLargeError(DrawingInputError):
    """The image has more pixels (or bytes) than the planner accepts."""

    def __init__(self, path: str, width: int, height: int, max_pixels: int):
        self.path = path
        self.width = width
        self.height = height
        self.max_pixels = max_pixels
        super().__init__(
            f"image {path!r} is {width}x{height} = {width * height / 1e6:.1f} megapixels, over "
            f"the limit of {max_pixels / 1e6:.0f}; downscale it (a drawing needs ~1000 px a side)"
        )


class NoEdgesError(DrawingInputError):
    """The image (or SVG) gives nothing to draw: blank, too smooth, or everything filtered out."""


class PaperSpecError(DrawingInputError):
    """The paper size or margin is not valid."""


class SvgParseError(DrawingInputError):
    """An SVG file or path ``d`` string cannot be parsed."""
