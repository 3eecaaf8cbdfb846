"""Collision-model fidelity (issue 21): urctl's model against the URDF collision meshes.

Run with ``nice -n 10 .venv/bin/python benchmarks/collision_fidelity.py [--n 10000]
[--models ur5,ur3,ur10] [--json FILE]`` (needs ``pip install 'urctl[bench]'``: pinocchio and
coal, and example-robot-data for the meshes).

The referee is independent of urctl's arrays: pinocchio reads example-robot-data's
``<model>_robot.urdf`` (its own kinematics, its collision STLs as coal BVHs), and coal decides
collisions and distances on the triangle meshes. Per model and scene:

* ``N`` configurations drawn uniformly within urctl's joint limits (seeded);
* scenes: ``table`` (the plane z = 0, a coal box 4 x 4 x 0.2 m whose top is z = 0) and
  ``obstacles`` (the table plus boxes and spheres around the arm, sized by the model's reach);
* self pairs: every pair of links that are not adjacent in the chain, except the pairs
  ``EXCLUDED`` names (two of the three pairs urctl's capsules leave out, each for its reason;
  the third, forearm - wrist 2, is checked: its meshes interpenetrate in 4.3 % of uniform
  configurations, which urctl's exact checker decides on the convex pieces and its capsules
  cannot; the SRDF of example-robot-data also excludes forearm - wrist 3, which can touch, so
  it is checked here too);
  every link but ``base_link`` and ``shoulder_link`` against the table (both stand at a
  constant height above it, joint 1 being vertical: the UR5's shoulder mesh 24 mm, which
  urctl does not count as a distance); every link against every obstacle;
* mesh verdicts: coal collision at zero margin (``mesh_colliding``) and with a 2 mm security
  margin (``mesh_2mm_free``: every pair at least 2 mm apart);
* urctl: ``CollisionChecker(model, scene).distance(Q) < 0`` (zero margins), in one batch.

Reported: mesh collisions urctl calls free (must be 0), the share of mesh-free configurations
urctl calls colliding (goal <= 1 %), how many configurations at least 2 mm from contact urctl
refuses (goal 0), and on a subsample of mesh-free configurations the distance error
``mesh distance - urctl distance`` (>= 0 when urctl is sound; median, p95, max; negative
values are counted separately) on mesh-free configurations less than ``NEAR_M`` = 25 mm from
contact (the UR5's upper-arm mesh stands a constant 29.5 mm above the table at its shoulder
housing, a pair urctl does not count). The batch throughput of ``distance`` is printed beside it
(benchmarks/collision.py holds the timing benchmark).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import urctl
from urctl.collision import CollisionChecker, Scene
from urctl.models import LINK_NAMES

#: Link pairs the referee does not check, with the reason (urctl.collision.geometry.ALLOWED_PAIRS
#: names these two and forearm - wrist 2, which urctl's exact checker checks on its convex
#: pieces; written out here so the referee does not read urctl's arrays).
EXCLUDED = {
    frozenset({"base_link", "upper_arm_link"}): "shoulder housing over the base",
    frozenset({"wrist_1_link", "wrist_3_link"}): "wrist 2 between them",
}
#: Pairs checked for contact whose distance is not compared: a joint's two sides across its
#: axis (urctl.collision.geometry.JOINT_PIECES: the forearm's wrist end is not checked against
#: wrist 2; the fold of wrist 2 into the forearm tube is).
DISTANCE_EXCLUDED = {frozenset({"forearm_link", "wrist_2_link"})}
LINKS = ("base_link", *LINK_NAMES)
TABLE = (4.0, 4.0, 0.2)  # m, the coal box standing for the plane z = 0
GOAL_FALSE_ALARM = 0.01
#: Distance errors are measured on mesh-free configurations closer than this (m) to contact.
NEAR_M = 0.025


def obstacles_for(reach: float) -> list[dict[str, Any]]:
    """Boxes and spheres in base (m), placed by the model's reach: a post, a wall, a shelf
    board, blocks and balls on and above the table."""
    r = reach
    return [
        {"type": "box", "center": [0.55 * r, 0.0, 0.25 * r], "size": [0.1, 0.1, 0.5 * r], "rpy": [0, 0, 0.3]},
        {"type": "box", "center": [0.0, -0.6 * r, 0.4 * r], "size": [1.2 * r, 0.02, 0.8 * r], "rpy": [0, 0, 0]},
        {"type": "box", "center": [-0.45 * r, 0.35 * r, 0.45 * r], "size": [0.5 * r, 0.3 * r, 0.02], "rpy": [0, 0, 0.2]},
        {"type": "box", "center": [0.3 * r, 0.5 * r, 0.06], "size": [0.12, 0.3 * r, 0.12], "rpy": [0.0, 0, 0.5]},
        {"type": "sphere", "center": [0.4 * r, -0.3 * r, 0.6 * r], "radius": 0.08},
        {"type": "sphere", "center": [-0.5 * r, -0.2 * r, 0.15 * r], "radius": 0.12},
    ]  # fmt: skip


def _rpy(rpy) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def erd_share() -> Path:
    """The ``share/`` folder holding example-robot-data (mesh URIs are package://...)."""
    from urctl.backends.sim.assets import example_robot_data_dir

    return example_robot_data_dir().parent


class MeshReferee:
    """pinocchio + coal on ``<name>_robot.urdf``'s collision meshes, table and obstacles."""

    def __init__(self, name: str, obstacles: list[dict[str, Any]]) -> None:
        import coal
        import pinocchio as pin

        self.pin = pin
        share = erd_share()
        urdf = (
            share
            / "example-robot-data"
            / "robots"
            / "ur_description"
            / "urdf"
            / f"{name}_robot.urdf"
        )
        model = pin.buildModelFromUrdf(str(urdf))
        gm = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=[str(share)])
        names = [g.name for g in gm.geometryObjects]
        link_of = {i: gm.geometryObjects[i].name.rsplit("_", 1)[0] for i in range(len(names))}
        idx = {link: i for i, link in link_of.items() if link in LINKS}
        if set(idx) != set(LINKS):
            raise SystemExit(f"{urdf.name}: links {sorted(idx)} != {LINKS}")
        self.pairs: list[tuple[str, str]] = []
        for a in range(len(LINKS)):
            for b in range(a + 2, len(LINKS)):
                if frozenset({LINKS[a], LINKS[b]}) in EXCLUDED:
                    continue
                gm.addCollisionPair(pin.CollisionPair(idx[LINKS[a]], idx[LINKS[b]]))
                self.pairs.append((LINKS[a], LINKS[b]))
        # distances leave out the joint gap urctl does not report as a distance (its contact
        # is checked above): forearm and wrist 2 across joint 4, >= 13.4 mm
        self._dist_rows = [
            i for i, p in enumerate(self.pairs) if frozenset(p) not in DISTANCE_EXCLUDED
        ]
        data = model.createData()
        pin.framesForwardKinematics(model, data, np.zeros(model.nq))
        T_bl_base = data.oMf[model.getFrameId("base")].homogeneous  # urctl base in base_link
        tx, ty, tz = TABLE
        shapes = [(coal.Box(tx, ty, tz), np.eye(3), np.array([0.0, 0.0, -tz / 2]), "table")]
        for k, o in enumerate(obstacles):
            c = np.asarray(o["center"], dtype=float)
            if o["type"] == "box":
                shapes.append((coal.Box(*map(float, o["size"])), _rpy(o["rpy"]), c, f"box{k}"))
            else:
                shapes.append((coal.Sphere(float(o["radius"])), np.eye(3), c, f"sphere{k}"))
        for shape, R, c, label in shapes:
            Rw = T_bl_base[:3, :3] @ R
            pw = T_bl_base[:3, :3] @ c + T_bl_base[:3, 3]
            gid = gm.addGeometryObject(pin.GeometryObject(label, 0, pin.SE3(Rw, pw), shape))
            for link in LINKS:
                if label == "table" and link in ("base_link", "shoulder_link"):
                    continue
                gm.addCollisionPair(pin.CollisionPair(idx[link], gid))
        self.model, self.data, self.gm = model, data, gm
        self.gd = gm.createData()
        self._margin = None
        # sanity: URDF tool0 == urctl tool0 (same kinematics), checked by the caller
        self.T_bl_base = T_bl_base

    def _set_margin(self, m: float) -> None:
        if m != self._margin:
            for req in self.gd.collisionRequests:
                req.security_margin = m
            self._margin = m

    def colliding(self, Q: np.ndarray, margin: float) -> np.ndarray:
        pin = self.pin
        self._set_margin(margin)
        out = np.empty(len(Q), dtype=bool)
        for n, q in enumerate(Q):
            out[n] = pin.computeCollisions(self.model, self.data, self.gm, self.gd, q, True)
        return out

    def distance(self, q: np.ndarray) -> float:
        pin = self.pin
        pin.computeDistances(self.model, self.data, self.gm, self.gd, q)
        res = self.gd.distanceResults
        n_self = len(self.pairs)
        return float(
            min(
                min(res[i].min_distance for i in self._dist_rows),
                min((res[i].min_distance for i in range(n_self, len(res))), default=math.inf),
            )
        )

    def tool0(self, q: np.ndarray) -> np.ndarray:
        pin = self.pin
        pin.framesForwardKinematics(self.model, self.data, q)
        T = self.data.oMf[self.model.getFrameId("tool0")].homogeneous
        return np.linalg.inv(self.T_bl_base) @ T


