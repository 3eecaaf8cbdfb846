"""The exact stage of the collision checker: the meshes' convex pieces and GJK, refereed by
references built independently of urctl's arrays.

* containment: every vertex, edge midpoint and face centroid of every UR5 collision mesh,
  placed by the URDF's own kinematics (MuJoCo), lies in the union of its link's pieces placed by
  urctl's ``fk_all``;
* GJK: the lower bound against MuJoCo's ``mj_geomDistance`` on the same point sets as mesh
  geoms (MuJoCo collides a mesh as its convex hull);
* the whole checker against the triangle meshes themselves: coal BVHs placed by MuJoCo's URDF
  kinematics, the pair list written out here by link names (not read from the checker).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import urctl
from urctl.collision import Box, CollisionChecker, Scene, Sphere
from urctl.collision._gjk import GJK_TOL_M, gjk
from urctl.collision.checker import REFINE_M
from urctl.collision.geometry import arm_hulls
from urctl.kinematics.fk import fk_all
from urctl.models import LINK_NAMES

UR5 = urctl.model("ur5")
LINKS = ("base_link", *LINK_NAMES)
#: A point on a piece's face is inside up to rounding: MuJoCo stores mesh vertices as float32
#: in the mesh's own principal frame (~3e-8 m at 0.4 m from its centre); 1e-7 m with room.
INSIDE_TOL = 1e-7


def _urdf():
    pytest.importorskip("mujoco", reason="needs MuJoCo (pip install 'urctl[sim]')")
    from urctl.backends.sim.assets import load_urdf_model
    from urctl.errors import OptionalDependencyError

    try:
        return load_urdf_model()
    except OptionalDependencyError:
        pytest.skip("example-robot-data is not installed: no UR5 meshes")


def _mesh_points_in_base(m, d, g):  # type: ignore[no-untyped-def]
    """Vertices, edge midpoints and face centroids of mesh geom ``g`` in urctl's base."""
    mid = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    f = m.mesh_face[m.mesh_faceadr[mid] : m.mesh_faceadr[mid] + m.mesh_facenum[mid]]
    mids = [(v[f[:, a]] + v[f[:, b]]) / 2 for a, b in ((0, 1), (1, 2), (2, 0))]
    v = np.concatenate([v, *mids, v[f].mean(axis=1)])
    world = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    R_wb, p_wb = d.body("base").xmat.reshape(3, 3), d.body("base").xpos
    return (world - p_wb) @ R_wb


@pytest.mark.sim
def test_ur5_pieces_contain_every_mesh_point():
    import mujoco
    from scipy.spatial import ConvexHull

    m = _urdf()
    d = mujoco.MjData(m)
    hv, off, body = arm_hulls(UR5)
    eqs = [ConvexHull(hv[off[h] : off[h + 1]]).equations for h in range(len(body))]
    rng = np.random.default_rng(3)
    worst = -math.inf
    n = 0
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, (6, 6)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        F = fk_all(UR5, q)
        for g in range(m.ngeom):
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                continue
            k = LINKS.index(m.body(m.geom_bodyid[g]).name)
            X = _mesh_points_in_base(m, d, g)
            Xk = (X - F[k, :3, 3]) @ F[k, :3, :3]  # in DH frame k
            # outside-ness of each point: its least violation over the link's pieces
            out = np.min(
                [
                    np.max(Xk @ eqs[h][:, :3].T + eqs[h][:, 3], axis=1)
                    for h in range(len(body))
                    if body[h] == k
                ],
                axis=0,
            )
            worst = max(worst, float(out.max()))
            n += len(X)
    assert n > 6 * 5000
    assert worst <= INSIDE_TOL, f"a mesh point is {worst:.2e} m outside its link's pieces"


