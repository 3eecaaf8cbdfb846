"""Browser 3D viewer (viser): the robot, table, frames, goal gizmo, live runs and replays.

Needs the ``viewer`` extra (``pip install 'urctl[viewer]'``); importing this package
does not import viser (it is loaded when a :class:`Viewer` starts).

>>> from urctl.viewer import Viewer, replay, run_view  # doctest: +SKIP
>>> v = Viewer(urctl.model("ur5"), port=8080)          # doctest: +SKIP
>>> v.update(q)   # from a control loop: non-blocking  # doctest: +SKIP
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__all__ = [
    "METHODS",
    "Look",
    "PortInUseError",
    "RunLog",
    "Viewer",
    "check_port_free",
    "read_run_log",
    "replay",
    "robot_geometry",
    "run_view",
]

_LAZY = {
    "Viewer": "urctl.viewer._viewer",
    "Look": "urctl.viewer._viewer",
    "PortInUseError": "urctl.viewer._viewer",
    "check_port_free": "urctl.viewer._viewer",
    "METHODS": "urctl.viewer._viewer",
    "replay": "urctl.viewer._replay",
    "read_run_log": "urctl.viewer._replay",
    "RunLog": "urctl.viewer._replay",
    "run_view": "urctl.viewer._serve",
    "robot_geometry": "urctl.viewer.geometry",
}

if TYPE_CHECKING:
    from urctl.viewer._replay import RunLog, read_run_log, replay
    from urctl.viewer._serve import run_view
    from urctl.viewer._viewer import METHODS, Look, PortInUseError, Viewer, check_port_free
    from urctl.viewer.geometry import robot_geometry


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later lookups (and pdoc, which reads __dict__) find it
        return value
    raise AttributeError(f"module 'urctl.viewer' has no attribute {name!r}")