@dataclass
class Result:
    model: str
    scene: str
    checker: str  # "exact" (capsules + convex pieces) or "capsules" (exact=False: today's)
    n: int
    mesh_colliding: int
    missed: int  # mesh collisions urctl calls free
    mesh_free: int
    false_alarms: int  # mesh-free configurations urctl calls colliding
    false_alarm_rate: float
    free_2mm: int
    refused_2mm: int  # configurations >= 2 mm from contact that urctl refuses
    dist_samples: int
    err_median_mm: float
    err_p95_mm: float
    err_max_mm: float
    unsound_distances: int  # urctl distance above the mesh distance by > 1e-6 m
    urctl_batch_us: float  # us per configuration of CollisionChecker.distance on the batch
    urctl_check_us: float  # us per configuration of CollisionChecker.free (touching or not)
    worst_pairs: str


def run(name: str, scene_name: str, n: int, n_dist: int, seed: int) -> list[Result]:
    model = urctl.model(name)
    obstacles = obstacles_for(model.reach) if scene_name == "obstacles" else []
    ref = MeshReferee(name, obstacles)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(model.q_min, model.q_max, (n, 6))
    # the two kinematics agree (else the comparison is meaningless)
    from urctl.kinematics import fk

    for q in Q[:20]:
        err = np.abs(ref.tool0(q) - fk(model, q)).max()
        if err > 1e-6:
            raise SystemExit(f"{name}: URDF tool0 differs from urctl's FK by {err:.2e}")
    coll = ref.colliding(Q, 0.0)
    near = ref.colliding(Q, 0.002)
    dists: dict[int, float] = {}
    out = []
    for exact in (False, True):
        chk = CollisionChecker(model, Scene.from_dicts(obstacles), exact=exact)
        out.append(_score(ref, chk, Q, coll, near, dists, n_dist, scene_name))
    return out


