"""The one small protocol every backend implements (kinematic, MuJoCo simulation, RTDE robot).

Controllers and tasks talk to a robot only through :class:`Robot`; nothing above this
layer knows which backend runs. Units: radians, rad/s, seconds; poses ``T_a_b`` as 4x4.

The control loop is synchronous and owned by the caller: each call to
:meth:`Robot.servo` sends one joint target and returns when the backend's control period
has elapsed (immediately in simulation, after ``waitPeriod`` on a real robot), so robot time
advances by exactly ``control_period`` per call.

Joint limits are the backend's to enforce, on every backend alike: :meth:`Robot.servo`
refuses a target outside the model's ``q_min``/``q_max`` with
:class:`~urctl.errors.JointLimitError` (and one that is not 6 finite angles with
:class:`~urctl.errors.InvalidInputError`) before anything moves, so the robot's joints and
time are unchanged; :func:`check_servo_target` is that check. A backend may refuse more
(the real robot also refuses a step faster than its ``speed_fraction``), never less.

What only some backends can do is a small runtime-checkable protocol each, tested with
``isinstance``: :class:`SupportsNativeJointMoves` (the real robot's ``moveJ``),
:class:`SupportsContacts`, :class:`SupportsObjects`, :class:`SupportsPaper`,
:class:`SupportsObstacles`, :class:`SupportsVideo`, :class:`SupportsTracking` (the
simulation), :class:`SupportsPeriodHook` and :class:`RemoteRobot`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urctl.errors import InvalidInputError, JointLimitError
from urctl.models import URModel
from urctl.tools import GRIPPER, NO_TOOL, PEN, Tool

if TYPE_CHECKING:  # what a backend records (backends/records.py)
    from urctl.backends.records import PenTrace, TrackingLog
    from urctl.collision.scene import Obstacle, Scene

__all__ = [
    "GRIPPER",
    "NO_TOOL",
    "PEN",
    "SPEED_CHECK_SLACK",
    "VIEWS",
    "Cube",
    "Framing",
    "RemoteRobot",
    "Robot",
    "RobotEvent",
    "SupportsContacts",
    "SupportsNativeJointMoves",
    "SupportsObjects",
    "SupportsObstacles",
    "SupportsPaper",
    "SupportsPeriodHook",
    "SupportsTracking",
    "SupportsVideo",
    "Tool",
    "Video",
    "check_servo_target",
]

#: Relative slack on a streamed joint-speed check against a remote robot's speed fraction:
#: the first step of a stream is measured from the actual joints read a moment earlier, which
#: carry encoder noise (~1e-5 rad). The real robot's stream and the simulator preview of a
#: run for it check with the same slack.
SPEED_CHECK_SLACK = 0.02


@dataclass(frozen=True)
class Cube:
    """A free cube to pick (:meth:`SupportsObjects.add_cube`): edge ``size`` (m), ``mass``
    (kg), its ``name`` and colour ``rgba``. The defaults are the pick-and-place's cube."""

    size: float = 0.04
    mass: float = 0.06
    name: str = "cube"
    rgba: tuple[float, float, float, float] = (0.85, 0.2, 0.15, 1.0)


@dataclass(frozen=True)
class RobotEvent:
    """Something that happened at a robot time: ``grip``, ``release``, ``pen_down``, ``fault``..."""

    time_s: float
    kind: str
    data: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Robot(Protocol):
    """A UR arm that accepts streamed joint targets at a fixed control period."""

    model: URModel
    #: Seconds per :meth:`servo` call (the controller's period: 0.002 s at 500 Hz).
    control_period: float

    @property
    def name(self) -> str:
        """Backend name: ``"kinematic"``, ``"sim"`` or ``"rtde"``."""
        ...

    @property
    def time(self) -> float:
        """Robot time in seconds since the backend started."""
        ...

    def q(self) -> NDArray[np.float64]:
        """Measured joint positions (rad), shape ``(6,)``."""
        ...

    def qd(self) -> NDArray[np.float64]:
        """Measured joint velocities (rad/s), shape ``(6,)``."""
        ...

    def servo(self, q_target: NDArray[np.float64]) -> None:
        """Stream one joint target (rad) and return after one control period.

        Raises :class:`~urctl.errors.JointLimitError` for a target outside the model's
        joint limits and :class:`~urctl.errors.InvalidInputError` for one that is not 6
        finite angles; then nothing was sent and neither the joints nor the time changed.
        """
        ...

    def tcp_pose(self) -> NDArray[np.float64]:
        """``T_base_tcp``: the measured pose of the mounted tool's centre point in ``base``
        (4x4, m), for the tool set by :meth:`set_tool` (``tool0`` without a tool)."""
        ...

    def stop(self) -> None:
        """Stop motion now (decelerate within the joint limits); safe to call twice."""
        ...

    def set_tool(self, tool: Tool) -> None:
        """Mount ``tool`` on tool0 (sets the robot's TCP offset)."""
        ...

    def set_gripper(self, closed: bool) -> None:
        """Close (grip) or open (release) the gripper; a no-op without a gripper."""
        ...

    def events(self) -> list[RobotEvent]:
        """Events the backend recorded (grip, release, contacts, faults), oldest first."""
        ...

    def close(self) -> None:
        """Release resources (simulation, connection); the object is unusable afterwards."""
        ...


