"""A robot's factory calibration: read it, save it, load it as a calibrated model.

Every UR arm is calibrated at the factory and its controller computes poses with the
calibrated DH table; the nominal table is off by millimetres. Sources:

* the controller's primary interface (port 30001, KinematicsInfo):
  :func:`urctl.calibration.primary.read_calibration`;
* the controller's ``calibration.conf`` file: :func:`urctl.calibration.conf.read_conf`;
* a ``cal.toml`` file written by :func:`save` (``urctl calibration --save``), read by
  :func:`load`.

``cal.toml`` holds the nominal model's name and the full calibrated DH table (standard DH,
metres and radians; ``theta`` is added to the joint angles)::

    model = "ur5e"
    source = "primary 192.168.1.10:30001"

    [dh]
    theta = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    alpha = [1.5707963267948966, 0.0, 0.0, 1.5707963267948966, -1.5707963267948966, 0.0]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from urctl.calibration.model import calibrated_model, from_deltas, nearest_model
from urctl.errors import InvalidInputError, UnknownModelError
from urctl.models import URModel

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "base_name",
    "calibrated_model",
    "dumps",
    "from_deltas",
    "load",
    "nearest_model",
    "save",
]

_KEYS = ("theta", "a", "d", "alpha")


def base_name(m: URModel) -> str:
    """The nominal model name of a calibrated model (``"ur5e-calibrated"`` -> ``"ur5e"``)."""
    name = m.name
    return name[: -len("-calibrated")] if name.endswith("-calibrated") else name


def dumps(m: URModel, *, base: str | None = None, source: str | None = None) -> str:
    """``m``'s calibration as cal.toml text (floats written with full precision)."""

    def row(x: np.ndarray) -> str:
        return "[" + ", ".join(repr(float(v)) for v in x) + "]"

    lines = [
        "# urctl calibration: the full calibrated DH table (standard DH, metres, radians)",
        f'model = "{base or base_name(m)}"',
    ]
    if source:
        lines.append(f"source = {_toml_str(source)}")
    lines += [
        "",
        "[dh]",
        f"theta = {row(m.q_offset)}",
        f"a = {row(m.a)}",
        f"d = {row(m.d)}",
        f"alpha = {row(m.alpha)}",
        "",
    ]
    return "\n".join(lines)


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def save(
    m: URModel, path: str | Path, *, base: str | None = None, source: str | None = None
) -> Path:
    """Write ``m``'s calibration to ``path`` (cal.toml format, see the module docstring)."""
    p = Path(path)
    try:
        p.write_text(dumps(m, base=base, source=source), encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"cannot write calibration file {p}: {exc.strerror}") from None
    return p


def load(path: str | Path) -> URModel:
    """The calibrated model stored in a cal.toml file.

    Raises :class:`~urctl.errors.InvalidInputError` naming the file and the key when the
    file is missing, is not TOML, or a key is missing or malformed.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidInputError(f"calibration file {p} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"cannot read calibration file {p}: {exc}") from None
    try:
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise InvalidInputError(f"calibration file {p} is not valid TOML: {exc}") from None
    name = doc.get("model")
    if not isinstance(name, str):
        raise InvalidInputError(
            f'calibration file {p}: key "model" must be a model name such as "ur5e"'
        )
    dh = doc.get("dh")
    if not isinstance(dh, dict):
        raise InvalidInputError(f"calibration file {p}: table [dh] is missing")
    vals = {}
    for key in _KEYS:
        v = dh.get(key)
        if (
            not isinstance(v, list)
            or len(v) != 6
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
            or not all(math.isfinite(x) for x in v)
        ):
            raise InvalidInputError(
                f"calibration file {p}: key dh.{key} must be a list of 6 finite numbers"
            )
        vals[key] = np.array(v, dtype=np.float64)
    try:
        return calibrated_model(
            name, theta=vals["theta"], a=vals["a"], d=vals["d"], alpha=vals["alpha"]
        )
    except UnknownModelError as exc:
        raise InvalidInputError(f'calibration file {p}: key "model": {exc}') from None
    except InvalidInputError as exc:
        raise InvalidInputError(f"calibration file {p}: {exc}") from None
