"""Convex pieces of the UR collision meshes for the exact narrow phase (offline, once).

For each model with published collision meshes (``ur3``, ``ur5``, ``ur10`` from
example-robot-data, the ROS-Industrial ``ur_description`` meshes, BSD-3-Clause), each link's
collision STL is read through its URDF by pinocchio (the URDF's own kinematics: the link pose
and the collision origin), expressed in urctl's DH frame ``body`` with
``urctl.kinematics.fk.fk_all`` (the transform URDF geometry -> DH frame is constant; the script
checks that at random angles), cut into slabs (the slab-shaped upper arm and forearm are concave: their housings, collars
and tube; UR5: at the planes ``CUTS_X`` names, elsewhere ``PIECES[link]`` slabs along the
mesh's principal axis), and each slab's
convex hull kept (its vertices: the mesh's own vertices in the slab plus the points where the
cut planes cross its triangles, so the union of the hulls contains the whole mesh, surface and
inside). ``tests/test_collision_hulls.py`` checks that every mesh vertex lies in the union.

The vertices are written, rounded outward by nothing (float64 as computed), to
``src/urctl/collision/hulls.npz``: per model ``<model>/vertices (V, 3)`` (m, DH frame of the
piece's body), ``<model>/offsets (H + 1,)`` (piece ``h`` is rows ``offsets[h]:offsets[h+1]``),
``<model>/body (H,)`` (1..6; 0 the base), and the hulls' edge graph: vertex ``i``'s
neighbours (global indices) are ``<model>/neighbours[neighbour_offsets[i]:neighbour_offsets[i+1]]``
(:func:`neighbours`; the kernels' support function climbs it).

Usage: ``python scripts/fit_hulls.py`` (needs ``pip install 'urctl[bench]'`` for pinocchio,
and trimesh, scipy from ``urctl[dev]``; about 10 s).
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "urctl" / "collision" / "hulls.npz"
MODELS = ("ur3", "ur5", "ur10")
LINKS = (
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
#: Slabs per link (measured with benchmarks/collision_fidelity.py on the UR5: one hull per link
#: calls 6 % of the mesh-free configurations colliding, nearly all forearm - wrist 3; four
#: upper-arm and six forearm slabs 0.2 %). Used where ``CUTS_X`` names no cuts.
PIECES = {"upper_arm_link": 4, "forearm_link": 6}
#: UR5: the upper arm and forearm cut by planes ``x = const`` of their DH frame (m; both links
#: run along DH x). The upper arm is a housing at each end (a rounded block, flat-sided in
#: part: its outline in x changes all along it), a collar, a short taper and a round tube
#: (r 50 mm); the cuts sit at the rings of vertices where the profile steps (x = 0.0596,
#: 0.0705, 0.0752, 0.0826 and 0.3424, 0.3496, 0.3545, 0.3656: a hull across a step fills
#: the step's corner) and every 15-20 mm through the housings. The forearm: the wrist-end
#: housing ends at x = 0.0387, the tube at 0.3184, the elbow housing's top steps at 0.335.
#: Measured (20k uniform configurations, seed 1, pinocchio + coal on the meshes as referee):
#: the four/six uniform slabs refused 4 and 6 configurations that are >= 2 mm from contact
#: (table; obstacles), all upper arm - wrist 1/3 and forearm - obstacle; these cuts none.
CUTS_X = {
    "ur5": {
        "upper_arm_link": (
            -0.03, -0.01, 0.01, 0.03, 0.045, 0.0596, 0.0705, 0.0752, 0.0826, 0.21,
            0.3424, 0.3496, 0.3545, 0.3656, 0.38, 0.395, 0.41, 0.425, 0.445,
        ),
        "forearm_link": (0.0387, 0.12, 0.2, 0.3184, 0.335, 0.38),
    },
}  # fmt: skip


def link_meshes(name: str):
    """``link -> (body, vertices (n, 3) in DH frame body, faces (m, 3))``."""
    import coal
    import pinocchio as pin

    import urctl
    from urctl.backends.sim.assets import example_robot_data_dir
    from urctl.kinematics.fk import fk_all

    share = example_robot_data_dir().parent
    urdf = (
        share / "example-robot-data" / "robots" / "ur_description" / "urdf" / f"{name}_robot.urdf"
    )
    model = pin.buildModelFromUrdf(str(urdf))
    gm = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=[str(share)])
    data = model.createData()
    gd = gm.createData()
    um = urctl.model(name)
    rng = np.random.default_rng(0)
    out = {}
    for g_id, g in enumerate(gm.geometryObjects):
        link = g.name.rsplit("_", 1)[0]
        if link not in LINKS or not isinstance(g.geometry, coal.BVHModelBase):
            continue
        body = LINKS.index(link)
        geo = g.geometry
        V = np.array(geo.vertices())
        F = np.array(
            [[t[0], t[1], t[2]] for t in (geo.tri_indices(i) for i in range(geo.num_tris))]
        )
        consts = []
        for _ in range(4):
            q = rng.uniform(-np.pi, np.pi, 6)
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, gm, gd)
            pin.framesForwardKinematics(model, data, q)
            T_bl_base = data.oMf[model.getFrameId("base")].homogeneous
            T_base_geom = np.linalg.inv(T_bl_base) @ gd.oMg[g_id].homogeneous
            T_base_dh = fk_all(um, q)[body]
            consts.append(np.linalg.inv(T_base_dh) @ T_base_geom)
        spread = max(np.abs(c - consts[0]).max() for c in consts)
        if spread > 1e-9:
            raise SystemExit(
                f"{name} {link}: URDF geometry -> DH frame not constant ({spread:.1e})"
            )
        T = consts[0]
        out[link] = (body, V @ T[:3, :3].T + T[:3, 3], F)
    return out


def slab_hulls(V: np.ndarray, F: np.ndarray, k: int) -> list[np.ndarray]:
    """Hull vertices of ``k`` slabs of the mesh along its principal axis."""
    from scipy.spatial import ConvexHull

    if k <= 1:
        return [V[ConvexHull(V).vertices]]
    c = V.mean(0)
    ax = np.linalg.svd(V - c)[2][0]
    t = (V - c) @ ax
    return _slabs(V, F, c, ax, np.linspace(t.min(), t.max(), k + 1))


def cut_hulls(V: np.ndarray, F: np.ndarray, xs: tuple[float, ...]) -> list[np.ndarray]:
    """Hull vertices of the slabs of the mesh between the planes ``x = xs[i]`` (and its ends)."""
    ax = np.array([1.0, 0.0, 0.0])
    c = np.zeros(3)
    return _slabs(V, F, c, ax, np.array([V[:, 0].min(), *sorted(xs), V[:, 0].max()]))


def _slabs(V: np.ndarray, F: np.ndarray, c: np.ndarray, ax: np.ndarray, cuts) -> list[np.ndarray]:
    """Each slab ``c + t ax``, ``cuts[i] <= t <= cuts[i+1]``: the mesh's surface inside it (its
    vertices there and the points where the planes cross its triangles), then their hull."""
    import trimesh
    from scipy.spatial import ConvexHull

    m = trimesh.Trimesh(V, F, process=False)
    out = []
    for lo, hi in itertools.pairwise(cuts):
        s = m.slice_plane(c + lo * ax, ax, cap=False).slice_plane(c + hi * ax, -ax, cap=False)
        P = np.asarray(s.vertices)
        out.append(P[ConvexHull(P).vertices])
    return out


def neighbours(P: np.ndarray) -> list[np.ndarray]:
    """Each hull vertex's neighbours on the hull (indices into ``P``, every vertex of ``P`` an
    extreme point): the edges of Qhull's triangulated facets. The kernels' support function
    climbs this graph (a vertex no neighbour beats along a direction is the hull's farthest
    along it); a vertex left out of the graph would be missed, so none may be."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(P)
    adj: list[set[int]] = [set() for _ in range(len(P))]
    for a, b, c in hull.simplices:
        adj[a] |= {b, c}
        adj[b] |= {a, c}
        adj[c] |= {a, b}
    if any(not n for n in adj):
        raise SystemExit("a hull vertex is on no facet: the pieces must be extreme points")
    return [np.array(sorted(n), dtype=np.int64) for n in adj]


def main() -> int:
    arrays: dict[str, np.ndarray] = {}
    for name in MODELS:
        meshes = link_meshes(name)
        verts, offs, bodies, nbrs = [], [0], [], []
        for link in LINKS:
            body, V, F = meshes[link]
            cuts = CUTS_X.get(name, {}).get(link)
            pieces = cut_hulls(V, F, cuts) if cuts else slab_hulls(V, F, PIECES.get(link, 1))
            for P in pieces:
                nbrs += [n + offs[-1] for n in neighbours(P)]
                verts.append(P)
                offs.append(offs[-1] + len(P))
                bodies.append(body)
        arrays[f"{name}/vertices"] = np.concatenate(verts)
        arrays[f"{name}/offsets"] = np.array(offs, dtype=np.int64)
        arrays[f"{name}/body"] = np.array(bodies, dtype=np.int64)
        arrays[f"{name}/neighbour_offsets"] = np.cumsum([0] + [len(n) for n in nbrs])
        arrays[f"{name}/neighbours"] = np.concatenate(nbrs)
        print(f"{name}: {len(bodies)} pieces, {offs[-1]} vertices")
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
