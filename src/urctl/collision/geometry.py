"""Capsule geometry of the arm, the mounted tools and a held object (data only, no distances).

A :class:`Capsule` is every point within ``radius`` of the segment ``p0``-``p1``; it is rigidly
attached to one *body*: 0 is the fixed base, ``k = 1..6`` the link moved by joint ``k``. Its
endpoints are given in DH frame ``body``, i.e. the frame ``urctl.kinematics.fk.fk_all(model,
q)[..., body, :, :]`` (frame 0 = ``base``, frame 6 = ``tool0``), so the world position of an
endpoint is ``T_base_body @ p``. Lengths in metres.

Where the numbers come from:

* **UR5** (nominal, simulated from the published URDF): capsules fitted offline to the collision
  meshes of example-robot-data (the ROS-Industrial ``ur_description`` meshes) by
  ``scripts/fit_capsules.py``, written here as literals so nothing reads meshes at run time.
  They contain each mesh's convex hull (what MuJoCo collides, not only the mesh: where a link
  has several capsules the hull's faces span the gaps between them), padded by :data:`PAD_M`;
  ``tests/test_collision_geometry.py`` checks every mesh vertex and points on every hull face
  at random configurations.
* **Every other model** (and calibrated tables): capsules around the simulated capsule arm that
  :mod:`urctl.backends.sim.scene` builds from the DH table (segments along the ``d`` and ``a``
  offsets, a housing cylinder on each joint axis). UR's published data sheets give no joint or
  tube diameters that could be read offline here, so the radii are the simulation's own
  (``0.055 * reach`` for the shoulder/elbow size, ``0.042 * reach`` for the wrists, limited by
  ``d1``; the same formula as ``_dh_robot``), padded by :data:`PAD_M`. They contain the sim's
  geoms (tested against the compiled MuJoCo model), so MuJoCo contacts referee the planner; they
  follow the DH plane, so they do *not* model a real arm's sideways tube offsets (the UR5's
  meshes put its upper arm tube 0.136 m along the shoulder axis from the DH plane: a real arm
  carries the table's ``d4`` partly as such offsets): do not rely on them for a real robot
  other than the UR5 without checking its drawing.
* **Tools** (:func:`tool_capsules`): around the simulated gripper and pen, whose dimensions come
  from :func:`urctl.tools.gripper_geometry` / :func:`urctl.tools.pen_geometry`.

Table policy (``Capsule.table``), against the plane ``z = 0`` of world:

* ``"skip"``: the base (it stands on the table), the shoulder link (joint 1 is vertical, so its
  height never changes) and the upper arm's shoulder housing (a capsule on joint 2's axis, which
  stays horizontal at height ``d1``: its lowest point is always ``d1 - radius`` above the base
  plane). This holds for an upright base (``T_world_base``'s z along world z); for a tilted or
  wall-mounted base check every capsule. The pen tip is skipped too: it presses into the paper
  on purpose (the TCP height check covers it).
* ``"touch"``: may touch the table but not go through it: the gripper fingers (at a pick the
  finger pads are 9 mm above the table with the cube centre at ``z = 0.02``) and a held object
  (at a place it sits on the table).
* ``"check"``: everything else keeps the planner's margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError
from urctl.models import LINK_NAMES, URModel
from urctl.tools import Tool, gripper_geometry, pen_geometry

__all__ = [
    "ALLOWED_PAIRS",
    "FINGER_INSET_M",
    "FINGER_TIP_OVERHANG_M",
    "FOLDS_FILE",
    "FOLD_UNIT_M",
    "JOINT_PIECES",
    "PAD_M",
    "PIECES_ONLY_PAIRS",
    "Capsule",
    "arm_capsules",
    "arm_hulls",
    "dh_fixed",
    "dh_link_ends",
    "fold_tables",
    "max_extent_from_joint",
    "object_capsules",
    "sim_radii",
    "tool_capsules",
]

Array = NDArray[np.float64]
Vec3 = tuple[float, float, float]

#: Safety padding (m) added to every radius beyond the geometry it wraps: covers the meshes'
#: and the simulation's rounding and a little calibration error, small against a typical
#: planning margin of 1-2 cm.
PAD_M = 0.002

_TABLE_MODES = ("check", "touch", "skip")
_LINKS_ALL = ("base_link", *LINK_NAMES, "tool", "object")


def _vec3(v: ArrayLike, what: str) -> Vec3:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{what} must be 3 finite numbers (m), got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _apply(T: Array, p: tuple[float, float, float]) -> Vec3:
    """``T @ p`` for a 4x4 pose and a point (m), as a tuple."""
    v = T @ np.array([p[0], p[1], p[2], 1.0])
    return (float(v[0]), float(v[1]), float(v[2]))


_in_tool0 = _apply


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius`` (m) of the segment ``p0``-``p1``, rigidly attached to one body.

    Attributes:
        name: unique, e.g. ``"upper_arm_link/tube"``, ``"gripper/finger_left"``, ``"object"``.
        link: ``"base_link"``, one of :data:`urctl.models.LINK_NAMES`, ``"tool"`` or ``"object"``.
        body: 0 = base (fixed); ``k = 1..6`` = the link moved by joint ``k``.
        p0, p1: endpoints (m) in DH frame ``body`` (``fk_all(model, q)[..., body, :, :]``;
            frame 0 = ``base``, frame 6 = ``tool0``).
        radius: metres, > 0.
        table: against the table plane: ``"check"`` (keep the margin), ``"touch"`` (may touch,
            not penetrate), ``"skip"`` (never checked).
    """

    name: str
    link: str
    body: int
    p0: Vec3
    p1: Vec3
    radius: float
    table: str = "check"

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", _vec3(self.p0, f"capsule {self.name!r} p0"))
        object.__setattr__(self, "p1", _vec3(self.p1, f"capsule {self.name!r} p1"))
        r = float(self.radius)
        if not (math.isfinite(r) and 0.0 < r < 5.0):
            raise InvalidInputError(
                f"capsule {self.name!r} radius must be a positive length in metres, got {r!r}"
            )
        object.__setattr__(self, "radius", r)
        if self.table not in _TABLE_MODES:
            raise InvalidInputError(
                f"capsule {self.name!r} table must be one of {_TABLE_MODES}, got {self.table!r}"
            )
        if not (isinstance(self.body, int) and 0 <= self.body <= 6):
            raise InvalidInputError(f"capsule {self.name!r} body must be 0..6, got {self.body!r}")
        if self.link not in _LINKS_ALL:
            raise InvalidInputError(
                f"capsule {self.name!r} link must be one of {_LINKS_ALL}, got {self.link!r}"
            )

    @property
    def length(self) -> float:
        """Length of the segment (m)."""
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))


