"""Independent tests of urctl.collision.checker and its kernels (issue 12).

- the compiled kernels against the batched numpy path (and the pure-Python kernels);
- the distance primitives against brute force (dense sampling and refinement of convex
  one-dimensional functions, clamp-based closed forms for boxes and cylinders);
- the motion bound behind the edge proofs against dense sampling of straight joint motions;
- ``step_fraction`` and ``edge_free`` soundness: every sampled configuration they vouch for
  keeps every margin.
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import urctl
from urctl.collision import (
    Box,
    CollisionChecker,
    Cylinder,
    HeldObject,
    Margins,
    Scene,
    Sphere,
    _kernels,
    _numpy,
)
from urctl.collision.checker import MAX_EVALS
from urctl.collision.scene import rpy_matrix
from urctl.errors import InvalidInputError
from urctl.kinematics.fk import fk_all
from urctl.tools import GRIPPER, PEN

UR5 = urctl.model("ur5")
Q_HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])

#: Golden-section search along a segment stops with a bracket of 0.618**26 of the segment;
#: the signed distance is 1-Lipschitz, so its value is within this fraction of the segment's
#: length of the true minimum (first order: the minimum may sit at a kink, e.g. inside a box).
GOLDEN_REL = 0.6180339887498949**_kernels.GOLDEN_ITERATIONS
#: Clearance below zero tolerated on sampled configurations that a proof vouches for: the
#: proof leaves nothing, this is rounding of the distance arithmetic (~1e-16 m) with room.
PROOF_TOL = 1e-9

seeds = st.integers(0, 2**31 - 1)
coord = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(coord, coord, coord).map(np.array)
joint = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
qs = st.tuples(*[joint] * 6).map(np.array)


# -- scenes and checkers -------------------------------------------------------------------
def random_obstacles(rng: np.random.Generator, n: int) -> tuple:
    """``n`` obstacles cycling through sphere, box, cylinder, around the UR5's workspace."""
    out = []
    for k in range(n):
        c = rng.uniform([-0.7, -0.7, 0.05], [0.7, 0.7, 0.8])
        rpy = rng.uniform(-math.pi, math.pi, 3)
        kind = (k + int(rng.integers(3))) % 3
        if kind == 0:
            out.append(Sphere(c, rng.uniform(0.02, 0.15)))
        elif kind == 1:
            out.append(Box(c, rng.uniform(0.02, 0.4, 3), rpy))
        else:
            out.append(Cylinder(c, rng.uniform(0.02, 0.12), rng.uniform(0.05, 0.5), rpy))
    return tuple(out)


def every_kind(rng: np.random.Generator) -> tuple:
    """One sphere, one box, one cylinder (and a random extra), so every kind is exercised."""
    o = random_obstacles(rng, 6)
    kinds = {}
    for x in o:
        kinds.setdefault(x.kind, x)
    return tuple(kinds.values()) + o[:1]


def tilted(rpy: tuple[float, float, float], z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[2, 3] = z
    return T


SETUPS = {
    # name: (model, tool, T_world_base, holding a cube)
    "ur5": ("ur5", None, np.eye(4), False),
    "ur5-gripper": ("ur5", GRIPPER, np.eye(4), False),
    "ur5-held": ("ur5", GRIPPER, np.eye(4), True),
    "ur10e-pen": ("ur10e", PEN, np.eye(4), False),
    "ur5-tilted": ("ur5", GRIPPER, tilted((0.4, -0.25, 0.0), 0.35), False),
    "ur3e-wall": ("ur3e", None, tilted((math.pi / 2, 0.0, 0.3), 0.6), False),
}


@functools.cache
def make(name: str, seed: int | None, n_obs: int = 0, exact: bool = True) -> CollisionChecker:
    """A checker of set-up ``name``; ``exact=False``: the capsules alone (what the numpy path
    computes, so the comparisons with it use that)."""
    model, tool, T, holding = SETUPS[name]
    obs = () if seed is None else every_kind(np.random.default_rng(seed))[: max(n_obs, 0) or None]
    held = HeldObject(GRIPPER.T_tool0_tcp, 0.04) if holding else None
    return CollisionChecker(urctl.model(model), Scene(obs, T), tool, held, exact=exact)


def random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-math.pi, math.pi, (n, 6))


def near_home(rng: np.random.Generator, n: int, spread: float = 0.7) -> np.ndarray:
    """Configurations around the home pose (uniform ones are mostly in collision)."""
    return Q_HOME + rng.normal(0.0, spread, (n, 6))


# -- kernels against the numpy path --------------------------------------------------------
def _pair_value(chk: CollisionChecker, q: np.ndarray, info: np.ndarray, args: tuple) -> float:
    """The numpy path's value of the pair ``info`` at ``q`` (the candidate it tags so)."""
    N = 1
    W = _numpy.world(q[None], chk._dh, chk._cb, chk._cp)[0]
    kind, a, b = (int(v) for v in info)
    cr = chk._cr
    cmarg, smarg, emarg = args[5], args[8], args[14]
    assert N == 1
    if kind == 1:
        z = W[a] @ chk._plane[:3] + chk._plane[3]
        return float(np.min(z) - cr[a] - cmarg[a])
    if kind == 0:
        d = _numpy.seg_seg(W[a, 0], W[a, 1], W[b, 0], W[b, 1])
        return float(d - cr[a] - cr[b] - smarg)
    k = b
    if chk._ok[k] == 0:
        d = _numpy.pt_seg(chk._oc[k], W[a, 0], W[a, 1]) - chk._odim[k, 0]
    else:
        d = _numpy.seg_solid(
            W[a, 0][None], W[a, 1][None], int(chk._ok[k]), chk._oc[k], chk._oR[k], chk._odim[k]
        )[0]
    return float(d - cr[a] - emarg)