# ---------------------------------------------------------------- optional capabilities
# What only some backends can do; test with isinstance (the protocols are runtime-checkable).
# Wrappers (the fault injector, the preview) offer exactly the capabilities of the backend
# they wrap (urctl.backends.wrappers).


@runtime_checkable
class SupportsNativeJointMoves(Protocol):
    """A backend with its own point-to-point joint motion (the real robot's ``moveJ``); the
    controller hands ``ik`` joint moves to it instead of streaming the trajectory."""

    def move_joints(self, path: NDArray[np.float64], speed: float, accel: float) -> None:
        """Run a joint motion through the waypoints ``path`` ``(n, 6)`` (rad); ``speed``
        (rad/s) and ``accel`` (rad/s^2) bound the fastest joint. Returns when it ended."""
        ...


@runtime_checkable
class SupportsServoFeedForward(Protocol):
    """A backend whose servo takes the trajectory's own velocity and acceleration as
    feed-forward (the simulation); the controller uses it while it streams a trajectory."""

    def servo_ff(self, q_target: ArrayLike, qd: ArrayLike, qdd: ArrayLike | None = None) -> None:
        """:meth:`Robot.servo` to ``q_target`` (rad) with the velocity ``qd`` (rad/s) and
        acceleration ``qdd`` (rad/s^2) the trajectory has at the period's end."""
        ...


@runtime_checkable
class SupportsContacts(Protocol):
    """A backend that counts contacts (the simulation; the kinematic backend reports zero)."""

    def collisions(self) -> dict[str, int]:
        """Control periods with contact by kind (``robot_table``, ``robot_self``,
        ``robot_object``, ``robot_obstacle``) and their ``total``."""
        ...


@runtime_checkable
class SupportsObjects(Protocol):
    """A backend that can place free cubes to pick (the simulation)."""

    def add_cube(self, T_base_cube: ArrayLike, cube: Cube | None = None) -> None:
        """Add ``cube`` (default :class:`Cube`) with its centre at ``T_base_cube`` (4x4, m,
        base frame)."""
        ...

    def object_pose(self, name: str = "cube") -> NDArray[np.float64]:
        """``T_base_<name>``: a cube's pose in base (4x4, m)."""
        ...


@runtime_checkable
class SupportsPaper(Protocol):
    """A backend with paper sheets that records what the pen draws (the simulation)."""

    def add_paper(
        self, T_base_corner: ArrayLike, width_m: float, height_m: float, name: str = "paper"
    ) -> None:
        """Fix a sheet whose corner frame is ``T_base_corner`` (4x4, m, base frame)."""
        ...

    def pen_trace(self) -> PenTrace:
        """The pen-tip contacts with paper so far, in each sheet's corner frame."""
        ...


@runtime_checkable
class SupportsObstacles(Protocol):
    """A backend that places the planning scene's obstacles, so its contacts referee the
    planner (the simulation: ``robot_obstacle`` contacts)."""

    def add_obstacles(self, obstacles: Scene | Iterable[Obstacle]) -> None:
        """Add static boxes, spheres and cylinders given in the robot's ``base`` frame."""
        ...


