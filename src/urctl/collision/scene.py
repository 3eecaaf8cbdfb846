"""Obstacles and the scene the robot works in (static, in the robot's ``base`` frame, metres).

The table is always there: the plane ``z = 0`` of ``world``, with the robot placed on it by
``T_world_base`` (identity by default: the base stands on the table). Obstacles are boxes,
spheres and cylinders given in ``base`` coordinates (what the pendant shows), so a scene file
reads like the poses a user teaches.

Orientation ``rpy = (r, p, y)`` follows the URDF convention ``R = Rz(y) Ry(p) Rx(r)`` (radians).

>>> from urctl.collision import Box, Scene
>>> s = Scene(obstacles=(Box(center=(0.4, 0.0, 0.2), size=(0.05, 0.6, 0.4)),))
>>> s.obstacles[0].kind, s.describe(0)
('box', 'obstacle 1 (box at [0.4, 0, 0.2])')
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl import se3
from urctl.errors import InvalidInputError

Array = NDArray[np.float64]

__all__ = [
    "Box",
    "Camera",
    "Cylinder",
    "Obstacle",
    "Scene",
    "check_above_table",
    "obstacle_from_dict",
    "obstacle_top_z",
    "rpy_matrix",
]

#: Largest obstacle dimension accepted (m): anything bigger is almost surely a unit mistake (mm).
MAX_SIZE_M = 20.0


def rpy_matrix(rpy: ArrayLike) -> Array:
    """``R = Rz(y) Ry(p) Rx(r)`` for ``rpy = (r, p, y)`` in radians (URDF convention)."""
    r, p, y = (float(v) for v in np.asarray(rpy, dtype=float).reshape(3))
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


def _vec(value: Any, n: int, name: str) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise InvalidInputError(f"{name} must be {n} numbers, got {len(arr)}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite numbers, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number (m), got {value!r}") from None
    if not (math.isfinite(v) and 0.0 < v <= MAX_SIZE_M):
        raise InvalidInputError(
            f"{name} must be a positive length up to {MAX_SIZE_M} m, got {value!r} (metres, not mm)"
        )
    return v


@dataclass(frozen=True)
class Box:
    """A box: ``center`` (m, base), full edge lengths ``size`` (m), orientation ``rpy`` (rad)."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="box", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, 3, "box center"))
        size = _vec(self.size, 3, "box size")
        for k, v in zip("xyz", size, strict=True):
            _positive(v, f"box size {k}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "rpy", _vec(self.rpy, 3, "box rpy"))

    @property
    def R(self) -> Array:
        """Rotation of the box's axes in ``base``."""
        return rpy_matrix(self.rpy)


@dataclass(frozen=True)
class Sphere:
    """A sphere: ``center`` (m, base) and ``radius`` (m)."""

    center: tuple[float, float, float]
    radius: float
    kind: str = field(default="sphere", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, 3, "sphere center"))
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder: ``center`` (m, base), ``radius`` and full ``height`` (m) along its
    local z axis, orientation ``rpy`` (rad)."""

    center: tuple[float, float, float]
    radius: float
    height: float
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="cylinder", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, 3, "cylinder center"))
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "height", _positive(self.height, "cylinder height"))
        object.__setattr__(self, "rpy", _vec(self.rpy, 3, "cylinder rpy"))

    @property
    def axis(self) -> Array:
        """The cylinder's axis (unit vector, base)."""
        return rpy_matrix(self.rpy)[:, 2]


Obstacle = Box | Sphere | Cylinder

_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # type: (required keys, optional keys)
    "box": (("center", "size"), ("rpy", "name")),
    "sphere": (("center", "radius"), ("name",)),
    "cylinder": (("center", "radius", "height"), ("rpy", "name")),
}


