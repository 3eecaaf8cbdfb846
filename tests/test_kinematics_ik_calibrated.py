"""IK of calibrated models (factory-sized DH corrections): every configuration recovered,
near the wrist, elbow and shoulder singularities included; every row passes the FK check.

Semantics checked (see kinematics/_calibrated.py): the solution set contains the
configuration the pose came from. Near the wrist singularity a calibrated arm can have
more than 8 solutions (a general 6R arm has up to 16); the wrist pair of slots then holds
the two nearest ``q_ref``, so these tests pass ``q_ref`` near (not at) the configuration.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import urctl
from urctl import se3

#: Largest FK residual of a returned row (m, and DESIGN.md's rotation metric): the brief's
#: 1e-10; Newton stops at 1e-14 and the rows are accepted at 1e-12.
RESID = 1e-10
#: A row "is" the configuration within this (rad, largest joint). The configurations below
#: are >= 1e-6 from the nominal singular values and the calibration moves the singularity
#: by ~1e-3, so rounding (1e-16) is amplified at most ~1e6 times: 1e-10; 1e-7 leaves margin
#: and is far below the spacing of distinct solutions there (measured >= 1e-4).
RECOVER = 1e-7
#: q_ref is the configuration plus noise this large (rad): near the wrist singularity the
#: slots keep the solutions nearest q_ref, and a reference within a few degrees must do.
REF_NOISE = 0.02

mm = st.floats(-2e-3, 2e-3)
mrad = st.floats(-2e-3, 2e-3)
six = arrays(np.float64, 6, elements=st.floats(-1.0, 1.0))


@st.composite
def calibrations(draw):
    """A nominal model plus factory-sized deltas: up to 2 mm in a/d, 2 mrad in alpha/theta."""
    base = urctl.model(draw(st.sampled_from(urctl.MODEL_NAMES)))
    dd, da, dal, dth = (draw(six) * 2e-3 for _ in range(4))
    return urctl.from_dh(
        base, d=base.d + dd, a=base.a + da, alpha=base.alpha + dal, q_offset=base.q_offset + dth
    )


@st.composite
def configurations(draw, model):
    q = draw(arrays(np.float64, 6, elements=st.floats(-math.pi, math.pi)))
    kind = draw(st.sampled_from(["free", "wrist", "elbow", "shoulder"]))
    eps = 10.0 ** draw(st.floats(-6.0, -2.0)) * draw(st.sampled_from([-1.0, 1.0]))
    if kind == "wrist":
        q[4] = eps + draw(st.sampled_from([0.0, math.pi]))
    elif kind == "elbow":
        q[2] = eps + draw(st.sampled_from([0.0, math.pi]))
    elif kind == "shoulder":  # q4 such that a2 c2 + a3 c23 + d5 s234 = eps (wrist on axis 1)
        a2, a3, d5 = model.a[1], model.a[2], model.d[4]
        s = (eps - a2 * math.cos(q[1]) - a3 * math.cos(q[1] + q[2])) / d5
        if abs(s) < 1.0:
            q[3] = math.asin(s) - q[1] - q[2]
    q = (q + math.pi) % (2 * math.pi) - math.pi
    # At an exact singularity (e.g. q = 0: stretched and wrist-aligned) the solutions form a
    # continuum and "the" configuration is not recoverable; keep >= 1e-7 away (the kinds
    # above are >= 1e-6 from the nominal singular values by construction).
    assume(float(urctl.singularity_measure(model, q)) >= 1e-7)
    return q


def check(model, q, q_ref):
    T = urctl.fk(model, q)
    sols = urctl.ik(model, T, q_ref)
    ok = np.all(np.isfinite(sols), axis=-1)
    Tq = urctl.fk(model, np.where(ok[:, None], sols, 0.0))
    assert np.all(se3.position_error(Tq, T)[ok] <= RESID)
    assert np.all(se3.rotation_error(Tq, T)[ok] <= RESID)
    dist = np.max(np.abs((sols - q + math.pi) % (2 * math.pi) - math.pi), axis=-1)
    assert np.nanmin(np.where(ok, dist, np.inf)) <= RECOVER, (q, dist)


@settings(max_examples=15)  # up to ~0.5 s per example near singularities
@given(st.data())
def test_calibrated_ik_recovers_every_configuration(data):
    model = data.draw(calibrations())
    q = data.draw(configurations(model))
    noise = data.draw(arrays(np.float64, 6, elements=st.floats(-REF_NOISE, REF_NOISE)))
    check(model, q, q + noise)


def test_calibrated_ik_sweep_has_no_misses():
    """A fixed sweep: wrist- and elbow-near configurations, 2 calibrations x 20, batched."""
    rng = np.random.default_rng(5)
    for k, name in enumerate(("ur5e", "ur10")):
        base = urctl.model(name)
        cal = urctl.from_dh(
            base,
            d=base.d + rng.uniform(-2e-3, 2e-3, 6),
            a=base.a + rng.uniform(-2e-3, 2e-3, 6),
            alpha=base.alpha + rng.uniform(-2e-3, 2e-3, 6),
            q_offset=rng.uniform(-2e-3, 2e-3, 6),
        )
        q = rng.uniform(-math.pi, math.pi, (20, 6))
        eps = 10.0 ** rng.uniform(-6, -2, 20) * rng.choice([-1, 1], 20)
        q[:, (4, 2)[k]] = eps + rng.choice([0.0, math.pi], 20)
        T = urctl.fk(cal, q)
        sols = urctl.ik(cal, T, q + rng.uniform(-REF_NOISE, REF_NOISE, q.shape))
        ok = np.all(np.isfinite(sols), axis=-1)
        Tq = urctl.fk(cal, np.where(ok[..., None], sols, 0.0))
        assert np.all(se3.position_error(Tq, T[:, None])[ok] <= RESID)
        dist = np.max(np.abs((sols - q[:, None] + math.pi) % (2 * math.pi) - math.pi), axis=-1)
        found = np.min(np.where(ok, dist, np.inf), axis=-1) <= RECOVER
        assert found.all(), q[~found]


def test_calibrated_ik_returns_all_eight_on_a_generic_pose():
    """Away from singularities and the workspace boundary all 8 branches are there and
    distinct, each within a few mrad of the nominal closed form's row in the same slot."""
    base = urctl.model("ur5e")
    cal = urctl.from_dh(base, d=base.d + 1e-3, a=base.a - 1e-3, q_offset=np.full(6, 1e-3))
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    T = urctl.fk(cal, q)
    sols = urctl.ik(cal, T, q)
    nominal = urctl.ik(base, T, q)
    assert np.all(np.isfinite(sols))
    # 0.05 rad: mm-level corrections move a solution by ~1e-2 rad at most at these poses.
    assert np.max(np.abs((sols - nominal + math.pi) % (2 * math.pi) - math.pi)) < 0.05
