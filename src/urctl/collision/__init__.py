"""Collision model of the arm, its tool and a held object, in a scene of obstacles above a table.

A pure batched layer like :mod:`urctl.kinematics`: numpy core, numba kernels when installed.

- :mod:`urctl.collision.geometry`: the capsules of each UR model (the UR5's fitted to its
  published collision meshes), the tools and a grasped cube;
- :mod:`urctl.collision.scene`: obstacles (boxes, spheres, cylinders) in ``base``;
- :class:`CollisionChecker`: signed distances, clearances (minus margins), the closest pair,
  and straight joint segments proven free by conservative advancement.

>>> import numpy as np, urctl
>>> from urctl.collision import Box, Scene, distance
>>> q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
>>> wall = Scene(obstacles=(Box(center=(0.0, -0.3, 0.3), size=(1.0, 0.02, 0.6)),))
>>> bool(distance(urctl.model("ur5"), q, wall) < distance(urctl.model("ur5"), q))
True
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from urctl.collision.checker import (
    DEFAULT_MARGINS,
    CollisionChecker,
    HeldObject,
    Margins,
    checker,
    motion_radii,
)
from urctl.collision.geometry import Capsule, arm_capsules, object_capsules, tool_capsules
from urctl.collision.scene import (
    Box,
    Camera,
    Cylinder,
    Obstacle,
    Scene,
    Sphere,
    obstacle_from_dict,
)
from urctl.models import URModel
from urctl.tools import Tool

__all__ = [
    "DEFAULT_MARGINS",
    "Box",
    "Camera",
    "Capsule",
    "CollisionChecker",
    "Cylinder",
    "HeldObject",
    "Margins",
    "Obstacle",
    "Scene",
    "Sphere",
    "arm_capsules",
    "checker",
    "closest_pair",
    "distance",
    "motion_radii",
    "object_capsules",
    "obstacle_from_dict",
    "tool_capsules",
]


def distance(
    model: URModel,
    q: ArrayLike,
    scene: Scene | None = None,
    *,
    tool: Tool | None = None,
    held: HeldObject | None = None,
):  # type: ignore[no-untyped-def]
    """Smallest signed distance (m) over every checked pair (self, table, obstacles) at
    ``q (..., 6)`` (rad); returns ``(...)``. Negative: two parts overlap by that much."""
    return checker(model, scene, tool, held).distance(q)


def closest_pair(
    model: URModel,
    q: ArrayLike,
    scene: Scene | None = None,
    *,
    tool: Tool | None = None,
    held: HeldObject | None = None,
) -> tuple[str, str, float]:
    """The closest pair at one configuration: ``(part, other part, signed distance m)``."""
    return checker(model, scene, tool, held).closest(q)
