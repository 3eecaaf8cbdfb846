"""Edges, tracing into polylines, simplification, merging and filtering."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from urctl.errors import NoEdgesError
from urctl.tasks.draw.edges import auto_canny_thresholds, detect_edges, thin_edges
from urctl.tasks.draw.strokes import (
    distance_to_strokes,
    drop_short_strokes,
    max_deviation,
    merge_strokes,
    polyline_length,
    sample_strokes,
    simplify_polyline,
    stroke_lengths,
    trace_edges,
)

#: Slack for float rounding in the deviation check (units of the points).
DEVIATION_SLACK = 1e-9


def _neighbour_count(e: np.ndarray) -> np.ndarray:
    p = np.pad(e.astype(int), 1)
    return sum(
        np.roll(np.roll(p, dr, 0), dc, 1) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc
    )[1:-1, 1:-1]


def test_edges_of_a_square_lie_on_its_border():
    img = np.full((100, 100), 255, np.uint8)
    img[30:70, 20:80] = 0
    e = detect_edges(img)
    rows, cols = np.nonzero(e)
    on_border = (np.minimum(np.abs(rows - 29.5), np.abs(rows - 69.5)) <= 2) | (
        np.minimum(np.abs(cols - 19.5), np.abs(cols - 79.5)) <= 2
    )
    assert on_border.all()
    assert e.sum() > 150
    lo, hi = auto_canny_thresholds(img)
    assert 0 < lo < hi


def test_explicit_thresholds_and_no_edges_error():
    img = np.full((64, 64), 200, np.uint8)
    img[:, 32:] = 180  # weak step: gradient ~80
    assert detect_edges(img, 20, 40, blur_sigma_px=0).any()
    with pytest.raises(NoEdgesError, match="lower the thresholds"):
        detect_edges(img, 400, 800)
    with pytest.raises(NoEdgesError):
        detect_edges(img, 50, 10)


@given(st.integers(0, 2**31 - 1))
def test_thinning_leaves_one_pixel_wide_curves(seed):
    rng = np.random.default_rng(seed)
    img = np.zeros((48, 48), np.uint8)
    for _ in range(4):
        p = rng.integers(0, 48, 4)
        cv2.line(img, (int(p[0]), int(p[1])), (int(p[2]), int(p[3])), 1, int(rng.integers(1, 4)))
    e = thin_edges(img > 0)
    nb = _neighbour_count(e)
    # A pixel with exactly two neighbours never has them touching each other (no corners).
    rr, cc = np.nonzero(e & (nb == 2))
    pe = np.pad(e, 1)
    for r, c in zip(rr, cc, strict=True):
        win = pe[r : r + 3, c : c + 3].copy()
        win[1, 1] = False
        (a, b) = np.argwhere(win)
        assert np.max(np.abs(a - b)) > 1
    # Thinning never disconnects: same number of 8-connected components.
    n_before = cv2.connectedComponents(img, connectivity=8)[0]
    n_after = cv2.connectedComponents(e.astype(np.uint8), connectivity=8)[0]
    assert n_after == n_before


def test_trace_circle_is_one_closed_stroke():
    img = np.zeros((80, 80), np.uint8)
    cv2.circle(img, (40, 40), 25, 1, 1)
    e = thin_edges(img > 0)
    strokes = trace_edges(e)
    assert len(strokes) == 1
    s = strokes[0]
    assert np.array_equal(s[0], s[-1])
    assert len(s) == e.sum() + 1
    r = np.hypot(s[:, 0] - 40, s[:, 1] - 40)
    assert np.all(np.abs(r - 25) < 1.5)


def test_trace_line_and_cross_cover_every_pixel_once():
    img = np.zeros((60, 60), np.uint8)
    cv2.line(img, (5, 5), (50, 30), 1, 1)
    strokes = trace_edges(thin_edges(img > 0))
    assert len(strokes) == 1
    assert {tuple(strokes[0][0]), tuple(strokes[0][-1])} == {(5.0, 5.0), (50.0, 30.0)}
    cv2.line(img, (5, 50), (50, 10), 1, 1)
    e = thin_edges(img > 0)
    strokes = trace_edges(e)
    assert 2 <= len(strokes) <= 3
    pts = {tuple(p) for s in strokes for p in s}
    assert pts == {(float(c), float(r)) for r, c in zip(*np.nonzero(e), strict=True)}


polylines = st.lists(
    st.tuples(st.floats(-100, 100), st.floats(-100, 100)), min_size=1, max_size=60
).map(lambda v: np.array(v, dtype=np.float64))


@given(polylines, st.floats(0.0, 5.0))
def test_simplify_max_deviation_within_tolerance(p, tol):
    q = simplify_polyline(p, tol)
    assert len(q) <= len(p)
    np.testing.assert_array_equal(q[0], p[0])
    np.testing.assert_array_equal(q[-1], p[-1])
    assert max_deviation(p, q) <= tol + DEVIATION_SLACK
    # q is a subsequence of p
    it = iter(map(tuple, p))
    assert all(any(x == y for y in it) for x in map(tuple, q))


def test_simplify_circle_reduces_points():
    t = np.linspace(0, 2 * np.pi, 500)
    p = np.column_stack([50 * np.cos(t), 50 * np.sin(t)])
    q = simplify_polyline(p, 0.2)
    assert len(q) < 80  # the optimum needs ~36 chords of sagitta 0.2 on r = 50
    assert max_deviation(p, q) <= 0.2


@given(polylines.filter(lambda p: len(p) >= 4), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_merge_rejoins_split_pieces(p, k, seed):
    # make points distinct so endpoints of different pieces do not coincide by accident
    p = p + np.arange(len(p))[:, None] * np.array([[1000.0, 0.0]])
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, len(p) - 1), size=min(k, len(p) - 2), replace=False))
    bounds = [0, *cuts.tolist(), len(p) - 1]
    pieces = [p[a : b + 1] for a, b in itertools.pairwise(bounds)]
    pieces = [x[::-1] if rng.random() < 0.5 else x for x in pieces]
    order = rng.permutation(len(pieces))
    merged = merge_strokes([pieces[i] for i in order], 1e-6)
    assert len(merged) == 1
    m = merged[0]
    assert np.array_equal(m, p) or np.array_equal(m, p[::-1])


def test_merge_closes_loops_and_keeps_separate_strokes():
    sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0.1]], dtype=float)
    far = np.array([[50, 50], [60, 50]], dtype=float)
    out = merge_strokes([sq, far], 0.5)
    assert len(out) == 2
    closed = next(s for s in out if len(s) > 2)
    np.testing.assert_array_equal(closed[0], closed[-1])


def test_drop_short_and_length():
    a = np.array([[0, 0], [3, 4]], dtype=float)
    b = np.array([[0, 0], [0.5, 0]], dtype=float)
    assert polyline_length(a) == 5.0
    assert [len(s) for s in drop_short_strokes([a, b, a[:1]], 1.0)] == [2]


@given(polylines.filter(lambda p: len(p) >= 2), st.floats(0.05, 2.0))
def test_distance_to_strokes_matches_exact_distance(p, spacing):
    rng = np.random.default_rng(0)
    q = rng.uniform(-120, 120, (20, 2))
    exact = np.array([max_deviation(x[None, :], p) for x in q])
    approx = distance_to_strokes(q, [p], spacing)
    assert np.all(approx >= exact - 1e-9)
    assert np.all(approx <= exact + spacing / 2 + 1e-9)
    on = sample_strokes([p], spacing)
    assert distance_to_strokes(on, [p], spacing).max() <= 1e-9


@given(st.lists(polylines, max_size=8))
def test_stroke_lengths_match_polyline_length(strokes):
    np.testing.assert_allclose(
        stroke_lengths(strokes), [polyline_length(s) for s in strokes], rtol=1e-9, atol=1e-9
    )