def _score(ref, chk, Q, coll, near, dists, n_dist, scene_name) -> Result:  # type: ignore[no-untyped-def]
    n = len(Q)
    chk.distance(Q[:10])
    t0 = time.perf_counter()
    d_u = chk.distance(Q)
    t_batch = (time.perf_counter() - t0) / n * 1e6
    chk.free(Q[:10], with_margins=False)
    t0 = time.perf_counter()
    touching = ~chk.free(Q, with_margins=False)
    t_check = (time.perf_counter() - t0) / n * 1e6
    called = d_u < 0.0
    if not np.array_equal(touching, called):
        raise SystemExit(f"{chk.model.name}: CollisionChecker.free disagrees with distance < 0")
    free = ~coll
    missed = int(np.sum(coll & ~called))
    fa = int(np.sum(free & called))
    refused = int(np.sum(~near & called))
    # which pairs urctl blames for its false alarms
    blame: dict[str, int] = {}
    for q in Q[free & called][:300]:
        a, b, _ = chk.closest(q)
        blame[f"{a}-{b}"] = blame.get(f"{a}-{b}", 0) + 1
    worst = ", ".join(f"{k} {v}" for k, v in sorted(blame.items(), key=lambda kv: -kv[1])[:4])
    # distance errors near contact: mesh distance below NEAR_M (above it the smallest mesh
    # pair can be the upper arm's shoulder housing over the table, at a constant height that
    # urctl does not count as a distance)
    errs_l = []
    for i in np.flatnonzero(free)[: 4 * n_dist]:
        if i not in dists:
            dists[i] = ref.distance(Q[i])
        dm = dists[i]
        if dm < NEAR_M:
            errs_l.append(dm - d_u[i])
        if len(errs_l) >= n_dist:
            break
    errs = np.array(errs_l)
    idx = errs
    return Result(
        model=chk.model.name,
        scene=scene_name,
        checker="exact" if chk.exact else "capsules",
        n=n,
        mesh_colliding=int(coll.sum()),
        missed=missed,
        mesh_free=int(free.sum()),
        false_alarms=fa,
        false_alarm_rate=fa / max(1, int(free.sum())),
        free_2mm=int((~near).sum()),
        refused_2mm=refused,
        dist_samples=len(idx),
        err_median_mm=float(np.median(errs) * 1e3) if len(errs) else math.nan,
        err_p95_mm=float(np.percentile(errs, 95) * 1e3) if len(errs) else math.nan,
        err_max_mm=float(errs.max() * 1e3) if len(errs) else math.nan,
        unsound_distances=int(np.sum(errs < -1e-6)),
        urctl_batch_us=t_batch,
        urctl_check_us=t_check,
        worst_pairs=worst,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10_000, help="configurations per model and scene")
    ap.add_argument(
        "--dist",
        type=int,
        default=300,
        help="mesh-free configurations whose distance error is measured",
    )
    ap.add_argument("--models", default="ur5,ur3,ur10")
    ap.add_argument("--scenes", default="table,obstacles")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    rows = []
    print(
        f"{'model':6} {'scene':9} {'checker':8} {'N':>6} {'mesh coll':>9} {'missed':>6} {'mesh free':>9} "
        f"{'false alarm':>13} {'>=2mm refused':>13} {'err med/p95/max mm':>20} {'us/q':>6} {'check':>6}  blamed"
    )
    for name in a.models.split(","):
        for scene in a.scenes.split(","):
            for r in run(name, scene, a.n, a.dist, a.seed):
                rows.append(r)
                print(
                    f"{r.model:6} {r.scene:9} {r.checker:8} {r.n:6d} {r.mesh_colliding:9d} {r.missed:6d} "
                    f"{r.mesh_free:9d} {r.false_alarms:6d} {100 * r.false_alarm_rate:5.2f}% "
                    f"{r.refused_2mm:6d}/{r.free_2mm:<6d} "
                    f"{r.err_median_mm:6.1f}/{r.err_p95_mm:5.1f}/{r.err_max_mm:5.1f} "
                    f"{r.urctl_batch_us:6.2f} {r.urctl_check_us:6.2f}  {r.worst_pairs}",
                    flush=True,
                )
    ok = all(
        r.checker == "capsules"
        or (
            r.missed == 0
            and r.false_alarm_rate <= GOAL_FALSE_ALARM
            and r.refused_2mm == 0
            and r.unsound_distances == 0
        )
        for r in rows
    )
    print(
        "goals for the exact checker (0 missed, <= 1 % false alarms, 0 refused at >= 2 mm, "
        f"sound distances): {'met' if ok else 'NOT met'}"
    )
    if a.json:
        a.json.write_text(json.dumps([asdict(r) for r in rows], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
