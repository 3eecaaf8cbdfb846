"""``urctl demo``: the main job (kinematics tour until the task modules land)."""

from __future__ import annotations

import argparse

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("demo", help="run the demo: pick-and-place with every scheme, and a drawing")
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    import time

    import urctl
    from urctl.cli.output import console

    c = console()
    m = urctl.model("ur5")
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (100_000, 6))
    t0 = time.perf_counter()
    T = urctl.fk(m, q)
    t1 = time.perf_counter()
    sols = urctl.ik(m, T)
    t2 = time.perf_counter()
    found = np.nanmin(np.abs(np.angle(np.exp(1j * (sols - q[:, None, :])))).max(-1), axis=1) < 1e-9
    c.print(f"FK of 100k configurations: {1e5 / (t1 - t0):,.0f} poses/s")
    c.print(f"IK of 100k poses (8 solutions each, FK-checked): {1e5 / (t2 - t1):,.0f} poses/s; "
            f"original configuration among the solutions: {found.mean():.1%}")
    return 0