def _mj_distance(A: np.ndarray, B: np.ndarray) -> float:
    import mujoco

    def mesh(name, P):  # type: ignore[no-untyped-def]
        return f'<mesh name="{name}" vertex="{" ".join(f"{x:.17g}" for x in P.ravel())}"/>'

    xml = (
        '<mujoco><option ccd_tolerance="1e-12" ccd_iterations="500"/><asset>'
        + mesh("a", A)
        + mesh("b", B)
        + '</asset><worldbody><geom type="mesh" mesh="a"/><geom type="mesh" mesh="b"/>'
        "</worldbody></mujoco>"
    )
    mm = mujoco.MjModel.from_xml_string(xml)
    dd = mujoco.MjData(mm)
    mujoco.mj_forward(mm, dd)
    # MuJoCo recentres a mesh on its centroid; the geom's pose puts it back: distances hold
    return float(mujoco.mj_geomDistance(mm, dd, 0, 1, 10.0, None))


def test_gjk_is_a_tight_lower_bound_against_mujoco():
    pytest.importorskip("mujoco", reason="needs MuJoCo (pip install 'urctl[sim]')")
    rng = np.random.default_rng(5)
    F = np.eye(4)
    n_sep = 0
    for _ in range(150):
        A = rng.normal(size=(int(rng.integers(4, 40)), 3)) * rng.uniform(0.01, 0.2, 3)
        B = rng.normal(size=(int(rng.integers(4, 40)), 3)) * rng.uniform(0.01, 0.2, 3)
        B += rng.normal(size=3) * 0.25
        hv = np.ascontiguousarray(np.vstack([A, B]))
        z = np.zeros(3)
        lb = gjk(hv, 0, len(A), F, len(A), len(hv), F, -1, z, np.eye(3), z)
        ref = _mj_distance(A, B)
        if ref > 1e-6:
            # sound, and tight: ours stops within GJK_TOL_M; MuJoCo's vertices are float32
            # (INSIDE_TOL) and its CCD stops within its tolerance
            assert lb <= ref + INSIDE_TOL
            assert lb >= ref - GJK_TOL_M - INSIDE_TOL
            n_sep += 1
        else:
            assert lb <= 1e-6  # overlapping: never called separated
    assert n_sep >= 60


def test_gjk_against_solids_matches_closed_forms():
    """A point set against a sphere, a box and a cylinder: the lower bound equals the
    brute-force distance of the set's points when the nearest feature is a vertex (a single
    point, so no face of the set is closer)."""
    rng = np.random.default_rng(8)
    F = np.eye(4)
    for _ in range(200):
        p = rng.normal(size=3) * 0.5
        hv = np.ascontiguousarray(p[None])
        c = rng.normal(size=3) * 0.1
        ang = rng.uniform(-3, 3, 3)
        from urctl.collision.scene import rpy_matrix

        R = np.ascontiguousarray(rpy_matrix(ang))
        # sphere: kind 0 is its centre point (the radius comes off outside)
        assert gjk(hv, 0, 1, F, 0, 0, F, 0, c, R, np.zeros(3)) == pytest.approx(
            float(np.linalg.norm(p - c)), abs=1e-7
        )
        half = rng.uniform(0.02, 0.2, 3)
        loc = (p - c) @ R
        box = float(np.linalg.norm(np.maximum(np.abs(loc) - half, 0.0)))
        if box > 1e-4:
            got = gjk(hv, 0, 1, F, 0, 0, F, 1, c, R, half)
            assert got <= box + 1e-12 and got == pytest.approx(box, abs=1e-6)
        r, h = rng.uniform(0.02, 0.2), rng.uniform(0.02, 0.3)
        dr = max(math.hypot(loc[0], loc[1]) - r, 0.0)
        dz = max(abs(loc[2]) - h, 0.0)
        cyl = math.hypot(dr, dz)
        if cyl > 1e-4:
            got = gjk(hv, 0, 1, F, 0, 0, F, 2, c, R, np.array([r, h, 0.0]))
            assert got <= cyl + 1e-12 and got == pytest.approx(cyl, abs=1e-6)


