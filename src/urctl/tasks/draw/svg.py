"""SVG input (svgelements: shapes, paths, transforms, ``<use>``, CSS) and ``plan.svg`` output.

Parsing is svgelements' (what vpype uses): every shape (``path``, ``line``, ``polyline``,
``polygon``, ``rect``, ``circle``, ``ellipse``), nested ``g``/``svg``/``a``, ``<use>``
references, ``transform`` attributes and CSS styles (a ``display: none`` class hides its
shapes). Definitions, masks, patterns, images and hidden elements are not drawn; fills are
hatched on request, text is lettered in a Hershey font (:mod:`~urctl.tasks.draw.svgfill`). This module
keeps the mapping to strokes: parsed coordinates are SVG user units of the document
(the root ``viewBox``'s units, y down) after every transform on the way to the element, and
curves are flattened so no point of the true curve is farther than ``tolerance`` (user
units) from the polyline (Wang's bound for Bezier curves; svgelements turns arcs into
cubics of at most 30 degrees first).

The file is first read as XML here (size limit, no entity declarations, root ``<svg>``),
so a bad file gets a one-line error before svgelements sees it; path data and transforms
are checked as strictly as the SVG grammar asks (svgelements alone skips what it cannot
read).
"""

from __future__ import annotations

import io
import itertools
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import ImageDecodeError, ImageNotFoundError, SvgParseError
from urctl.tasks.draw import svgfill
from urctl.tasks.draw._deps import svgelements as _svgelements

#: How ``parse_svg`` draws a shape's fill: ``none`` (only its stroke), ``hatch``.
FILLS = ("none", "hatch")

__all__ = [
    "FILLS",
    "flatten_path",
    "parse_path_d",
    "parse_svg",
    "parse_transform",
    "plan_svg_text",
    "write_plan_svg",
]

Array = NDArray[np.float64]
# A segment: ("L", p0, p1) | ("Q", p0, p1, p2) | ("C", p0, p1, p2, p3); points are (2,) arrays.
Segment = tuple

#: Largest SVG file accepted (bytes).
MAX_SVG_BYTES = 50 * 1024 * 1024
#: Most segments a single Bezier is split into when flattened.
MAX_BEZIER_SEGMENTS = 1000

#: Characters path data may hold: commands, numbers, separators.
_PATH_CHARS_RE = re.compile(r"[^MmLlHhVvCcSsQqTtAaZz0-9eE.,+\-\s]")
#: Transform functions and how many numbers each takes.
_TRANSFORM_ARGS = {
    "matrix": (6,),
    "translate": (1, 2),
    "scale": (1, 2),
    "rotate": (1, 3),
    "skewX": (1,),
    "skewY": (1,),
}
_NUM_RE = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _pt(p: Any) -> Array:
    return np.array([float(p.x), float(p.y)])


def _segments_of(path: Any) -> list[list[Segment]]:
    """Subpaths of an svgelements ``Path`` as line/quadratic/cubic segments (arcs as cubics);
    a closed subpath ends with a line back to its start."""
    se = _svgelements()
    subpaths: list[list[Segment]] = []
    segs: list[Segment] | None = None
    for s in path:
        if isinstance(s, se.Move):
            if segs:
                subpaths.append(segs)
            segs = []
            continue
        if segs is None:  # drawing after Z without M starts at the closed subpath's start
            segs = []
        if isinstance(s, se.Close):
            segs.append(("L", _pt(s.start), _pt(s.end)))
            subpaths.append(segs)
            segs = None
        elif isinstance(s, se.Line):
            segs.append(("L", _pt(s.start), _pt(s.end)))
        elif isinstance(s, se.QuadraticBezier):
            segs.append(("Q", _pt(s.start), _pt(s.control), _pt(s.end)))
        elif isinstance(s, se.CubicBezier):
            segs.append(("C", _pt(s.start), _pt(s.control1), _pt(s.control2), _pt(s.end)))
        elif isinstance(s, se.Arc):
            for c in s.as_cubic_curves():
                segs.append(("C", _pt(c.start), _pt(c.control1), _pt(c.control2), _pt(c.end)))
    if segs:
        subpaths.append(segs)
    return subpaths