@pytest.mark.parametrize("setup", ["ur5-held", "ur10e-pen", "ur3e-wall"])
@settings(max_examples=8)  # the numpy path is slow-ish: 3 set-ups x 8 scenes x 48 configurations
@given(seed=seeds)
def test_kernels_match_numpy_path(setup: str, seed: int) -> None:
    chk = make(setup, seed % 50, exact=False)  # 50 scenes per set-up: cached checkers
    rng = np.random.default_rng(seed)
    Q = np.vstack([random_q(rng, 24), near_home(rng, 24)])
    for args, query in ((chk._args0, chk.distance), (chk._args, chk.clearance)):
        d_k = query(Q)
        _, info_k = chk._batch(Q, args)
        d_n, info_n = _numpy.clearance_batch(Q, args)
        # 1e-9 m: the same formulas in a different order (numpy reductions, golden section
        # in lockstep); a comparison of two nearly equal golden probes may flip, which moves
        # the result by at most the golden bracket (GOLDEN_REL of a <= 1.5 m segment)
        np.testing.assert_allclose(d_k, d_n, atol=1e-9 + 1.5 * GOLDEN_REL * 1e-3)
        for n in np.flatnonzero(np.any(info_k != info_n, axis=-1)):
            # a tie: the kernel's pair, valued by the numpy path, is the minimum too
            v = _pair_value(chk, Q[n], info_k[n], args)
            assert v == pytest.approx(d_n[n], abs=1e-9), (info_k[n], info_n[n])


def test_kernels_match_numpy_path_with_obstacles_in_contact() -> None:
    """Configurations where obstacles are placed on the arm: negative distances agree too."""
    rng = np.random.default_rng(7)
    Q = random_q(rng, 16)
    chk0 = CollisionChecker(UR5, tool=GRIPPER)
    for q in Q:
        W, _ = chk0.world_capsules(q)
        p = W[rng.integers(len(W)), rng.integers(2)]
        obs = (
            Sphere(p + rng.normal(0, 0.02, 3), 0.05),
            Box(p + rng.normal(0, 0.05, 3), (0.1, 0.2, 0.05), rng.uniform(-3, 3, 3)),
            Cylinder(p + rng.normal(0, 0.05, 3), 0.04, 0.3, rng.uniform(-3, 3, 3)),
        )
        chk = CollisionChecker(UR5, Scene(obs), GRIPPER, exact=False)
        d_k = chk.distance(q[None])
        d_n, _ = _numpy.clearance_batch(q[None], chk._args0)
        assert d_k[0] < 0.05
        # 1e-9 m plus the golden bracket: see test_kernels_match_numpy_path
        np.testing.assert_allclose(d_k, d_n, atol=1e-9 + 1.5 * GOLDEN_REL * 1e-3)


def test_single_configuration_paths_agree() -> None:
    chk = make("ur5-gripper", 3)
    Q = random_q(np.random.default_rng(1), 30)
    d = chk.distance(Q)
    c = chk.clearance(Q)
    for n, q in enumerate(Q):
        assert chk.clearance1(q) == c[n]  # the same compiled kernel: bit for bit
        assert chk.step_fraction(q, np.zeros(6))[0] == c[n]
        _, _, dist = chk.closest(q)
        assert dist == d[n]
    # clearance is distance minus margins: never above distance minus the smallest margin
    m = chk.margins
    assert np.all(c <= d - min(m.table_m, m.self_m, m.obstacle_m, m.touch_m) + 1e-12)


@pytest.mark.parametrize("setup", sorted(SETUPS))
def test_free_answers_as_the_full_query(setup: str) -> None:
    """``free`` (the target query: it skips pairs shown clear and stops at the first pair
    below its margin, and stops a link pair's pieces at the first piece pair below) must give
    the sign of the full query everywhere: uniform configurations (mostly in collision), ones
    near home and ones grazing the obstacles, with the margins and without."""
    rng = np.random.default_rng(sum(map(ord, setup)))
    for seed in range(4):
        chk = make(setup, seed, 8)
        Q = np.vstack([random_q(rng, 400), near_home(rng, 400), near_home(rng, 400, 1.5)])
        for with_margins, full in ((True, chk.clearance), (False, chk.distance)):
            v = full(Q)
            f = chk.free(Q, with_margins)
            assert f.dtype == np.bool_ and f.shape == v.shape
            assert np.array_equal(f, v >= 0.0), np.flatnonzero(f != (v >= 0.0))[:5]
    assert chk.free(Q[0]).shape == () and chk.free(Q.reshape(-1, 2, 6)).shape == (600, 2)
    with pytest.raises(InvalidInputError, match="shape"):
        chk.free(np.zeros(5))
    with pytest.raises(InvalidInputError, match="finite"):
        chk.free(np.full(6, np.nan))


def test_large_batch_uses_parallel_kernel_and_agrees() -> None:
    chk = make("ur5-gripper", 4)
    Q = random_q(np.random.default_rng(2), 5000)  # >= 4096: the parallel kernel
    d_big = chk.distance(Q)
    d_small = np.concatenate([chk.distance(Q[i : i + 1000]) for i in range(0, 5000, 1000)])
    assert np.array_equal(d_big, d_small)  # the same per-configuration kernel
    assert np.array_equal(chk.free(Q, with_margins=False), d_big >= 0.0)  # free's too
    assert chk.distance(Q.reshape(50, 100, 6)).shape == (50, 100)


def test_no_numba_dispatch_gives_same_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    chk = make("ur5-tilted", 5)
    Q = random_q(np.random.default_rng(3), 200)
    d_fast, c_fast = chk.distance(Q), chk.clearance(Q)
    monkeypatch.setattr(_kernels, "HAVE_NUMBA", False)
    d_np, c_np = chk.distance(Q), chk.clearance(Q)
    # see test_kernels_match_numpy_path
    np.testing.assert_allclose(d_np, d_fast, atol=1e-9 + 1.5 * GOLDEN_REL * 1e-3)
    np.testing.assert_allclose(c_np, c_fast, atol=1e-9 + 1.5 * GOLDEN_REL * 1e-3)
    _, _, dist = chk.closest(Q[0])
    assert dist == pytest.approx(d_fast[0], abs=1e-9)


_NO_NUMBA_SCRIPT = r"""
import json, sys, numpy as np, urctl
from urctl.collision import Box, CollisionChecker, Cylinder, Scene, Sphere, _kernels
assert not _kernels.HAVE_NUMBA
from urctl.tools import GRIPPER
obs = (Sphere((0.3, 0.2, 0.4), 0.08), Box((-0.3, 0.3, 0.3), (0.1, 0.3, 0.2), (0.2, 0.1, 0.5)),
       Cylinder((0.2, -0.4, 0.3), 0.05, 0.4, (1.0, 0.0, 0.0)))
chk = CollisionChecker(urctl.model("ur5"), Scene(obs), GRIPPER)
Q = np.array(json.loads(sys.argv[1]))
out = {"distance": chk.distance(Q).tolist(), "clearance1": [chk.clearance1(q) for q in Q],
       "step": [chk.step_fraction(q, Q[0] - q) for q in Q[1:3]],
       "edge": chk.edge(Q[0], Q[1])}
print(json.dumps(out))
"""