# ---------------------------------------------------------------------------- UR5 (meshes)

#: UR5 capsules fitted to example-robot-data's collision meshes by ``scripts/fit_capsules.py``
#: (``python scripts/fit_capsules.py --write`` regenerates this table, about 30 s on 2 cores).
#: Each link's capsules contain its mesh's convex hull (sampled on every hull face at most 2 mm
#: apart) by PAD_M. Rows: name, link, body, p0, p1 (m, DH frame ``body``), radius (m, includes
#: PAD_M and 1 um for the 6-decimal rounding), table mode. The upper arm and forearm have a
#: housing on the joint axis at each end (radius the housing's own, measured on its outer side)
#: and tube capsules covering the hull between them: that hull is a flat-sided slab as wide as
#: the housings and as long as they are along the joint axes, so the upper arm gets two tubes
#: side by side along joint 2's axis (70 mm radius; a horizontal upper arm keeps 19 mm to the
#: table) and the tapering forearm one tilted tube (68 mm). The upper arm's shoulder housing
#: lies on joint 2's axis (x = -a2 in frame 2). The base plate (147 mm across, 24 mm thick) is
#: three flat capsules side by side (one would reach 82 mm high instead of 42 mm).
#: Capsule union / mesh convex hull volume (Monte Carlo, from the script): base 3.5, shoulder
#: 1.8, upper arm 1.64, forearm 1.95, wrists 2.1, 2.1, 2.2 (fitted to the mesh vertices only, the
#: upper arm and forearm were 1.16 and 1.32, but 25 mm of their hulls stuck out).
_UR5_MESH: tuple[tuple[str, str, int, Vec3, Vec3, float, str], ...] = (
    ("base_link/plate_a", "base_link", 0, (-0.050999, -0.058125, 0.008828), (-0.050999, 0.071205, 0.008828), 0.028549, "skip"),
    ("base_link/plate_b", "base_link", 0, (-0.000412, -0.059020, 0.007967), (-0.000412, 0.080938, 0.007967), 0.033918, "skip"),
    ("base_link/plate_c", "base_link", 0, (0.051020, -0.057506, 0.008809), (0.051020, 0.070190, 0.008809), 0.028912, "skip"),
    ("shoulder_link/capsule", "shoulder_link", 1, (-0.000088, -0.014017, 0.006115), (-0.000022, -0.000678, 0.012474), 0.084869, "skip"),
    ("upper_arm_link/elbow_housing", "upper_arm_link", 2, (0.000000, 0.000000, 0.070650), (0.000000, 0.000000, 0.204387), 0.062018, "check"),
    ("upper_arm_link/tube_a", "upper_arm_link", 2, (0.395752, 0.000116, 0.098207), (0.025110, 0.000125, 0.098262), 0.068607, "check"),
    ("upper_arm_link/tube_b", "upper_arm_link", 2, (0.029735, 0.000031, 0.156721), (0.396189, 0.000043, 0.155313), 0.070167, "check"),
    ("upper_arm_link/shoulder_housing", "upper_arm_link", 2, (0.425000, 0.000000, 0.070650), (0.425000, 0.000000, 0.204447), 0.062099, "skip"),
    ("forearm_link/wrist_end", "forearm_link", 3, (0.000000, 0.000000, -0.041026), (0.000000, 0.000000, 0.065094), 0.041330, "check"),
    ("forearm_link/tube", "forearm_link", 3, (0.373705, -0.000965, 0.041464), (0.028312, -0.000462, 0.017959), 0.067694, "check"),
    ("forearm_link/elbow_housing", "forearm_link", 3, (0.392250, 0.000000, -0.023718), (0.392250, 0.000000, 0.070661), 0.060668, "check"),
    ("wrist_1_link/capsule", "wrist_1_link", 4, (0.000118, -0.001155, -0.002061), (0.000070, -0.000786, -0.002065), 0.064755, "check"),
    ("wrist_2_link/capsule", "wrist_2_link", 5, (0.000174, 0.000458, -0.002117), (0.000315, 0.001909, -0.002149), 0.064661, "check"),
    ("wrist_3_link/capsule", "wrist_3_link", 6, (-0.000111, -0.003352, -0.021221), (-0.000001, 0.000012, -0.021183), 0.042117, "check"),
)  # fmt: skip


