"""Calibrated IK benchmark: miss rate and speed of urctl.ik on calibrated models vs nominal.

Run with ``.venv/bin/python benchmarks/calibrated_ik.py [--cals 8] [--poses 50] [--json]``.

For ``--cals`` random factory-sized calibrations (up to 2 mm in a/d, 2 mrad in alpha/theta,
over the UR family) and ``--poses`` configurations per calibration and kind (``free``:
uniform; ``wrist`` / ``elbow``: q5 / q3 within 1e-6..1e-2 rad of 0 or pi; ``shoulder``: the
wrist centre within 1e-6..1e-2 m of joint 1's axis), the pose ``fk(cal, q)`` is solved with
``q_ref = q + 0.02 rad`` noise, and a *miss* is a configuration not among the returned rows
within 1e-7 rad (or a returned row whose FK residual exceeds 1e-10). Three solvers:

* ``nominal``: urctl.ik on the nominal model and its own poses (the reference);
* ``calibrated``: urctl.ik on the calibrated model;
* ``legacy``: what urctl.ik did for calibrated models before (closed-form seeds of the
  calibrated table's nominal part, 8 plain Newton steps, FK check at 1e-9).

Times are wall time per pose of one batched call per calibration and kind.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

import urctl
from urctl import se3
from urctl.kinematics.ik import _check, _into_limits, ik_numpy
from urctl.kinematics.jacobian import jacobian_body

KINDS = ("free", "wrist", "elbow", "shoulder")
REF_NOISE = 0.02
RECOVER = 1e-7
RESID = 1e-10


def random_cal(rng, name):
    m = urctl.model(name)
    return urctl.from_dh(
        m,
        d=m.d + rng.uniform(-2e-3, 2e-3, 6),
        a=m.a + rng.uniform(-2e-3, 2e-3, 6),
        alpha=m.alpha + rng.uniform(-2e-3, 2e-3, 6),
        q_offset=rng.uniform(-2e-3, 2e-3, 6),
    )


def configs(rng, kind, n, m):
    q = rng.uniform(-math.pi, math.pi, (n, 6))
    eps = 10 ** rng.uniform(-6, -2, n) * rng.choice([-1, 1], n)
    if kind == "wrist":
        q[:, 4] = eps + rng.choice([0, math.pi], n)
    elif kind == "elbow":
        q[:, 2] = eps + rng.choice([0, math.pi], n)
    elif kind == "shoulder":
        a2, a3, d5 = m.a[1], m.a[2], m.d[4]
        s = (eps - a2 * np.cos(q[:, 1]) - a3 * np.cos(q[:, 1] + q[:, 2])) / d5
        q = q[np.abs(s) < 1]
        q[:, 3] = np.arcsin(s[np.abs(s) < 1]) - q[:, 1] - q[:, 2]
    return (q + math.pi) % (2 * math.pi) - math.pi


def legacy_ik(model, T, q_ref):
    sols = ik_numpy(model, T, q_ref[..., 5])
    q = np.where(np.isfinite(sols), sols, 0.0)
    finite = np.all(np.isfinite(sols), axis=-1)
    with np.errstate(all="ignore"):
        for _ in range(8):
            Tq = urctl.fk(model, q)
            xi = se3.se3_log(se3.inverse(Tq) @ T[..., None, :, :])
            J = jacobian_body(model, q)
            try:
                dq = np.linalg.solve(J, xi[..., None])[..., 0]
            except np.linalg.LinAlgError:
                dq = (np.linalg.pinv(J) @ xi[..., None])[..., 0]
            q = q + dq
    q = (q + math.pi) % (2 * math.pi) - math.pi
    q = np.where(finite[..., None], q, np.nan)
    return _into_limits(_check(model, T, q), model.q_min, model.q_max)


def misses(model, q, sols, T):
    ok = np.all(np.isfinite(sols), axis=-1)
    Tq = urctl.fk(model, np.where(ok[..., None], sols, 0.0))
    bad_row = ok & (
        (se3.position_error(Tq, T[:, None]) > RESID) | (se3.rotation_error(Tq, T[:, None]) > RESID)
    )
    dist = np.max(np.abs((sols - q[:, None] + math.pi) % (2 * math.pi) - math.pi), axis=-1)
    found = np.min(np.where(ok, dist, np.inf), axis=-1) <= RECOVER
    return int(np.sum(~found | np.any(bad_row, axis=-1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cals", type=int, default=8)
    ap.add_argument("--poses", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for kind in KINDS:
        tot = {"nominal": [0, 0, 0.0], "calibrated": [0, 0, 0.0], "legacy": [0, 0, 0.0]}
        for k in range(args.cals):
            name = urctl.MODEL_NAMES[k % len(urctl.MODEL_NAMES)]
            cal = random_cal(rng, name)
            q = configs(rng, kind, args.poses, cal)
            ref = q + rng.uniform(-REF_NOISE, REF_NOISE, q.shape)
            for label, m, solver in (
                ("nominal", urctl.model(name), urctl.ik),
                ("calibrated", cal, urctl.ik),
                ("legacy", cal, legacy_ik),
            ):
                T = urctl.fk(m, q)
                t0 = time.perf_counter()
                with np.errstate(all="ignore"):
                    sols = solver(m, T, ref)
                dt = time.perf_counter() - t0
                tot[label][0] += misses(m, q, sols, T)
                tot[label][1] += len(q)
                tot[label][2] += dt
        for label, (miss, n, dt) in tot.items():
            rows.append(
                {
                    "kind": kind,
                    "solver": label,
                    "poses": n,
                    "misses": miss,
                    "miss_rate": miss / max(n, 1),
                    "us_per_pose": 1e6 * dt / max(n, 1),
                }
            )
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"{'kind':9s} {'solver':11s} {'poses':>6s} {'misses':>7s} {'rate':>8s} {'us/pose':>9s}")
    for r in rows:
        print(
            f"{r['kind']:9s} {r['solver']:11s} {r['poses']:6d} {r['misses']:7d} "
            f"{100 * r['miss_rate']:7.2f}% {r['us_per_pose']:9.0f}"
        )


if __name__ == "__main__":
    main()