def parse_path_d(d: str) -> list[list[Segment]]:
    """Parse a path's ``d`` attribute into subpaths of line/quadratic/cubic segments.

    A closed subpath (Z) ends with a line back to its start. Raises :class:`SvgParseError`
    for data the SVG grammar does not allow (no leading moveto, an unknown command, a
    command without all its numbers, an arc flag other than 0 or 1).
    """
    text = d.strip()
    if not text:
        return []
    if text[0] not in "Mm":
        raise SvgParseError(f"path data must start with M (moveto), got {d[:30]!r}")
    bad = _PATH_CHARS_RE.search(text)
    if bad:
        raise SvgParseError(
            f"path data has {bad.group()!r} at character {bad.start()}, not a path command; "
            "fix the path's d attribute"
        )
    try:
        path = _svgelements().Path(text)
    except (ValueError, IndexError) as exc:
        raise SvgParseError(
            f"path data {d[:30]!r} is malformed ({exc or 'a command lacks numbers'}); "
            "fix the path's d attribute"
        ) from None
    return _segments_of(path)


def _bezier_points(ctrl: Array, tolerance: float) -> Array:
    """Points of a Bezier (control points ``(k, 2)``) from t=0 to 1 within ``tolerance``."""
    deg = len(ctrl) - 1
    if deg == 1:
        return ctrl.copy()
    second = ctrl[2:] - 2 * ctrl[1:-1] + ctrl[:-2]
    M = float(np.max(np.hypot(second[:, 0], second[:, 1])))
    n = math.ceil(math.sqrt(deg * (deg - 1) / 8.0 * M / tolerance)) if M > 0 else 1
    n = min(max(n, 1), MAX_BEZIER_SEGMENTS)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    if deg == 2:
        return (1 - t) ** 2 * ctrl[0] + 2 * (1 - t) * t * ctrl[1] + t**2 * ctrl[2]
    return (
        (1 - t) ** 3 * ctrl[0]
        + 3 * (1 - t) ** 2 * t * ctrl[1]
        + 3 * (1 - t) * t**2 * ctrl[2]
        + t**3 * ctrl[3]
    )


def flatten_path(
    subpaths: list[list[Segment]], tolerance: float, matrix: ArrayLike | None = None
) -> list[Array]:
    """Polylines ``(n, 2)`` of parsed subpaths, transformed by a 3x3 affine ``matrix``."""
    if not tolerance > 0:
        raise SvgParseError(f"curve tolerance {tolerance} must be positive")
    A = np.eye(3) if matrix is None else np.asarray(matrix, dtype=np.float64)
    out: list[Array] = []
    for segs in subpaths:
        pts: list[Array] = []
        for seg in segs:
            ctrl = np.array(seg[1:], dtype=np.float64) @ A[:2, :2].T + A[:2, 2]
            p = _bezier_points(ctrl, tolerance)
            pts.append(p if not pts else p[1:])
        if pts:
            out.append(np.concatenate(pts, axis=0))
    return out


def _matrix3(m: Any) -> Array:
    """3x3 affine matrix of an svgelements ``Matrix``."""
    return np.array([[m.a, m.c, m.e], [m.b, m.d, m.f], [0.0, 0.0, 1.0]], dtype=np.float64)


def parse_transform(text: str | None) -> Array:
    """3x3 affine matrix of an SVG ``transform`` attribute (functions applied right to left)."""
    if not text or not text.strip():
        return np.eye(3)
    for name, args in re.findall(r"([a-zA-Z]+)\s*\(([^)]*)\)", text):
        if name not in _TRANSFORM_ARGS:
            raise SvgParseError(
                f"unknown SVG transform {name!r}; use matrix, translate, "
                "scale, rotate, skewX or skewY"
            )
        if len(_NUM_RE.findall(args)) not in _TRANSFORM_ARGS[name]:
            raise SvgParseError(f"SVG transform {name}({args}) has the wrong number of arguments")
    return _matrix3(_svgelements().Matrix(text))


def _read_svg_bytes(source: str | os.PathLike[str] | bytes) -> tuple[bytes, str]:
    """The SVG's bytes and a name for errors, checked: size, no entities, XML, root <svg>."""
    if isinstance(source, bytes):
        data, name = source, "<svg bytes>"
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        data, name = source.encode(), "<svg text>"
    else:
        p = Path(source)
        if not p.is_file():
            raise ImageNotFoundError(str(source))
        if p.stat().st_size > MAX_SVG_BYTES:
            raise ImageDecodeError(str(source), f"SVG over {MAX_SVG_BYTES // 2**20} MiB")
        data, name = p.read_bytes(), str(source)
    if b"<!ENTITY" in data[:4096]:
        raise SvgParseError(f"{name}: SVG with entity declarations is refused; remove the DTD")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise ImageDecodeError(name, f"SVG is not well-formed XML: {exc}") from None
    if root.tag.rsplit("}", 1)[-1] != "svg":
        raise ImageDecodeError(name, f"root element is <{root.tag.rsplit('}', 1)[-1]}>, not <svg>")
    return data, name