def _uses_meshes(model: URModel) -> bool:
    """Same rule as the simulation (``urctl.backends.sim.scene.uses_urdf_meshes``)."""
    return (
        model.name == "ur5"
        and model.mesh_source == "example-robot-data"
        and not model.calibrated
        and bool(_UR5_MESH)
    )


# ---------------------------------------------------------------------------- convex pieces

#: Where the convex pieces of the published collision meshes live: ``scripts/fit_hulls.py``
#: writes them (example-robot-data's ``ur_description`` collision STLs, from ROS-Industrial's
#: ``universal_robot``, BSD-3-Clause; only the fitted vertices are stored). Per model
#: ``<model>/vertices (V, 3)`` (m, DH frame of the piece's body), ``<model>/offsets (H+1,)``,
#: ``<model>/body (H,)``: each link's mesh cut into slabs (UR5: the upper arm into 20 and the
#: forearm into 7 at the planes where their profiles step, the others whole; UR3, UR10: 4 and
#: 6 uniform slabs) and the convex hull of each slab, so their union contains the mesh. And
#: the hulls' edge graph, ``<model>/neighbour_offsets (V+1,)``, ``<model>/neighbours``.
HULLS_FILE = "hulls.npz"
_HULLS: dict[str, tuple[Array, NDArray[np.int64], NDArray[np.int64]]] = {}
_NEIGHBOURS: dict[str, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}


