"""Stroke ordering: permutation with reversal, never worse than the input or greedy order."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from urctl.tasks.draw.order import (
    greedy_order,
    improve_order,
    order_strokes,
    pen_up_travel,
    reloop_closed_strokes,
)

#: Relative slack for float summation when comparing travels.
TRAVEL_RTOL = 1e-9


def _random_strokes(
    seed: int, n: int, closed_frac: float = 0.3, min_points: int = 1
) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        c = rng.uniform(0, 200, 2)
        k = int(rng.integers(min_points, 6))
        s = c + np.cumsum(rng.normal(0, 5, (k, 2)), axis=0)
        if k >= 3 and rng.random() < closed_frac:
            s = np.vstack([s, s[:1]])
        out.append(s)
    return out


def _check_permutation(strokes, ordered):
    used = [False] * len(strokes)
    for s in ordered:
        hits = [
            i
            for i, t in enumerate(strokes)
            if not used[i] and (np.array_equal(s, t) or np.array_equal(s, t[::-1]))
        ]
        assert hits, "an ordered stroke is not one of the inputs (or its reverse)"
        used[hits[0]] = True
    assert all(used)


@given(st.integers(0, 2**31 - 1), st.integers(0, 60))
def test_order_is_a_permutation_with_reversal_and_never_worse(seed, n):
    strokes = _random_strokes(seed, n)
    order = order_strokes(strokes)
    assert sorted(order.index.tolist()) == list(range(n))
    ordered = order.apply(strokes)
    _check_permutation(strokes, ordered)
    travel = pen_up_travel(ordered)
    input_travel = pen_up_travel(strokes)
    greedy_travel = pen_up_travel(greedy_order(strokes).apply(strokes))
    assert travel <= input_travel * (1 + TRAVEL_RTOL) + 1e-12
    assert travel <= greedy_travel * (1 + TRAVEL_RTOL) + 1e-12


@given(st.integers(0, 2**31 - 1), st.integers(2, 40))
def test_improve_never_increases_travel_from_any_start(seed, n):
    strokes = _random_strokes(seed, n)
    rng = np.random.default_rng(seed)
    from urctl.tasks.draw.order import StrokeOrder

    start = StrokeOrder(rng.permutation(n), rng.random(n) < 0.5)
    before = pen_up_travel(start.apply(strokes))
    after = improve_order(strokes, start, kicks=20)
    assert pen_up_travel(after.apply(strokes)) <= before * (1 + TRAVEL_RTOL) + 1e-12
    _check_permutation(strokes, after.apply(strokes))


@pytest.mark.parametrize("seed", range(4))
def test_tiny_instances_reach_the_optimum(seed):
    n = 5
    strokes = _random_strokes(seed, n, closed_frac=0.0)
    best = np.inf
    for perm in itertools.permutations(range(n)):
        for flips in itertools.product((False, True), repeat=n):
            seq = [strokes[i][::-1] if f else strokes[i] for i, f in zip(perm, flips, strict=True)]
            best = min(best, pen_up_travel(seq))
    got = pen_up_travel(order_strokes(strokes).apply(strokes))
    assert got <= best * (1 + TRAVEL_RTOL) + 1e-9  # exact optimum on 5 strokes


def test_no_worse_than_vpype_linesort_two_opt():
    vp = pytest.importorskip("vpype")
    vpype_cli = pytest.importorskip("vpype_cli")
    for seed in range(3):
        # vpype drops 1-point lines, so give it strokes of 2+ points only
        strokes = _random_strokes(100 + seed, 300, min_points=2)
        doc = vp.Document()
        doc.add(vp.LineCollection([s[:, 0] + 1j * s[:, 1] for s in strokes]), 1)
        doc = vpype_cli.execute("linesort --two-opt", doc)
        theirs = [np.column_stack([ln.real, ln.imag]) for ln in doc.layers[1]]
        assert len(theirs) == len(strokes)
        ours = order_strokes(strokes).apply(strokes)
        assert pen_up_travel(ours) <= pen_up_travel(theirs)


def test_time_limit_is_respected():
    strokes = _random_strokes(7, 400)
    import time

    t = time.perf_counter()
    order = order_strokes(strokes, time_limit_s=0.05)
    # 3 s: the 0.05 s search cap plus the greedy pass, with slack for a loaded CI machine.
    assert time.perf_counter() - t < 3.0
    assert sorted(order.index.tolist()) == list(range(400))


def test_edge_cases():
    assert pen_up_travel([]) == 0.0
    one = [np.array([[0.0, 0.0], [1.0, 1.0]])]
    assert order_strokes(one).index.tolist() == [0]
    assert order_strokes([]).index.tolist() == []
    pts = [np.array([[float(i), 0.0]]) for i in range(5)]  # single-point strokes
    assert pen_up_travel(order_strokes(pts[::-1]).apply(pts[::-1])) == pytest.approx(4.0)


def test_reloop_starts_closed_strokes_near_their_neighbours():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], dtype=float)
    before = [np.array([[20.0, 12.0], [12.0, 12.0]]), square, np.array([[12.0, 9.0], [20.0, 9.0]])]
    after = reloop_closed_strokes(before)
    assert pen_up_travel(after) < pen_up_travel(before)
    np.testing.assert_array_equal(after[1][0], after[1][-1])
    assert polyline_len(after[1]) == pytest.approx(40.0)
    np.testing.assert_allclose(after[1][0], [10, 10])


def polyline_len(s):
    return float(np.sum(np.hypot(*np.diff(s, axis=0).T)))


@given(st.integers(0, 2**31 - 1))
def test_tour_undo_restores_the_exact_order(seed):
    from urctl.tasks.draw.order import StrokeOrder, _endpoints, _Tour

    rng = np.random.default_rng(seed)
    n = 12
    strokes = _random_strokes(seed, n, min_points=2)
    t = _Tour(_endpoints(strokes), StrokeOrder(rng.permutation(n), rng.random(n) < 0.5))
    before = (t.tour[:], t.flip[:], t.pos[:])
    t.log = []
    for _ in range(8):
        kind = rng.integers(3)
        if kind == 0:
            i, j = sorted(rng.integers(0, n, 2).tolist())
            t.reverse(i, j)
        elif kind == 1:
            i = int(rng.integers(0, n - 3))
            j = i + int(rng.integers(0, 3))
            choices = [p for p in range(-1, n) if not i - 1 <= p <= j]
            t.move(i, j, int(rng.choice(choices)), bool(rng.random() < 0.5))
        else:
            p1 = int(rng.integers(1, n - 2))
            p2 = int(rng.integers(p1 + 1, n))
            p3 = int(rng.integers(p2 + 1, n + 1)) if p2 + 1 <= n else n
            if p3 > p2:
                t.double_bridge(p1, p2, p3)
        assert sorted(t.tour) == list(range(n))
        assert all(t.pos[s] == k for k, s in enumerate(t.tour))
    t.undo(t.log)
    assert (t.tour, t.flip, t.pos) == before