#: Colours put on the root ``<svg>`` (when it sets none) to tell a shape whose stroke or
#: fill nobody set (it inherits these) from one set to ``none``.
_UNSET_STROKE = "#fe01fd"
_UNSET_FILL = "#fd02fc"
#: Marks the content of ``<symbol>`` elements, drawn only through a ``<use>``.
_SYMBOL_MARK = "data-urctl-symbol"


def _mark_unset(data: bytes) -> bytes:
    """The SVG with the sentinel colours on its root and its symbols marked (see above)."""
    root = ET.fromstring(data)
    style = root.attrib.get("style", "")
    attrs = b""
    if "stroke" not in root.attrib and "stroke:" not in style.replace(" ", ""):
        attrs += f' stroke="{_UNSET_STROKE}"'.encode()
    if "fill" not in root.attrib and "fill:" not in style.replace(" ", ""):
        attrs += f' fill="{_UNSET_FILL}"'.encode()
    data = re.sub(
        rb"<((?:[A-Za-z_][\w.-]*:)?svg)\b", lambda m: b"<" + m.group(1) + attrs, data, count=1
    )
    return re.sub(
        rb"<((?:[A-Za-z_][\w.-]*:)?symbol)\b",
        lambda m: b"<" + m.group(1) + f' {_SYMBOL_MARK}="1"'.encode(),
        data,
    )


def _num(v: Any, default: float = 1.0) -> float:
    try:
        return float(str(v).strip().rstrip("%")) / (100.0 if str(v).strip().endswith("%") else 1.0)
    except (TypeError, ValueError):
        return default


def _skip_reason(el: Any, in_use: bool) -> str | None:
    """Why a shape is not drawn (None: it is): what the SVG shows decides. A shape shows a
    line if its stroke is visible; a shape nobody styled (no stroke, no fill anywhere) is
    drawn as a line too, the usual plotter convention."""
    v = el.values
    if v.get(_SYMBOL_MARK) and not in_use:
        return "inside a <symbol> that no <use> shows"
    if str(v.get("visibility", "")).strip() in ("hidden", "collapse"):
        return "hidden (visibility: hidden)"
    if _num(v.get("opacity", 1)) <= 0:
        return "invisible (opacity 0)"
    stroke = str(v.get("stroke", "none")).strip().lower()
    fill_set = _fill_set(v)
    if stroke == _UNSET_STROKE:
        if fill_set:
            return "fill-only (no stroke: give it a stroke to draw its outline, or --fill hatch)"
        return None
    no_stroke = (
        stroke in ("none", "transparent")
        or _num(v.get("stroke-opacity", 1)) <= 0
        or _num(v.get("stroke-width", 1)) <= 0
        or (el.stroke is not None and el.stroke.value is not None and el.stroke.alpha == 0)
    )
    if no_stroke:
        if fill_set:
            return "fill-only (no stroke: give it a stroke to draw its outline, or --fill hatch)"
        return "with no visible stroke (stroke: none, width or opacity 0)"
    return None


def _tag(el: Any) -> str:
    return str(el.values.get("tag") or type(el).__name__.lower())


