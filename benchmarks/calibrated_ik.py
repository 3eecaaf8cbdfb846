"""Calibrated IK benchmark: misses and speed of urctl.ik on calibrated models vs nominal.

Run with ``PYTHONPATH=src .venv/bin/python benchmarks/calibrated_ik.py [--cals 8] [--poses 30]``.

For ``--cals`` random factory-sized calibrations (up to 2 mm in a/d, 2 mrad in alpha/theta,
over the UR family) and ``--poses`` configurations per calibration and kind, the pose
``T = fk(cal, q)`` is solved by ``urctl.ik(cal, T, q_ref)``. Kinds: ``free`` (uniform);
near-singular ``wrist`` / ``elbow`` (q5 / q3 within 1e-6..1e-2 rad of 0 or pi),
``wrist0`` / ``elbow0`` (q5 / q3 exactly 0 or pi, +-1e-6, or uniform in +-1e-3 of them) and
``shoulder`` (the wrist centre within 1e-6..1e-2 m of joint 1's axis).

A *miss* is a configuration not among the returned rows, or a returned row whose FK
residual exceeds 1e-10 (m, and rad). "Among" means within ``max(1e-10, 1e-14 / s)`` rad
(largest joint, wrapped) with ``s`` the smallest singular value of the calibrated Jacobian
at ``q``: Newton's residual (<= 1e-15, rounding) fixes ``q`` only to ``1e-15 / s``; 100x
margin; that is 1e-10 wherever ``s >= 1e-3``.

``q_ref``: ``near`` (``q`` plus 0.02 rad noise, the way a taught pose is solved next to the
current joints) and ``none`` (zeros). Near the wrist singularity a calibrated arm can have
more solutions than the 8 slots (10 measured); the ones farthest from ``q_ref`` are then
dropped, so with ``q_ref = none`` a configuration can be left out with all 8 rows full:
that is counted apart (``full``) from a miss.

Times: wall time per pose of one batched call per calibration and kind (both solvers get
the same configurations); ``ratio`` is calibrated / nominal.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings

import numpy as np

import urctl
from urctl import se3

KINDS = ("free", "wrist", "wrist0", "elbow", "elbow0", "shoulder")
NEAR_KINDS = KINDS[1:]
REF_NOISE = 0.02
RESID = 1e-10


def random_cal(rng: np.random.Generator, name: str) -> urctl.URModel:
    m = urctl.model(name)
    return urctl.from_dh(
        m,
        d=m.d + rng.uniform(-2e-3, 2e-3, 6),
        a=m.a + rng.uniform(-2e-3, 2e-3, 6),
        alpha=m.alpha + rng.uniform(-2e-3, 2e-3, 6),
        q_offset=rng.uniform(-2e-3, 2e-3, 6),
    )


def _exactish(rng: np.random.Generator, n: int) -> np.ndarray:
    """0, +-1e-6 or uniform in +-1e-3, around 0 or pi."""
    pick = rng.integers(0, 4, n)
    eps = np.select(
        [pick == 0, pick == 1, pick == 2], [0.0, 1e-6, -1e-6], rng.uniform(-1e-3, 1e-3, n)
    )
    return eps + rng.choice([0.0, math.pi], n)


def configs(rng: np.random.Generator, kind: str, n: int, m: urctl.URModel) -> np.ndarray:
    q = rng.uniform(-math.pi, math.pi, (n, 6))
    eps = 10 ** rng.uniform(-6, -2, n) * rng.choice([-1, 1], n)
    if kind == "wrist":
        q[:, 4] = eps + rng.choice([0, math.pi], n)
    elif kind == "elbow":
        q[:, 2] = eps + rng.choice([0, math.pi], n)
    elif kind == "wrist0":
        q[:, 4] = _exactish(rng, n)
    elif kind == "elbow0":
        q[:, 2] = _exactish(rng, n)
    elif kind == "shoulder":
        a2, a3, d5 = m.a[1], m.a[2], m.d[4]
        s = (eps - a2 * np.cos(q[:, 1]) - a3 * np.cos(q[:, 1] + q[:, 2])) / d5
        q = q[np.abs(s) < 1]
        q[:, 3] = np.arcsin(s[np.abs(s) < 1]) - q[:, 1] - q[:, 2]
    return (q + math.pi) % (2 * math.pi) - math.pi


def recover_tol(model: urctl.URModel, q: np.ndarray) -> np.ndarray:
    """``max(1e-10, 1e-13 / smallest singular value of J(q))`` (see the module docstring)."""
    s = np.linalg.svd(urctl.jacobian_space(model, q), compute_uv=False)[..., -1]
    return np.maximum(1e-10, 1e-13 / np.maximum(s, 1e-300))


def score(model: urctl.URModel, q: np.ndarray, sols: np.ndarray, T: np.ndarray) -> tuple[int, int]:
    """(misses, left out with all 8 rows full) of one batch."""
    ok = np.all(np.isfinite(sols), axis=-1)
    Tq = urctl.fk(model, np.where(ok[..., None], sols, 0.0))
    bad_row = ok & (
        (se3.position_error(Tq, T[:, None]) > RESID) | (se3.rotation_error(Tq, T[:, None]) > RESID)
    )
    dist = np.max(np.abs((sols - q[:, None] + math.pi) % (2 * math.pi) - math.pi), axis=-1)
    found = np.min(np.where(ok, dist, np.inf), axis=-1) <= recover_tol(model, q)
    full = ~found & ok.all(axis=-1) & ~np.any(bad_row, axis=-1)
    miss = (~found & ~full) | np.any(bad_row, axis=-1)
    return int(np.sum(miss)), int(np.sum(full))


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--cals", type=int, default=8)
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    for name in urctl.MODEL_NAMES:  # warm-up (numba compilation of the nominal path)
        m = urctl.model(name)
        urctl.ik(m, urctl.fk(m, np.zeros((2, 6))), np.zeros(6))
    rows = []
    warned: list[str] = []
    for kind in KINDS:
        tot = {"poses": 0, "near": 0, "none": 0, "full": 0, "t_nom": 0.0, "t_near": 0.0}
        tot["t_none"] = 0.0
        for k in range(args.cals):
            name = urctl.MODEL_NAMES[k % len(urctl.MODEL_NAMES)]
            cal = random_cal(rng, name)
            nom = urctl.model(name)
            q = configs(rng, kind, args.poses, cal)
            ref = q + rng.uniform(-REF_NOISE, REF_NOISE, q.shape)
            T = urctl.fk(cal, q)
            Tn = urctl.fk(nom, q)
            t0 = time.perf_counter()
            urctl.ik(nom, Tn, ref)
            tot["t_nom"] += time.perf_counter() - t0
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                t0 = time.perf_counter()
                sols = urctl.ik(cal, T, ref)
                tot["t_near"] += time.perf_counter() - t0
                t0 = time.perf_counter()
                sols0 = urctl.ik(cal, T)
                tot["t_none"] += time.perf_counter() - t0
            warned += [str(x.message) for x in w]
            m1, f1 = score(cal, q, sols, T)
            m0, f0 = score(cal, q, sols0, T)
            tot["poses"] += len(q)
            tot["near"] += m1 + f1  # with q_ref next to q, a left-out q is a miss too
            tot["none"] += m0
            tot["full"] += f0
        n = max(tot["poses"], 1)
        rows.append(
            {
                "kind": kind,
                "poses": tot["poses"],
                "misses_qref_near": tot["near"],
                "misses_qref_none": tot["none"],
                "left_out_full_qref_none": tot["full"],
                "nominal_ms": 1e3 * tot["t_nom"] / n,
                "calibrated_ms": 1e3 * tot["t_near"] / n,
                "calibrated_ms_qref_none": 1e3 * tot["t_none"] / n,
                "ratio": tot["t_near"] / max(tot["t_nom"], 1e-12),
            }
        )
    if args.json:
        print(json.dumps({"rows": rows, "warnings": warned}, indent=2))
        return
    head = f"{'kind':9s} {'poses':>5s} {'miss(ref)':>9s} {'miss(none)':>10s} {'full':>5s}"
    print(head + f" {'nominal ms':>10s} {'calib ms':>9s} {'ratio':>7s}")
    for group, kinds in (("generic", ("free",)), ("near-singular", NEAR_KINDS)):
        sel = [r for r in rows if r["kind"] in kinds]
        for r in sel:
            print(
                f"{r['kind']:9s} {r['poses']:5d} {r['misses_qref_near']:9d} "
                f"{r['misses_qref_none']:10d} {r['left_out_full_qref_none']:5d} "
                f"{r['nominal_ms']:10.3f} {r['calibrated_ms']:9.2f} {r['ratio']:7.0f}"
            )
        n = sum(r["poses"] for r in sel)
        m1 = sum(r["misses_qref_near"] for r in sel)
        m0 = sum(r["misses_qref_none"] for r in sel)
        print(f"  {group}: misses {m1}/{n} (q_ref near), {m0}/{n} (q_ref none)")
    print(f"warnings raised: {len(warned)}" + (f" (first: {warned[0]})" if warned else ""))


if __name__ == "__main__":
    main()
