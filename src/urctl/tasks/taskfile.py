"""Task files (TOML): frames taught on the robot and task options.

Example::

    # frames: TCP poses in the robot base frame, UR pose vectors (m, rad)
    start  = [-0.45, 0.25, 0.02, 3.14159, 0.0, 0.0]
    target = [-0.45, -0.25, 0.02, 3.14159, 0.0, 0.0]
    corner = [-0.60, -0.15, 0.0, 3.14159, 0.0, 0.0]
    method = "ik"          # ik | rr | tj | dls
    model = "ur5"
    z_offset = 0.15        # m
    tool = "gripper"       # gripper | none
    home = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
    margins = [10, 10, 5]  # safety margins, mm: table, obstacles, between links (or one number)

Poses may also be written in the command line's comma form, ``start = "-0.45,0.25,0.02,3.14159,0,0"``.
Angles are radians (task files have no degrees switch: write ``-1.5708`` for -90 degrees).

Every error names the file, the line and the key (never a command-line flag).
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any

from urctl.errors import InvalidInputError, TaskFileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["KNOWN_KEYS", "TaskConfig", "TaskFileError", "load_task_file", "update_task_file"]

POSE_KEYS = ("start", "target", "corner")
KNOWN_KEYS = {
    "start": "pose",
    "target": "pose",
    "corner": "pose",
    "home": "joints",
    "method": "str",
    "model": "str",
    "backend": "str",
    "tool": "str",
    "z_offset": "float",
    "speed": "float",
    "paper": "str",
    "margin": "float",
    "lift": "float",
    "pen_speed": "float",
    "obstacles": "obstacles",
    "margins": "margins",
}
#: Refuse task files bigger than this (a task file is a few lines).
MAX_BYTES = 1_000_000
#: The tools a task file may name (pick-place: gripper, none; draw: pen).
TOOLS = ("gripper", "none", "pen")
#: Ranges of the numeric options (inclusive unless marked open): (low, high, unit, open low).
RANGES: dict[str, tuple[float, float, str, bool]] = {
    "z_offset": (0.0, 0.5, "m", True),
    "speed": (0.0, 1.0, "(a fraction of the joint speed limits)", True),
    "pen_speed": (0.001, 1.0, "m/s", False),
    "lift": (0.002, 0.2, "m", False),
    "margin": (0.0, math.inf, "mm", False),
}
_TWO_PI = 2.0 * math.pi


class TaskConfig(dict[str, Any]):
    """The checked values of a task file (a plain dict of its keys), plus where each key
    is: :meth:`where` gives ``"file:line"`` for error messages about a value."""

    def __init__(self, path: str = "", lines: dict[str, str] | None = None) -> None:
        super().__init__()
        self.path = path
        self.lines: dict[str, str] = dict(lines or {})

    def where(self, key: str) -> str:
        """``file:line`` of ``key`` (the file alone when the line is unknown)."""
        return self.lines.get(key, self.path)

    def error(self, key: str, message: str) -> TaskFileError:
        """A :class:`TaskFileError` ``"file:line: message"`` about ``key``'s value."""
        return TaskFileError(f"{self.where(key)}: {message}")


def _line_of(text: str, key: str) -> int | None:
    k = re.escape(key)
    m = re.search(
        rf"^[ \t]*({k}|\"{k}\"|'{k}')[ \t]*=|^[ \t]*\[[ \t]*{k}[ \t]*\]", text, flags=re.MULTILINE
    )
    return None if m is None else text.count("\n", 0, m.start()) + 1


