"""SVG input (a small parser: shapes and paths flattened to polylines) and ``plan.svg`` output.

Parsed coordinates are SVG user units of the document, y down, after applying every
``transform`` on the way to the element. Supported: ``path`` (M L H V C S Q T A Z, absolute
and relative), ``line``, ``polyline``, ``polygon``, ``rect`` (with rounded corners),
``circle``, ``ellipse``, nested ``g``/``svg``/``a`` with ``matrix``, ``translate``, ``scale``,
``rotate``, ``skewX``, ``skewY`` transforms. ``defs``, ``clipPath``, ``mask``, ``symbol``,
``marker``, ``pattern``, ``text`` and ``display="none"`` subtrees are skipped.

Curves are flattened so no point of the true curve is farther than ``tolerance`` (user units)
from the polyline (Wang's bound for Bezier curves; arcs are first turned into cubics).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.tasks.draw.errors import ImageDecodeError, ImageNotFoundError, SvgParseError

__all__ = [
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

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NUM_RE = re.compile(_NUM)
_CMD_RE = re.compile(r"[MmLlHhVvCcSsQqTtAaZz]")
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7, "Z": 0}
_SKIP_TAGS = {
    "defs",
    "clipPath",
    "mask",
    "symbol",
    "marker",
    "pattern",
    "text",
    "style",
    "metadata",
    "title",
    "desc",
    "image",
    "linearGradient",
    "radialGradient",
}


class _Scanner:
    """Reads commands, numbers and arc flags from a path ``d`` string."""

    _ws = re.compile(r"[\s,]*")

    def __init__(self, d: str):
        self.d = d
        self.i = 0

    def skip(self) -> None:
        m = self._ws.match(self.d, self.i)
        self.i = m.end() if m else self.i

    def done(self) -> bool:
        self.skip()
        return self.i >= len(self.d)

    def command(self) -> str | None:
        self.skip()
        m = _CMD_RE.match(self.d, self.i)
        if not m:
            return None
        self.i = m.end()
        return m.group()

    def at_number(self) -> bool:
        self.skip()
        return _NUM_RE.match(self.d, self.i) is not None

    def number(self) -> float:
        self.skip()
        m = _NUM_RE.match(self.d, self.i)
        if not m:
            raise SvgParseError(
                f"path data: expected a number at character {self.i} of {self._excerpt()!r}; "
                "fix the path's d attribute"
            )
        self.i = m.end()
        return float(m.group())

    def flag(self) -> bool:
        self.skip()
        if self.i < len(self.d) and self.d[self.i] in "01":
            self.i += 1
            return self.d[self.i - 1] == "1"
        raise SvgParseError(
            f"path data: expected an arc flag 0 or 1 at character {self.i} of "
            f"{self._excerpt()!r}; fix the path's d attribute"
        )

    def _excerpt(self) -> str:
        return self.d[max(0, self.i - 20) : self.i + 20]


def _arc_to_cubics(
    p0: Array, rx: float, ry: float, phi_deg: float, large: bool, sweep: bool, p1: Array
) -> list[Segment]:
    """SVG elliptical arc (endpoint form) as cubic Bezier segments (SVG spec F.6.5)."""
    if np.allclose(p0, p1):
        return []
    rx, ry = abs(rx), abs(ry)
    if rx == 0 or ry == 0:
        return [("L", p0, p1)]
    phi = math.radians(phi_deg % 360.0)
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = (p0 - p1) / 2.0
    x1p = c * dx + s * dy
    y1p = -s * dx + c * dy
    lam = (x1p / rx) ** 2 + (y1p / ry) ** 2
    if lam > 1:
        rx *= math.sqrt(lam)
        ry *= math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * y1p * y1p - ry * ry * x1p * x1p
    den = rx * rx * y1p * y1p + ry * ry * x1p * x1p
    coef = math.sqrt(max(0.0, num / den)) if den > 0 else 0.0
    if large == sweep:
        coef = -coef
    cxp = coef * rx * y1p / ry
    cyp = -coef * ry * x1p / rx
    mid = (p0 + p1) / 2.0
    cx = c * cxp - s * cyp + mid[0]
    cy = s * cxp + c * cyp + mid[1]

    def ang(ux: float, uy: float, vx: float, vy: float) -> float:
        return math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)

    th1 = ang(1, 0, (x1p - cxp) / rx, (y1p - cyp) / ry)
    dth = ang((x1p - cxp) / rx, (y1p - cyp) / ry, (-x1p - cxp) / rx, (-y1p - cyp) / ry)
    if not sweep and dth > 0:
        dth -= 2 * math.pi
    elif sweep and dth < 0:
        dth += 2 * math.pi
    n = max(1, math.ceil(abs(dth) / (math.pi / 2) - 1e-9))
    step = dth / n
    k = 4.0 / 3.0 * math.tan(step / 4.0)

    def point(t: float) -> Array:
        x, y = rx * math.cos(t), ry * math.sin(t)
        return np.array([c * x - s * y + cx, s * x + c * y + cy])

    def deriv(t: float) -> Array:
        x, y = -rx * math.sin(t), ry * math.cos(t)
        return np.array([c * x - s * y, s * x + c * y])

    segs: list[Segment] = []
    t = th1
    a = p0.copy()
    for i in range(n):
        t2 = t + step
        b = p1.copy() if i == n - 1 else point(t2)
        segs.append(("C", a, a + k * deriv(t), b - k * deriv(t2), b))
        a, t = b, t2
    return segs


def parse_path_d(d: str) -> list[list[Segment]]:
    """Parse a path's ``d`` attribute into subpaths of line/quadratic/cubic segments.

    A closed subpath (Z) ends with a line back to its start. Raises :class:`SvgParseError`.
    """
    sc = _Scanner(d)
    subpaths: list[list[Segment]] = []
    cur = np.zeros(2)
    start = np.zeros(2)
    segs: list[Segment] | None = None
    last_cmd = ""
    last_ctrl: Array | None = None  # reflected control point for S / T
    cmd: str | None = None
    while not sc.done():
        c = sc.command()
        if c is None:
            if cmd is None or cmd in "Zz":
                raise SvgParseError(
                    f"path data must start with a command (M, L, C, ...), got {d[:30]!r}"
                )
            c = "l" if cmd == "m" else "L" if cmd == "M" else cmd
        if cmd is None and c not in "Mm":
            raise SvgParseError(f"path data must start with M (moveto), got {d[:30]!r}")
        cmd = c
        up = c.upper()
        rel = c != up
        if up == "Z":
            if segs is not None:
                if not np.allclose(cur, start):
                    segs.append(("L", cur.copy(), start.copy()))
                elif not segs:
                    segs.append(("L", cur.copy(), start.copy()))
                subpaths.append(segs)
                segs = None
            cur = start.copy()
            last_cmd, last_ctrl = "Z", None
            continue
        if not sc.at_number():
            raise SvgParseError(
                f"path command {c!r} needs {_ARGS[up]} numbers at character {sc.i}; "
                "fix the path's d attribute"
            )
        base = cur if rel else np.zeros(2)
        if up == "A":
            rx, ry, phi = sc.number(), sc.number(), sc.number()
            large, sweep = sc.flag(), sc.flag()
            args = [sc.number(), sc.number()]
        else:
            args = [sc.number() for _ in range(_ARGS[up])]
        if up == "M":
            if segs:
                subpaths.append(segs)
            cur = base + args
            start = cur.copy()
            segs = []
            last_cmd, last_ctrl = "M", None
            continue
        if segs is None:  # drawing after Z without M starts at the closed subpath's start
            segs = []
            start = cur.copy()
        if up == "L":
            p = base + args
            segs.append(("L", cur.copy(), p))
            cur, last_ctrl = p, None
        elif up == "H":
            p = np.array([(cur[0] if rel else 0.0) + args[0], cur[1]])
            segs.append(("L", cur.copy(), p))
            cur, last_ctrl = p, None
        elif up == "V":
            p = np.array([cur[0], (cur[1] if rel else 0.0) + args[0]])
            segs.append(("L", cur.copy(), p))
            cur, last_ctrl = p, None
        elif up in ("C", "S"):
            if up == "C":
                c1 = base + args[0:2]
                c2, p = base + args[2:4], base + args[4:6]
            else:
                smooth = last_cmd in ("C", "S") and last_ctrl is not None
                c1 = 2 * cur - last_ctrl if smooth and last_ctrl is not None else cur.copy()
                c2, p = base + args[0:2], base + args[2:4]
            segs.append(("C", cur.copy(), c1, c2, p))
            cur, last_ctrl = p, c2
        elif up in ("Q", "T"):
            if up == "Q":
                c1, p = base + args[0:2], base + args[2:4]
            else:
                smooth = last_cmd in ("Q", "T") and last_ctrl is not None
                c1 = 2 * cur - last_ctrl if smooth and last_ctrl is not None else cur.copy()
                p = base + args[0:2]
            segs.append(("Q", cur.copy(), c1, p))
            cur, last_ctrl = p, c1
        elif up == "A":
            p = base + args
            segs.extend(_arc_to_cubics(cur.copy(), rx, ry, phi, large, sweep, p))
            cur, last_ctrl = p, None
        last_cmd = up
    if segs:
        subpaths.append(segs)
    return subpaths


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


def _angle(v: str) -> float:
    return math.radians(float(v))


def parse_transform(text: str | None) -> Array:
    """3x3 affine matrix of an SVG ``transform`` attribute (functions applied right to left)."""
    M = np.eye(3)
    if not text:
        return M
    for name, args in re.findall(r"([a-zA-Z]+)\s*\(([^)]*)\)", text):
        v = [float(x) for x in _NUM_RE.findall(args)]
        T = np.eye(3)
        try:
            if name == "matrix":
                a, b, c, d, e, f = v
                T = np.array([[a, c, e], [b, d, f], [0, 0, 1.0]])
            elif name == "translate":
                T[0, 2] = v[0]
                T[1, 2] = v[1] if len(v) > 1 else 0.0
            elif name == "scale":
                T[0, 0] = v[0]
                T[1, 1] = v[1] if len(v) > 1 else v[0]
            elif name == "rotate":
                a = math.radians(v[0])
                R = np.array(
                    [[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]]
                )
                if len(v) == 3:
                    Tc = np.array([[1, 0, v[1]], [0, 1, v[2]], [0, 0, 1.0]])
                    Tm = np.array([[1, 0, -v[1]], [0, 1, -v[2]], [0, 0, 1.0]])
                    R = Tc @ R @ Tm
                T = R
            elif name == "skewX":
                T[0, 1] = math.tan(math.radians(v[0]))
            elif name == "skewY":
                T[1, 0] = math.tan(math.radians(v[0]))
            else:
                raise SvgParseError(
                    f"unknown SVG transform {name!r}; use matrix, translate, "
                    "scale, rotate, skewX or skewY"
                )
        except (ValueError, IndexError):
            raise SvgParseError(
                f"SVG transform {name}({args}) has the wrong number of arguments"
            ) from None
        M = M @ T
    return M


def _num(el: ET.Element, name: str, default: float = 0.0) -> float:
    v = el.get(name)
    if v is None:
        return default
    m = _NUM_RE.match(v.strip())
    if not m:
        raise SvgParseError(f"<{_tag(el)}> attribute {name}={v!r} is not a number")
    return float(m.group())


def _points_attr(text: str | None) -> Array:
    v = [float(x) for x in _NUM_RE.findall(text or "")]
    if len(v) % 2:
        v = v[:-1]
    return np.array(v, dtype=np.float64).reshape(-1, 2)


def _tag(el: ET.Element) -> str:
    return el.tag.rsplit("}", 1)[-1]


def _ellipse_path(cx: float, cy: float, rx: float, ry: float) -> list[list[Segment]]:
    d = (
        f"M{cx + rx},{cy} A{rx},{ry} 0 0 1 {cx},{cy + ry} A{rx},{ry} 0 0 1 {cx - rx},{cy} "
        f"A{rx},{ry} 0 0 1 {cx},{cy - ry} A{rx},{ry} 0 0 1 {cx + rx},{cy} Z"
    )
    return parse_path_d(d)


def _rect_path(x: float, y: float, w: float, h: float, rx: float, ry: float):
    if rx <= 0 and ry <= 0:
        return parse_path_d(f"M{x},{y} H{x + w} V{y + h} H{x} Z")
    rx = ry if rx <= 0 else rx
    ry = rx if ry <= 0 else ry
    rx, ry = min(rx, w / 2), min(ry, h / 2)
    return parse_path_d(
        f"M{x + rx},{y} H{x + w - rx} A{rx},{ry} 0 0 1 {x + w},{y + ry} V{y + h - ry} "
        f"A{rx},{ry} 0 0 1 {x + w - rx},{y + h} H{x + rx} A{rx},{ry} 0 0 1 {x},{y + h - ry} "
        f"V{y + ry} A{rx},{ry} 0 0 1 {x + rx},{y} Z"
    )


def _element_subpaths(el: ET.Element) -> list[list[Segment]]:
    tag = _tag(el)
    if tag == "path":
        return parse_path_d(el.get("d", ""))
    if tag == "line":
        p0 = np.array([_num(el, "x1"), _num(el, "y1")])
        p1 = np.array([_num(el, "x2"), _num(el, "y2")])
        return [[("L", p0, p1)]]
    if tag in ("polyline", "polygon"):
        P = _points_attr(el.get("points"))
        if len(P) == 0:
            return []
        if tag == "polygon" and len(P) > 1 and not np.allclose(P[0], P[-1]):
            P = np.vstack([P, P[:1]])
        if len(P) == 1:
            return [[("L", P[0], P[0])]]
        return [[("L", P[i], P[i + 1]) for i in range(len(P) - 1)]]
    if tag == "rect":
        w, h = _num(el, "width"), _num(el, "height")
        if w <= 0 or h <= 0:
            return []
        return _rect_path(
            _num(el, "x"), _num(el, "y"), w, h, _num(el, "rx", -1.0), _num(el, "ry", -1.0)
        )
    if tag == "circle":
        r = _num(el, "r")
        return _ellipse_path(_num(el, "cx"), _num(el, "cy"), r, r) if r > 0 else []
    if tag == "ellipse":
        rx, ry = _num(el, "rx"), _num(el, "ry")
        if rx <= 0 or ry <= 0:
            return []
        return _ellipse_path(_num(el, "cx"), _num(el, "cy"), rx, ry)
    return []


def _read_svg_root(source: str | os.PathLike[str] | bytes) -> tuple[ET.Element, str]:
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
    if _tag(root) != "svg":
        raise ImageDecodeError(name, f"root element is <{_tag(root)}>, not <svg>")
    return root, name


def _walk(el: ET.Element, M: Array, out: list[tuple[list[list[Segment]], Array]]) -> None:
    tag = _tag(el)
    if tag in _SKIP_TAGS or el.get("display") == "none":
        return
    if "display:none" in (el.get("style") or "").replace(" ", ""):
        return
    M = M @ parse_transform(el.get("transform"))
    if tag in ("svg", "g", "a", "switch"):
        for child in el:
            _walk(child, M, out)
        return
    sub = _element_subpaths(el)
    if sub:
        out.append((sub, M))


def parse_svg(
    source: str | os.PathLike[str] | bytes, tolerance: float | None = None
) -> list[Array]:
    """Polylines ``(n, 2)`` in document user units (y down) of every shape in an SVG.

    ``source`` is a file path, SVG text or bytes. ``tolerance`` (user units) bounds the
    flattening error; by default it is 1/2000 of the drawing's larger side. Raises
    :class:`ImageNotFoundError`, :class:`ImageDecodeError` (not XML / not SVG) or
    :class:`SvgParseError` (bad path data or attributes).
    """
    root, _name = _read_svg_root(source)
    items: list[tuple[list[list[Segment]], Array]] = []
    _walk(root, np.eye(3), items)
    if tolerance is None:
        ctrl = [
            np.array(seg[1:]) @ M[:2, :2].T + M[:2, 2]
            for sub, M in items
            for segs in sub
            for seg in segs
        ]
        if not ctrl:
            return []
        allc = np.concatenate(ctrl, axis=0)
        side = float(np.max(allc.max(axis=0) - allc.min(axis=0)))
        tolerance = max(side / 2000.0, 1e-9)
    out: list[Array] = []
    for sub, M in items:
        out.extend(flatten_path(sub, tolerance, M))
    return out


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
