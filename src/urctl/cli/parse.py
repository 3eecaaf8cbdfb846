"""Parsing of command-line numbers, poses and joint lists, with one-line errors."""

from __future__ import annotations

import math
import re
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urctl.errors import InvalidInputError
from urctl.models import DEGREE_LIKE, check_joint_values

if TYPE_CHECKING:
    from urctl.models import URModel

__all__ = [
    "NUMBER_LIST",
    "check_joint_values",
    "check_rotation_vector",
    "parse_floats",
    "parse_joint_angles",
    "parse_joints",
    "parse_pose",
    "parse_pose_vector",
    "protect_negative_numbers",
]

_TWO_PI = 2.0 * math.pi

#: A token made only of comma-separated numbers, e.g. ``-0.2,0.4,0.3,3.14,0,0``.
NUMBER_LIST = re.compile(
    r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(\s*,\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*\s*,?\s*$"
)


def protect_negative_numbers(argv: list[str]) -> list[str]:
    """Prefix tokens that start with ``-`` and are number lists (or malformed lists: any
    token with a comma that is not a ``--`` option) with a space, so argparse sees values
    and the parser names what is wrong.

    argparse takes ``-0.2,0.4`` for an option; ``" -0.2,0.4"`` is a plain value, and
    :func:`parse_floats` strips the space again.
    """
    return [
        " " + a
        if a.startswith("-") and (NUMBER_LIST.match(a) or ("," in a and not a.startswith("--")))
        else a
        for a in argv
    ]


def parse_floats(
    text: str | list[str], count: int | None, what: str, hint: str = ""
) -> NDArray[np.float64]:
    """Numbers from ``"a,b,c"`` (or a list of tokens); exactly ``count`` of them when given."""
    if isinstance(text, (list, tuple)):
        text = ",".join(t.strip() for t in text)
    parts = [p.strip() for p in str(text).strip().strip(",").split(",")]
    if parts == [""]:
        parts = []
    values = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise InvalidInputError(
                f"{what}: {p!r} is not a number; give comma-separated numbers{hint}"
            ) from None
        if not math.isfinite(v):
            raise InvalidInputError(f"{what}: {p!r} is not finite; every number must be finite")
        values.append(v)
    if count is not None and len(values) != count:
        raise InvalidInputError(
            f"{what} needs {count} comma-separated numbers{hint}, got {len(values)}: {text.strip()!r}"
        )
    return np.array(values, dtype=np.float64)


def check_rotation_vector(rv: NDArray[np.float64], what: str = "pose") -> None:
    """Refuse a rotation vector longer than 2 pi (rad), with a hint when it looks like degrees."""
    angle = float(np.linalg.norm(rv))
    if angle > _TWO_PI + 1e-9:
        hint = (
            "; it looks like degrees: give radians or pass --deg"
            if angle <= DEGREE_LIKE * math.sqrt(3)
            else ""
        )
        raise InvalidInputError(
            f"{what}: rotation vector {','.join(f'{v:g}' for v in rv)} is {angle:.4g} rad long, "
            f"more than one turn (2 pi){hint}"
        )


def parse_pose_vector(text: str, what: str = "pose", *, deg: bool = False) -> NDArray[np.float64]:
    """A UR pose vector ``x,y,z,rx,ry,rz`` (metres; rotation vector in radians, or degrees
    with ``deg``) as 6 numbers in metres and radians; rotation vectors longer than 2 pi are
    refused."""
    unit = "degrees" if deg else "radians"
    vec = parse_floats(text, 6, what, f" x,y,z,rx,ry,rz (metres, {unit})")
    if deg:
        vec[3:] = np.radians(vec[3:])
    check_rotation_vector(vec[3:], what)
    return vec


def parse_pose(text: str, what: str = "pose", *, deg: bool = False) -> NDArray[np.float64]:
    """A UR pose vector ``x,y,z,rx,ry,rz`` (metres, rotation vector in radians, or in
    degrees with ``deg``) as a 4x4 ``T``; rotation vectors longer than 2 pi are refused."""
    from urctl.se3 import pose_from_vector

    return pose_from_vector(parse_pose_vector(text, what, deg=deg))


def parse_joints(
    text: str | list[str], what: str = "joints", *, model: URModel | None = None, deg: bool = False
) -> NDArray[np.float64]:
    """Six joint angles ``q1,...,q6`` in radians (degrees with ``deg``), returned in radians;
    checked against ``model``'s joint limits when a model is given."""
    q = parse_joint_angles(text, what, deg=deg)
    if model is not None:
        check_joint_values(q, model, what)
    return q


def parse_joint_angles(
    text: str | list[str], what: str = "joints", *, deg: bool = False
) -> NDArray[np.float64]:
    """Six joint angles ``q1,...,q6`` in radians (degrees with ``deg``), returned in radians,
    not yet checked against a model's limits (:func:`~urctl.models.check_joint_values`)."""
    q = parse_floats(text, 6, what, f" q1,...,q6 ({'degrees' if deg else 'radians'})")
    return np.radians(q) if deg else q


def margins_text(m: Any) -> str:
    """One line naming the margins (mm), for every report."""
    return (
        f"margins: table {m.table_m * 1e3:g} mm, obstacles {m.obstacle_m * 1e3:g} mm, "
        f"between links {m.self_m * 1e3:g} mm"
    )


def margins_dict(m: Any) -> dict[str, float]:
    """The margins (mm) as a report's JSON gives them."""
    from urctl.tasks.scenefile import margins_mm

    return margins_mm(m)
