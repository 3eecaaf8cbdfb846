"""Parsing of command-line numbers, poses and joint lists, with one-line errors."""

from __future__ import annotations

import math
import re

import numpy as np
from numpy.typing import NDArray

from urctl.errors import InvalidInputError

__all__ = ["NUMBER_LIST", "parse_floats", "parse_joints", "parse_pose", "protect_negative_numbers"]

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


def parse_pose(text: str, what: str = "pose") -> NDArray[np.float64]:
    """A UR pose vector ``x,y,z,rx,ry,rz`` (metres, rotation vector in radians) as a 4x4 ``T``."""
    from urctl.se3 import pose_from_vector

    vec = parse_floats(text, 6, what, " x,y,z,rx,ry,rz (metres, radians)")
    return pose_from_vector(vec)


def parse_joints(text: str | list[str], what: str = "joints") -> NDArray[np.float64]:
    """Six joint angles ``q1,...,q6`` in radians."""
    return parse_floats(text, 6, what, " q1,...,q6 (radians)")