def test_pure_python_kernels_match_compiled() -> None:
    """URCTL_NO_NUMBA=1 in a fresh interpreter: the uncompiled kernels give the same numbers."""
    if not _kernels.HAVE_NUMBA:
        pytest.skip("numba not installed: nothing compiled to compare with")
    obs = (
        Sphere((0.3, 0.2, 0.4), 0.08),
        Box((-0.3, 0.3, 0.3), (0.1, 0.3, 0.2), (0.2, 0.1, 0.5)),
        Cylinder((0.2, -0.4, 0.3), 0.05, 0.4, (1.0, 0.0, 0.0)),
    )
    chk = CollisionChecker(UR5, Scene(obs), GRIPPER)
    Q = np.vstack(
        [Q_HOME, [0.8, -1.2, 1.3, -1.7, -1.57, 0.0], random_q(np.random.default_rng(4), 6)]
    )
    env = dict(os.environ, URCTL_NO_NUMBA="1")
    res = subprocess.run(
        [sys.executable, "-c", _NO_NUMBA_SCRIPT, json.dumps(Q.tolist())],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=True,
    )
    out = json.loads(res.stdout)
    # 1e-12 m: the numpy path without numba (distance) and the same Python source compiled
    # or interpreted (clearance1, step, edge) differ by rounding only (no fastmath)
    np.testing.assert_allclose(out["distance"], chk.distance(Q), atol=1e-9)
    np.testing.assert_allclose(out["clearance1"], [chk.clearance1(q) for q in Q], atol=1e-12)
    np.testing.assert_allclose(
        out["step"], [chk.step_fraction(q, Q[0] - q) for q in Q[1:3]], rtol=1e-9, atol=1e-12
    )
    st_, cmin, _frac, n = chk.edge(Q[0], Q[1])
    assert out["edge"][0] == st_ and out["edge"][3] == n
    assert out["edge"][1] == pytest.approx(cmin, abs=1e-12)


# -- primitives against brute force --------------------------------------------------------
def convex_min(f, n: int = 2001, levels: int = 4) -> float:  # type: ignore[no-untyped-def]
    """Minimum over [0, 1] of a convex function evaluated on arrays: a grid, then finer grids
    around the best point (for a convex f the minimiser lies between its grid neighbours)."""
    lo, hi = 0.0, 1.0
    best = math.inf
    for _ in range(levels):
        t = np.linspace(lo, hi, n)
        v = f(t)
        i = int(np.argmin(v))
        best = min(best, float(v[i]))
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, n - 1)]
    return best