def parse_svg(
    source: str | os.PathLike[str] | bytes,
    tolerance: float | None = None,
    *,
    skipped: list[str] | None = None,
    fill: str = "none",
    hatch_spacing: float | None = None,
) -> list[Array]:
    """Polylines ``(n, 2)`` in document user units (y down) of every shape the SVG shows
    as a line.

    ``source`` is a file path, SVG text or bytes. ``tolerance`` (user units) bounds the
    flattening error; by default it is 1/2000 of the drawing's larger side. Shapes whose
    stroke is invisible (``stroke: none``, zero width or opacity, hidden, fill-only) and
    ``<symbol>`` content outside a ``<use>`` are not drawn; with ``skipped`` given, one line
    per kind of skipped element is appended to it (e.g. ``"1 <rect> fill-only ..."``), text
    and images included. Raises :class:`ImageNotFoundError`, :class:`ImageDecodeError`
    (not XML / not SVG) or :class:`SvgParseError` (bad path data or attributes).

    ``fill="hatch"`` also draws every visible fill as hatch lines ``hatch_spacing`` apart
    (user units; default 1/100 of the drawing's larger side) at 45 degrees, by the shape's
    fill rule, and a fill-only shape's outline (:func:`~urctl.tasks.draw.svgfill.hatch_region`).
    ``<text>`` is drawn in a single-stroke Hershey font when ``hershey-fonts`` is installed
    (:func:`~urctl.tasks.draw.svgfill.text_lines`; its ``x``, ``y``, ``font-size`` and
    ``text-anchor``; ``tspan`` layout and other faces are not followed).
    """
    if fill not in FILLS:
        raise ValueError(f"unknown fill {fill!r}; use {', '.join(FILLS)}")
    data, name = _read_svg_bytes(source)
    se = _svgelements()
    try:
        doc = se.SVG.parse(io.BytesIO(_mark_unset(data)), reify=False)
    except (ValueError, IndexError, ET.ParseError) as exc:
        raise SvgParseError(f"{name}: cannot read the SVG ({exc})") from None
    # svgelements maps the root viewBox to pixels; undo it to stay in the document's units.
    viewport = getattr(doc, "viewbox_transform", None)
    to_user = np.linalg.inv(_matrix3(se.Matrix(viewport))) if viewport else np.eye(3)
    got = _Collected(se, name, to_user, fill)
    got.walk(doc, False)
    items, lettering, skips = got.items, got.lettering, got.skips
    if skipped is not None:
        skipped.extend(f"{n} <{tag}> {why}" for (tag, why), n in skips.items())
    if not items and not lettering:
        return []
    hatching = any(draw == "both" for _, _, draw, _ in items)
    # (the 1.0 stands in only where no fill is hatched: hatching with no spacing given sets it)
    spacing = 1.0 if hatch_spacing is None else hatch_spacing
    if tolerance is None or (hatching and hatch_spacing is None):
        # the defaults follow the drawing's larger side (its control points' extent)
        ctrl = [
            np.array(seg[1:]) @ M[:2, :2].T + M[:2, 2]
            for sub, M, _, _ in items
            for segs in sub
            for seg in segs
        ] + lettering
        if not ctrl:
            return []
        allc = np.concatenate(ctrl, axis=0)
        side = float(np.max(allc.max(axis=0) - allc.min(axis=0)))
        tolerance = max(side / 2000.0, 1e-9) if tolerance is None else tolerance
        spacing = max(side / 100.0, 1e-9) if hatch_spacing is None else hatch_spacing
    out: list[Array] = []
    for sub, M, draw, rule in items:
        lines = flatten_path(sub, tolerance, M)
        out.extend(lines)
        if draw == "both":
            out.extend(svgfill.hatch_region(lines, spacing, 45.0, rule))
    out.extend(lettering)
    return out


class _Collected:
    """What an SVG document shows, walked once: shapes to flatten (``items``: subpaths, their
    transform to user units, ``"line"`` or ``"both"`` (also hatch the fill), the fill rule),
    ``lettering`` (text strokes, already in user units) and ``skips`` (kind, reason: count)."""

    def __init__(self, se: Any, name: str, to_user: NDArray[Any], fill: str) -> None:
        self.se, self.name, self.to_user, self.fill = se, name, to_user, fill
        self.texts = svgfill.have_hershey()
        self.items: list[tuple[list[list[Segment]], Array, str, str]] = []
        self.lettering: list[Array] = []
        self.skips: dict[tuple[str, str], int] = {}

    def _skip(self, el: Any, why: str) -> None:
        self.skips[(_tag(el), why)] = self.skips.get((_tag(el), why), 0) + 1

    def walk(self, node: Any, in_use: bool) -> None:
        se = self.se
        for el in node:
            if isinstance(el, se.Use):
                self.walk(el, True)
            elif isinstance(el, list):  # groups, nested svg
                self.walk(el, in_use)
            elif (
                isinstance(el, se.Text)
                and self.texts
                and (
                    _skip_reason(el, in_use) is None or _has_fill(el)  # glyphs are filled
                )
            ):
                self.lettering.extend(_text_lines(el, self.to_user))
            elif isinstance(el, se.Text) and not self.texts:
                self._skip(
                    el,
                    "not drawn (install hershey-fonts: pip install 'urctl[draw]', or convert "
                    "text to paths)",
                )
            elif isinstance(el, (se.Text, se.Image)):
                self._skip(el, "not drawn")
            elif isinstance(el, se.Shape):
                self._shape(el, in_use)

    def _shape(self, el: Any, in_use: bool) -> None:
        se = self.se
        why = _skip_reason(el, in_use)
        hatch = self.fill == "hatch" and _has_fill(el)
        if why is not None and not hatch:
            self._skip(el, why)
            return
        try:
            path = se.Path(el)
        except (ValueError, IndexError) as exc:
            raise SvgParseError(f"{self.name}: a <{_tag(el)}> is malformed ({exc})") from None
        M = self.to_user @ _matrix3(path.transform)
        path.transform = se.Matrix()
        sub = _segments_of(path)
        if sub:
            rule = str(el.values.get("fill-rule", "nonzero")).strip().lower()
            rule = rule if rule in svgfill.FILL_RULES else "nonzero"
            self.items.append((sub, M, "both" if hatch else "line", rule))