# -- the checker against the triangle meshes (coal) ------------------------------------------
#: Self pairs checked, by link names: every pair not adjacent in the chain but these two
#: (urctl.collision.geometry.ALLOWED_PAIRS gives the reasons; its third, forearm - wrist 2, the
#: exact checker checks on the convex pieces, PIECES_ONLY_PAIRS); written out, not read.
EXCLUDED = {
    frozenset({"base_link", "upper_arm_link"}),
    frozenset({"wrist_1_link", "wrist_3_link"}),
}
SCENE = (
    Box(center=(0.45, 0.0, 0.2), size=(0.1, 0.1, 0.4), rpy=(0, 0, 0.3)),
    Sphere(center=(0.3, -0.3, 0.5), radius=0.1),
)


def _coal_referee():  # type: ignore[no-untyped-def]
    coal = pytest.importorskip("coal", reason="needs coal (pip install 'urctl[dev]')")
    import mujoco

    m = _urdf()
    meshes = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        f = m.mesh_face[m.mesh_faceadr[mid] : m.mesh_faceadr[mid] + m.mesh_facenum[mid]]
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(f), len(v))
        bvh.addVertices(np.asarray(v, dtype=float))
        bvh.addTriangles(np.asarray(f, dtype=np.int64))
        bvh.endModel()
        meshes[m.body(m.geom_bodyid[g]).name] = (g, bvh)
    return coal, m, meshes


def _mesh_distance(coal, m, d, meshes, q, skip=frozenset()):  # type: ignore[no-untyped-def]
    """Smallest distance (m) of the UR5 meshes at ``q``: self pairs (but ``skip``'s too), the
    table (every link but the base and the shoulder, which stand at a constant height) and
    SCENE, in urctl's base."""
    import mujoco

    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    R_wb, p_wb = d.body("base").xmat.reshape(3, 3), d.body("base").xpos
    pose = {}
    for link, (g, _) in meshes.items():
        R = R_wb.T @ d.geom_xmat[g].reshape(3, 3)
        p = R_wb.T @ (d.geom_xpos[g] - p_wb)
        pose[link] = coal.Transform3s(R, p)
    best = math.inf

    def dist(o1, T1, o2, T2):  # type: ignore[no-untyped-def]
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        return coal.distance(o1, T1, o2, T2, req, res)

    for i, a in enumerate(LINKS):
        for b in LINKS[i + 2 :]:
            if frozenset({a, b}) not in EXCLUDED | skip:
                best = min(best, dist(meshes[a][1], pose[a], meshes[b][1], pose[b]))
    table = coal.Box(4.0, 4.0, 0.2)
    T_table = coal.Transform3s(np.eye(3), np.array([0.0, 0.0, -0.1]))
    for link in LINKS[2:]:
        best = min(best, dist(meshes[link][1], pose[link], table, T_table))
    box = coal.Box(*SCENE[0].size)
    T_box = coal.Transform3s(SCENE[0].R, np.asarray(SCENE[0].center))
    ball = coal.Sphere(SCENE[1].radius)
    T_ball = coal.Transform3s(np.eye(3), np.asarray(SCENE[1].center))
    for link in LINKS:
        best = min(best, dist(meshes[link][1], pose[link], box, T_box))
        best = min(best, dist(meshes[link][1], pose[link], ball, T_ball))
    return best


#: The pair whose joint gap urctl does not count as a distance (JOINT_PIECES; its contact it
#: checks): forearm and wrist 2 face each other across joint 4, 13.4 mm or more apart.
JOINT_GAP = frozenset({frozenset({"forearm_link", "wrist_2_link"})})

#: Distances are compared below this (m): the UR5's upper-arm mesh keeps a constant 29.5 mm
#: above the table at its shoulder housing (on joint 2's horizontal axis), a pair urctl does not
#: count (that capsule's table check is skipped: it cannot change); every other smallest pair
#: of the meshes below 25 mm is one urctl counts.
NEAR_M = 0.025