def brute_pt_seg(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return convex_min(lambda t: np.linalg.norm(a + t[:, None] * (b - a) - p, axis=-1))


def _proj_dist(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points x (n, 3) to segment a-b by clamped projection."""
    d = b - a
    L = float(d @ d)
    t = np.zeros(len(x)) if L == 0.0 else np.clip((x - a) @ d / L, 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d - x, axis=-1)


def brute_seg_seg(p1, q1, p2, q2) -> float:  # type: ignore[no-untyped-def]
    # min over s of the (convex) distance from p1 + s (q1 - p1) to segment 2
    return convex_min(lambda s: _proj_dist(p1 + s[:, None] * (q1 - p1), p2, q2))


def box_sdf_clamp(x: np.ndarray, c, R, half) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Box signed distance the other way round: clamp to the box outside, faces inside."""
    loc = (x - c) @ R
    out = np.linalg.norm(loc - np.clip(loc, -half, half), axis=-1)
    inside = np.all(np.abs(loc) <= half, axis=-1)
    depth = np.min(half - np.abs(loc), axis=-1)
    return np.where(inside, -depth, out)


def cyl_sdf_clamp(x: np.ndarray, c, R, r: float, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    loc = (x - c) @ R
    rho = np.hypot(loc[:, 0], loc[:, 1])
    scale = np.where(rho > r, r / np.maximum(rho, 1e-300), 1.0)
    near = np.column_stack([loc[:, 0] * scale, loc[:, 1] * scale, np.clip(loc[:, 2], -h, h)])
    out = np.linalg.norm(loc - near, axis=-1)
    inside = (rho <= r) & (np.abs(loc[:, 2]) <= h)
    depth = np.minimum(r - rho, h - np.abs(loc[:, 2]))
    return np.where(inside, -depth, out)


def brute_seg_solid(a, b, kind, c, R, dim) -> float:  # type: ignore[no-untyped-def]
    if kind == 1:
        return convex_min(lambda t: box_sdf_clamp(a + t[:, None] * (b - a), c, R, dim))
    return convex_min(lambda t: cyl_sdf_clamp(a + t[:, None] * (b - a), c, R, dim[0], dim[1]))


def k_seg_seg(p1, q1, p2, q2) -> float:  # type: ignore[no-untyped-def]
    return float(_kernels.seg_seg(*p1, *q1, *p2, *q2))


def n_seg_seg(p1, q1, p2, q2) -> float:  # type: ignore[no-untyped-def]
    return float(_numpy.seg_seg(p1[None], q1[None], p2[None], q2[None])[0])


SEG_SEG = {"kernel": k_seg_seg, "numpy": n_seg_seg}

#: Closed-form segment distances against the refined brute force: the refinement's last grid
#: spacing is ~1e-12 of the segment; Ericson's formulas lose a few digits for near-parallel
#: segments (a * e - b * b cancels: about sqrt(machine epsilon) ~ 1.5e-8 relative to the
#: lengths, measured 2e-9 m), so 3e-8 m on segments up to 2 m long.
SEG_TOL = 3e-8


def _check_seg_seg(p1, q1, p2, q2) -> None:  # type: ignore[no-untyped-def]
    want = min(brute_seg_seg(p1, q1, p2, q2), brute_seg_seg(p2, q2, p1, q1))
    for name, f in SEG_SEG.items():
        assert f(p1, q1, p2, q2) == pytest.approx(want, abs=SEG_TOL), name
        assert f(q2, p2, q1, p1) == pytest.approx(want, abs=SEG_TOL), name + " (swapped)"


@given(vec3, vec3, vec3, vec3)
def test_seg_seg_matches_brute_force(p1, q1, p2, q2) -> None:  # type: ignore[no-untyped-def]
    _check_seg_seg(p1, q1, p2, q2)


@given(vec3, vec3, vec3, st.floats(-2, 2), st.floats(-2, 2), st.floats(-1e-7, 1e-7))
def test_seg_seg_parallel_and_nearly_parallel(p1, d, off, s0, s1, tilt) -> None:  # type: ignore[no-untyped-def]
    q1 = p1 + d
    p2 = p1 + off + s0 * d
    q2 = p1 + off + s1 * d + tilt
    _check_seg_seg(p1, q1, p2, q2)


@given(vec3, vec3, vec3)
def test_seg_seg_degenerate(p, a, b) -> None:  # type: ignore[no-untyped-def]
    want = brute_pt_seg(p, a, b)
    for name, f in SEG_SEG.items():
        assert f(p, p, a, b) == pytest.approx(want, abs=SEG_TOL), name
        assert f(a, b, p, p) == pytest.approx(want, abs=SEG_TOL), name
        # two points: their distance (exact up to rounding)
        assert f(p, p, a, a) == pytest.approx(float(np.linalg.norm(p - a)), abs=1e-15), name


def test_seg_seg_fixed_cases() -> None:
    z = np.zeros(3)
    x = np.array([1.0, 0, 0])
    cases = [
        # crossing at right angles 0.3 apart
        ((z - x, z + x, np.array([0, -1.0, 0.3]), np.array([0, 1.0, 0.3])), 0.3),
        # collinear, overlapping
        ((z, 2 * x, x, 3 * x), 0.0),
        # collinear, a gap of 0.5
        ((z, x, 1.5 * x, 3 * x), 0.5),
        # parallel, offset 0.2, overlapping in x
        ((z, x, np.array([0.5, 0.2, 0]), np.array([2.0, 0.2, 0])), 0.2),
        # parallel, offset 0.2, disjoint in x (gap 1): endpoint distance
        ((z, x, np.array([2.0, 0.2, 0]), np.array([3.0, 0.2, 0])), math.hypot(1.0, 0.2)),
        # touching at an endpoint
        ((z, x, x, x + np.array([0, 1.0, 0])), 0.0),
    ]
    for args, want in cases:
        for name, f in SEG_SEG.items():
            # 1e-12: these closed forms are exact up to rounding of unit-size numbers
            assert f(*args) == pytest.approx(want, abs=1e-12), (name, want)


@given(vec3, vec3, vec3)
def test_pt_seg_matches_brute_force(p, a, b) -> None:  # type: ignore[no-untyped-def]
    want = brute_pt_seg(p, a, b)
    # SEG_TOL: see there
    assert float(_kernels.pt_seg(*p, *a, *b)) == pytest.approx(want, abs=SEG_TOL)
    assert float(_numpy.pt_seg(p[None], a[None], b[None])[0]) == pytest.approx(want, abs=SEG_TOL)
    # zero-length segment: the distance between the points
    assert float(_kernels.pt_seg(*p, *a, *a)) == pytest.approx(np.linalg.norm(p - a), abs=1e-15)


solid = st.tuples(
    st.sampled_from([1, 2]),
    vec3,
    st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
    st.tuples(*[st.floats(0.01, 0.6)] * 3),
)


def _solid_arrays(kind, c, rpy, dims):  # type: ignore[no-untyped-def]
    dim = np.array(dims, dtype=float)
    if kind == 2:
        dim[2] = 0.0
    return kind, np.asarray(c, float), rpy_matrix(rpy), dim


def _check_seg_solid(a, b, kind, c, R, dim) -> float:  # type: ignore[no-untyped-def]
    want = brute_seg_solid(a, b, kind, c, R, dim)
    L = float(np.linalg.norm(b - a))
    got_k = float(_kernels.seg_solid(*a, *b, kind, c, R, dim))
    got_n = float(_numpy.seg_solid(a[None], b[None], kind, c, R, dim)[0])
    for got in (got_k, got_n):
        # below: the result is the signed distance of a point of the segment, never less
        # than the minimum (1e-9: the brute force's last grid and rounding)
        assert got >= want - 1e-9
        # above: the golden-section bracket (GOLDEN_REL of the segment, 1-Lipschitz)
        assert got <= want + GOLDEN_REL * L + 1e-9
    # both ends are points of the segment
    for p in (a, b):
        f = box_sdf_clamp if kind == 1 else None
        if f is not None:
            v = float(f(p[None], c, R, dim)[0])
        else:
            v = float(cyl_sdf_clamp(p[None], c, R, dim[0], dim[1])[0])
        assert got_k <= v + 1e-12
    return want


@given(vec3, vec3, solid)
def test_seg_solid_matches_brute_force(a, b, sol) -> None:  # type: ignore[no-untyped-def]
    kind, c, R, dim = _solid_arrays(*sol)
    _check_seg_solid(a, b, kind, c, R, dim)


@given(solid, st.tuples(*[st.floats(-0.9, 0.9)] * 3), st.tuples(*[st.floats(-0.9, 0.9)] * 3))
def test_seg_solid_inside_is_negative(sol, u, v) -> None:  # type: ignore[no-untyped-def]
    """Segments with both ends inside the solid: negative, and the depth matches."""
    kind, c, R, dim = _solid_arrays(*sol)
    if kind == 1:
        la, lb = np.array(u) * dim, np.array(v) * dim
    else:  # inside the cylinder: radial fraction, height fraction
        la = np.array([u[0] * dim[0] / math.sqrt(2), u[1] * dim[0] / math.sqrt(2), u[2] * dim[1]])
        lb = np.array([v[0] * dim[0] / math.sqrt(2), v[1] * dim[0] / math.sqrt(2), v[2] * dim[1]])
    a, b = c + R @ la, c + R @ lb
    want = _check_seg_solid(a, b, kind, c, R, dim)
    assert want < 0
    assert float(_kernels.seg_solid(*a, *b, kind, c, R, dim)) < 0


@given(vec3, solid)
def test_seg_solid_degenerate_segment_is_point_sdf(p, sol) -> None:  # type: ignore[no-untyped-def]
    kind, c, R, dim = _solid_arrays(*sol)
    if kind == 1:
        want = float(box_sdf_clamp(p[None], c, R, dim)[0])
    else:
        want = float(cyl_sdf_clamp(p[None], c, R, dim[0], dim[1])[0])
    # 1e-12: one point, two closed forms of its signed distance (rounding only)
    assert float(_kernels.seg_solid(*p, *p, kind, c, R, dim)) == pytest.approx(want, abs=1e-12)
    assert float(_numpy.sdf(p, kind, c, R, dim)) == pytest.approx(want, abs=1e-12)


@given(vec3, vec3, solid)
def test_slab_gap_is_a_signed_lower_bound(a, b, sol) -> None:  # type: ignore[no-untyped-def]
    """The kernel prunes a capsule-box/cylinder pair when this bound already exceeds the best
    distance so far; it must never exceed the signed distance, inside (negative) included."""
    slab = getattr(_kernels, "_slab_gap", None)
    if slab is None:
        pytest.skip("no slab-gap pruning in this kernel")
    kind, c, R, dim = _solid_arrays(*sol)
    want = brute_seg_solid(a, b, kind, c, R, dim)
    assert float(slab(*a, *b, kind, c, R, dim)) <= want + 1e-9  # brute force's last grid


def test_slab_gap_inside_a_box_is_negative() -> None:
    """A segment through the middle of a 0.2 m box is 0.1 m deep: a bound of 0 would let the
    kernel skip the pair and report a shallower (wrong) depth."""
    slab = getattr(_kernels, "_slab_gap", None)
    if slab is None:
        pytest.skip("no slab-gap pruning in this kernel")
    c, R, dim = np.zeros(3), np.eye(3), np.array([0.1, 0.1, 0.1])
    depth = float(_kernels.seg_solid(-0.05, 0, 0, 0.05, 0, 0, 1, c, R, dim))
    assert depth == pytest.approx(-0.1, abs=GOLDEN_REL * 0.1)  # the centre; golden bracket
    assert float(slab(-0.05, 0, 0, 0.05, 0, 0, 1, c, R, dim)) <= depth


def test_solid_fixed_cases() -> None:
    I3 = np.eye(3)
    c = np.zeros(3)
    box = np.array([0.5, 0.2, 0.1])
    cyl = np.array([0.1, 0.3, 0.0])
    cases = [
        # box: a segment above the top face, parallel to it
        ((np.array([-1, 0, 0.4]), np.array([1, 0, 0.4]), 1, box), 0.3),
        # box: through the centre along x: the depth at the centre, -0.1 (half z edge)
        ((np.array([-1, 0, 0.0]), np.array([1, 0, 0.0]), 1, box), -0.1),
        # box: past an edge diagonally
        ((np.array([0.8, -1, 0.4]), np.array([0.8, 1, 0.4]), 1, box), math.hypot(0.3, 0.3)),
        # cylinder: beside it, parallel to the axis
        ((np.array([0.4, 0, -1]), np.array([0.4, 0, 1]), 2, cyl), 0.3),
        # cylinder: above the cap, crossing the axis
        ((np.array([-1, 0, 0.5]), np.array([1, 0, 0.5]), 2, cyl), 0.2),
        # cylinder: through the axis at mid height: depth = radius
        ((np.array([-1, 0, 0.0]), np.array([1, 0, 0.0]), 2, cyl), -0.1),
        # cylinder: past the rim
        ((np.array([0.4, -1, 0.7]), np.array([0.4, 1, 0.7]), 2, cyl), math.hypot(0.3, 0.4)),
    ]
    for (a, b, kind, dim), want in cases:
        got = float(_kernels.seg_solid(*a, *b, kind, c, I3, dim))
        # the golden bracket on a 2 m segment (the minimum may sit at a kink)
        assert got == pytest.approx(want, abs=2 * GOLDEN_REL + 1e-12), (kind, want)


# -- capsules and the motion bound ---------------------------------------------------------
def test_world_capsules_follow_fk_all() -> None:
    for name in ("ur5-gripper", "ur10e-pen"):
        chk = make(name, None)
        for q in random_q(np.random.default_rng(5), 10):
            W, r = chk.world_capsules(q)
            F = fk_all(chk.model, q)
            for k, cap in enumerate(chk.capsules):
                T = F[cap.body]
                # 1e-12 m: the kernels' frames and fk_all multiply the same DH matrices
                np.testing.assert_allclose(W[k, 0], T[:3, :3] @ cap.p0 + T[:3, 3], atol=1e-12)
                np.testing.assert_allclose(W[k, 1], T[:3, :3] @ cap.p1 + T[:3, 3], atol=1e-12)
                assert r[k] == cap.radius


def _capsule_points(chk: CollisionChecker, rng: np.random.Generator, m: int) -> tuple:
    """``m`` random points of each capsule (on its axis and on its surface), in body frames."""
    cps = []
    for cap in chk.capsules:
        p0, p1 = np.array(cap.p0), np.array(cap.p1)
        t = rng.random(m)[:, None]
        u = rng.normal(size=(m, 3))
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        rad = cap.radius * (np.arange(m) % 2)[:, None]  # half on the axis, half on the surface
        cps.append(p0 + t * (p1 - p0) + rad * u)
    return np.array(cps)  # (C, m, 3)


def _points_along(chk: CollisionChecker, q: np.ndarray, dq: np.ndarray, pts: np.ndarray, n: int):  # type: ignore[no-untyped-def]
    """World points (n, C, m, 3) of the capsules' body-frame points along q + t dq."""
    t = np.linspace(0.0, 1.0, n)
    F = fk_all(chk.model, q + t[:, None] * dq)  # (n, 7, 4, 4)
    Fb = F[:, chk._cb]  # (n, C, 4, 4)
    return np.einsum("ncij,cmj->ncmi", Fb[..., :3, :3], pts) + Fb[:, :, None, :3, 3]


@pytest.mark.parametrize("name", ["ur5-held", "ur10e-pen", "ur3e-wall"])
@settings(max_examples=30)  # 400 configurations x 64 capsule points per example
@given(q=qs, dq=st.tuples(*[st.floats(-1.5, 1.5)] * 6).map(np.array), seed=seeds)
def test_points_move_at_most_the_motion_bound(name: str, q, dq, seed: int) -> None:  # type: ignore[no-untyped-def]
    chk = make(name, None)
    pts = _capsule_points(chk, np.random.default_rng(seed), 4)
    P = _points_along(chk, q, dq, pts, 400)  # (n, C, m, 3)
    path = np.sum(np.linalg.norm(np.diff(P, axis=0), axis=-1), axis=0)  # (C, m)
    bound = (np.abs(dq) * chk.rad).sum(axis=-1)  # (C,)
    # chords of a sampled path are shorter than the path; 1e-12 m for rounding
    assert np.all(path <= bound[:, None] * (1 + 1e-12) + 1e-12)
    # and the displacement after a fraction t of the step is at most t times the bound
    t = np.linspace(0.0, 1.0, 400)
    disp = np.linalg.norm(P - P[0], axis=-1)  # (n, C, m)
    assert np.all(disp <= t[:, None, None] * bound[None, :, None] * (1 + 1e-12) + 1e-12)
    # rad[c, i] = 0 for the joints that do not move capsule c
    for k, cap in enumerate(chk.capsules):
        assert np.all(chk.rad[k, cap.body :] == 0)


def test_motion_radii_bound_the_distance_from_each_axis() -> None:
    """rad[c, i] is at least the largest distance from joint i's axis of the points of
    capsule c sampled over random configurations (the definition the proof needs)."""
    chk = make("ur5-gripper", None)
    rng = np.random.default_rng(6)
    pts = _capsule_points(chk, rng, 40)
    Q = random_q(rng, 300)
    F = fk_all(chk.model, Q)  # (n, 7, 4, 4)
    worst = np.zeros_like(chk.rad)
    for k, cap in enumerate(chk.capsules):
        Fb = F[:, cap.body]
        P = np.einsum("nij,mj->nmi", Fb[:, :3, :3], pts[k]) + Fb[:, None, :3, 3]
        for i in range(cap.body):
            z, o = F[:, i, :3, 2], F[:, i, :3, 3]
            rel = P - o[:, None]
            perp = rel - np.sum(rel * z[:, None], -1, keepdims=True) * z[:, None]
            worst[k, i] = np.max(np.linalg.norm(perp, axis=-1))
    moved = chk.rad > 0
    assert np.all(worst[moved] <= chk.rad[moved] * (1 + 1e-12))


def _pair_dist(W: np.ndarray, r: np.ndarray, a: int, b: int) -> np.ndarray:
    """Capsule-capsule distances along a batch W (n, C, 2, 3)."""
    return _numpy.seg_seg(W[:, a, 0], W[:, a, 1], W[:, b, 0], W[:, b, 1]) - r[a] - r[b]


@settings(max_examples=25)  # 40 pairs x 300 samples per example
@given(q=qs, dq=st.tuples(*[st.floats(-1.0, 1.0)] * 6).map(np.array))
def test_self_pair_distance_changes_only_with_joints_between(q, dq) -> None:  # type: ignore[no-untyped-def]
    """For a self pair (a, b), body a < body b, the distance changes at most
    t * sum_{body a <= i < body b} |dq_i| rad[b, i] after a fraction t of the step."""
    chk = make("ur5-gripper", None)
    t = np.linspace(0.0, 1.0, 300)
    W = _numpy.world(q + t[:, None] * dq, chk._dh, chk._cb, chk._cp)
    for a, b in chk._pairs:
        if chk._cb[a] > chk._cb[b]:
            a, b = b, a
        ba, bb = chk._cb[a], chk._cb[b]
        D = _pair_dist(W, chk._cr, a, b)
        bound = float(np.sum(np.abs(dq[ba:bb]) * chk.rad[b, ba:bb]))
        assert np.all(np.abs(D - D[0]) <= t * bound + 1e-12)


@pytest.mark.parametrize("name", ["ur5-tilted", "ur3e-wall", "ur5"])
@given(q=qs, dq=st.tuples(*[st.floats(-1.0, 1.0)] * 6).map(np.array))
def test_table_height_bound_with_the_kernels_joint1_rule(name: str, q, dq) -> None:  # type: ignore[no-untyped-def]
    """Joint 1 turns about the base z axis, so it changes heights above the table only by
    the tilt (|n x z_base|) times its radius: the kernel's special treatment, checked."""
    chk = make(name, None)
    plane = chk._plane
    tilt = math.hypot(plane[0], plane[1])
    t = np.linspace(0.0, 1.0, 300)
    W = _numpy.world(q + t[:, None] * dq, chk._dh, chk._cb, chk._cp)
    H = np.min(W @ plane[:3] + plane[3], axis=-1)  # (n, C): lowest end of each axis
    for c in range(len(chk.capsules)):
        bound = tilt * abs(dq[0]) * chk.rad[c, 0] + float(np.sum(np.abs(dq[1:]) * chk.rad[c, 1:]))
        assert np.all(np.abs(H[:, c] - H[0, c]) <= t * bound + 1e-12)


# -- step_fraction and edges: soundness ----------------------------------------------------
def _clear_configs(chk: CollisionChecker, rng: np.random.Generator, n: int) -> np.ndarray:
    Q = np.vstack([random_q(rng, 20 * n), near_home(rng, 20 * n)])
    rng.shuffle(Q)
    return Q[chk.clearance(Q) >= 0][:n]


@pytest.mark.parametrize("name", list(SETUPS))
@settings(max_examples=25)  # 6 set-ups x 25 scenes x 3 steps, each sampled 400 times
@given(seed=seeds, scale=st.floats(0.05, 3.0))
def test_step_fraction_is_sound(name: str, seed: int, scale: float) -> None:
    chk = make(name, seed % 20, 4)
    rng = np.random.default_rng(seed)
    Q = _clear_configs(chk, rng, 3)
    for q in Q:
        dq = rng.normal(size=6) * scale
        c, s = chk.step_fraction(q, dq)
        assert c == pytest.approx(chk.clearance1(q), abs=0.0)
        assert s >= 0
        s = min(s, 4.0)  # beyond a few steps the check only re-tests the same region
        t = np.linspace(0.0, s, 400)
        cl = chk.clearance(q + t[:, None] * dq)
        assert np.all(cl >= -PROOF_TOL), (q.tolist(), dq.tolist(), s, float(cl.min()))


@pytest.mark.parametrize("name", ["ur5-held", "ur10e-pen", "ur5-tilted"])
def test_step_fraction_is_sound_for_many_small_steps(name: str) -> None:
    """Tiny steps (0.01 rad): the kernel's lever about axis i (its distance from the axis
    here plus what the later joints add over one full step, capped by rad) is exact only for
    fractions up to 1, so step_fraction caps what it claims at 1; over [0, s] the
    configurations are clear."""
    chk = make(name, 3, 4)
    rng = np.random.default_rng(21)
    full = 0
    for q in find_clear(chk, 60, seed=21):
        dq = rng.normal(size=6)
        dq *= 0.01 / np.linalg.norm(dq)
        _, s = chk.step_fraction(q, dq)
        assert 0.0 <= s <= 1.0
        full += s == 1.0
        t = np.linspace(0.0, s, 200)
        cl = chk.clearance(q + t[:, None] * dq)
        assert np.all(cl >= -PROOF_TOL), (q.tolist(), dq.tolist(), s, float(cl.min()))
    assert full >= 20  # most tiny steps away from contact are proven whole


@pytest.mark.parametrize("name", ["ur5-gripper", "ur5-tilted"])
def test_step_fraction_is_sound_near_contact(name: str) -> None:
    """Steps straight toward an obstacle placed on the arm's path: the proven fraction stops
    before the contact (clearance sampled >= 0 up to it) and the contact lies beyond it."""
    rng = np.random.default_rng(11)
    base = make(name, None)
    done = 0
    for q in find_clear(base, 200, seed=11):
        dq = rng.normal(size=6) * 0.5
        W, _ = base.world_capsules(q + dq)
        p = W[-1, 1]  # the last capsule's end after the full step
        chk = CollisionChecker(
            base.model, Scene((Sphere(p, 0.05),), base.scene.T_world_base), base.tool
        )
        c, s = chk.step_fraction(q, dq)
        if c < 0:
            continue
        assert s < 1.0  # the end of the step is in contact
        t = np.linspace(0.0, s, 500)
        assert np.all(chk.clearance(q + t[:, None] * dq) >= -PROOF_TOL)
        done += 1
    assert done >= 20


def _dense_min(chk: CollisionChecker, qa: np.ndarray, qb: np.ndarray, n: int = 2000) -> float:
    t = np.linspace(0.0, 1.0, n)
    return float(np.min(chk.clearance(qa + t[:, None] * (qb - qa))))


@pytest.mark.parametrize("name", list(SETUPS))
@settings(max_examples=10)  # 6 set-ups x 10 scenes x 4 edges, each sampled 2000 times
@given(seed=seeds)
def test_edge_free_is_sound(name: str, seed: int) -> None:
    chk = make(name, seed % 20, 4)
    rng = np.random.default_rng(seed)
    Q = _clear_configs(chk, rng, 4)
    for qa, qb in zip(Q[::2], Q[1::2], strict=False):
        # long random edges and short ones (near the start, often near an obstacle)
        for qe in (qb, qa + 0.2 * (qb - qa)):
            st_, cmin, frac, n = chk.edge(qa, qe)
            assert st_ in (-1, 0, 1) and 2 <= n <= MAX_EVALS + 2
            dense = _dense_min(chk, qa, qe)
            if st_ == 1:
                assert dense >= -PROOF_TOL, (qa.tolist(), qe.tolist(), dense)
            if dense < 0:
                assert st_ != 1
            if st_ == 0:
                assert cmin < 0  # it saw a configuration below the margin
            # the part proven from qa is free
            t = np.linspace(0.0, min(frac, 1.0), 300)
            assert np.all(chk.clearance(qa + t[:, None] * (qe - qa)) >= -PROOF_TOL)


def test_edges_near_obstacles_are_sound() -> None:
    """Edges that pass close to an obstacle (placed near the arm's mid-edge pose)."""
    rng = np.random.default_rng(12)
    base = CollisionChecker(UR5, tool=GRIPPER)
    counts = {0: 0, 1: 0, -1: 0}
    Qc = find_clear(base, 120, seed=12)
    for qa, qb in zip(Qc[::2], Qc[1::2], strict=True):
        W, _ = base.world_capsules(0.5 * (qa + qb))
        k = int(rng.integers(3, len(W)))
        p = W[k, 1] + rng.normal(size=3) * 0.08
        obs = (
            Sphere(p, 0.04),
            Box(p + np.array([0.1, 0, 0]), (0.05, 0.05, 0.3), rng.uniform(-1, 1, 3)),
        )
        chk = CollisionChecker(UR5, Scene(obs), GRIPPER)
        if chk.clearance1(qa) < 0 or chk.clearance1(qb) < 0:
            continue
        st_ = chk.edge(qa, qb)[0]
        counts[st_] += 1
        dense = _dense_min(chk, qa, qb)
        if st_ == 1:
            assert dense >= -PROOF_TOL
        if dense < 0:
            assert st_ != 1
    assert counts[1] >= 2 and counts[0] >= 2, counts  # both outcomes were exercised


def find_clear(chk: CollisionChecker, n: int, seed: int = 0) -> np.ndarray:
    """``n`` configurations that keep every margin (searched, so the tests do not depend on
    the capsule fit); fails loudly when the model has (almost) none."""
    rng = np.random.default_rng(seed)
    Q = np.vstack([near_home(rng, 3000, 0.5), random_q(rng, 3000)])
    Q = Q[chk.clearance(Q) >= 0.002]
    if len(Q) < n:
        pytest.fail(f"only {len(Q)} of 6000 sampled configurations keep the margins")
    return Q[:n]


def test_edge_through_obstacle_is_not_free() -> None:
    """A sphere on the tool's path at mid-edge: free ends, blocked middle."""
    chk0 = CollisionChecker(UR5, tool=GRIPPER)
    for qa in find_clear(chk0, 30, seed=1):
        qb = qa.copy()
        qb[0] += 1.2  # swing the shoulder: the tool sweeps an arc
        if chk0.clearance1(qb) < 0 or not chk0.edge_free(qa, qb):
            continue
        W, _ = chk0.world_capsules(0.5 * (qa + qb))
        chk = CollisionChecker(UR5, Scene((Sphere(W[-1, 1], 0.05),)), GRIPPER)
        if chk.clearance1(qa) < 0 or chk.clearance1(qb) < 0:
            continue
        assert not chk.edge_free(qa, qb)
        assert chk.edge(qa, qb)[0] == 0
        assert _dense_min(chk0, qa, qb) >= 0  # without the sphere the edge is clear
        return
    pytest.fail("no edge found to test")


def test_edge_free_trivial_cases() -> None:
    chk = make("ur5", None)
    q = find_clear(chk, 1)[0]
    assert chk.edge_free(q, q)
    st_, _, frac, n = chk.edge(q, q)
    assert st_ == 1 and frac == 1.0 and n == 2
    # a configuration below the table: blocked at once
    q_low = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])  # upper arm pointing down
    assert chk.clearance1(q_low) < 0
    assert chk.edge(q_low, q)[0] == 0 and chk.edge(q, q_low)[0] == 0


# -- naming, inputs ------------------------------------------------------------------------
def test_closest_names_the_pair() -> None:
    q = Q_HOME.copy()
    chk = CollisionChecker(UR5, Scene((Sphere((0.0, 0.0, -0.5), 0.1),), names=("ball",)))
    a, b, d = chk.closest(q)
    assert isinstance(a, str) and isinstance(b, str)
    W, _ = chk.world_capsules(q)
    p = W[-1, 1]
    chk = CollisionChecker(UR5, Scene((Sphere(p, 0.01),), names=("ball",)))
    a, b, d = chk.closest(q)
    assert a == "wrist_3_link" and "ball" in b and d < 0
    q_low = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    assert chk.closest(q_low)[1] == "the table"


def test_bad_configurations_are_rejected() -> None:
    chk = make("ur5", None)
    with pytest.raises(InvalidInputError, match="shape"):
        chk.distance(np.zeros(5))
    with pytest.raises(InvalidInputError, match="finite"):
        chk.clearance(np.full(6, np.nan))


def test_margins_are_validated_and_applied() -> None:
    with pytest.raises(InvalidInputError, match="table_m"):
        Margins(table_m=2.0)
    q = np.array([0.0, -0.2, 0.0, -1.57, 0.0, 0.0])  # arm stretched out low over the table
    # the capsules alone: there clearance is distance minus margin exactly (the exact stage
    # refines a pair when its clearance is small, so a margin can change which pairs it refines)
    a = CollisionChecker(UR5, margins=Margins(0.0, 0.0, 0.0, 0.0), exact=False)
    b = CollisionChecker(
        UR5, margins=Margins(table_m=0.05, obstacle_m=0.0, self_m=0.0), exact=False
    )
    assert a.clearance1(q) == pytest.approx(a.distance(q), abs=1e-15)
    if a.closest(q)[1] == "the table":
        assert b.clearance1(q) == pytest.approx(a.clearance1(q) - 0.05, abs=1e-12)


def test_held_object_checker_builds() -> None:
    """A grasped cube joins the model (its corners are zero-radius capsules)."""
    held = HeldObject(GRIPPER.T_tool0_tcp, 0.04)
    chk = CollisionChecker(UR5, tool=GRIPPER, held=held)
    assert any(c.link == "object" for c in chk.capsules)
    plain = CollisionChecker(UR5, tool=GRIPPER)
    Q = find_clear(plain, 50)
    # a held cube only adds parts: never more clearance
    assert np.all(chk.clearance(Q) <= plain.clearance(Q) + 1e-12)
    # and the numpy path agrees with the capsule kernels on it (test_kernels_match_numpy_path)
    caps = CollisionChecker(UR5, tool=GRIPPER, held=held, exact=False)
    d_n, _ = _numpy.clearance_batch(Q, caps._args)
    np.testing.assert_allclose(caps.clearance(Q), d_n, atol=1e-9 + 1.5 * GOLDEN_REL * 1e-3)


def test_tilted_base_checks_shoulder_capsules_against_table() -> None:
    """A wall-mounted base (z axis horizontal, 0.10 m above the table): the upper arm's
    shoulder housing is not on a horizontal axis any more and can dip into the table.
    geometry.py: the "skip" policy "holds for an upright base; for a tilted or wall-mounted
    base check every capsule"."""
    T = tilted((math.pi / 2, 0.0, 0.0), 0.10)
    chk = CollisionChecker(UR5, Scene(T_world_base=T), exact=False)
    Q = random_q(np.random.default_rng(9), 4000)
    W = _numpy.world(Q, chk._dh, chk._cb, chk._cp)
    lowest = np.min(W @ chk._plane[:3] + chk._plane[3], axis=-1) - chk._cr  # (N, C)
    moving = chk._cb >= 1  # the base itself does not move: its height is the user's choice
    assert np.all(lowest[:, ~moving] > 0)  # the base stays above the table ...
    deep = np.min(lowest[:, moving], axis=-1) < -0.005  # ... a moving capsule 5+ mm into it
    assert np.count_nonzero(deep) > 10
    # there, the smallest distance must be negative (it is what the table check is for)
    assert np.all(chk.distance(Q[deep]) < 0)


def _unsafe_or_raises(fn, is_unsafe) -> bool:  # type: ignore[no-untyped-def]
    try:
        return bool(is_unsafe(fn()))
    except InvalidInputError:
        return True


def test_non_finite_inputs_are_never_called_clear() -> None:
    chk = make("ur5-gripper", 2, 3)
    q = find_clear(chk, 1)[0]
    q_nan = q.copy()
    q_nan[0] = np.nan
    dq_nan = np.zeros(6)
    dq_nan[2] = np.nan
    # each call must either raise InvalidInputError or report the input unsafe
    assert _unsafe_or_raises(lambda: chk.clearance1(q_nan), lambda c: not c >= 0)
    assert _unsafe_or_raises(lambda: chk.step_fraction(q_nan, np.ones(6)), lambda r: not r[0] >= 0)
    assert _unsafe_or_raises(lambda: chk.step_fraction(q, dq_nan), lambda r: not r[1] > 0)
    assert _unsafe_or_raises(lambda: chk.edge_free(q, q_nan), lambda free: not free)
    assert _unsafe_or_raises(lambda: chk.edge_free(q_nan, q), lambda free: not free)