#: The video cameras that frame the work (``--camera``; :class:`Framing`).
VIEWS = ("auto", "front", "side", "top", "iso")


@dataclass(frozen=True)
class Framing:
    """What a video must show: ``view`` (one of :data:`VIEWS`), ``points_base`` the task's
    points that must stay in the picture (pick, place, goal, paper corners; base frame, m,
    ``(N, 3)``), ``paths_base`` polylines drawn into the video as the plan (base, m, each
    ``(M, 3)``), ``goals_base`` goal frames drawn as axes (base, 4x4)."""

    view: str = "auto"
    points_base: tuple[tuple[float, float, float], ...] = ()
    paths_base: tuple[NDArray[np.float64], ...] = field(default=(), compare=False)
    goals_base: tuple[NDArray[np.float64], ...] = field(default=(), compare=False)

    @classmethod
    def of(cls, view: str, points: Any = (), paths: Any = (), goals: Any = ()) -> Framing:
        """A framing from array-likes: points ``(N, 3)``, polylines, 4x4 goal frames."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return cls(
            view=view,
            points_base=tuple((float(x), float(y), float(z)) for x, y, z in pts),
            paths_base=tuple(np.asarray(p, dtype=float).reshape(-1, 3) for p in paths),
            goals_base=tuple(np.asarray(T, dtype=float) for T in goals),
        )

    def __post_init__(self) -> None:
        if self.view not in VIEWS:
            raise InvalidInputError(
                f"unknown camera {self.view!r}; choose one of: {', '.join(VIEWS)}"
            )


@dataclass(frozen=True)
class Video:
    """How a video is recorded (:meth:`SupportsVideo.start_video`): ``fps`` frames per
    second of robot time, ``width`` x ``height`` pixels, from the scene camera ``camera``
    (``"overview"``, ``"top"``) or from one that frames what a :class:`Framing` names."""

    fps: float = 30.0
    width: int = 640
    height: int = 480
    camera: str | Framing = "overview"


@runtime_checkable
class SupportsVideo(Protocol):
    """A backend that renders its run to a video file (the simulation)."""

    def start_video(self, path: str | Path, video: Video | None = None) -> None:
        """Start recording an MP4 at ``path`` as ``video`` says (default :class:`Video`)."""
        ...

    def stop_video(self) -> Path | None:
        """Finish the video; its path, ``None`` if none was recording."""
        ...


@runtime_checkable
class SupportsTracking(Protocol):
    """A backend that logs commanded vs measured joints each period (the simulation)."""

    def tracking_log(self) -> TrackingLog:
        """Commanded vs measured joints and effort, one row per control period."""
        ...


@runtime_checkable
class SupportsPeriodHook(Protocol):
    """A backend that advances on its own (a gripper dwell) and calls ``period_hook`` once
    per control period meanwhile (the fault injector fires a due fault from it)."""

    period_hook: Callable[[], None] | None


@runtime_checkable
class RemoteRobot(Protocol):
    """A robot reached over the network with a hard speed cap (the RTDE backend)."""

    host: str
    #: The fraction of the joint speed limits the robot may use, in (0, 1].
    speed_fraction: float


def check_servo_target(
    model: URModel, q_target: ArrayLike, what: str = "servo target"
) -> NDArray[np.float64]:
    """``q_target`` as a new ``(6,)`` float array of finite joint angles (rad) inside
    ``model``'s limits: the check every backend's :meth:`Robot.servo` makes first.

    Raises :class:`~urctl.errors.InvalidInputError` (shape, NaN) or
    :class:`~urctl.errors.JointLimitError` (the first joint outside ``[q_min, q_max]``);
    ``what`` names the value in the message.
    """
    try:
        q = np.array(q_target, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be 6 joint angles (rad)") from None
    if q.shape != (6,):
        raise InvalidInputError(f"{what} must have shape (6,), got {q.shape}")
    lo, hi = model.q_min, model.q_max
    ok = (q >= lo) & (q <= hi)  # False for NaN too
    if not ok.all():
        if not np.isfinite(q).all():
            raise InvalidInputError(f"{what} contains NaN or infinity; nothing was sent")
        j = int(np.flatnonzero(~ok)[0])
        raise JointLimitError(j, float(q[j]), float(lo[j]), float(hi[j]), what=f"{what} position")
    return q