@pytest.mark.sim
def test_checker_is_sound_and_tight_on_the_meshes():
    """300 uniform configurations: a mesh collision is always called one; below NEAR_M urctl's
    distance never exceeds the meshes' (sound), and near contact (urctl below REFINE_M) it is
    within the convex slabs' excess of the mesh distance."""
    import mujoco

    coal, m, meshes = _coal_referee()
    d = mujoco.MjData(m)
    chk = CollisionChecker(UR5, Scene(SCENE), exact=True)
    rng = np.random.default_rng(11)
    Q = rng.uniform(UR5.q_min, UR5.q_max, (300, 6))
    ours = chk.distance(Q)
    touching = ~chk.free(Q, with_margins=False)  # the quick boolean query
    near_err = []
    n_near = 0
    for q, u, t in zip(Q, ours, touching, strict=True):
        ref = _mesh_distance(coal, m, d, meshes, q)
        if ref <= 0.0:
            assert u < 0.0, "a mesh collision called free"
            assert t, "a mesh collision called free by CollisionChecker.free"
            continue
        # distances: forearm - wrist 2 is checked for contact, but its joint's own gap is not
        # a distance urctl reports (JOINT_PIECES): the meshes' distance without that pair
        ref = _mesh_distance(coal, m, d, meshes, q, JOINT_GAP)
        if ref >= NEAR_M:
            continue
        # coal's BVH distance is exact up to rounding; 1e-7 m covers it and GJK_TOL_M
        assert u <= ref + 1e-7, f"urctl {u:.6f} m above the meshes' {ref:.6f} m"
        n_near += 1
        if 0.0 <= u < REFINE_M:
            near_err.append(ref - u)
    assert n_near >= 30 and len(near_err) >= 10
    # the slabs' hulls stick out of the concave housings by a few mm at most where it counts
    assert float(np.median(near_err)) < 0.005, np.median(near_err)


def _self_mesh_distances(coal, m, d, meshes, q):  # type: ignore[no-untyped-def]
    """coal's distance (m) of every checked self pair of the UR5 meshes at ``q``, by pair."""
    import mujoco

    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    pose = {
        link: coal.Transform3s(d.geom_xmat[g].reshape(3, 3).copy(), d.geom_xpos[g].copy())
        for link, (g, _) in meshes.items()
    }
    out = {}
    for i, a in enumerate(LINKS):
        for b in LINKS[i + 2 :]:
            if frozenset({a, b}) not in EXCLUDED:
                req, res = coal.DistanceRequest(), coal.DistanceResult()
                out[a, b] = coal.distance(meshes[a][1], pose[a], meshes[b][1], pose[b], req, res)
    return out


@pytest.mark.sim
def test_forearm_wrist_2_folds_are_refused_as_the_meshes_refuse_them():
    """The pair the capsules cannot decide (they overlap in every configuration): with the
    convex pieces, a configuration whose forearm and wrist 2 meshes interpenetrate is called
    colliding, blaming that pair when it is the only one, and one whose self pairs are all
    2 mm or more apart is called free. Self-collision alone: the base stands 10 m above the
    table, so the table never decides."""
    coal, m, meshes = _coal_referee()
    import mujoco

    d = mujoco.MjData(m)
    lifted = Scene(
        T_world_base=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 10.0], [0, 0, 0, 1]])
    )
    chk = CollisionChecker(UR5, lifted, exact=True, margins=urctl.collision.Margins(0, 0, 0, 0))
    rng = np.random.default_rng(4)
    Q = rng.uniform(UR5.q_min, UR5.q_max, (300, 6))
    ours = chk.distance(Q)
    only_pair = free = 0
    for q, u in zip(Q, ours, strict=True):
        ref = _self_mesh_distances(coal, m, d, meshes, q)
        hits = [p for p, v in ref.items() if v <= 0.0]
        if hits:
            assert u < 0.0, ("a mesh self-collision called free", hits, q.tolist())
            if hits == [("forearm_link", "wrist_2_link")]:
                only_pair += 1
                assert chk.closest(q)[:2] == ("forearm_link", "wrist_2_link"), q.tolist()
        elif min(ref.values()) >= 0.002:
            free += 1
            assert u >= 0.0, ("free by 2 mm on the meshes, refused", q.tolist(), u)
    # the fold is in 4.3 % of uniform configurations (benchmarks/collision_fidelity.py)
    assert only_pair >= 5 and free >= 100, (only_pair, free)