def _numbers(value: Any) -> list[float] | None:
    """Six numbers from a TOML list or the CLI's comma form ``"a,b,c,d,e,f"`` (else None)."""
    if isinstance(value, str):
        parts = [p.strip() for p in value.strip().strip(",").split(",")]
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            return None
        return nums if len(nums) == 6 else None
    if (
        isinstance(value, list)
        and len(value) == 6
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        return [float(v) for v in value]
    return None


_DEG_HINT = "; it looks like degrees: task files take radians (e.g. -1.5708 for -90 degrees)"


def _check_value(key: str, kind: str, value: Any, where: str, model_name: str) -> Any:
    """The checked value of one known key (raises TaskFileError naming ``where`` and ``key``)."""
    if kind == "margins":  # safety margins in mm: one number or [table, obstacle, self]
        from urctl.tasks.scenefile import margins_from_mm

        try:
            return margins_from_mm(value, f"{where}: {key}")
        except InvalidInputError as exc:
            raise TaskFileError(str(exc)) from None
    if kind in ("pose", "joints"):
        unit = "x, y, z, rx, ry, rz (m, rad)" if kind == "pose" else "q1..q6 (rad)"
        form = ' or the command line\'s comma form "x,y,z,rx,ry,rz"' if kind == "pose" else ""
        nums = _numbers(value)
        if nums is None:
            raise TaskFileError(
                f"{where}: {key} must be a list of 6 numbers {unit}{form}, got {value!r}"
            )
        if not all(math.isfinite(v) for v in nums):
            raise TaskFileError(f"{where}: {key} must be finite numbers, got {value!r}")
        if kind == "pose":
            angle = math.sqrt(sum(v * v for v in nums[3:]))
            if angle > _TWO_PI + 1e-9:
                hint = (
                    _DEG_HINT.replace("-1.5708 for -90", "3.14159 for 180") if angle <= 624 else ""
                )
                raise TaskFileError(
                    f"{where}: {key} must have a rotation vector of at most 2 pi rad, got "
                    f"{angle:.4g} rad{hint}"
                )
        else:
            _check_home(key, nums, where, model_name)
        return nums
    if kind == "float":
        if (
            not isinstance(value, (int, float))
            or isinstance(value, bool)
            or not math.isfinite(value)
        ):
            raise TaskFileError(f"{where}: {key} must be a finite number, got {value!r}")
        if key in RANGES:
            lo, hi, unit, open_low = RANGES[key]
            if not ((lo < value if open_low else lo <= value) and value <= hi):
                span = (
                    f"at least {lo:g}"
                    if math.isinf(hi)
                    else f"in {'(' if open_low else '['}{lo:g}, {hi:g}]"
                )
                raise TaskFileError(f"{where}: {key} must be {span} {unit}, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise TaskFileError(f"{where}: {key} must be a string, got {value!r}")
    if key == "model":  # as --model: case and dashes do not matter (UR5e, ur-5e)
        from urctl.models import model

        try:
            return model(value).name
        except InvalidInputError:
            pass
    choices = _choices(key)
    if choices and value not in choices:
        low = value.strip().lower()
        hint = f" (write {low!r})" if low in choices else ""
        raise TaskFileError(
            f"{where}: {key} must be one of {', '.join(choices)}, got {value!r}{hint}"
        )
    return value


def _choices(key: str) -> tuple[str, ...]:
    if key == "method":
        from urctl.control.params import METHODS

        return tuple(METHODS)
    if key == "model":
        from urctl.models import MODEL_NAMES

        return MODEL_NAMES
    if key == "backend":
        from urctl.backends import BACKEND_NAMES

        return tuple(BACKEND_NAMES)
    if key == "tool":
        return TOOLS
    return ()


def _check_home(key: str, q: list[float], where: str, model_name: str) -> None:
    from urctl.models import MODEL_NAMES, looks_like_degrees, model

    m = model(model_name if model_name in MODEL_NAMES else "ur5")
    for j in range(6):
        if not (m.q_min[j] <= q[j] <= m.q_max[j]):
            hint = _DEG_HINT if looks_like_degrees(q) else ""
            raise TaskFileError(
                f"{where}: {key} must be inside the {m.name}'s joint limits: joint {j + 1} = "
                f"{q[j]:g} rad is outside [{m.q_min[j]:.4g}, {m.q_max[j]:.4g}]{hint}"
            )


def load_task_file(path: str | Path) -> TaskConfig:
    """Read and check a task file; returns the known keys with checked values.

    Poses are lists of 6 finite numbers (UR pose vectors; the CLI's comma string is
    accepted too) with rotation vectors of at most 2 pi, ``home`` 6 joint angles (rad)
    inside the model's limits, ``method``/``model``/``backend``/``tool`` one of their
    choices, numbers inside their ranges (:data:`RANGES`). Raises :class:`TaskFileError`
    naming the file, the line and the key when something is wrong.
    """
    from urctl.tasks.scenefile import read_toml

    p = Path(path)
    text, data = read_toml(p, "task file", TaskFileError)
    lines = {k: f"{p}:{n}" for k in data if (n := _line_of(text, k)) is not None}
    out = TaskConfig(str(p), lines)
    model_name = data.get("model") if isinstance(data.get("model"), str) else "ur5"
    for key, value in data.items():
        where = out.where(key)
        kind = KNOWN_KEYS.get(key)
        if kind == "obstacles":
            from urctl.tasks.scenefile import scene_from_toml

            try:
                out[key] = scene_from_toml(text, data, str(p))
            except InvalidInputError as exc:
                raise TaskFileError(str(exc)) from None
            continue
        if kind is None:
            raise TaskFileError(
                f"{where}: unknown key {key!r}; known keys: {', '.join(sorted(KNOWN_KEYS))}"
            )
        out[key] = _check_value(key, kind, value, where, str(model_name))
    return out


def update_task_file(path: str | Path, key: str, vector: list[float]) -> None:
    """Set ``key = [...]`` in a task file (created if missing), keeping the other lines.

    Written atomically (temporary file, then rename) so a crash leaves the old file intact.
    """
    if key not in KNOWN_KEYS or KNOWN_KEYS[key] not in ("pose", "joints"):
        raise TaskFileError(f"cannot save {key!r}; choose one of: {', '.join(POSE_KEYS)}, home")
    p = Path(path)
    text = p.read_text(encoding="utf-8") if p.exists() else ""
    line = f"{key} = [{', '.join(f'{v:.6f}' for v in vector)}]"
    pattern = re.compile(rf"^[ \t]*{re.escape(key)}[ \t]*=.*$", flags=re.MULTILINE)
    if pattern.search(text):
        text = pattern.sub(line, text, count=1)
    else:
        text = (text.rstrip("\n") + "\n" if text else "") + line + "\n"
    tomllib.loads(text)  # never write a file we cannot read back
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(p)
