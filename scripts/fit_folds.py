"""Distance tables of the fold pairs for the exact narrow phase (offline, once).

A pair of :data:`urctl.collision.geometry.PIECES_ONLY_PAIRS` (UR5: forearm - wrist 2) has its
capsules overlapping in every configuration, so the checker decides it on the links' convex
pieces: a GJK call at every evaluation, about half of an evaluation's time. But only the two
joints between the links move them relative to each other (forearm body 3, wrist 2 body 5:
joints ``q[3]`` and ``q[4]``), so their distance is a function of two angles, periodic in
2 pi. This script tabulates it once on an ``N x N`` grid over ``[0, 2 pi)^2``
(``h = 2 pi / N``), and the kernel bounds it between grid points (``_kernels._fold_fill``).
What is stored must keep two promises:

* **a lower bound** on the pieces' distance everywhere. A turn by ``delta`` about an axis moves a
  point at most its distance from the axis times ``|delta|``, and the distance between two
  bodies changes at most by the largest displacement of a point, so the distance ``D`` obeys
  ``D(q) >= D(v) - rho_a |q_a - v_a| - rho_b |q_b - v_b|`` for any grid point ``v``, with
  ``rho_b`` the largest distance of a wrist-2 vertex from joint 5's axis and ``rho_a`` that from
  joint 4's axis over every angle of joint 5 (both computed here from the vertices, sampled in
  q5 with the sampling's slack added). The kernel takes the largest of these cones from the
  four grid points around ``q``: exact at a grid point, at most ``(rho_a + rho_b) h / 2`` low
  in a cell's centre. ``D(v)`` is the kernel's own GJK lower bound (``_kernels._link_link``,
  with the same left-out joint pieces), rounded down to the storage unit;
* **Lipschitz with the rates the edge proof uses**, so that what conservative advancement
  proves from the table at one configuration, the table confirms at the next (the checker's
  point queries and its edge proofs agree). GJK's bound is loose where the pieces overlap, so
  the grid is raised to its Lipschitz envelope ``g(v) = max_n g(n) - rate |v - n|`` (sound: a
  lower bound at ``n`` less the most the distance can fall on the way is a lower bound at
  ``v``), in whole storage units: the per-step decrement is ``rho h`` rounded up to units,
  and the rates stored (``rate = units / h``, used for the cones too) are what the kernel's
  motion bound takes. On such a grid the four cones equal the cones of every grid point
  (continuous across cells) and their maximum changes at most at those rates.

Values are rounded down to 0.1 mm and stored as int16. ``tests/test_collision_hulls.py``
checks the table against the pieces at random angles (never above, within two allowances),
and the planner's tests that every edge it proves free the checker calls free at every sample.

Output ``src/urctl/collision/folds.npz``: per model and pair ``<model>/<link a>+<link b>/table``
(int16, 0.1 mm units, ``(N, N)``, rows ``q[joint]``, columns ``q[joint + 1]``, grid point
``i`` at ``i h``), ``.../joint`` (the first joint's index) and ``.../rates`` (m/rad).

Usage: ``python scripts/fit_folds.py`` (numba; about 10 s on two cores). Run it again after
``scripts/fit_hulls.py``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from urctl.collision import _kernels  # noqa: E402
from urctl.collision.checker import CollisionChecker  # noqa: E402
from urctl.collision.geometry import _LINKS_ALL, PIECES_ONLY_PAIRS, dh_fixed  # noqa: E402
from urctl.models import model as get_model  # noqa: E402

OUT = ROOT / "src" / "urctl" / "collision" / "folds.npz"
#: Grid points per joint turn: h = 6.1 mrad; the cones lose at most 0.6 mm on the UR5's pair.
N = 1024
#: Storage unit (m); values are rounded down to it.
UNIT_M = 1e-4


@numba.njit(parallel=True, cache=False)
def _grid(n, joint, dh, cb, cp, hull, la, lb, out):  # type: ignore[no-untyped-def]
    hv, hoff, hbody, hsph, lpo = hull
    h = 2.0 * math.pi / n
    for i in numba.prange(n):
        q = np.zeros(6)
        W = np.empty((cb.shape[0], 2, 3))
        F = np.empty((7, 4, 4))
        for j in range(n):
            q[joint] = i * h
            q[joint + 1] = j * h
            _kernels._world_frames(q, dh, cb, cp, W, F)
            out[i, j] = _kernels._link_link(hv, hoff, hbody, hsph, lpo, la, lb, F)


def rates(model, hv, hoff, lpo, lb: int, joint: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """``(rho_a, rho_b)`` (m per rad) of the outer link ``lb`` (module doc): its vertices'
    largest distance from the first joint's axis over every angle of the second (sampled every
    0.1 mrad, plus the most a vertex moves between samples), and from the second joint's axis."""
    pts = np.concatenate([hv[hoff[h] : hoff[h + 1]] for h in range(lpo[lb], lpo[lb + 1])])
    k = joint + 1
    B = dh_fixed(float(model.d[k]), float(model.a[k]), float(model.alpha[k]))
    w = pts @ B[:3, :3].T + B[:3, 3]  # the outer link's vertices in frame ``k`` at q[k] = 0
    rxy = np.hypot(w[:, 0], w[:, 1])
    rho_b = float(rxy.max())
    A = dh_fixed(float(model.d[joint]), float(model.a[joint]), float(model.alpha[joint]))
    dth = 1e-4
    best = 0.0
    for th in np.arange(0.0, 2.0 * math.pi, dth):
        c, s_ = math.cos(th), math.sin(th)
        p = np.stack([c * w[:, 0] - s_ * w[:, 1], s_ * w[:, 0] + c * w[:, 1], w[:, 2]], axis=1)
        x = p @ A[:3, :3].T + A[:3, 3]  # in frame ``joint``: its z is the first joint's axis
        best = max(best, float(np.hypot(x[:, 0], x[:, 1]).max()))
    return best + rho_b * dth, rho_b


