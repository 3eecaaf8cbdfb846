"""The one place that imports MuJoCo (so ``import urctl`` works with numpy alone).

``MUJOCO_GL`` defaults to ``egl`` (headless offscreen rendering) and must be set before
MuJoCo is first imported; a user's own setting (``osmesa``, ``glfw``) wins.
"""

from __future__ import annotations

import os

from urctl.errors import OptionalDependencyError

os.environ.setdefault("MUJOCO_GL", "egl")

try:
    import mujoco
except ImportError:  # pragma: no cover - exercised only without the extra
    raise OptionalDependencyError("simulation", "sim", "mujoco") from None

__all__ = ["mujoco"]