def obstacle_from_dict(
    d: Mapping[str, Any], where: str = "obstacle", key_where: Callable[[str], str] | None = None
) -> Obstacle:
    """One obstacle from a TOML/JSON table such as ``{type = "box", center = [...], size = [...]}``.

    Raises :class:`~urctl.errors.InvalidInputError` naming ``where`` and the key at fault;
    ``key_where(key)``, when given, says where that key is (a scene file: its line).
    """
    at = key_where or (lambda _key: where)
    if not isinstance(d, Mapping):
        raise InvalidInputError(f"{where}: an obstacle must be a table with a type, got {d!r}")
    kind = d.get("type")
    if kind not in _KEYS:
        raise InvalidInputError(
            f"{at('type')}: unknown obstacle type {kind!r}; choose one of: box, sphere, cylinder"
        )
    required, optional = _KEYS[str(kind)]
    for k in d:
        if k != "type" and k not in required and k not in optional:
            raise InvalidInputError(
                f"{at(k)}: unknown key {k!r} for a {kind}; expected {', '.join(required + optional)}"
            )
    for k in required:
        if k not in d:
            raise InvalidInputError(f"{where}: a {kind} needs {k!r} ({', '.join(required)})")
    try:
        if kind == "box":
            return Box(center=d["center"], size=d["size"], rpy=d.get("rpy", (0.0, 0.0, 0.0)))
        if kind == "sphere":
            return Sphere(center=d["center"], radius=d["radius"])
        return Cylinder(
            center=d["center"],
            radius=d["radius"],
            height=d["height"],
            rpy=d.get("rpy", (0.0, 0.0, 0.0)),
        )
    except InvalidInputError as exc:
        named = [k for k in d if k != "type" and re.search(rf"\b{re.escape(str(k))}\b", str(exc))]
        raise InvalidInputError(f"{at(named[0]) if named else where}: {exc}") from None


def obstacle_top_z(ob: Obstacle, T_world_base: Array) -> float:
    """The height (m, world: the table top is ``z = 0``) of the obstacle's highest point."""
    R_wb, p_wb = np.asarray(T_world_base)[:3, :3], np.asarray(T_world_base)[:3, 3]
    z = float((R_wb @ np.asarray(ob.center, dtype=float) + p_wb)[2])
    if isinstance(ob, Sphere):
        return z + ob.radius
    R = R_wb @ rpy_matrix(ob.rpy)
    if isinstance(ob, Box):
        return z + float(np.abs(R[2]) @ (0.5 * np.asarray(ob.size)))
    axis_z = abs(float(R[2, 2]))  # a cylinder: its axis' tilt from the vertical
    return z + 0.5 * ob.height * axis_z + ob.radius * float(np.sqrt(max(0.0, 1 - axis_z**2)))


def check_above_table(ob: Obstacle, T_world_base: Array, where: str) -> None:
    """Refuse an obstacle wholly below the table top (nothing could touch it: a sign or unit
    slip in its position), naming ``where``."""
    top = obstacle_top_z(ob, T_world_base)
    if top <= 0.0:
        raise InvalidInputError(
            f"{where}: the {ob.kind} at {list(ob.center)} lies wholly below the table (its top "
            f"is at z = {top:.3f} m, the table top at z = 0 of world); positions are in the "
            "robot's base frame, metres: raise it above the table or drop it"
        )


@dataclass(frozen=True)
class Camera:
    """A named camera for the simulation's videos: at ``eye``, looking at ``target`` (base
    frame, m, the image's up towards world +z), ``fovy`` its vertical field of view (deg)."""

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fovy: float = 45.0

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z][\w-]{0,39}", self.name):
            raise InvalidInputError(
                f"camera name {self.name!r} must be a word (letters, digits, _ or -, "
                "starting with a letter)"
            )
        for key in ("eye", "target"):
            v = np.asarray(getattr(self, key), dtype=float).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise InvalidInputError(f"camera {self.name}: {key} must be 3 finite numbers (m)")
            object.__setattr__(self, key, tuple(float(x) for x in v))
        d = np.subtract(self.target, self.eye)
        if float(np.linalg.norm(d)) < 0.05:
            raise InvalidInputError(f"camera {self.name}: eye and target must be >= 5 cm apart")
        if float(np.linalg.norm(d[:2])) < 1e-3 * float(np.linalg.norm(d)):
            raise InvalidInputError(
                f"camera {self.name}: looking straight up or down leaves its image's up "
                "undefined; move the eye a little sideways"
            )
        if not (10.0 <= float(self.fovy) <= 120.0):
            raise InvalidInputError(f"camera {self.name}: fovy must be 10-120 deg, got {self.fovy}")


