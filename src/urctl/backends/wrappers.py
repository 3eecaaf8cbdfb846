"""Explicit wrappers around a backend (the fault injector, the simulator preview).

A :class:`RobotWrapper` forwards the :class:`~urctl.backends.base.Robot` protocol method by
method (a subclass overrides what it changes) and offers exactly the optional capabilities
of the backend it wraps: wrapping a simulation gives an object that is also
:class:`~urctl.backends.base.SupportsPaper`, :class:`~urctl.backends.base.SupportsVideo`, ...
and wrapping the kinematic backend gives one that is not. Nothing is passed through by
``__getattr__``, so mypy sees every call and ``isinstance`` tells the truth.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.backends.base import (
    Robot,
    RobotEvent,
    SupportsContacts,
    SupportsObjects,
    SupportsObstacles,
    SupportsPaper,
    SupportsTracking,
    SupportsVideo,
    Tool,
)
from urctl.models import URModel

if TYPE_CHECKING:
    from collections.abc import Iterable

    from urctl.backends.base import Cube, Video
    from urctl.backends.records import PenTrace, TrackingLog
    from urctl.collision.scene import Obstacle, Scene

__all__ = ["RobotWrapper"]

Array = NDArray[np.float64]


class _Inner:
    inner: Any


class _ForwardContacts(_Inner):
    def collisions(self) -> dict[str, int]:
        return dict(self.inner.collisions())


class _ForwardObjects(_Inner):
    def add_cube(self, T_base_cube: ArrayLike, cube: Cube | None = None) -> None:
        self.inner.add_cube(T_base_cube, cube)

    def object_pose(self, name: str = "cube") -> Array:
        return np.asarray(self.inner.object_pose(name))


class _ForwardPaper(_Inner):
    def add_paper(
        self, T_base_corner: ArrayLike, width_m: float, height_m: float, name: str = "paper"
    ) -> None:
        self.inner.add_paper(T_base_corner, width_m, height_m, name)

    def pen_trace(self) -> PenTrace:
        return self.inner.pen_trace()  # type: ignore[no-any-return]


class _ForwardObstacles(_Inner):
    def add_obstacles(self, obstacles: Scene | Iterable[Obstacle]) -> None:
        self.inner.add_obstacles(obstacles)


class _ForwardVideo(_Inner):
    def start_video(self, path: str | Path, video: Video | None = None) -> None:
        self.inner.start_video(path, video)

    def stop_video(self) -> Path | None:
        return self.inner.stop_video()  # type: ignore[no-any-return]


class _ForwardTracking(_Inner):
    def tracking_log(self) -> TrackingLog:
        return self.inner.tracking_log()  # type: ignore[no-any-return]


#: Optional capabilities a wrapper offers when (and only when) the wrapped backend does.
FORWARDED: tuple[tuple[type, type], ...] = (
    (SupportsContacts, _ForwardContacts),
    (SupportsObjects, _ForwardObjects),
    (SupportsPaper, _ForwardPaper),
    (SupportsObstacles, _ForwardObstacles),
    (SupportsVideo, _ForwardVideo),
    (SupportsTracking, _ForwardTracking),
)


_COMPOSED: dict[tuple[type, tuple[type, ...]], type] = {}


def _with_capabilities(cls: type, mixins: tuple[type, ...]) -> type:
    """``cls`` with the capability mixins (one class per combination, made once)."""
    if not mixins:
        return cls
    key = (cls, mixins)
    if key not in _COMPOSED:
        _COMPOSED[key] = type(cls.__name__, (cls, *mixins), {"__module__": cls.__module__})
    return _COMPOSED[key]


class RobotWrapper:
    """A backend ``inner`` seen through a wrapper (see the module docstring).

    Subclasses add capability mixins of their own in :attr:`CAPABILITIES` (the fault
    injector adds one that refuses native joint moves after a fault).
    """

    #: (protocol, mixin) pairs: the mixin joins the wrapper when ``inner`` implements it.
    CAPABILITIES: ClassVar[tuple[tuple[type, type], ...]] = FORWARDED

    def __new__(cls, inner: Robot, *args: Any, **kwargs: Any) -> RobotWrapper:
        mixins = tuple(m for proto, m in cls.CAPABILITIES if isinstance(inner, proto))
        return object.__new__(_with_capabilities(cls, mixins))

    def __init__(self, inner: Robot) -> None:
        #: The wrapped backend.
        self.inner = inner
        self.model: URModel = inner.model
        self.control_period: float = inner.control_period

    # -- the Robot protocol, forwarded ------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.inner.name)

    @property
    def time(self) -> float:
        return float(self.inner.time)

    def q(self) -> Array:
        return self.inner.q()

    def qd(self) -> Array:
        return self.inner.qd()

    def servo(self, q_target: Array) -> None:
        self.inner.servo(q_target)

    def tcp_pose(self) -> Array:
        return self.inner.tcp_pose()

    def stop(self) -> None:
        self.inner.stop()

    def set_tool(self, tool: Tool) -> None:
        self.inner.set_tool(tool)

    def set_gripper(self, closed: bool) -> None:
        self.inner.set_gripper(closed)

    def events(self) -> list[RobotEvent]:
        return list(self.inner.events())

    def close(self) -> None:
        self.inner.close()