def arm_hulls(model: URModel) -> tuple[Array, NDArray[np.int64], NDArray[np.int64]] | None:
    """``(vertices (V, 3), offsets (H + 1,), body (H,))`` of the arm's convex mesh pieces, or
    None where the model has no meshes or its capsules were not fitted to them (every model
    but the nominal UR5 today: its distances then come from the capsules alone)."""
    if not _uses_meshes(model):
        return None
    name = model.name
    if name not in _HULLS:
        from importlib import resources

        with resources.files("urctl.collision").joinpath(HULLS_FILE).open("rb") as f:
            z = np.load(f)
            v = np.ascontiguousarray(z[f"{name}/vertices"], dtype=np.float64)
            off = np.ascontiguousarray(z[f"{name}/offsets"], dtype=np.int64)
            body = np.ascontiguousarray(z[f"{name}/body"], dtype=np.int64)
            nbo = np.ascontiguousarray(z[f"{name}/neighbour_offsets"], dtype=np.int64)
            nb = np.ascontiguousarray(z[f"{name}/neighbours"], dtype=np.int64)
        for a in (v, off, body, nbo, nb):
            a.setflags(write=False)
        _HULLS[name] = (v, off, body)
        _NEIGHBOURS[name] = (nbo, nb)
    return _HULLS[name]


def arm_hull_neighbours(model: URModel) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """The edge graph of :func:`arm_hulls`' pieces: vertex ``i``'s neighbours on its hull are
    ``nb[nbo[i]:nbo[i + 1]]`` (indices into the vertices); None where there are no pieces."""
    if arm_hulls(model) is None:
        return None
    return _NEIGHBOURS[model.name]


#: The fold pairs' distance tables (``scripts/fit_folds.py`` writes them from the pieces above):
#: per model and pair ``<model>/<link a>+<link b>/table`` (int16, units of :data:`FOLD_UNIT_M`,
#: ``(n, n)`` grid points over ``(q[joint], q[joint + 1])`` in ``[0, 2 pi)^2``), ``.../joint``
#: and ``.../rates`` (see :func:`fold_tables`).
FOLDS_FILE = "folds.npz"
FOLD_UNIT_M = 1e-4
_NO_FOLDS = np.zeros(1)
_NO_FOLDS.setflags(write=False)
_FOLDS: dict[str, Array] = {}


