"""The compiled primitives' early exit (:func:`urctl.collision._primitives._seg_solid_to`): a
segment-solid query asked only up to a level returns a sound lower bound, checked against the
signed distance sampled densely along the segment (numpy's ``sdf``, an independent path)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from urctl import se3
from urctl.collision import _numpy
from urctl.collision._primitives import GOLDEN_ITERATIONS, seg_solid, seg_solid_to

#: Dense samples along the segment: their minimum is above the true minimum by at most
#: half a sample spacing (the signed distance is 1-Lipschitz), here < 0.6 mm on 1.2 m.
SAMPLES = 1001

coord = st.floats(-0.6, 0.6, allow_nan=False)
size = st.floats(0.01, 0.4, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    a=st.tuples(coord, coord, coord),
    b=st.tuples(coord, coord, coord),
    rv=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
    dim=st.tuples(size, size, size),
    kind=st.sampled_from([1, 2]),
    enough=st.floats(-0.3, 0.8, allow_nan=False),
)
def test_an_early_answer_is_a_lower_bound_and_a_late_one_the_distance(
    a: tuple[float, float, float],
    b: tuple[float, float, float],
    rv: tuple[float, float, float],
    dim: tuple[float, float, float],
    kind: int,
    enough: float,
) -> None:
    A, B = np.array(a), np.array(b)
    c = np.zeros(3)
    R = se3.so3_exp(np.array(rv))
    D = np.array(dim)
    t = np.linspace(0.0, 1.0, SAMPLES)[:, None]
    dense = float(_numpy.sdf(A + t * (B - A), kind, c, R, D).min())
    spacing = np.linalg.norm(B - A) / (SAMPLES - 1)
    full = seg_solid(*A, *B, kind, c, R, D)
    early = seg_solid_to(*A, *B, kind, c, R, D, enough)
    # sound: never above the true minimum, which dense is at or above; a search run to the end
    # may exceed it by its last bracket (0.618**26 of the segment, < 5 um here)
    golden = 0.6180339887498949**GOLDEN_ITERATIONS * np.linalg.norm(B - A)
    assert early <= dense + golden + 1e-12
    assert early <= full + 1e-12
    if early < enough:
        # not stopped early: the golden search ran to the end, the same value as the full one
        assert early == full
    else:
        # stopped early: the bound answers "at least enough", and the distance is indeed that
        assert dense + 0.5 * spacing >= enough - 1e-9