def test_the_joint_pieces_left_out_never_meet_the_other_link():
    """JOINT_PIECES leaves the forearm's wrist-end piece out against wrist 2: the two face each
    other across joint 4 at the gap the joint keeps. Their relative pose depends on q4 and q5
    alone, so a grid over both (every 0.025 rad, a full turn each) bounds the distance: between
    grid points the wrist 2 piece moves at most LEVER * 0.025 rad (LEVER bounds its points'
    distance from joints 4 and 5 together, 0.3 m here against ~0.2 m measured)."""
    from urctl.collision.geometry import _LINKS_ALL, JOINT_PIECES
    from urctl.kinematics._frames import frames

    LEVER = 0.3
    step = 0.025
    chk = CollisionChecker(UR5, exact=True)
    hv, hoff, hbody, _, lpo, _, _ = chk._hull
    for (link, other), k in JOINT_PIECES.items():
        la, lb = _LINKS_ALL.index(link), _LINKS_ALL.index(other)
        a = lpo[la] + k
        assert chk._hull[3][a, 4] == lb
        F = np.empty((7, 4, 4))
        best = math.inf
        grid = np.arange(-math.pi, math.pi, step)
        for q4 in grid:
            for q5 in grid:
                frames(np.array([0.0, -1.57, 1.57, q4, q5, 0.0]), chk._dh, F)
                for b in range(lpo[lb], lpo[lb + 1]):
                    best = min(
                        best,
                        gjk(hv, hoff[a], hoff[a + 1], F[hbody[a]], hoff[b], hoff[b + 1],
                            F[hbody[b]], -1, F[0, 0, :3], F[0, :3, :3], F[0, 0, :3]),
                    )  # fmt: skip
        assert best - LEVER * step > 0.0, (link, other, best)


def test_fold_tables_bound_the_pieces_distance_from_below_and_tightly():
    """The fold pair's table (``scripts/fit_folds.py``) replaces its GJK call: at random
    configurations over the whole +-2 pi range, where the pieces are apart (GJK converged, so
    its value is the distance to GJK_TOL_M), the table's cones are never above it and at most
    two allowances plus the 0.1 mm storage unit below (the nearest grid point's cone loses up
    to one allowance, and the distance moves up to one allowance on the way to it)."""
    from urctl.collision import _kernels
    from urctl.collision.geometry import _LINKS_ALL, FOLD_UNIT_M, fold_tables

    chk = CollisionChecker(UR5, exact=True)
    hv, hoff, hbody, hsph, lpo, _, _ = chk._hull
    ft = fold_tables(UR5)
    assert ft[0] == 1  # one fold pair on the UR5: forearm - wrist 2
    la, lb, joint, n = (int(v) for v in ft[1:5])
    assert (_LINKS_ALL[la], _LINKS_ALL[lb], joint) == ("forearm_link", "wrist_2_link", 3)
    # the distance's rates (m/rad) times half a grid step; the stored rates are those rounded
    # up to whole storage units per step
    allowance = float(ft[5] + ft[6]) * math.pi / n
    NL = len(_LINKS_ALL)
    rng = np.random.default_rng(5)
    W = np.empty((len(chk.capsules), 2, 3))
    F = np.empty((7, 4, 4))
    apart = 0
    for q in rng.uniform(UR5.q_min, UR5.q_max, (3000, 6)):
        _kernels._world_frames(q, chk._dh, chk._cb, chk._cp, W, F)
        d = _kernels._link_link(hv, hoff, hbody, hsph, lpo, la, lb, F)
        cache = np.full(NL * NL, np.nan)
        _kernels._fold_fill(q, ft, cache, NL)
        t = cache[la * NL + lb]
        assert t == cache[lb * NL + la]
        if d > 0.0:
            apart += 1
            assert t <= d + GJK_TOL_M, (q.tolist(), t, d)
            assert d - t <= 2 * allowance + FOLD_UNIT_M + GJK_TOL_M, (q.tolist(), t, d)
    assert apart > 2500  # the pieces overlap in ~5 % of configurations