def envelope(low: np.ndarray, da: int, db: int) -> np.ndarray:
    """The smallest array ``>= low`` whose neighbours differ by at most ``da`` (rows) and
    ``db`` (columns), periodic: ``max_n low[n] - da |di| - db |dj|``, by forward and backward
    passes (twice round each ring) along rows, then columns."""
    g = low.astype(np.int64).copy()
    n = g.shape[0]
    for axis, dec in ((0, da), (1, db)):
        g = np.moveaxis(g, axis, 0)
        for _ in range(2):
            for i in range(n):
                np.maximum(g[i], g[i - 1] - dec, out=g[i])
            for i in range(n - 1, -1, -1):
                np.maximum(g[i], g[(i + 1) % n] - dec, out=g[i])
        g = np.moveaxis(g, 0, axis)
    return g


def main() -> int:
    out: dict[str, np.ndarray] = {}
    for name in ("ur5",):
        model = get_model(name)
        chk = CollisionChecker(model, exact=True)
        hv, hoff, hbody, hsph, lpo, _, _ = chk._hull
        for pair in PIECES_ONLY_PAIRS:
            a, b = sorted(pair, key=_LINKS_ALL.index)
            la, lb = _LINKS_ALL.index(a), _LINKS_ALL.index(b)
            ba, bb = int(hbody[lpo[la]]), int(hbody[lpo[lb]])
            if bb - ba != 2:
                raise SystemExit(f"{a} - {b}: {bb - ba} joints apart, the table needs 2")
            joint = ba  # q[ba] turns body ba + 1, q[ba + 1] turns body bb
            t0 = time.perf_counter()
            d = np.empty((N, N))
            _grid(N, joint, chk._dh, chk._cb, chk._cp, (hv, hoff, hbody, hsph, lpo), la, lb, d)
            rho_a, rho_b = rates(model, hv, hoff, lpo, lb, joint)
            h = 2.0 * math.pi / N
            allowance = (rho_a + rho_b) * h / 2.0  # the most the cones lose, mid-cell
            low = np.floor(d / UNIT_M)
            da, db = math.ceil(rho_a * h / UNIT_M), math.ceil(rho_b * h / UNIT_M)
            g = envelope(low, da, db)
            if g.min() < -32768:
                raise SystemExit(f"{a} - {b}: {g.min() * UNIT_M} m does not fit in int16")
            table = np.minimum(g, 32767)  # capping from above keeps both promises
            step = np.abs(np.diff(table, axis=0, append=table[:1])).max()
            if step > da or np.abs(np.diff(table, axis=1, append=table[:, :1])).max() > db:
                raise SystemExit("the envelope is not Lipschitz: a bug")
            key = f"{name}/{a}+{b}"
            out[f"{key}/table"] = table.astype(np.int16)
            out[f"{key}/joint"] = np.array(joint, dtype=np.int64)
            out[f"{key}/rates"] = np.array([da, db], dtype=float) * UNIT_M / h
            print(
                f"{key}: {N}x{N} in {time.perf_counter() - t0:.1f} s, rho {rho_a:.4f} "
                f"{rho_b:.4f} m/rad (rates stored {out[f'{key}/rates'].round(4).tolist()}), "
                f"allowance {allowance * 1e3:.2f} mm, distance {d.min() * 1e3:.1f} .. "
                f"{d.max() * 1e3:.1f} mm, raised by the envelope at "
                f"{np.mean(g > low) * 100:.2f} % of the points"
            )
    np.savez_compressed(OUT, **out)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
