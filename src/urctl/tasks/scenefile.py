"""Scene files: obstacles as ``[[obstacles]]`` tables in TOML (also accepted in task files).

Positions are in the robot's ``base`` frame (what the pendant shows), metres; angles rad::

    [[obstacles]]
    type = "box"                 # full edge lengths
    center = [0.45, 0.0, 0.2]
    size = [0.02, 0.8, 0.4]
    rpy = [0.0, 0.0, 0.3]        # optional, URDF convention R = Rz(y) Ry(p) Rx(r)

    [[obstacles]]
    type = "sphere"
    center = [-0.3, 0.3, 0.15]
    radius = 0.05

    [[obstacles]]
    type = "cylinder"            # axis along its local z
    center = [0.0, -0.5, 0.25]
    radius = 0.04
    height = 0.5

A top-level ``margins`` (mm) sets the safety margins a command keeps in this scene (the
command line's ``--margins`` wins): one number for the table, the obstacles and between the
arm's links alike, or ``[table, obstacle, self]``::

    margins = [10, 10, 5]        # the defaults

Errors name the file, the line of the key at fault (the table's header line for a missing
key) and the key; an obstacle wholly below the table is refused.
"""

from __future__ import annotations

import re
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from urctl.collision import DEFAULT_MARGINS, Margins
from urctl.collision.scene import Camera, Scene, check_above_table, obstacle_from_dict
from urctl.errors import InvalidInputError, SceneFileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SceneFileError",
    "load_scene_file",
    "load_scene_margins",
    "margins_from_mm",
    "margins_mm",
    "margins_of",
    "scene_from_toml",
    "scene_of",
]

#: Refuse scene files bigger than this (a scene is a few dozen lines).
MAX_BYTES = 1_000_000


def _table_lines(text: str, table: str = "obstacles") -> list[int]:
    """Line numbers of the ``[[obstacles]]`` (``[[<table>]]``) headers, in order."""
    return [
        text.count("\n", 0, m.start()) + 1
        for m in re.finditer(rf"^[ \t]*\[\[[ \t]*{table}[ \t]*\]\]", text, flags=re.MULTILINE)
    ]


def _key_line(text: str, headers: list[int], i: int, key: str) -> int | None:
    """The line of ``key = ...`` in the ``i``-th ``[[obstacles]]`` table (None if not found)."""
    if i >= len(headers):
        return None
    lines = text.splitlines()
    end = headers[i + 1] - 1 if i + 1 < len(headers) else len(lines)
    pattern = re.compile(rf"^[ \t]*{re.escape(key)}[ \t]*=")
    for n in range(headers[i], end):  # headers are 1-based: line n + 1 is lines[n]
        if pattern.match(lines[n]):
            return n + 1
    return None


def scene_from_toml(text: str, data: dict[str, Any], source: str) -> Scene:
    """The scene of a parsed TOML document's ``obstacles`` array (``source`` names the file)."""
    items = data.get("obstacles", [])
    if not isinstance(items, list) or not all(isinstance(d, dict) for d in items):
        m = re.search(r"^[ \t]*obstacles[ \t]*=", text, flags=re.MULTILINE)
        where = f"{source}:{text.count(chr(10), 0, m.start()) + 1}" if m else source
        raise SceneFileError(
            f"{where}: obstacles must be [[obstacles]] tables (type, center, ...), got {items!r}"
        )
    lines = _table_lines(text)
    obstacles = []
    names = []
    for i, d in enumerate(items):
        where = f"{source}:{lines[i]}" if i < len(lines) else source

        def key_where(key: str, i: int = i, where: str = where) -> str:
            line = _key_line(text, lines, i, key)
            return f"{source}:{line}: obstacle {i + 1}" if line else f"{where}: obstacle {i + 1}"

        try:
            ob = obstacle_from_dict(d, f"{where}: obstacle {i + 1}", key_where)
            check_above_table(ob, np.eye(4), key_where("center"))
        except InvalidInputError as exc:
            raise SceneFileError(str(exc)) from None
        obstacles.append(ob)
        names.append(str(d.get("name", "")))
    return Scene(obstacles=tuple(obstacles), names=tuple(names) if any(names) else ())


#: The largest margin (mm) a file or the command line may ask for.
MAX_MARGIN_MM = 500.0