@pytest.mark.parametrize("held", [False, True], ids=["arm", "arm-and-cube"])
def test_the_climbing_support_finds_every_pieces_farthest_vertex(held):
    """The kernels' support function climbs the pieces' edge graph (``hulls.npz``'s
    neighbours; the held cube's own edges) instead of reading every vertex: along 2000
    random directions per piece, from a random start vertex, the vertex it stops at is as far
    along as the farthest of all (the reference reads every vertex). A graph that misses an
    edge, or a start outside the piece, stops short and fails this."""
    from urctl.collision import HeldObject
    from urctl.collision._gjk import _hull_support

    T = np.eye(4)
    T[2, 3] = 0.15
    obj = HeldObject(T, 0.04) if held else None
    chk = CollisionChecker(UR5, Scene(), held=obj)
    hv, hoff, hbody = chk._hull[0], chk._hull[1], chk._hull[2]
    H = len(hbody)
    assert len(hoff) > H + 1, "the pieces carry no edge graph"
    rng = np.random.default_rng(7)
    F = np.eye(4)
    out = np.empty(3)
    for h in range(H):
        v0, v1 = int(hoff[h]), int(hoff[h + 1])
        for d in rng.normal(size=(2000, 3)):
            k0 = int(rng.integers(v0, v1))
            k = _hull_support(hv, hoff, H + 1, v0, v1, k0, F, d[0], d[1], d[2], out)
            assert v0 <= k < v1
            # equal up to rounding in the dot products (1e-12 m on vertices within 1 m)
            assert hv[k] @ d >= np.max(hv[v0:v1] @ d) - 1e-12, (h, k0, d)


def test_gjk_answers_the_same_from_a_remembered_start_or_a_stale_one():
    """GJK's support climbs start where the piece's last climb ended (``_gjk._start``, kept in
    the work array between evaluations). Whatever that entry holds (nothing, a vertex of the
    piece, a vertex of another piece, any number), the answer is the cold start's up to GJK's
    tolerance (for overlapping pieces: never separated); a start outside the piece is never
    used."""
    from urctl.collision._gjk import GJK_WORK, gjk_to

    chk = CollisionChecker(UR5, Scene())
    hv, hoff, hbody = chk._hull[0], chk._hull[1], chk._hull[2]
    H = len(hbody)
    rng = np.random.default_rng(11)
    Fa = np.eye(4)
    z = np.zeros(3)
    for _ in range(300):
        ha, hb = (int(x) for x in rng.choice(H, 2, replace=False))
        Fb = np.eye(4)
        Fb[:3, :3] = urctl.se3.so3_exp(rng.normal(size=3))
        Fb[:3, 3] = rng.normal(size=3) * 0.2
        a0, a1, b0, b1 = int(hoff[ha]), int(hoff[ha + 1]), int(hoff[hb]), int(hoff[hb + 1])
        gw = np.full(GJK_WORK + H, -1.0)
        args = (hv, hoff, H + 1, a0, a1, Fa, b0, b1, Fb, -1, z, np.eye(3), z, 1e300, 1.0, 0.0, 0.0)
        cold = gjk_to(*args, gw, -1, -1)
        for junk in (-1.0, float(rng.integers(0, len(hv))), 1e9, float(rng.integers(a0, a1))):
            gw[GJK_WORK:] = junk
            warm = gjk_to(*args, gw, ha, hb)
            if cold > GJK_TOL_M:
                # separated: both converge to the distance within GJK_TOL_M
                assert abs(warm - cold) <= 2 * GJK_TOL_M, (ha, hb, junk, warm, cold)
            else:
                # overlapping: the value is the best separation seen, which depends on the
                # path; it is never called separated
                assert warm <= GJK_TOL_M, (ha, hb, junk, warm, cold)
            # what it leaves behind is a vertex of each piece
            assert a0 <= gw[GJK_WORK + ha] < a1
            assert b0 <= gw[GJK_WORK + hb] < b1
