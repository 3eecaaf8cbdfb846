"""Robot geometry for the viewer: triangle meshes per link and their poses in ``base``.

Pure numpy (no viser): STL parsing, a minimal URDF chain reader, and DH capsules for
models without meshes. Every pose is ``T_base_<link>`` (4x4, metres) in urctl's
controller ``base`` frame; ROS ``base_link`` (the URDF's root) is ``base`` rotated by pi
about z (:data:`urctl.kinematics.fk.T_BASE_LINK_BASE`).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.collision.scene import rpy_matrix
from urctl.errors import InvalidInputError
from urctl.kinematics.fk import T_BASE_LINK_BASE, as_joints, dh_transforms, fk_all
from urctl.models import JOINT_NAMES, URModel
from urctl.se3 import so3_exp

__all__ = [
    "LinkMesh",
    "RobotGeometry",
    "capsule_mesh",
    "example_robot_data_dir",
    "load_stl",
    "robot_geometry",
]

Array = NDArray[np.float64]

#: Light grey of the arm's links (RGB 0-255).
LINK_COLOR = (184, 190, 200)
#: Dark grey of the tool flange (wrist 3).
FLANGE_COLOR = (70, 72, 78)
#: UR blue of the joint housings (RGB 0-255), used for capsule joints.
JOINT_COLOR = (70, 130, 200)

#: URDF joint names in urctl's joint order (shoulder_pan .. wrist_3).
_URDF_JOINTS = JOINT_NAMES


@dataclass(frozen=True, eq=False)
class LinkMesh:
    """One rigid part of the drawn robot.

    Attributes:
        name: scene name of the part (``"base_link"``, ``"shoulder_link"``, ``"dh3_joint"`` ...).
        vertices: ``(n, 3)`` float32, metres, in the part's own frame.
        faces: ``(m, 3)`` uint32 vertex indices.
        color: RGB 0-255.
    """

    name: str
    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]
    color: tuple[int, int, int]


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """Meshes of an arm and a function from joint angles to each mesh's pose in ``base``.

    Attributes:
        model: the arm.
        links: one mesh a part.
        source: ``"meshes"`` (URDF + STL from example-robot-data) or ``"capsules"`` (built
            from the DH table).
        poses_fn: joint angles ``(..., 6)`` (rad) to ``T_base_<part>`` ``(..., n_links, 4, 4)``.
        urdf_poses_fn: joint angles to ``{urdf link: T_base_<link>}`` (meshes only).
    """

    model: URModel
    links: list[LinkMesh]
    source: str
    poses_fn: Callable[[Array], Array]
    urdf_poses_fn: Callable[[Array], dict[str, Array]] | None = None

    def urdf_link_poses(self, q: ArrayLike) -> dict[str, Array]:
        """``T_base_<link>`` of every URDF link (meshes only), ``{name: (..., 4, 4)}``."""
        if self.urdf_poses_fn is None:
            raise InvalidInputError("capsule geometry has no URDF links")
        return self.urdf_poses_fn(as_joints(q))

    def link_poses(self, q: ArrayLike) -> Array:
        """``T_base_<link>`` of every part at joint angles ``q`` (rad): ``(..., n_links, 4, 4)``."""
        return self.poses_fn(as_joints(q))


# ----------------------------------------------------------------------------- STL


def load_stl(path: str | os.PathLike[str]) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """Read a binary or ASCII STL file; returns deduplicated ``(vertices (n,3), faces (m,3))``.

    Units are whatever the file holds (the UR meshes are in metres).
    """
    data = Path(path).read_bytes()
    tris: NDArray[np.float32] | None = None
    if len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if 84 + 50 * n == len(data):
            rec = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tris = np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].astype(np.float32)
    if tris is None:
        text = data.decode("ascii", errors="replace")
        if not text.lstrip().startswith("solid"):
            raise InvalidInputError(f"{path} is neither a binary nor an ASCII STL file")
        nums = [
            [float(v) for v in line.split()[1:4]]
            for line in text.splitlines()
            if line.strip().startswith("vertex")
        ]
        if not nums or len(nums) % 3:
            raise InvalidInputError(f"{path}: ASCII STL has no complete triangles")
        tris = np.asarray(nums, dtype=np.float32).reshape(-1, 3, 3)
    flat = tris.reshape(-1, 3)
    vertices, inverse = np.unique(flat, axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3).astype(np.uint32)
    return vertices.astype(np.float32), faces


# ----------------------------------------------------------------------------- URDF


def example_robot_data_dir() -> Path | None:
    """The ``example-robot-data`` share folder (meshes, URDFs), or ``None`` if not installed."""
    candidates = []
    try:
        import example_robot_data  # type: ignore[import-not-found]

        getter = getattr(example_robot_data, "getModelPath", None)
        if getter is not None:
            try:
                candidates.append(Path(getter("ur_description/urdf/ur5_robot.urdf")))
            except Exception:
                pass
    except Exception:
        pass
    import sys

    for prefix in {sys.prefix, sys.base_prefix}:
        for site in Path(prefix).glob("lib/python*/site-packages"):
            candidates.append(site / "cmeel.prefix" / "share")
    for c in candidates:
        d = c / "example-robot-data" if (c / "example-robot-data").is_dir() else c
        if (d / "robots" / "ur_description").is_dir():
            return d
    return None


def _origin(el: ET.Element | None) -> Array:
    T = np.eye(4)
    if el is None:
        return T
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = xyz
    return T


def _axis_rotation(axis: Array, angle: Array) -> Array:
    """Rotations about a unit ``axis`` by ``angle`` (..., ) -> (..., 4, 4) (:func:`so3_exp`)."""
    angle = np.asarray(angle, dtype=np.float64)
    out = np.zeros((*angle.shape, 4, 4))
    out[..., :3, :3] = so3_exp(angle[..., None] * np.asarray(axis, dtype=np.float64))
    out[..., 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class _UrdfJoint:
    name: str
    parent: str
    child: str
    T_parent_joint: Array
    axis: Array
    index: int | None  # urctl joint index, None for fixed joints


def _read_urdf_chain(urdf: Path) -> tuple[str, list[_UrdfJoint], dict[str, tuple[str, Array]]]:
    """Root link, joints in tree order, and per-link (mesh path, T_link_mesh) of collision STLs."""
    root = ET.parse(urdf).getroot()
    share = urdf.parents[3]  # .../example-robot-data
    meshes: dict[str, tuple[str, Array]] = {}
    for link in root.findall("link"):
        coll = link.find("collision")
        if coll is None:
            continue
        geom = coll.find("geometry/mesh")
        if geom is None:
            continue
        fname = geom.get("filename", "")
        if fname.startswith("package://"):
            rel = fname[len("package://") :].split("/", 1)[1]
            path = share / rel
        else:
            path = (urdf.parent / fname).resolve()
        meshes[link.get("name", "")] = (str(path), _origin(coll.find("origin")))
    joints: list[_UrdfJoint] = []
    for el in root.findall("joint"):
        name = el.get("name", "")
        axis_el, parent_el, child_el = el.find("axis"), el.find("parent"), el.find("child")
        if parent_el is None or child_el is None:
            raise InvalidInputError(f"{urdf}: joint {name!r} lacks a parent or child link")
        xyz = "0 0 1" if axis_el is None else axis_el.get("xyz", "0 0 1")
        axis = np.array([float(v) for v in xyz.split()])
        joints.append(
            _UrdfJoint(
                name=name,
                parent=parent_el.get("link", ""),
                child=child_el.get("link", ""),
                T_parent_joint=_origin(el.find("origin")),
                axis=axis / np.linalg.norm(axis),
                index=_URDF_JOINTS.index(name) if name in _URDF_JOINTS else None,
            )
        )
    children = {j.child for j in joints}
    roots = [j.parent for j in joints if j.parent not in children]
    if not roots:
        raise InvalidInputError(f"{urdf}: no root link")
    # order joints parent-first
    ordered: list[_UrdfJoint] = []
    known = {roots[0]}
    pending = list(joints)
    while pending:
        progressed = False
        for j in list(pending):
            if j.parent in known:
                ordered.append(j)
                known.add(j.child)
                pending.remove(j)
                progressed = True
        if not progressed:
            break
    return roots[0], ordered, meshes


def _mesh_geometry(model: URModel) -> RobotGeometry | None:
    share = example_robot_data_dir()
    if share is None:
        return None
    urdf = share / "robots" / "ur_description" / "urdf" / f"{model.name}_robot.urdf"
    if not urdf.is_file():
        return None
    root, joints, meshes = _read_urdf_chain(urdf)
    link_order = [root] + [j.child for j in joints]
    links: list[LinkMesh] = []
    mesh_links: list[str] = []
    T_link_mesh: list[Array] = []
    for name in link_order:
        if name not in meshes:
            continue
        path, T = meshes[name]
        if not Path(path).is_file():
            return None
        v, f = load_stl(path)
        links.append(LinkMesh(name, v, f, FLANGE_COLOR if name == "wrist_3_link" else LINK_COLOR))
        mesh_links.append(name)
        T_link_mesh.append(T)
    T_link_mesh_arr = np.stack(T_link_mesh)
    T_base_root = np.linalg.inv(T_BASE_LINK_BASE)  # base_link pose in base: Rz(pi)

    def poses(q: Array) -> Array:
        T_of = _urdf_all(joints, root, T_base_root, q)
        return np.stack([T_of[n] for n in mesh_links], axis=-3) @ T_link_mesh_arr

    return RobotGeometry(
        model, links, "meshes", poses, lambda q: _urdf_all(joints, root, T_base_root, q)
    )


def _urdf_all(
    joints: list[_UrdfJoint], root: str, T_base_root: Array, q: Array
) -> dict[str, Array]:
    T_of: dict[str, Array] = {root: np.broadcast_to(T_base_root, (*q.shape[:-1], 4, 4))}
    for j in joints:
        T = T_of[j.parent] @ j.T_parent_joint
        if j.index is not None:
            T = T @ _axis_rotation(j.axis, q[..., j.index])
        T_of[j.child] = T
    return T_of


# ----------------------------------------------------------------------------- capsules


def capsule_mesh(
    p0: ArrayLike, p1: ArrayLike, radius: float, segments: int = 20, rings: int = 6
) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A closed capsule mesh from point ``p0`` to ``p1`` (metres) of ``radius``."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    # unit sphere rings from south to north pole; the northern half is shifted by `length`
    lat = np.concatenate(
        [np.linspace(-math.pi / 2, 0, rings + 1), np.linspace(0, math.pi / 2, rings + 1)]
    )
    shift = np.concatenate([np.zeros(rings + 1), np.full(rings + 1, length)])
    lon = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    cl, sl = np.cos(lat)[:, None], np.sin(lat)[:, None]
    x = radius * cl * np.cos(lon)[None, :]
    y = radius * cl * np.sin(lon)[None, :]
    z = radius * sl + shift[:, None] + 0 * lon[None, :]
    verts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    n_rows = lat.size
    faces = []
    for r in range(n_rows - 1):
        for s in range(segments):
            a = r * segments + s
            b = r * segments + (s + 1) % segments
            c = (r + 1) * segments + s
            d = (r + 1) * segments + (s + 1) % segments
            faces.append((a, b, d))
            faces.append((a, d, c))
    # rotate local z onto the axis
    z_axis = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z_axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x_axis = np.cross(helper, z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    R = np.stack([x_axis, y_axis, z_axis], axis=1)
    verts = verts @ R.T + p0
    return verts.astype(np.float32), np.asarray(faces, dtype=np.uint32)


def _merge(parts: list[tuple[NDArray[np.float32], NDArray[np.uint32]]]):
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs).astype(np.float32), np.concatenate(fs).astype(np.uint32)


def _capsule_geometry(model: URModel) -> RobotGeometry:
    """Capsules along the DH links; part i (1..6) is rigid in DH frame i."""
    r = 0.055 * max(model.reach, 0.3) / 0.99  # UR5 reach ~0.99 m -> 5.5 cm
    links: list[LinkMesh] = []
    # base pedestal (frame 0)
    h = max(0.35 * abs(model.d[0]), r)
    v, f = capsule_mesh((0, 0, 0.0), (0, 0, h), 1.25 * r)
    links.append(LinkMesh("base", v, f, LINK_COLOR))
    A0 = dh_transforms(model, np.zeros(6))  # link geometry in frame i is independent of q_i
    for i in range(6):
        A_inv = np.linalg.inv(A0[i])
        # in frame i: origin of frame i-1, the point after d_i, and the joint i axis
        o_prev = (A_inv @ np.array([0, 0, 0, 1.0]))[:3]
        z_prev = A_inv[:3, :3] @ np.array([0, 0, 1.0])
        p_mid = o_prev + model.d[i] * z_prev
        o_i = np.zeros(3)
        rad = r * (1.0 if i < 3 else 0.8)
        parts = []
        if np.linalg.norm(p_mid - o_prev) > 1e-6:
            parts.append(capsule_mesh(o_prev, p_mid, 0.8 * rad))
        if np.linalg.norm(o_i - p_mid) > 1e-6:
            parts.append(capsule_mesh(p_mid, o_i, 0.8 * rad))
        if parts:
            v, f = _merge(parts)
            links.append(LinkMesh(f"dh{i + 1}_link", v, f, LINK_COLOR))
        # joint housing around joint i's axis, at frame i-1's origin, rigid with link i
        v, f = capsule_mesh(o_prev - 0.9 * rad * z_prev, o_prev + 0.9 * rad * z_prev, 1.05 * rad)
        links.append(LinkMesh(f"dh{i + 1}_joint", v, f, JOINT_COLOR))
    frame_of = [0] + [int(l.name[2]) for l in links[1:]]

    def poses(q: Array) -> Array:
        T = fk_all(model, q)
        return T[..., frame_of, :, :]

    return RobotGeometry(model, links, "capsules", poses)


_GEOMETRY_CACHE: dict[tuple[int, bool], RobotGeometry] = {}


def robot_geometry(model: URModel, prefer_meshes: bool = True) -> RobotGeometry:
    """The drawn robot for ``model``: meshes when ``model.mesh_source`` has them, else capsules."""
    key = (id(model), prefer_meshes)
    if key not in _GEOMETRY_CACHE:
        geo = None
        if prefer_meshes and model.mesh_source == "example-robot-data" and not model.calibrated:
            try:
                geo = _mesh_geometry(model)
            except (OSError, ET.ParseError, ValueError, AttributeError):
                geo = None
        _GEOMETRY_CACHE[key] = geo if geo is not None else _capsule_geometry(model)
    return _GEOMETRY_CACHE[key]