def margins_from_mm(value: Any, what: str) -> Margins:
    """Safety margins from millimetres: one number (table, obstacles and between links
    alike) or three ``[table, obstacle, self]``; the touch margin keeps its default. Raises
    :class:`~urctl.errors.InvalidInputError` naming ``what``."""
    vals = [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    ok = isinstance(vals, (list, tuple)) and len(vals) in (1, 3)
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
    if not ok:
        raise InvalidInputError(
            f"{what} needs 1 or 3 numbers in mm (MM, or TABLE,OBSTACLE,SELF), got {value!r}"
        )
    mm = [float(v) for v in vals]
    if not all(0.0 <= v <= MAX_MARGIN_MM for v in mm):  # NaN fails too
        raise InvalidInputError(
            f"{what}: each margin must be 0-{MAX_MARGIN_MM:g} mm, got {value!r}"
        )
    t, o, sm = (mm[0], mm[0], mm[0]) if len(mm) == 1 else mm
    return Margins(t / 1e3, o / 1e3, sm / 1e3, DEFAULT_MARGINS.touch_m)


def margins_mm(m: Margins) -> dict[str, float]:
    """The margins (mm) as every report gives them."""
    return {
        "table_mm": m.table_m * 1e3,
        "obstacle_mm": m.obstacle_m * 1e3,
        "self_mm": m.self_m * 1e3,
        "touch_mm": m.touch_m * 1e3,
    }


def read_toml(p: Path, what: str, error: type[InvalidInputError]) -> tuple[str, dict[str, Any]]:
    """The text and the TOML document of the ``what`` (e.g. ``"scene file"``) at ``p``, at
    most :data:`MAX_BYTES`; raises ``error`` naming the file when it is missing, too large,
    unreadable or not TOML."""
    if not p.is_file():
        raise error(f"{what} {str(p)!r} does not exist; check the path")
    if p.stat().st_size > MAX_BYTES:
        raise error(f"{what} {str(p)!r} is larger than 1 MB; is it the right file?")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read {what} {str(p)!r}: {exc}") from None
    try:
        return text, tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise error(f"{what} {str(p)!r} is not valid TOML: {exc}") from None


def _read(p: Path) -> tuple[str, dict[str, Any]]:
    return read_toml(p, "scene file", SceneFileError)


def load_scene_margins(path: str | Path) -> Margins | None:
    """The ``margins`` of a scene file (None when it has none)."""
    p = Path(path)
    text, data = _read(p)
    if "margins" not in data:
        return None
    m = re.search(r"^[ \t]*margins[ \t]*=", text, flags=re.MULTILINE)
    where = f"{p}:{text.count(chr(10), 0, m.start()) + 1}" if m else str(p)
    try:
        return margins_from_mm(data["margins"], f"{where}: margins")
    except InvalidInputError as exc:
        raise SceneFileError(str(exc)) from None


def load_scene_file(path: str | Path) -> Scene:
    """Read a scene file (``[[obstacles]]`` tables and ``margins``, see
    :func:`load_scene_margins`; other top-level keys are refused)."""
    p = Path(path)
    text, data = _read(p)
    for key in data:
        if key not in ("obstacles", "margins", "cameras"):
            raise SceneFileError(
                f"{p}: unknown key {key!r}; a scene file holds [[obstacles]] and [[cameras]] "
                "tables and margins only"
            )
    if "margins" in data:
        load_scene_margins(p)  # a bad value is refused whichever of the two reads the file
    scene = scene_from_toml(text, data, str(p))
    return replace(scene, cameras=cameras_from_toml(text, data, str(p)))


#: The keys of a ``[[cameras]]`` table.
CAMERA_KEYS = ("name", "eye", "target", "fovy")


def cameras_from_toml(text: str, data: dict[str, Any], source: str) -> tuple[Camera, ...]:
    """The named video cameras of a scene file's ``[[cameras]]`` tables: ``name``, ``eye``
    and ``target`` (base frame, m), optional ``fovy`` (deg, default 45). A name may not be
    one of the video's own views (``auto``, ``front``, ...) or ``overview``."""
    from urctl.backends.base import VIEWS

    items = data.get("cameras", [])
    lines = _table_lines(text, "cameras")
    if not isinstance(items, list) or not all(isinstance(d, dict) for d in items):
        raise SceneFileError(f"{source}: cameras must be [[cameras]] tables (name, eye, target)")
    out = []
    for i, d in enumerate(items):
        where = f"{source}:{lines[i]}: camera {i + 1}" if i < len(lines) else source
        unknown = sorted(set(d) - set(CAMERA_KEYS))
        missing = [k for k in ("name", "eye", "target") if k not in d]
        if unknown or missing:
            what = f"unknown key {unknown[0]!r}" if unknown else f"missing {missing[0]!r}"
            raise SceneFileError(f"{where}: {what}; a camera has {', '.join(CAMERA_KEYS)}")
        if d["name"] in (*VIEWS, "overview"):
            raise SceneFileError(
                f"{where}: the name {d['name']!r} is one of the video's own cameras "
                f"({', '.join((*VIEWS, 'overview'))}); pick another"
            )
        try:
            out.append(Camera(str(d["name"]), d["eye"], d["target"], float(d.get("fovy", 45.0))))
        except (InvalidInputError, TypeError, ValueError) as exc:
            raise SceneFileError(f"{where}: {exc}") from None
    return tuple(out)


def scene_of(path: str | Path | None, task: Scene | None = None) -> Scene | None:
    """The obstacles of a task file's scene ``task`` and of the scene file at ``path`` (in
    base, m; None if neither is given), with the scene file's cameras."""
    parts = [sc for sc in (task, load_scene_file(path) if path else None) if sc is not None]
    if not parts:
        return None
    obstacles = tuple(o for sc in parts for o in sc.obstacles)
    names = tuple(n for sc in parts for n in (sc.names or ("",) * len(sc.obstacles)))
    cameras = tuple(c for sc in parts for c in sc.cameras)
    return Scene(obstacles=obstacles, names=names if any(names) else (), cameras=cameras)


def margins_of(
    mm: list[float] | None,
    path: str | Path | None = None,
    task: Margins | None = None,
    what: str = "--margins",
) -> Margins:
    """The margins ``mm`` (the command line's, one or three numbers in mm, checked and named
    ``what``), else a task file's ``task``, else the scene file's at ``path``, else the
    defaults."""
    if mm is not None:
        return margins_from_mm(mm, what)
    if task is not None:
        return task
    if path:
        return load_scene_margins(path) or DEFAULT_MARGINS
    return DEFAULT_MARGINS