@dataclass(frozen=True)
class Scene:
    """What the robot must not touch besides itself: the table plane and ``obstacles``.

    Attributes:
        obstacles: boxes, spheres and cylinders in ``base`` (metres).
        T_world_base: the robot base in the table frame; the table top is ``z = 0`` of world.
        names: optional display names, one per obstacle (e.g. from a scene file).
        cameras: named cameras of the scene for the simulation's videos (``--camera NAME``);
            the collision model ignores them.
    """

    obstacles: tuple[Obstacle, ...] = ()
    T_world_base: Array = field(default_factory=lambda: np.eye(4))
    names: tuple[str, ...] = ()
    cameras: tuple[Camera, ...] = ()

    def __post_init__(self) -> None:
        obs = tuple(self.obstacles)
        for i, o in enumerate(obs):
            if not isinstance(o, Box | Sphere | Cylinder):
                raise InvalidInputError(
                    f"obstacle {i + 1} must be a Box, Sphere or Cylinder, got {type(o).__name__}"
                )
        object.__setattr__(self, "obstacles", obs)
        T = np.array(se3.validate_pose(self.T_world_base, "T_world_base"), dtype=float)
        T.setflags(write=False)
        object.__setattr__(self, "T_world_base", T)
        names = tuple(str(n) for n in self.names)
        if names and len(names) != len(obs):
            raise InvalidInputError("Scene.names must give one name per obstacle")
        object.__setattr__(self, "names", names)
        cams = tuple(self.cameras)
        seen = [c.name for c in cams]
        if len(set(seen)) != len(seen):
            raise InvalidInputError(f"camera names must differ, got {seen}")
        object.__setattr__(self, "cameras", cams)

    @classmethod
    def from_dicts(
        cls,
        items: Iterable[Mapping[str, Any]],
        *,
        T_world_base: ArrayLike | None = None,
        where: str = "obstacles",
    ) -> Scene:
        """A scene from ``[[obstacles]]`` tables (see :func:`obstacle_from_dict`)."""
        obs = []
        names = []
        for i, d in enumerate(items):
            obs.append(obstacle_from_dict(d, f"{where}[{i + 1}]"))
            names.append(str(d.get("name", "")) if isinstance(d, Mapping) else "")
        return cls(
            obstacles=tuple(obs),
            T_world_base=np.eye(4) if T_world_base is None else np.asarray(T_world_base, float),
            names=tuple(names) if any(names) else (),
        )

    def with_obstacles(self, extra: Iterable[Obstacle]) -> Scene:
        """This scene with ``extra`` obstacles appended."""
        extra = tuple(extra)
        names = self.names + ("",) * len(extra) if self.names else ()
        return Scene(self.obstacles + extra, self.T_world_base, names)

    def describe(self, i: int) -> str:
        """A human name for obstacle ``i`` (0-based), for messages."""
        o = self.obstacles[i]
        name = self.names[i] if self.names and self.names[i] else ""
        c = ", ".join(f"{v:.3g}" for v in o.center)
        label = f"obstacle {i + 1}" + (f" {name!r}" if name else "")
        return f"{label} ({o.kind} at [{c}])"

    def to_dicts(self) -> list[dict[str, Any]]:
        """The obstacles as plain tables (the scene-file form)."""
        out: list[dict[str, Any]] = []
        for o in self.obstacles:
            d: dict[str, Any] = {"type": o.kind, "center": list(o.center)}
            if isinstance(o, Box):
                d["size"] = list(o.size)
                d["rpy"] = list(o.rpy)
            elif isinstance(o, Sphere):
                d["radius"] = o.radius
            else:
                d["radius"] = o.radius
                d["height"] = o.height
                d["rpy"] = list(o.rpy)
            out.append(d)
        return out
