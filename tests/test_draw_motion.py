"""Time-optimal pen motion (issue 15): rounded and smoothed strokes stay within their
tolerance and keep their ends, hops leave and land vertically, and the TOPP pass meets the
limits and is time-optimal where the answer is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from urctl.tasks.draw import motion
from urctl.tasks.draw.motion import (
    DEFAULT_CLEAR_M,
    PenPiece,
    blend_polyline,
    hop_points,
    smooth_polyline,
    topp,
)


def _dist_to_polyline(P: np.ndarray, S: np.ndarray) -> np.ndarray:
    A, B = S[:-1], S[1:]
    AB = B - A
    L2 = np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-30)
    u = np.clip(np.einsum("nij,ij->ni", P[:, None] - A[None], AB) / L2, 0.0, 1.0)
    C = A[None] + u[..., None] * AB[None]
    return np.min(np.linalg.norm(P[:, None] - C, axis=2), axis=1)


polylines = st.lists(
    st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)), min_size=2, max_size=8
).map(lambda p: np.c_[np.asarray(p), np.zeros(len(p))])


@settings(max_examples=25, deadline=None)
@given(polylines, st.sampled_from([1e-4, 2e-4, 5e-4]))
def test_rounded_and_smoothed_strokes_keep_their_ends_and_stay_within_tolerance(P, tol):
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-6]
    P = P[keep]
    if len(P) < 2:
        return
    for fn in (blend_polyline, smooth_polyline):
        Q, stops = fn(P, tol)
        # the first and last point are the plan's exactly, and the motion stops there
        assert np.array_equal(Q[0], P[0]) and np.array_equal(Q[-1], P[-1])
        assert stops[0] and stops[-1]
        # never two stops in a row (the segment between would get no speed)
        assert not np.any(stops[:-1] & stops[1:])
        # within the tolerance of the plan (1e-9 m: round-off)
        assert np.max(_dist_to_polyline(Q, P)) <= tol + 1e-9


def test_a_reversal_is_a_stop_and_a_right_angle_is_rounded():
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.0]])
    Q, stops = smooth_polyline(P, 2e-4)
    far = np.argmax(Q[:, 0])
    assert stops[far] and Q[far, 0] == pytest.approx(0.01, abs=1e-12)  # reached exactly
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.01, 0.01, 0.0]])
    Q, stops = blend_polyline(P, 2e-4)
    assert stops.sum() == 2
    # the corner is cut (an arc, not the vertex) and the arc stays within the tolerance of
    # the two segments (1e-12 m: round-off)
    assert np.min(np.linalg.norm(Q - P[1], axis=1)) > 1e-5
    assert np.max(_dist_to_polyline(Q, P)) <= 2e-4 + 1e-12


def test_a_hop_leaves_and_lands_vertically_within_the_clearance():
    up = np.array([0.0, 0.0, 1.0])
    e, s = np.array([0.0, 0.0, -0.002]), np.array([0.03, 0.0, -0.002])
    H, t_max = hop_points(e, s, up, 0.005, 0.002)
    Q, _ = blend_polyline(H, np.inf, t_max)
    low = Q[:, 2] <= DEFAULT_CLEAR_M + 1e-12
    # below the clearance the pen is straight above one of the stroke ends (1e-12: round-off)
    xy_ok = np.minimum(np.abs(Q[low, 0] - e[0]), np.abs(Q[low, 0] - s[0])) < 1e-12
    assert np.all(xy_ok)
    assert Q[:, 2].max() == pytest.approx(0.005, abs=1e-12)
    assert np.array_equal(Q[0], e) and np.array_equal(Q[-1], s)


def _line(n=201, length=0.02):
    s = np.linspace(0.0, length, n)
    d = np.array([2.0, -1.0, 0.5, 0.0, 0.0, 1.0])  # rad per m of path
    return s, s[:, None] * d[None], d


def test_topp_on_a_straight_joint_line_is_bang_bang():
    s, q, _ = _line()
    v = np.full(6, 100.0)  # speed never binds
    a = np.full(6, 10.0)
    sd = topp(s, q, v, a)
    # closed form: accelerate then brake at a / max|d| = 5 m/s^2 over half the length each
    acc = 10.0 / 2.0
    peak = np.sqrt(acc * s[-1])
    assert sd.max() == pytest.approx(peak, rel=1e-9)  # the switch lies on the grid
    P = np.c_[s, np.zeros((len(s), 2))]
    pc = PenPiece.timed(
        "stroke", P, np.r_[True, np.zeros(len(s) - 2, bool), True], np.eye(3), q, v, a, np.inf
    )
    assert pc.duration == pytest.approx(2.0 * np.sqrt(s[-1] / acc), rel=1e-9)


def test_topp_meets_the_speed_and_tool_speed_limits():
    s, q, d = _line(401, 0.2)
    v = np.full(6, 0.5)  # binds on joint 0 (2 rad/m): path speed 0.25 m/s
    sd = topp(s, q, v, np.full(6, 50.0))
    assert np.max(np.abs(d[0]) * sd) <= 0.5 * (1 + 1e-9)
    assert sd.max() == pytest.approx(0.25, rel=1e-6)
    sd = topp(s, q, v, np.full(6, 50.0), v_tool=0.1)
    assert sd.max() == pytest.approx(0.1, rel=1e-9)


def test_piece_sampling_starts_and_ends_exactly_and_moves_along_the_points():
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.01, 0.01, 0.0]])
    Q, stops = smooth_polyline(P, 2e-4)
    q = np.c_[Q, np.zeros((len(Q), 3))]  # a stand-in joint path proportional to the position
    pc = PenPiece.timed("stroke", Q, stops, np.eye(3), q, np.full(6, 1.0), np.full(6, 5.0), 0.25)
    T0, _ = pc.sample(0.0)
    T1, tw = pc.sample(pc.duration)
    assert np.array_equal(T0[:3, 3], P[0]) and np.array_equal(T1[:3, 3], P[-1])
    assert np.all(tw == 0.0)
    pts = np.array([pc.sample(t)[0][:3, 3] for t in np.linspace(0, pc.duration, 57)])
    assert np.max(_dist_to_polyline(pts, P)) <= 2e-4 + 1e-9
    # sampled speeds stay under the path-speed bound (1e-9: round-off)
    speeds = [np.linalg.norm(pc.sample(t)[1][:3]) for t in np.linspace(0, pc.duration, 57)]
    assert max(speeds) <= 0.25 + 1e-9


def test_compiled_and_python_topp_passes_agree():
    kernel = motion._topp_kernel
    py = getattr(kernel, "py_func", None)
    if py is None:
        pytest.skip("numba not active: only the Python pass runs")
    s = np.linspace(0.0, 0.01, 60)
    q = np.c_[np.sin(40 * s), s, np.cos(30 * s), s**2, 0 * s, s]
    args = (
        np.diff(s),
        np.gradient(q, s, axis=0),
        np.gradient(np.gradient(q, s, axis=0), s, axis=0),
    )
    rest = (np.full(6, 1.0), np.full((60, 6), 8.0), np.full(60, 1e30), 0.0, 0.0)
    assert np.allclose(kernel(*args, *rest), py(*args, *rest), rtol=1e-12, atol=1e-15)