def fold_tables(model: URModel) -> Array:
    """The distance tables of :data:`PIECES_ONLY_PAIRS` as the kernels' flat array: the
    number of tables, then per table ``link a, link b`` (indices in ``_LINKS_ALL``), the
    first joint's index ``j``, ``n``, the rates (m/rad) at which the table may change per
    radian of ``q[j]`` and of ``q[j + 1]``, and its ``n * n`` grid values (m, row-major:
    ``q[j]`` rows). ``[0]`` where the model has none (every model without :func:`arm_hulls`).
    Only two joints move such a pair's links relative to each other, so its distance is a
    function of their two angles: a lookup (``_kernels._fold_fill``) replaces the
    GJK call the pair needs at every evaluation. ``scripts/fit_folds.py`` says why the values
    are a lower bound on the pieces' distance and why the rates make edge proofs agree with
    point queries."""
    if not _uses_meshes(model):
        return _NO_FOLDS
    name = model.name
    if name not in _FOLDS:
        from importlib import resources

        parts: list[Array] = []
        with resources.files("urctl.collision").joinpath(FOLDS_FILE).open("rb") as f:
            z = np.load(f)
            for key in sorted(
                k for k in z.files if k.startswith(f"{name}/") and k.endswith("/table")
            ):
                a, b = key[len(name) + 1 : -len("/table")].split("+")
                table = np.asarray(z[key], dtype=np.float64) * FOLD_UNIT_M
                joint = int(z[key[: -len("table")] + "joint"])
                rates = [float(v) for v in z[key[: -len("table")] + "rates"]]
                head = [_LINKS_ALL.index(a), _LINKS_ALL.index(b), joint, table.shape[0], *rates]
                parts += [np.array(head, dtype=float), table.ravel()]
        flat = np.ascontiguousarray(np.concatenate([np.array([len(parts) // 2], float), *parts]))
        flat.setflags(write=False)
        _FOLDS[name] = flat
    return _FOLDS[name]


# ---------------------------------------------------------------------------- DH models


def dh_fixed(d: float, a: float, alpha: float) -> Array:
    """``Tz(d) Tx(a) Rx(alpha)``: pose of DH frame i in the frame turned by joint i (the constant
    part of one standard DH transform)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0, a], [0, ca, -sa, 0], [0, sa, ca, d], [0, 0, 0, 1.0]])


def sim_radii(model: URModel) -> tuple[float, float]:
    """Radii (m) of the simulated capsule arm's shoulder/elbow and wrist joint housings.

    The simulator builds its capsule arm with these (``urctl.backends.sim.arm``; a test
    compares with the compiled scene): ``0.055 * reach`` and ``0.042 * reach`` (reach at least 0.3 m), the big one
    at most ``0.45 d1 + 0.01``. Link tubes are ``0.85`` of these, housings ``1.1 r`` half long.
    """
    scale = max(model.reach, 0.3)
    r_big = min(0.055 * scale, 0.45 * abs(float(model.d[0])) + 0.01)
    r_small = min(0.042 * scale, r_big)
    return r_big, r_small


def dh_link_ends(d: float, a: float, r: float, *, first: bool) -> list[tuple[float, float, float]]:
    """End points (m) of the simulated capsule arm's link segments in the frame turned by joint i+1.

    A link runs along that frame's z by ``d``, then along its x by ``a`` (one or two segments).
    The shoulder column (``first``) starts above the base cylinder, which holds joint 1's
    housing. A link with neither offset gets a 1 mm stub so it still has a segment. The
    simulator builds its geoms from these points and the collision model its capsules.
    """
    z0 = min(0.45 * d + 0.85 * r, 0.95 * d) if first else 0.0
    ends: list[tuple[float, float, float]] = [(0.0, 0.0, z0)]
    if abs(d - z0) > 1e-9:
        ends.append((0.0, 0.0, d))
    if abs(a) > 1e-9:
        ends.append((a, 0.0, d))
    if len(ends) == 1:
        ends.append((0.0, 0.0, 1e-3))
    return ends


def _dh_capsules(model: URModel) -> tuple[Capsule, ...]:
    r_big, r_small = sim_radii(model)
    d1 = float(model.d[0])
    out = [
        # the base cylinder (radius 1.3 r_big, from the table to 0.4 d1)
        Capsule(
            "base_link/column",
            "base_link",
            0,
            (0, 0, 0),
            (0, 0, 0.4 * d1),
            1.3 * r_big + PAD_M,
            "skip",
        )
    ]
    for i in range(6):
        link = LINK_NAMES[i]
        r = r_big if i < 3 else r_small
        d, a = float(model.d[i]), float(model.a[i])
        # geoms are built in the frame turned by joint i+1 (origin on its axis); map to frame i+1
        T_inv = np.asarray(np.linalg.inv(dh_fixed(d, a, float(model.alpha[i]))), dtype=np.float64)

        if i > 0:
            h = 1.1 * r
            out.append(
                Capsule(
                    f"{link}/housing", link, i + 1, _apply(T_inv, (0, 0, -h)), _apply(T_inv, (0, 0, h)),
                    r + PAD_M, "skip" if i == 1 else "check",
                )
            )  # fmt: skip
        ends = dh_link_ends(d, a, r, first=i == 0)
        for k in range(len(ends) - 1):
            part = "column" if i == 0 else "tube"
            name = f"{link}/{part}" if len(ends) == 2 else f"{link}/{part}{k}"
            out.append(
                Capsule(
                    name, link, i + 1, _apply(T_inv, ends[k]), _apply(T_inv, ends[k + 1]), 0.85 * r + PAD_M,
                    "skip" if i == 0 else "check",
                )
            )  # fmt: skip
    return tuple(out)


def arm_capsules(model: URModel) -> tuple[Capsule, ...]:
    """The arm's capsules (base, then links in joint order), endpoints in DH frame ``body``.

    The nominal UR5 gets the capsules fitted to its published collision meshes; every other
    model (and any calibrated table) gets capsules around the simulation's DH capsule arm.
    """
    if not isinstance(model, URModel):
        raise InvalidInputError(
            f"model must be a urctl URModel (urctl.model('ur5')), got {model!r}"
        )
    if _uses_meshes(model):
        return tuple(Capsule(*row) for row in _UR5_MESH)
    return _dh_capsules(model)


# ---------------------------------------------------------------------------- tools


def _box_capsule_along(half: tuple[float, float, float], axis: int, inset: float) -> float:
    """Radius of a capsule along box ``axis`` whose segment stops ``inset`` inside each face."""
    others = [half[j] for j in range(3) if j != axis]
    return math.sqrt(inset**2 + others[0] ** 2 + others[1] ** 2)


def tool_capsules(tool: Tool, opening_m: float | None = None) -> tuple[Capsule, ...]:
    """Capsules (body 6, link ``"tool"``, endpoints in ``tool0``) of the mounted tool.

    Args:
        tool: a :class:`urctl.tools.Tool`; ``()`` for kind ``"none"`` (or a user tool without
            simulated geometry).
        opening_m: gripper finger opening (m) between the pads; default the largest
            (``max_opening``, where the fingers are during every approach and retreat). Pass
            the held object's width when carrying it.

    Gripper: the body cylinder (flange to palm), the palm box, one capsule per finger with its
    pad (``table="touch"``: their lowest points sit ``FINGER_TIP_OVERHANG_M`` beyond the pads).
    Pen: the holder cylinder, the pen body over its spring travel (``"check"``) and the tip over
    its spring travel (``"skip"``).
    """
    if not isinstance(tool, Tool):
        raise InvalidInputError(f"tool must be a urctl.tools.Tool, got {tool!r}")
    T = np.asarray(tool.T_tool0_tcp, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError("Tool.T_tool0_tcp must be a finite 4x4 pose (metres)")
    p_tool0_in_tcp = np.linalg.inv(T)[:3, 3]
    z_flange = float(p_tool0_in_tcp[2])
    if tool.kind == "gripper":
        g = gripper_geometry(tool)
        fl, te = g["finger_length"], g["tip_beyond_tcp"]
        ft, fw, pt = g["finger_thickness"], g["finger_width"], g["pad_thickness"]
        opening = g["max_opening"] if opening_m is None else float(opening_m)
        if not (0.0 <= opening <= g["max_opening"]):
            raise InvalidInputError(
                f"gripper opening {opening_m!r} m must be within 0-{g['max_opening']} m"
            )
        half_open = opening / 2
        palm_bottom = -(fl - te)
        phz = g["palm_half_z"]
        palm_c = palm_bottom - phz
        # the palm box is sized for the largest opening whatever the fingers' position
        palm_half = (g["max_opening"] / 2 + ft + pt + 0.004, fw / 2 + 0.008, phz)
        palm_inset = 0.01
        r_palm = _box_capsule_along(palm_half, 0, palm_inset) + PAD_M
        caps = [
            Capsule(
                "gripper/body", "tool", 6, _in_tool0(T, (0, 0, z_flange)),
                _in_tool0(T, (0, 0, palm_c)), g["body_radius"] + PAD_M,
            ),
            Capsule(
                "gripper/palm", "tool", 6, _in_tool0(T, (-(palm_half[0] - palm_inset), 0, palm_c)),
                _in_tool0(T, ((palm_half[0] - palm_inset), 0, palm_c)), r_palm,
            ),
        ]  # fmt: skip
        # finger + pad box: x from the pad face (half_open) out by pt + ft, y +-(fw/2 + 1 mm),
        # z from the palm (pads reach 1 mm above it) to the pad tips (te + 1 mm beyond the TCP)
        fhalf = ((pt + ft) / 2, fw / 2 + 0.001, fl / 2 + 0.001)
        fz = palm_bottom + fl / 2
        inset = FINGER_INSET_M
        r_f = _box_capsule_along(fhalf, 2, inset) + PAD_M
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            x = sgn * (half_open + fhalf[0])
            caps.append(
                Capsule(
                    f"gripper/finger_{side}", "tool", 6,
                    _in_tool0(T, (x, 0, fz - fhalf[2] + inset)),
                    _in_tool0(T, (x, 0, fz + fhalf[2] - inset)), r_f, "touch",
                )
            )  # fmt: skip
        return tuple(caps)
    if tool.kind == "pen":
        pg = pen_geometry(tool)
        travel = pg["spring_travel"]
        return (
            Capsule(
                "pen/holder", "tool", 6, _in_tool0(T, (0, 0, z_flange)),
                _in_tool0(T, (0, 0, pg["holder_end"])), pg["holder_radius"] + PAD_M,
            ),
            Capsule(
                "pen/body", "tool", 6, _in_tool0(T, (0, 0, -pg["length"] - travel)),
                _in_tool0(T, (0, 0, pg["body_end"])), pg["body_radius"] + PAD_M,
            ),
            Capsule(
                "pen/tip", "tool", 6, _in_tool0(T, (0, 0, pg["tip_start"] - travel)),
                _in_tool0(T, (0, 0, -pg["radius"])), pg["radius"] + PAD_M, "skip",
            ),
        )  # fmt: skip
    if tool.kind in ("none", "", None):
        return ()
    raise InvalidInputError(f"unknown tool kind {tool.kind!r}; choose none, gripper or pen")


#: The finger capsules' segments stop this far (m) inside the finger boxes' ends: a longer
#: inset makes the capsule's end hemisphere flatter (less overhang past the pad tips, see
#: :data:`FINGER_TIP_OVERHANG_M`) at the price of a larger radius.
FINGER_INSET_M = 0.015


def _finger_overhang() -> float:
    g = gripper_geometry(Tool("g", np.eye(4), "gripper"))
    fhalf = ((g["pad_thickness"] + g["finger_thickness"]) / 2, g["finger_width"] / 2 + 0.001)
    r = math.sqrt(FINGER_INSET_M**2 + fhalf[0] ** 2 + fhalf[1] ** 2) + PAD_M
    return r - FINGER_INSET_M


#: How far (m) the finger capsules reach past the pad tips along the TCP's z (default gripper).
FINGER_TIP_OVERHANG_M = _finger_overhang()


# ---------------------------------------------------------------------------- held object


def object_capsules(T_tool0_object: ArrayLike, size_m: float) -> tuple[Capsule, ...]:
    """Two capsules (body 6, link ``"object"``, ``table="touch"``) containing a held cube.

    Args:
        T_tool0_object: pose of the cube's centre in ``tool0`` (4x4, m); its axes along the faces.
        size_m: the cube's edge (m).

    The cube is split into two halves along its y; each half gets a capsule along the cube's x
    through the half's centre, radius ``sqrt((s/4)^2 + (s/2)^2) + PAD_M``. Along the cube's z
    (down at a place) they reach ``0.118 s/2 + PAD_M`` past the faces: 4.4 mm for a 40 mm cube.
    """
    T = np.asarray(T_tool0_object, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError("T_tool0_object must be a finite 4x4 pose (metres)")
    s = float(size_m)
    if not (math.isfinite(s) and 0.001 <= s <= 1.0):
        raise InvalidInputError(f"object size {size_m!r} m must be 1 mm to 1 m (metres, not mm)")
    h = s / 2
    r = math.sqrt((h / 2) ** 2 + h**2) + PAD_M
    caps = []
    for k, y in enumerate((-h / 2, h / 2)):
        caps.append(
            Capsule(
                f"object/{k}", "object", 6, _in_tool0(T, (-h, y, 0.0)), _in_tool0(T, (h, y, 0.0)),
                r, "touch",
            )
        )  # fmt: skip
    return tuple(caps)


# ---------------------------------------------------------------------------- pairs, bounds

#: Link pairs never checked for self-collision although not adjacent, with the reason (as an
#: SRDF's ``disable_collisions``). Adjacent bodies (k, k+1) and tool/object with wrist_3 (same
#: body) are excluded by the checker itself; this lists only the extra pairs.
#:
#: Measured (``python scripts/fit_capsules.py --pairs``: 20 000 uniform random configurations in
#: +-2 pi per model, the capsules above, signed distance = segment distance - radii):
#:
#: * base_link - upper_arm_link: overlapping in 100 % of the samples on ur5 (meshes), ur10,
#:   ur5e, ur10e, ur16e, ur20, ur30; on ur3/ur3e in 33 %, never more than 8.2 mm apart. On the
#:   UR5 the upper arm's tube capsules (round around the hull's flat slab, 41 mm past its inner
#:   face) also meet the base plate's right beside the shoulder with the whole arm above the
#:   table (7 %); the meshes' hulls there stay 11.7-16.4 mm apart.
#: * wrist_1_link - wrist_3_link: the distance depends on q5 alone and stays within a few mm:
#:   ur5 +4.1..+8.0 mm, ur10 0.0..+3.5 mm, ur20 -2.7..+7.3 mm (overlapping in 19 %), the
#:   others constant (+4..+42 mm).
#: * forearm_link - wrist_2_link: ur5 -48.0..-2.4 mm (overlapping in every sample: the forearm's
#:   wrist-end capsule on joint 4's axis touches wrist 2's, -4.2..-2.4 mm, and the forearm's
#:   tube, which covers the hull up to the wrist end, reaches into it by up to 48 mm as q4
#:   turns wrist 2 past it; the meshes' convex hulls, as MuJoCo collides them, -20.6..+15.6 mm,
#:   overlapping in 25 % of 3000 samples), the DH models constant (+28..+75 mm).
#:
#: Every other non-adjacent pair really meets in some configurations (e.g. upper_arm - wrist_2,
#: tool - forearm) or keeps a harmless positive minimum (tool - wrist_1 on the UR5: 27.5 mm,
#: pen - wrist_1: 37 mm or more, base - wrist_2 on the DH models except ur20: 8.9 mm or more),
#: and stays checked.
ALLOWED_PAIRS: dict[frozenset[str], str] = {
    frozenset({"base_link", "upper_arm_link"}): (
        "the shoulder housing (and on the DH models the tube's root) turns on joint 2's axis "
        "right above the base: their capsules overlap in every configuration on most models; "
        "elsewhere the upper arm reaches the base only by pointing down through the table, "
        "which the table check refuses, or (UR5) with its tube capsules beside the shoulder "
        "where the meshes' hulls stay over 11 mm apart (tested)"
    ),
    frozenset({"wrist_1_link", "wrist_3_link"}): (
        "wrist 2's housing sits between them: their distance depends on q5 alone and varies by "
        "a few mm (capsule padding makes it touch on some models); they cannot meet"
    ),
    frozenset({"forearm_link", "wrist_2_link"}): (
        "wrist 2 turns about joint 4 right next to the forearm's wrist end (UR5: the "
        "capsules overlap by 2-48 mm in every configuration, and the meshes' own hulls by up "
        "to 21 mm: parts of one joint, not a reachable collision; DH models: a constant "
        "distance)"
    ),
}


#: Pairs of :data:`ALLOWED_PAIRS` that are checked after all where both links have convex mesh
#: pieces (the nominal UR5 with ``exact=True``): their capsules overlap in every configuration,
#: so the capsules cannot decide them, but the pieces can. UR5, forearm - wrist 2: the URDF
#: meshes interpenetrate (joint 4 turned so far that wrist 2's housing enters the forearm's
#: wrist end) in 4.3 % of uniform configurations in +-2 pi, a pose the real arm cannot take;
#: the pieces overlap there and stay apart elsewhere (``benchmarks/collision_fidelity.py``,
#: whose referee checks the pair on the meshes).
PIECES_ONLY_PAIRS: dict[frozenset[str], str] = {
    frozenset({"forearm_link", "wrist_2_link"}): (
        "checked on the convex pieces: the meshes meet when joint 4 folds wrist 2 into the "
        "forearm's wrist end"
    ),
}
#: ``(link, other link): k``: piece ``k`` of ``link`` (in :func:`arm_hulls` order) is not checked
#: against ``other``: a joint's two sides facing each other across its axis, at a gap that the
#: joint keeps. UR5: the forearm's wrist-end piece (on joint 4's axis) and wrist 2's housing
#: are 13.4 mm or more apart (``tests/test_collision_hulls.py`` sweeps q4, q5, the only joints
#: between them); counted, that gap would be the closest pair of nearly every configuration.
#: The fold is the forearm tube's pieces against wrist 2's, which stay checked.
JOINT_PIECES: dict[tuple[str, str], int] = {("forearm_link", "wrist_2_link"): 0}


def max_extent_from_joint(model: URModel, capsules: tuple[Capsule, ...]) -> Array:
    """Upper bound (m), for each joint ``i`` (0..5), on the distance from joint ``i``'s origin
    (DH frame ``i``'s origin, on joint ``i+1``'s axis in 1-based numbering) of any point of the
    capsules on bodies ``i+1..6``, over all configurations. Shape ``(6,)``.

    Triangle inequality along the chain: the constant distances between consecutive frame
    origins (``sqrt(a^2 + d^2)``), plus the endpoint's distance from the origin of frame
    ``body - 1`` (exact: the body only turns about that frame's z through its origin), plus the
    radius. Capsules on body 0 are ignored.
    """
    hop = np.hypot(model.a, model.d)  # |origin_j origin_{j+1}|, j = 0..5
    out = np.zeros(6)
    for c in capsules:
        if c.body == 0:
            continue
        k = c.body
        T = dh_fixed(float(model.d[k - 1]), float(model.a[k - 1]), float(model.alpha[k - 1]))
        pts = T[:3, :3] @ np.array([c.p0, c.p1]).T + T[:3, 3:4]
        local = float(np.max(np.linalg.norm(pts, axis=0))) + c.radius
        for i in range(k):
            out[i] = max(out[i], float(np.sum(hop[i : k - 1])) + local)
    return out
