"""Paper sizes, the paper -> base mapping and TCP goals for drawing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from urctl.errors import PaperSpecError, UrctlError
from urctl.se3 import pose_from_vector
from urctl.tasks.draw.paper import (
    T_base_paper_from_corner,
    T_base_paper_from_tcp,
    base_to_paper,
    check_margin,
    drawing_waypoints,
    paper_size_mm,
    paper_to_base,
    stroke_tcp_poses,
)

ROUND_TRIP_TOL_MM = 1e-9  # float64 round trip of mm values of order 1e3


def test_named_and_custom_paper_sizes():
    assert paper_size_mm("a4") == (210.0, 297.0)
    assert paper_size_mm("Letter") == (215.9, 279.4)
    assert paper_size_mm("200x150") == (200.0, 150.0)
    assert paper_size_mm("120.5 x 80mm") == (120.5, 80.0)
    assert paper_size_mm((100, 50)) == (100.0, 50.0)
    assert paper_size_mm("a4-landscape") == (297.0, 210.0)
    assert paper_size_mm("letter-l") == (279.4, 215.9)


@pytest.mark.parametrize(
    "spec",
    ["a9", "x", "0x10", "10x", "-5x5", "5000x10", (1, float("nan")), (1, 2, 3), "abc", (0, 10)],
)
def test_bad_paper_specs_raise_paper_spec_error(spec):
    with pytest.raises(PaperSpecError) as exc:
        paper_size_mm(spec)
    assert isinstance(exc.value, UrctlError)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("margin", [-1, 105, 200, float("inf")])
def test_bad_margins(margin):
    with pytest.raises(PaperSpecError):
        check_margin((210.0, 297.0), margin)


pose_vectors = st.tuples(
    *(st.floats(-0.8, 0.8) for _ in range(3)), *(st.floats(-3.0, 3.0) for _ in range(3))
).map(np.array)
points = st.lists(
    st.tuples(st.floats(-300, 300), st.floats(-300, 300)), min_size=1, max_size=20
).map(np.array)


@given(pose_vectors, points, st.floats(-0.05, 0.05))
def test_paper_to_base_round_trip(corner, pts, z_m):
    T = T_base_paper_from_corner(corner)
    p_base = paper_to_base(pts, T, z_m)
    back = base_to_paper(p_base, T)
    np.testing.assert_allclose(back[:, :2], pts, atol=ROUND_TRIP_TOL_MM)
    np.testing.assert_allclose(back[:, 2], z_m * 1e3, atol=ROUND_TRIP_TOL_MM)
    # Distances are preserved (metres vs mm).
    if len(pts) > 1:
        np.testing.assert_allclose(
            np.linalg.norm(p_base[1] - p_base[0]) * 1e3, np.linalg.norm(pts[1] - pts[0]), atol=1e-9
        )


@given(pose_vectors, points, st.floats(-3.0, 3.0))
def test_tcp_goals_point_into_the_paper(corner, pts, yaw):
    T = T_base_paper_from_corner(corner)
    poses = stroke_tcp_poses(pts, T, 0.0, yaw)
    z_paper = T[:3, 2]
    for P in poses:
        np.testing.assert_allclose(P[:3, 2], -z_paper, atol=1e-12)
        np.testing.assert_allclose(P[:3, :3].T @ P[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(P[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(poses[:, :3, 3], paper_to_base(pts, T), atol=1e-15)


def test_paper_frame_from_recorded_tcp_pose():
    corner = np.array([0.4, -0.1, 0.02, 0.3, -0.2, 0.1])
    T_paper = T_base_paper_from_corner(corner)
    T_tcp = stroke_tcp_poses(np.zeros((1, 2)), T_paper)[0]
    np.testing.assert_allclose(T_base_paper_from_tcp(T_tcp), T_paper, atol=1e-12)


def test_identity_corner_maps_mm_to_metres():
    p = paper_to_base(np.array([[210.0, 297.0]]), pose_from_vector(np.zeros(6)))
    np.testing.assert_allclose(p, [[0.210, 0.297, 0.0]])


def test_drawing_waypoints_lift_and_kinds():
    T = T_base_paper_from_corner([0.3, -0.2, 0.05, 0, 0, 0])
    strokes = [
        np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]]),
        np.array([[20.0, 20.0], [25.0, 20.0]]),
    ]
    wps = drawing_waypoints(strokes, T, lift_m=0.01)
    kinds = [w.kind for w in wps]
    assert kinds == ["travel", "down", "draw", "draw", "up", "travel", "down", "draw", "up"]
    z = np.array([w.T_base_tcp[2, 3] for w in wps])
    up = np.array([k in ("travel", "up") for k in kinds])
    np.testing.assert_allclose(z[up], 0.06)
    np.testing.assert_allclose(z[~up], 0.05)
    np.testing.assert_allclose(wps[4].T_base_tcp[:2, 3], [0.31, -0.195])
    with pytest.raises(PaperSpecError):
        drawing_waypoints(strokes, T, lift_m=0.0)
