"""The controller's ``calibration.conf`` (on the robot: ``/root/.urcontrol/calibration.conf``).

An ini-like file; the ``[mounting]`` section holds the factory deltas added to the nominal
DH table, six numbers per key in brackets (metres, radians)::

    [mounting]
    delta_theta = [ 1.2e-05, -0.0003, 0.0007, -0.0004, 1.1e-05, 0 ]
    delta_a = [ 2.1e-05, 0.0006, -0.0004, 3.3e-05, -1.2e-05, 0 ]
    delta_d = [ 0.0004, 0.5e-05, -0.9e-05, -0.0003, 0.0005, 0.0002 ]
    delta_alpha = [ 0.001, -0.0008, 0.0005, 0.0003, -0.0002, 0 ]
    joint_checksum = [ ... ]

Other sections and keys are ignored; ``#`` and ``;`` start comments. The file does not name
the model (and deltas fit every model alike): pass it (``--model``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from urctl.calibration.model import from_deltas
from urctl.errors import InvalidInputError, UnknownModelError
from urctl.models import URModel, model

__all__ = ["DELTA_KEYS", "parse_conf", "read_conf"]

#: The four keys of ``[mounting]`` urctl reads.
DELTA_KEYS = ("delta_theta", "delta_a", "delta_d", "delta_alpha")

_SECTION = re.compile(r"^\[([^\]]+)\]$")


def parse_conf(text: str, source: str = "calibration.conf") -> dict[str, np.ndarray]:
    """The four ``[mounting]`` delta lists of a calibration.conf text, as arrays of 6."""
    section = None
    raw: dict[str, str] = {}
    for line in text.splitlines():
        s = re.split(r"[#;]", line, maxsplit=1)[0].strip()
        if not s:
            continue
        m = _SECTION.match(s)
        if m:
            section = m.group(1).strip().lower()
            continue
        if section == "mounting" and "=" in s:
            key, val = s.split("=", 1)
            raw[key.strip().lower()] = val.strip()
    out = {}
    for key in DELTA_KEYS:
        if key not in raw:
            raise InvalidInputError(f"{source}: key [mounting] {key} is missing")
        body = raw[key].strip()
        if not (body.startswith("[") and body.endswith("]")):
            raise InvalidInputError(f"{source}: key {key} must be a list like [a, b, c, d, e, f]")
        try:
            vals = [float(x) for x in body[1:-1].replace(",", " ").split()]
        except ValueError:
            raise InvalidInputError(
                f"{source}: key {key} holds a value that is not a number"
            ) from None
        if len(vals) != 6 or not np.all(np.isfinite(vals)):
            raise InvalidInputError(
                f"{source}: key {key} must have 6 finite numbers, got {len(vals)}"
            )
        out[key] = np.array(vals)
    return out


def read_conf(path: str | Path, base: str | URModel) -> URModel:
    """The calibrated model of a calibration.conf file for the nominal model ``base``
    (a name or a model: the file holds only deltas, which fit every model alike)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise InvalidInputError(f"calibration.conf file {p} not found") from None
    except OSError as exc:
        raise InvalidInputError(f"cannot read {p}: {exc.strerror}") from None
    deltas = parse_conf(text, str(p))
    try:
        src = model(base) if isinstance(base, str) else base
        return from_deltas(
            src,
            delta_theta=deltas["delta_theta"],
            delta_a=deltas["delta_a"],
            delta_d=deltas["delta_d"],
            delta_alpha=deltas["delta_alpha"],
        )
    except (UnknownModelError, InvalidInputError) as exc:
        raise InvalidInputError(f"{p}: {exc}") from None
