"""The collision model of one robot set-up: arm, mounted tool, held object, table and obstacles.

A :class:`CollisionChecker` turns the capsules of :mod:`urctl.collision.geometry` and a
:class:`~urctl.collision.scene.Scene` into flat arrays once, then answers, for joint
configurations ``q`` (rad, ``(..., 6)``):

- :meth:`~CollisionChecker.distance`: the smallest signed distance (m) over all checked
  pairs (self, table, obstacles), negative when two parts overlap;
- :meth:`~CollisionChecker.clearance`: the same with each pair's safety margin taken off,
  so ``>= 0`` means safe;
- :meth:`~CollisionChecker.closest`: which pair is closest, in words;
- :meth:`~CollisionChecker.edge_free`: whether the straight joint segment between two
  configurations keeps every margin at *every* configuration on it, proven by conservative
  advancement (not sampled).

The motion bound: for a joint step ``dq`` a point of body ``k`` moves at most
``sum_{i < k} |dq_i| * rad_i`` where ``rad_i`` (:func:`motion_radii`) bounds the distance
of every point of the bodies joint ``i`` turns from its axis; for a self pair of bodies
``a < b`` only joints ``a .. b-1`` change their distance. At clearance ``d`` every
configuration within a step whose bound is below ``d`` is free (Schwarzer, Saha, Latombe,
IEEE T-RO 2005). Tests check the bound against dense sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.collision import _kernels
from urctl.collision._primitives import _INF
from urctl.collision.geometry import (
    _LINKS_ALL,
    _NO_FOLDS,
    ALLOWED_PAIRS,
    JOINT_PIECES,
    PIECES_ONLY_PAIRS,
    Capsule,
    arm_capsules,
    arm_hull_neighbours,
    arm_hulls,
    fold_tables,
    object_capsules,
    tool_capsules,
)
from urctl.collision.scene import Box, Cylinder, Scene, Sphere, rpy_matrix
from urctl.errors import InvalidInputError
from urctl.kinematics._frames import dh_rows
from urctl.models import URModel
from urctl.tools import Tool

Array = NDArray[np.float64]

__all__ = [
    "DEFAULT_MARGINS",
    "CollisionChecker",
    "HeldObject",
    "Margins",
    "checker",
    "motion_radii",
]

#: Conservative advancement gives up proving an edge when a step would be shorter than this
#: fraction of the edge (the clearance is then within ~um of the margin) ...
MIN_STEP = 1e-3
#: ... or after this many clearance evaluations (a long edge grazing the margin).
MAX_EVALS = 600
#: A pair whose capsule bound (minus its margin) is below this (m) gets the exact distance of
#: the links' convex mesh pieces (GJK): the capsules decide alone only where they are clear by
#: more than this, so near every contact the answer is the meshes' (their convex slabs').
REFINE_M = 0.02
#: The held cube's corners are points; capsules need a positive radius, 1 um changes nothing.
_CORNER_RADIUS_M = 1e-6


@dataclass(frozen=True)
class Margins:
    """Safety margins (m): the distance every pair must keep.

    Attributes:
        table_m: arm and tool surfaces above the table plane (capsules marked ``"check"``).
        obstacle_m: every robot capsule from every obstacle.
        self_m: non-adjacent links (and tool, held object) from each other.
        touch_m: capsules marked ``"touch"`` (finger tips, held object corners) above the
            table: -1 mm lets them touch it (within the 1 mm a grasp and a
            place land in), never go further into it.
    """

    table_m: float = 0.01
    obstacle_m: float = 0.01
    self_m: float = 0.005
    touch_m: float = -0.001

    def __post_init__(self) -> None:
        for name in ("table_m", "obstacle_m", "self_m", "touch_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and -0.05 <= v <= 0.5):
                raise InvalidInputError(f"margin {name} must be within -0.05..0.5 m, got {v!r}")


#: The margins every command and planned path keeps unless told otherwise.
DEFAULT_MARGINS = Margins()
_ZERO = Margins(0.0, 0.0, 0.0, 0.0)
_ZERO_STEP = np.zeros(6)
_ZERO_STEP.setflags(write=False)


@dataclass(frozen=True)
class HeldObject:
    """A grasped cube: its pose in ``tool0`` (4x4, m) and edge ``size_m``; it moves with the arm."""

    T_tool0_object: Array
    size_m: float

    def __post_init__(self) -> None:
        T = np.array(se3.validate_pose(self.T_tool0_object, "T_tool0_object"), dtype=float)
        T.setflags(write=False)
        object.__setattr__(self, "T_tool0_object", T)
        if not (math.isfinite(self.size_m) and 0.001 <= self.size_m <= 1.0):
            raise InvalidInputError(f"held object size must be 0.001-1 m, got {self.size_m!r}")


def _object_corner_capsules(obj: HeldObject) -> tuple[Capsule, ...]:
    """The cube's 8 corners as zero-radius capsules, checked as ``touch`` against the table:
    the capsules that contain the cube reach below its bottom face, which may rest on the table."""
    h = 0.5 * obj.size_m
    out = []
    for k, (sx, sy, sz) in enumerate(
        np.array(np.meshgrid([-h, h], [-h, h], [-h, h])).reshape(3, -1).T
    ):
        p = obj.T_tool0_object[:3, :3] @ np.array([sx, sy, sz]) + obj.T_tool0_object[:3, 3]
        pt = (float(p[0]), float(p[1]), float(p[2]))
        out.append(
            Capsule(f"object/corner{k}", "object", 6, pt, pt, _CORNER_RADIUS_M, table="touch")
        )
    return tuple(out)


def motion_radii(model: URModel, capsules: tuple[Capsule, ...]) -> Array:
    """``rad (C, 6)``: ``rad[c, i]`` bounds, over all configurations, the distance from joint
    ``i``'s axis of any point of capsule ``c`` (0 when joint ``i`` does not move it).

    Bound used: the distance to the axis is at most the distance to DH frame ``i``'s origin
    (which lies on the axis), at most the sum of the DH frame offsets ``sqrt(d_j^2 + a_j^2)``
    from frame ``i`` to the capsule's body ``b``, plus the capsule's farthest endpoint from
    its frame origin, plus its radius. A point of body ``b`` then moves at most
    ``sum_{i < b} |dq_i| rad[c, i]`` for a joint step ``dq`` (its speed is
    ``|sum_i qd_i z_i x (p - o_i)| <= sum_i |qd_i| |p - o_i|``).
    """
    L = np.hypot(model.d, model.a)
    rad = np.zeros((len(capsules), 6))
    for k, c in enumerate(capsules):
        ext = max(float(np.linalg.norm(c.p0)), float(np.linalg.norm(c.p1))) + c.radius
        for i in range(c.body):
            rad[k, i] = float(np.sum(L[i : c.body])) + ext
    return rad


#: :func:`_hull_arrays`' results by what they depend on: a planner builds a checker per scene,
#: and these arrays (half of a build's 1.6 ms) do not depend on the scene. Read-only; bounded.
_HULL_CACHE: dict[tuple[Any, ...], tuple[Any, ...]] = {}
_HULL_CACHE_MAX = 64


def _hull_arrays_cached(
    model: URModel, caps: tuple[Capsule, ...], held: HeldObject | None, exact: bool
) -> tuple[Any, ...]:
    """:func:`_hull_arrays`, kept per arm pieces (``arm_hulls``' own cached arrays, so per
    model whose meshes they are), capsule links, held object and ``exact``."""
    hulls = arm_hulls(model) if exact else None
    held_key = None if held is None else (held.size_m, held.T_tool0_object.tobytes())
    key = (id(hulls), exact, held_key, tuple(c.link for c in caps))
    out = _HULL_CACHE.get(key)
    if out is None:
        out = _hull_arrays(model, caps, held, exact)
        for a in out[:-1]:
            a.setflags(write=False)
        if len(_HULL_CACHE) >= _HULL_CACHE_MAX:
            _HULL_CACHE.clear()
        _HULL_CACHE[key] = out
    return out


def _hull_arrays(
    model: URModel, caps: tuple[Capsule, ...], held: HeldObject | None, exact: bool
) -> tuple[Any, ...]:
    """The exact stage's arrays: convex pieces ``hv (V, 3)`` (body frames), ``hoff``: piece
    ``h`` is ``hv[hoff[h]:hoff[h+1]]`` (``H+1`` values), then the pieces' edge graph (vertex
    ``i``'s neighbours are ``nb[nbo[i]:nbo[i+1]]``, ``hoff = [offsets, nbo (V+1), nb]``: the
    support function climbs it, :func:`urctl.collision._gjk._hull_support`), ``hbody (H,)``, bounding spheres ``hsph (H, 5)`` (centre in the body frame, radius; and
    the link id the piece is not checked against, -1 for none: ``JOINT_PIECES``),
    ``lpo (NL+1,)`` pieces of link ``l`` (index in ``geometry._LINKS_ALL``) are
    ``lpo[l]:lpo[l+1]``, ``clink (C,)`` each capsule's link, and the refine threshold (m;
    ``-inf`` when ``exact`` is off). The arm's pieces come from :func:`arm_hulls`; a held cube
    is its own 8 corners (exact)."""
    # (link id, body, vertices, each vertex's neighbours: local offsets and indices)
    pieces: list[tuple[int, int, Array, NDArray[np.int64], NDArray[np.int64]]] = []
    hulls = arm_hulls(model) if exact else None
    if hulls is not None:
        v, off, body = hulls
        nbo, nb = arm_hull_neighbours(model)  # type: ignore[misc]
        for h in range(len(body)):
            a, b = int(off[h]), int(off[h + 1])
            local = nbo[a : b + 1] - nbo[a]
            pieces.append((int(body[h]), int(body[h]), v[a:b], local, nb[nbo[a] : nbo[b]] - a))
    if held is not None and exact:
        s = 0.5 * held.size_m
        corners = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
        T = held.T_tool0_object
        # corner 4 ix + 2 iy + iz: its cube edges go to the corners one sign away
        cube_nb = np.array([[i ^ 4, i ^ 2, i ^ 1] for i in range(8)], dtype=np.int64).ravel()
        pieces.append(
            (
                _LINKS_ALL.index("object"),
                6,
                corners @ T[:3, :3].T + T[:3, 3],
                np.arange(0, 25, 3, dtype=np.int64),
                cube_nb,
            )
        )
    pieces.sort(key=lambda p: p[0])
    NL = len(_LINKS_ALL)
    lpo = np.zeros(NL + 1, dtype=np.int64)
    for lk, *_ in pieces:
        lpo[lk + 1 :] += 1
    hv = np.ascontiguousarray(
        np.concatenate([p[2] for p in pieces]) if pieces else np.zeros((0, 3)), dtype=float
    )
    hoff = np.cumsum([0] + [len(p[2]) for p in pieces]).astype(np.int64)
    edges = np.cumsum([0] + [len(p[4]) for p in pieces]).astype(np.int64)
    nbo_all = np.concatenate(
        [p[3][:-1] + edges[h] for h, p in enumerate(pieces)] + [edges[-1:]]
    ).astype(np.int64)
    nb_all = np.concatenate(
        [np.zeros(0, np.int64)] + [p[4] + hoff[h] for h, p in enumerate(pieces)]
    )
    hoff = np.concatenate([hoff, nbo_all, nb_all]).astype(np.int64)
    hbody = np.array([p[1] for p in pieces], dtype=np.int64)
    hsph = np.zeros((len(pieces), 5))
    hsph[:, 4] = -1.0
    for h, (_, _, P, _, _) in enumerate(pieces):
        c = 0.5 * (P.min(0) + P.max(0))
        hsph[h, :3] = c
        hsph[h, 3] = float(np.linalg.norm(P - c, axis=1).max()) + 1e-9
    for (link, other), k in JOINT_PIECES.items():
        lk = _LINKS_ALL.index(link)
        if lpo[lk + 1] - lpo[lk] > k:
            hsph[lpo[lk] + k, 4] = float(_LINKS_ALL.index(other))
    clink = np.array([_LINKS_ALL.index(c.link) for c in caps], dtype=np.int64)
    refine = REFINE_M if pieces else -1e300
    return hv, hoff, hbody, hsph, lpo, clink, refine


def _pairs(
    capsules: tuple[Capsule, ...], exact_links: frozenset[str] = frozenset()
) -> NDArray[np.int64]:
    """Self-collision pairs of capsule indices: non-adjacent bodies, less
    :data:`~urctl.collision.geometry.ALLOWED_PAIRS`; a pair
    :data:`~urctl.collision.geometry.PIECES_ONLY_PAIRS` names is kept when both its links have
    convex pieces (``exact_links``: the kernel then decides it on the pieces alone, its
    capsules overlapping in every configuration)."""
    out = []
    for a in range(len(capsules)):
        for b in range(a + 1, len(capsules)):
            ca, cb = capsules[a], capsules[b]
            if abs(ca.body - cb.body) <= 1:  # the same body or adjacent bodies (joints touch)
                continue
            pair = frozenset((ca.link, cb.link))
            decided_by_pieces = pair in PIECES_ONLY_PAIRS and pair <= exact_links
            if pair in ALLOWED_PAIRS and not decided_by_pieces:
                continue
            if "corner" in ca.name or "corner" in cb.name:  # corners: table only
                continue
            out.append((a, b))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _configurations(q: ArrayLike) -> Array:
    """``q`` as float joint configurations ``(..., 6)`` (rad), checked: the last axis six
    long, every value finite (:class:`~urctl.errors.InvalidInputError` otherwise)."""
    qa = np.asarray(q, dtype=float)
    if qa.shape[-1:] != (6,):
        raise InvalidInputError(f"joint configurations must have shape (..., 6), got {qa.shape}")
    if not np.all(np.isfinite(qa)):
        raise InvalidInputError("joint configurations must be finite (rad)")
    return qa


#: Batches of at least this many configurations run on every core.
PARALLEL_BATCH = 4096


def _query(
    Q: Array, pk: tuple[Any, ...], target: float, out: Array, info: NDArray[np.int64]
) -> None:
    """The kernels' batch query (``target`` inf: clearances, 0: their signs only) into ``out``
    and ``info``, on every core for a large batch."""
    if Q.shape[0] >= PARALLEL_BATCH:
        _kernels.query_batch_par_p(Q, *pk, target, out, info)
    else:
        _kernels.query_batch_p(Q, *pk, target, out, info)


class CollisionChecker:
    """Compiled collision model of ``model`` with ``tool`` (and a ``held`` object) in ``scene``.

    Build once per set-up (a few ms); every query is then a kernel call.

    ``exact`` (default on): near contact (a capsule bound below :data:`REFINE_M`) a pair's
    distance is that of the links' convex mesh pieces (GJK), where the model has them: the
    nominal UR5 (:func:`~urctl.collision.geometry.arm_hulls`), whose simulation collides the
    same pieces; a held cube is exact (its corners) on every model. Every other model, and
    ``exact=False``, uses the capsules alone (sound, but up to tens of mm fat).

    >>> import numpy as np, urctl
    >>> from urctl.collision import CollisionChecker
    >>> chk = CollisionChecker(urctl.model("ur5"))
    >>> q_home = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    >>> bool(chk.clearance(q_home) > 0)
    True
    >>> bool(chk.edge_free(q_home, np.array([1.0, -1.2, 1.3, -1.7, -1.57, 0.0])))
    True
    """

    def __init__(
        self,
        model: URModel,
        scene: Scene | None = None,
        tool: Tool | None = None,
        held: HeldObject | None = None,
        margins: Margins = DEFAULT_MARGINS,
        exact: bool = True,
    ) -> None:
        self.model = model
        self.exact = exact
        self.scene = scene if scene is not None else Scene()
        self.tool = tool
        self.held = held
        self.margins = margins
        caps = arm_capsules(model)
        if tool is not None:
            caps = caps + tool_capsules(tool)
        if held is not None:
            held_caps = tuple(
                Capsule(c.name, c.link, c.body, c.p0, c.p1, c.radius, table="skip")
                for c in object_capsules(held.T_tool0_object, held.size_m)
            )
            caps = caps + held_caps + _object_corner_capsules(held)
        self.capsules: tuple[Capsule, ...] = caps
        self._dh = dh_rows(model)
        self._cb = np.array([c.body for c in caps], dtype=np.int64)
        self._cp = np.ascontiguousarray(np.array([[c.p0, c.p1] for c in caps], dtype=float))
        self._cr = np.array([c.radius for c in caps], dtype=float)
        Tw = self.scene.T_world_base
        # "skip" holds for a link whose height never changes: the base itself, and links
        # turned only about a vertical joint 1 (an upright base); on a tilted base they turn
        # toward the table, so only the base link and the sprung pen tip stay skipped
        upright = bool(np.hypot(Tw[2, 0], Tw[2, 1]) < 1e-9)
        self._ctab = np.array(
            [
                0
                if c.table == "skip" and (upright or c.body == 0 or c.link in ("tool", "object"))
                else 1
                for c in caps
            ],
            dtype=np.int64,
        )
        self._touch = np.array([c.table == "touch" for c in caps])
        self._plane = np.ascontiguousarray(
            np.array([Tw[2, 0], Tw[2, 1], Tw[2, 2], Tw[2, 3]], dtype=float)
        )
        obs = self.scene.obstacles
        K = len(obs)
        self._ok = np.zeros(K, dtype=np.int64)
        self._oc = np.zeros((K, 3))
        self._oR = np.zeros((K, 3, 3))
        self._odim = np.zeros((K, 3))
        self._obnd = np.zeros(K)
        for k, o in enumerate(obs):
            self._oc[k] = o.center
            if isinstance(o, Sphere):
                self._ok[k] = 0
                self._oR[k] = np.eye(3)
                self._odim[k, 0] = o.radius
                self._obnd[k] = o.radius
            elif isinstance(o, Box):
                self._ok[k] = 1
                self._oR[k] = o.R
                self._odim[k] = 0.5 * np.asarray(o.size)
                self._obnd[k] = float(np.linalg.norm(self._odim[k]))
            elif isinstance(o, Cylinder):
                self._ok[k] = 2
                self._oR[k] = rpy_matrix(o.rpy)
                self._odim[k, :2] = (o.radius, 0.5 * o.height)
                self._obnd[k] = math.hypot(o.radius, 0.5 * o.height)
        self.rad = motion_radii(model, caps)
        self._hull = _hull_arrays_cached(model, caps, held, exact)
        lpo = self._hull[4]
        with_pieces = frozenset(n for i, n in enumerate(_LINKS_ALL) if lpo[i + 1] > lpo[i])
        self._pairs = _pairs(caps, with_pieces)
        self._args = self._margin_args(margins)
        self._args0 = self._margin_args(_ZERO)
        # the same as two flat buffers, and the fold pairs' distance tables (shared, not
        # copied): what the compiled entry points take
        fold = fold_tables(model) if exact and lpo[-1] > 0 else _NO_FOLDS
        self._pk = (*_kernels.pack(self._args, self._hull), fold)
        self._pk0 = (*_kernels.pack(self._args0, self._hull), fold)
        # touching allowed where it is (finger tips, a held cube on the table), else none
        self._pkc = (
            *_kernels.pack(self._margin_args(Margins(0.0, 0.0, 0.0, margins.touch_m)), self._hull),
            fold,
        )

    # -- internals ------------------------------------------------------------------------
    def _margin_args(self, m: Margins) -> tuple[Any, ...]:
        cmarg = np.where(self._touch, m.touch_m, m.table_m).astype(float)
        return (
            self._dh,
            self._cb,
            self._cp,
            self._cr,
            self._ctab,
            cmarg,
            self._plane,
            self._pairs,
            float(m.self_m),
            self._ok,
            self._oc,
            self._oR,
            self._odim,
            self._obnd,
            float(m.obstacle_m),
            self.rad,
        )

    def _batch(self, q: ArrayLike, margins: Any) -> tuple[Array, NDArray[np.int64]]:
        """Clearances (``margins`` true, or ``self._args``) or raw distances, and pair info."""
        if isinstance(margins, tuple):
            margins = margins is self._args
        qa = _configurations(q)
        Q = np.ascontiguousarray(qa.reshape(-1, 6))
        out = np.empty(Q.shape[0])
        info = np.empty((Q.shape[0], 3), dtype=np.int64)
        pk = self._pk if margins else self._pk0
        if _kernels.HAVE_NUMBA:
            _query(Q, pk, _INF, out, info)  # the kernels' infinity: the full query
        else:
            from urctl.collision import _numpy

            out, info = _numpy.clearance_batch(Q, self._args if margins else self._args0)
            # the exact stage: where a pair's capsule bound is below REFINE_M, the kernel
            # (interpreted) gives the pieces' distance; elsewhere it equals the capsule value
            if self._hull[-1] > -1e299:
                for n in np.flatnonzero(out < self._hull[-1]):
                    out[n], _ = _kernels.evaluate_p(Q[n], _ZERO_STEP, *pk, info[n])
        return out.reshape(qa.shape[:-1]), info.reshape(*qa.shape[:-1], 3)

    # -- queries --------------------------------------------------------------------------
    def distance(self, q: ArrayLike) -> Array:
        """Smallest signed distance (m) over all checked pairs, ``(...)`` for ``q (..., 6)``."""
        return self._batch(q, False)[0]

    def clearance(self, q: ArrayLike) -> Array:
        """Smallest pair distance minus its margin (m), ``(...)``; ``>= 0`` is safe."""
        return self._batch(q, True)[0]

    def free(self, q: ArrayLike, with_margins: bool = True) -> NDArray[np.bool_]:
        """Whether each configuration is clear, ``(...)`` for ``q (..., 6)``: every pair at or
        above its margin (``with_margins`` false: not touching). The same answers as
        ``clearance(q) >= 0`` (``distance(q) >= 0``), faster: a pair whose bound already
        shows it clear is not refined, and a configuration stops at its first pair below."""
        qa = _configurations(q)
        if not _kernels.HAVE_NUMBA:
            return self._batch(qa, with_margins)[0] >= 0.0
        Q = np.ascontiguousarray(qa.reshape(-1, 6))
        out = np.empty(Q.shape[0])
        info = np.empty((Q.shape[0], 3), dtype=np.int64)
        _query(Q, self._pk if with_margins else self._pk0, 0.0, out, info)
        return (out >= 0.0).reshape(qa.shape[:-1])

    def clearance1(self, q: Array) -> float:
        """:meth:`clearance` of one configuration ``(6,)`` (the control loop's fast path)."""
        info = np.empty(3, dtype=np.int64)
        c, _ = _kernels.evaluate_p(
            np.ascontiguousarray(q, dtype=float), _ZERO_STEP, *self._pk, info
        )
        return float(c)

    def penetration1(self, q: Array) -> float:
        """Smallest pair distance (m) of one configuration where touching is allowed only
        where the model allows it (finger tips and a held cube on the table): negative means
        two parts overlap."""
        info = np.empty(3, dtype=np.int64)
        d, _ = _kernels.evaluate_p(
            np.ascontiguousarray(q, dtype=float), _ZERO_STEP, *self._pkc, info
        )
        return float(d)

    def penetration_pair1(self, q: Array) -> tuple[str, str, float]:
        """The pair behind :meth:`penetration1` at ``q (6,)``: (part, other part, m)."""
        info = np.empty(3, dtype=np.int64)
        d, _ = _kernels.evaluate_p(
            np.ascontiguousarray(q, dtype=float), _ZERO_STEP, *self._pkc, info
        )
        return (*self.describe_pair(int(info[0]), int(info[1]), int(info[2])), float(d))

    def distance1(self, q: Array) -> float:
        """:meth:`distance` of one configuration ``(6,)`` (m)."""
        info = np.empty(3, dtype=np.int64)
        d, _ = _kernels.evaluate_p(
            np.ascontiguousarray(q, dtype=float), _ZERO_STEP, *self._pk0, info
        )
        return float(d)

    def step_fraction(self, q: Array, dq: Array) -> tuple[float, float]:
        """``(clearance at q, largest fraction s <= 1 of the step dq proven to keep the margins)``."""
        info = np.empty(3, dtype=np.int64)
        c, s = _kernels.evaluate_p(
            np.ascontiguousarray(q, dtype=float),
            np.abs(np.asarray(dq, dtype=float)),
            *self._pk,
            info,
        )
        return float(c), min(float(s), 1.0)

    def closest(self, q: ArrayLike, with_margins: bool = False) -> tuple[str, str, float]:
        """The closest pair at one configuration ``q (6,)``: (part, other part, distance m)."""
        qq = np.asarray(q, dtype=float).reshape(6)
        d, info = self._batch(qq[None], with_margins)
        kind, a, b = (int(v) for v in info[0])
        return (*self.describe_pair(kind, a, b), float(d[0]))

    def margin_breach(self, q: ArrayLike) -> tuple[str, str, str, float | None]:
        """The pair at ``q (6,)`` that breaks its margin most (not merely the closest pair):
        ``(part, other part, how, distance)``, ``how`` as in "12.0 mm into", "3.0 mm from"
        (the pair's own distance, also returned) or "4.0 mm inside its margin from" (when
        the pair breaking its margin is not the closest one; distance None)."""
        a, b, d = self.closest(q, with_margins=True)
        a0, b0, d0 = self.closest(q)
        if (a0, b0) != (a, b):
            return a, b, f"{-d * 1000:.1f} mm inside its margin from", None
        how = f"{-d0 * 1000:.1f} mm into" if d0 < 0 else f"{d0 * 1000:.1f} mm from"
        return a, b, how, d0

    def describe_pair(self, kind: int, a: int, b: int) -> tuple[str, str]:
        """Names of the parts of a pair as the kernels report it (kind 0 self, 1 table, 2 obstacle)."""
        if kind < 0:
            return ("nothing", "nothing")
        first = self._part(a)
        if kind == 0:
            return first, self._part(b)
        if kind == 1:
            return first, "the table"
        return first, self.scene.describe(b)

    def _part(self, c: int) -> str:
        cap = self.capsules[c]
        return {"tool": "the tool", "object": "the held object"}.get(cap.link, cap.link)

    def edge_free(self, q_a: ArrayLike, q_b: ArrayLike, max_evals: int = MAX_EVALS) -> bool:
        """True when every configuration on the straight joint segment keeps every margin
        (proven by conservative advancement within ``max_evals`` clearance evaluations)."""
        return self.edge(q_a, q_b, max_evals)[0] == 1

    def edge(
        self, q_a: ArrayLike, q_b: ArrayLike, max_evals: int = MAX_EVALS
    ) -> tuple[int, float, float, int]:
        """``(status, a clearance (m), fraction proven from q_a, evaluations)``; status 1 free,
        0 blocked, -1 not proven (grazing the margin, or ``max_evals`` spent). The clearance
        is negative when an evaluated configuration is below the margin, else >= 0 (the
        proof's queries keep only its sign: :func:`urctl.collision._advance._edge`)."""
        qa = np.ascontiguousarray(np.asarray(q_a, dtype=float).reshape(6))
        qb = np.ascontiguousarray(np.asarray(q_b, dtype=float).reshape(6))
        res = np.zeros(3)
        st = _kernels.edge_p(qa, qb, *self._pk, MIN_STEP, int(max_evals), 1, res)
        return int(st), float(res[0]), float(res[1]), int(res[2])

    def checked_link_pairs(self) -> frozenset[frozenset[str]]:
        """The pairs of parts (link names, ``"tool"``, ``"object"``) this model checks against
        each other for self-collision; tests compare it with the robot's SRDF."""
        return frozenset(
            frozenset((self.capsules[int(a)].link, self.capsules[int(b)].link))
            for a, b in self._pairs
        )

    def kernel_args(self) -> tuple[Any, ...]:
        """The arguments the compiled ``*_p`` kernels take (for the planner): the two flat
        buffers and the fold tables."""
        return self._pk

    def world_capsules(self, q: ArrayLike) -> tuple[Array, Array]:
        """Capsule endpoints in base ``(C, 2, 3)`` at one configuration, and radii ``(C,)``."""
        W = np.empty((len(self.capsules), 2, 3))
        _kernels.world(np.asarray(q, dtype=float).reshape(6), self._dh, self._cb, self._cp, W)
        return W, self._cr.copy()


_CACHE: dict[tuple[int, int, int, int, Margins], CollisionChecker] = {}


def checker(
    model: URModel,
    scene: Scene | None = None,
    tool: Tool | None = None,
    held: HeldObject | None = None,
    margins: Margins = DEFAULT_MARGINS,
) -> CollisionChecker:
    """A cached :class:`CollisionChecker` for this set-up (same objects give the same checker)."""
    key = (id(model), id(scene), id(tool), id(held), margins)
    chk = _CACHE.get(key)
    if chk is None or chk.model is not model or chk.scene is not (scene or chk.scene):
        chk = CollisionChecker(model, scene, tool, held, margins)
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[key] = chk
    return chk