def _fill_set(v: Any) -> bool:
    """True when the style values ``v`` give a fill: a colour (not none, transparent or
    unset) with an opacity above 0."""
    fill = str(v.get("fill", "none")).strip().lower()
    return fill not in ("none", "transparent", _UNSET_FILL) and _num(v.get("fill-opacity", 1)) > 0


def _has_fill(el: Any) -> bool:
    """True when the element's fill shows (a fill set, the element visible)."""
    v = el.values
    if str(v.get("visibility", "")).strip() in ("hidden", "collapse"):
        return False
    if _num(v.get("opacity", 1)) <= 0:
        return False
    return _fill_set(v)


def _text_lines(el: Any, to_user: NDArray[Any]) -> list[Array]:
    """A ``<text>`` element's Hershey strokes in user units (its transform applied)."""
    text = str(el.text or "")
    size = float(el.font_size or 16.0)
    anchor = str(el.values.get("text-anchor") or "start").strip()
    lines = svgfill.text_lines(text, float(el.x or 0.0), float(el.y or 0.0), size, anchor)
    M = to_user @ _matrix3(el.transform)
    return [p @ M[:2, :2].T + M[:2, 2] for p in lines]


def plan_svg_text(
    strokes_mm: Sequence[ArrayLike],
    paper_mm: tuple[float, float],
    *,
    show_travel: bool = True,
    pen_width_mm: float = 0.4,
) -> str:
    """SVG text of a drawing on its paper: strokes dark, pen-up moves light and dashed.

    Coordinates are paper mm (the SVG is ``W mm x H mm`` with a matching viewBox); paper y
    (up) becomes SVG y (down) so the picture looks as seen from above the paper.
    """
    w, h = paper_mm

    def fmt(p: Array) -> str:
        return " ".join(f"{x:.3f},{h - y:.3f}" for x, y in p)

    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:g}mm" height="{h:g}mm" '
        f'viewBox="0 0 {w:g} {h:g}">',
        f'  <rect x="0" y="0" width="{w:g}" height="{h:g}" fill="white" stroke="#cccccc" '
        'stroke-width="0.3"/>',
    ]
    arrs = [np.asarray(s, dtype=np.float64) for s in strokes_mm]
    if show_travel and len(arrs) > 1:
        lines.append(
            '  <g id="pen-up" fill="none" stroke="#ff9e9e" stroke-width="0.25" '
            'stroke-dasharray="1,1">'
        )
        for a, b in itertools.pairwise(arrs):
            lines.append(f'    <polyline points="{fmt(np.array([a[-1], b[0]]))}"/>')
        lines.append("  </g>")
    lines.append(
        f'  <g id="strokes" fill="none" stroke="#1a1a1a" stroke-width="{pen_width_mm:g}" '
        'stroke-linecap="round" stroke-linejoin="round">'
    )
    for s in arrs:
        pts = s if len(s) > 1 else np.vstack([s, s])
        lines.append(f'    <polyline points="{fmt(pts)}"/>')
    lines.append("  </g>")
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def write_plan_svg(
    strokes_mm: Sequence[ArrayLike],
    paper_mm: tuple[float, float],
    path: str | os.PathLike[str],
    *,
    show_travel: bool = True,
) -> Path:
    """Write :func:`plan_svg_text` to ``path``; return the path."""
    p = Path(path)
    p.write_text(plan_svg_text(strokes_mm, paper_mm, show_travel=show_travel), encoding="utf-8")
    return p
