"""The SVG parser (paths, shapes, transforms) and plan.svg output."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from urctl.errors import ImageDecodeError, ImageNotFoundError, SvgParseError
from urctl.tasks.draw.svg import (
    flatten_path,
    parse_path_d,
    parse_svg,
    parse_transform,
    plan_svg_text,
)

#: Flattening tolerance used in these tests (user units) and the float slack on top of it.
TOL = 0.01
SLACK = 1e-9


def _svg(body: str, extra: str = "") -> str:
    return f'<svg xmlns="http://www.w3.org/2000/svg" {extra}>{body}</svg>'


def test_lines_absolute_relative_h_v_and_close():
    subs = parse_path_d("M10 10 L20 10 h5 v5 H10 V12 l1,1 z m 5 5 l 1 0")
    polys = flatten_path(subs, TOL)
    assert len(polys) == 2
    np.testing.assert_allclose(
        polys[0], [[10, 10], [20, 10], [25, 10], [25, 15], [10, 15], [10, 12], [11, 13], [10, 10]]
    )
    # after z the current point is the subpath start (10, 10); m is relative to it
    np.testing.assert_allclose(polys[1], [[15, 15], [16, 15]])


def test_implicit_lineto_after_moveto_and_compact_numbers():
    polys = flatten_path(parse_path_d("M0,0 10,0 10-10m-5.5.5-1e1,0"), TOL)
    np.testing.assert_allclose(polys[0], [[0, 0], [10, 0], [10, -10]])
    np.testing.assert_allclose(polys[1], [[4.5, -9.5], [-5.5, -9.5]])


def _bezier(ctrl, t):
    ctrl = np.asarray(ctrl, float)
    n = len(ctrl) - 1
    return sum(math.comb(n, k) * (1 - t) ** (n - k) * t**k * ctrl[k] for k in range(n + 1))


def _dist_to_polyline(p, poly):
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1
    )
    return float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))


@pytest.mark.parametrize(
    "d, ctrl",
    [
        ("M0 0 C 10 20 30 20 40 0", [(0, 0), (10, 20), (30, 20), (40, 0)]),
        ("M0 0 c 10 20 30 20 40 0", [(0, 0), (10, 20), (30, 20), (40, 0)]),
        ("M0 0 Q 20 40 40 0", [(0, 0), (20, 40), (40, 0)]),
        ("M5 5 q 20 40 40 0", [(5, 5), (25, 45), (45, 5)]),
    ],
)
def test_bezier_flattening_within_tolerance(d, ctrl):
    poly = flatten_path(parse_path_d(d), TOL)[0]
    np.testing.assert_allclose(poly[0], ctrl[0])
    np.testing.assert_allclose(poly[-1], ctrl[-1])
    for t in np.linspace(0, 1, 101):
        assert _dist_to_polyline(_bezier(ctrl, t), poly) <= TOL + SLACK


def test_smooth_curves_reflect_control_points():
    a = flatten_path(parse_path_d("M0 0 C0 10 10 10 10 0 S20 -10 20 0"), TOL)[0]
    b = flatten_path(parse_path_d("M0 0 C0 10 10 10 10 0 C10 -10 20 -10 20 0"), TOL)[0]
    np.testing.assert_allclose(a, b)
    c = flatten_path(parse_path_d("M0 0 Q5 10 10 0 T20 0"), TOL)[0]
    d = flatten_path(parse_path_d("M0 0 Q5 10 10 0 Q15 -10 20 0"), TOL)[0]
    np.testing.assert_allclose(c, d)


def test_arcs_and_circles_stay_on_the_circle():
    poly = flatten_path(parse_path_d("M10 0 A10 10 0 0 1 -10 0 a10 10 0 0 1 20 0z"), TOL)[0]
    r = np.hypot(poly[:, 0], poly[:, 1])
    assert np.all(np.abs(r - 10) <= TOL + 1e-3)  # cubic arc approximation error ~3e-4 r
    polys = parse_svg(_svg('<circle cx="50" cy="40" r="20"/>'), TOL)
    r = np.hypot(polys[0][:, 0] - 50, polys[0][:, 1] - 40)
    assert np.all(np.abs(r - 20) <= TOL + 20 * 3e-4)
    np.testing.assert_allclose(polys[0][0], polys[0][-1])
    # compact flags "01" in an arc
    compact = flatten_path(parse_path_d("M10 0a10 10 0 01-20 0"), TOL)[0]
    np.testing.assert_allclose(compact[-1], [-10, 0], atol=1e-12)


def test_shapes_and_transforms():
    svg = _svg(
        '<g transform="translate(100 0)">'
        '<rect x="0" y="0" width="10" height="5"/>'
        '<line x1="0" y1="0" x2="3" y2="4" transform="scale(2)"/>'
        '<polyline points="0,0 1,1 2,0"/>'
        '<polygon points="0,0 4,0 4,4"/>'
        '<ellipse cx="0" cy="0" rx="4" ry="2" transform="rotate(90)"/>'
        "</g>"
        '<defs><path d="M0 0 L 1000 1000"/></defs>'
        '<path d="M0 0 L5 5" display="none"/>'
        '<text x="0" y="0">lettered</text>'
    )
    polys = parse_svg(svg, TOL)
    # the five shapes, then the text's Hershey strokes (tests/test_draw_svgfill.py)
    assert len(polys) > 5
    rect, line, pl, pg, el = polys[:5]
    np.testing.assert_allclose(rect, [[100, 0], [110, 0], [110, 5], [100, 5], [100, 0]])
    np.testing.assert_allclose(line, [[100, 0], [106, 8]])
    np.testing.assert_allclose(pl, [[100, 0], [101, 1], [102, 0]])
    np.testing.assert_allclose(pg[0], pg[-1])
    # ellipse rotated by 90 deg: extent 2 in x, 4 in y around (100, 0)
    np.testing.assert_allclose(el[:, 0].max() - el[:, 0].min(), 4, atol=0.05)
    np.testing.assert_allclose(el[:, 1].max() - el[:, 1].min(), 8, atol=0.05)


def test_transform_parsing():
    M = parse_transform("translate(10,20) rotate(90) scale(2, 3)")
    np.testing.assert_allclose(M @ [1, 1, 1], [10 - 3, 20 + 2, 1], atol=1e-12)
    M = parse_transform("matrix(1 0 0 1 5 6) rotate(180 1 1) skewX(45)")
    np.testing.assert_allclose(M @ [0, 1, 1], [5 + 2 - 1, 6 + 1, 1], atol=1e-12)
    with pytest.raises(SvgParseError):
        parse_transform("wobble(3)")
    with pytest.raises(SvgParseError):
        parse_transform("matrix(1 2)")


@pytest.mark.parametrize("d", ["L 10 10", "M 0 0 L 5", "M 0 0 A 1 1 0 2 1 5 5", "M0 0 C 1 2 3"])
def test_bad_path_data(d):
    with pytest.raises(SvgParseError):
        flatten_path(parse_path_d(d), TOL)


def test_bad_files(tmp_path):
    with pytest.raises(ImageNotFoundError):
        parse_svg(tmp_path / "none.svg")
    bad = tmp_path / "bad.svg"
    bad.write_text("<svg><path d='M0 0 L1 1'></svg")
    with pytest.raises(ImageDecodeError):
        parse_svg(bad)
    with pytest.raises(ImageDecodeError, match="not <svg>"):
        parse_svg("<html></html>")


coords = st.floats(-500, 500, allow_nan=False).map(lambda v: round(v, 3))
polyline_st = st.lists(st.tuples(coords, coords), min_size=2, max_size=30)


@given(polyline_st, st.booleans())
def test_polyline_path_round_trip(pts, relative):
    p = np.array(pts)
    if relative:
        rel = np.diff(p, axis=0)
        d = f"m{p[0, 0]},{p[0, 1]} " + " ".join(f"l{x:.6f} {y:.6f}" for x, y in rel)
    else:
        d = f"M{p[0, 0]},{p[0, 1]} " + " ".join(f"L{x} {y}" for x, y in p[1:])
    got = flatten_path(parse_path_d(d), TOL)
    assert len(got) == 1
    np.testing.assert_allclose(got[0], p, atol=1e-5)


@given(st.lists(polyline_st, min_size=1, max_size=5))
def test_plan_svg_round_trip(strokes):
    strokes = [np.array(s) for s in strokes]
    text = plan_svg_text(strokes, (1000.0, 1000.0), show_travel=True)
    got = parse_svg(text, TOL)
    # paper outline rect + one pen-up polyline per gap + the strokes (y flipped)
    n = len(strokes)
    assert len(got) == 1 + (n - 1) + n
    for s, g in zip(strokes, got[n:], strict=True):
        np.testing.assert_allclose(g, np.column_stack([s[:, 0], 1000.0 - s[:, 1]]), atol=1e-3)


def test_use_references_css_and_the_viewbox_units():
    svg = _svg(
        "<style>.hidden{display:none}</style>"
        '<defs><path id="p" d="M0 0 L10 10"/></defs>'
        '<use href="#p" x="5"/>'
        '<path class="hidden" d="M0 0 L50 50"/>'
        '<line x1="0" y1="0" x2="20" y2="0" style="display: none"/>',
        extra='width="100mm" height="100mm" viewBox="0 0 100 100"',
    )
    polys = parse_svg(svg, TOL)
    assert len(polys) == 1  # the referenced path once, moved by <use>; hidden ones not drawn
    # coordinates stay in viewBox units (not pixels), exactly (float rounding, 1e-9)
    np.testing.assert_allclose(polys[0], [[5, 0], [15, 10]], atol=1e-9)


# -- issue 16: honour what the SVG shows, and say what was skipped ----------------------

SHOWN = _svg(
    "<style>.ink{stroke:black;fill:none} .gone{stroke:none}</style>"
    '<defs><circle id="c" cx="0" cy="0" r="8" stroke="black" fill="none"/></defs>'
    '<use href="#c" x="20" y="20"/>'
    '<use xlink:href="#c" x="50" y="20"/>'
    '<line x1="10" y1="80" x2="90" y2="80" style="stroke:none"/>'
    '<line x1="10" y1="85" x2="90" y2="85" class="gone"/>'
    '<rect x="60" y="60" width="20" height="20" fill="black"/>'
    '<path d="M10 50 L40 50" class="ink"/>'
    '<path d="M10 60 L40 60"/>'
    '<text x="5" y="5">hi</text>',
    extra='xmlns:xlink="http://www.w3.org/1999/xlink" viewBox="0 0 100 100"',
)


def test_use_elements_are_drawn_where_they_place_their_reference():
    polys = parse_svg(SHOWN, TOL)
    # (the text "hi" at (5, 5) stands above y = 6)
    centres = sorted(
        tuple(np.round(p.mean(axis=0))) for p in polys if len(p) > 5 and p[:, 1].min() > 6
    )
    # both <use> (href and xlink:href) draw the r=8 circle at their x, y (float rounding)
    assert centres == [(20.0, 20.0), (50.0, 20.0)]


def test_invisible_and_fill_only_shapes_are_skipped_and_said():
    skipped: list[str] = []
    polys = parse_svg(SHOWN, TOL, skipped=skipped)
    # the text "hi" at (5, 5) is lettered above y = 6 (test_draw_svgfill); the lines below it
    ys = sorted(float(p[0, 1]) for p in polys if len(p) == 2 and p[0, 1] > 20)
    # drawn: the CSS-stroked path and the unstyled one (plotter convention); not the
    # stroke:none lines (style and CSS class) nor the filled square
    assert ys == [50.0, 60.0]
    assert not any(np.allclose(p.min(axis=0), [60, 60]) for p in polys)
    text = "; ".join(skipped)
    assert "2 <line> with no visible stroke" in text
    assert "1 <rect> fill-only" in text and "--fill hatch" in text
    assert "<text>" not in text


@pytest.mark.parametrize(
    ("attrs", "drawn"),
    [
        ('stroke="black"', True),
        ('stroke="black" stroke-width="0"', False),
        ('stroke="black" stroke-opacity="0"', False),
        ('stroke="black" visibility="hidden"', False),
        ('stroke="black" opacity="0"', False),
        ('stroke="none"', False),
        ('fill="red"', False),
        ('stroke="red" fill="red"', True),
        ("", True),
    ],
)
def test_stroke_visibility_decides(attrs, drawn):
    polys = parse_svg(_svg(f'<path d="M0 0 L10 0" {attrs}/>', 'viewBox="0 0 10 10"'), TOL)
    assert (len(polys) == 1) is drawn


def test_inherited_stroke_and_symbols_only_through_use():
    svg = _svg(
        '<g stroke="blue"><path d="M0 0 L10 0"/></g>'
        '<symbol id="s"><path d="M0 5 L10 5" stroke="black"/></symbol>'
        '<use href="#s" y="2"/>',
        'viewBox="0 0 20 20"',
    )
    skipped: list[str] = []
    polys = parse_svg(svg, TOL, skipped=skipped)
    # the group's stroke is inherited; the symbol is drawn once, where <use> puts it
    assert sorted(float(p[0, 1]) for p in polys) == [0.0, 7.0]
    assert skipped == ["1 <path> inside a <symbol> that no <use> shows"]


def test_plan_of_an_svg_lists_what_was_skipped(tmp_path):
    from urctl.tasks.draw import plan_drawing

    p = tmp_path / "s.svg"
    p.write_text(SHOWN)
    plan = plan_drawing(p, paper="a5")
    # two circles, two lines and the text "hi" (h: 2 strokes, i: stem and dot, ordered and
    # joined by the planner into as many strokes as it keeps)
    assert plan.stroke_count > 4
    assert plan.summary()["skipped"] == plan.skipped and len(plan.skipped) == 2
    assert plan.trace_mode is None  # an SVG is not traced
