"""What a move returns: its per-step log and its result (errors, limits, clearances, timing)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import Robot
from urctl.errors import RobotFaultError, UrctlError

Array = NDArray[np.float64]

__all__ = ["EventCallback", "MoveLog", "MoveResult", "fault_report", "merge_results"]

#: ``on_event(kind, data)``: what a task run tells its caller while it runs.
EventCallback = Callable[[str, dict[str, Any]], None]


@dataclass
class MoveLog:
    """Per-step samples of one move (robot time in s, joints in rad, errors in m / metric)."""

    t: list[float] = field(default_factory=list)
    q_cmd: list[Array] = field(default_factory=list)
    q_meas: list[Array] = field(default_factory=list)
    position_error: list[float] = field(default_factory=list)
    rotation_error: list[float] = field(default_factory=list)

    def arrays(self) -> dict[str, Array]:
        return {
            "t": np.asarray(self.t),
            "q_cmd": np.asarray(self.q_cmd).reshape(-1, 6),
            "q_meas": np.asarray(self.q_meas).reshape(-1, 6),
            "position_error": np.asarray(self.position_error),
            "rotation_error": np.asarray(self.rotation_error),
        }


@dataclass
class MoveResult:
    """Outcome of one move. Errors use docs/design.md metrics at the last measured pose."""

    name: str
    method: str
    converged: bool
    position_error_m: float
    rotation_error: float
    duration_s: float
    steps: int
    max_joint_speed_ratio: float
    min_table_clearance_m: float
    min_manipulability: float
    min_singularity: float
    wall_time_s: float
    message: str = ""
    log: MoveLog = field(default_factory=MoveLog, repr=False)
    #: Largest TCP distance (m) from the moving goal while a path was being followed.
    max_tracking_error_m: float = 0.0
    #: True when the gross motion followed a planned collision-free joint path.
    planned: bool = False
    #: Wall time the planner took (s), and the planned path's joint-space length (rad).
    plan_time_s: float = 0.0
    path_length_rad: float = 0.0
    #: Smallest robot-to-anything distance (m) over the executed (measured) motion: self,
    #: table and obstacles, from the capsule model (nan without one). Parts that may touch
    #: the table (finger tips, a held cube) count from their 1 mm allowance, so a negative
    #: value always means a contact the model does not allow.
    min_clearance_m: float = float("nan")
    #: True when the move stopped because its law kept running into a safety margin.
    stalled: bool = False
    #: The two parts at ``min_clearance_m`` (e.g. ``("wrist_3_link", "the table")``).
    closest_pair: tuple[str, str] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "method": self.method,
            "converged": self.converged,
            "position_error_m": self.position_error_m,
            "rotation_error": self.rotation_error,
            "duration_s": self.duration_s,
            "steps": self.steps,
            "max_joint_speed_ratio": self.max_joint_speed_ratio,
            "min_table_clearance_m": self.min_table_clearance_m,
            "min_manipulability": self.min_manipulability,
            "min_singularity": self.min_singularity,
            "wall_time_s": self.wall_time_s,
            "message": self.message,
            "max_tracking_error_m": self.max_tracking_error_m,
            "planned": self.planned,
            "plan_time_s": self.plan_time_s,
            "path_length_rad": self.path_length_rad,
            "min_clearance_m": self.min_clearance_m,
            "closest_pair": None if self.closest_pair is None else list(self.closest_pair),
        }


def merge_results(a: MoveResult, b: MoveResult) -> MoveResult:
    """One result for two consecutive parts of a move (``b`` ends it)."""
    log = MoveLog(
        a.log.t + b.log.t,
        a.log.q_cmd + b.log.q_cmd,
        a.log.q_meas + b.log.q_meas,
        a.log.position_error + b.log.position_error,
        a.log.rotation_error + b.log.rotation_error,
    )
    return dataclasses.replace(
        b,
        duration_s=a.duration_s + b.duration_s,
        steps=a.steps + b.steps,
        max_joint_speed_ratio=max(a.max_joint_speed_ratio, b.max_joint_speed_ratio),
        min_table_clearance_m=min(a.min_table_clearance_m, b.min_table_clearance_m),
        min_manipulability=min(a.min_manipulability, b.min_manipulability),
        min_singularity=min(a.min_singularity, b.min_singularity),
        wall_time_s=a.wall_time_s + b.wall_time_s,
        log=log,
        max_tracking_error_m=max(a.max_tracking_error_m, b.max_tracking_error_m),
        min_clearance_m=float(np.fmin(a.min_clearance_m, b.min_clearance_m)),
        closest_pair=a.closest_pair if a.min_clearance_m < b.min_clearance_m else b.closest_pair,
    )


def fault_report(
    exc: UrctlError, robot: Robot, on_event: EventCallback | None
) -> dict[str, Any] | None:
    """The ``fault`` entry of a task run's report for the error that ended it: kind, robot
    time (s) and message of a :class:`~urctl.errors.RobotFaultError`, also told to
    ``on_event`` as a ``fault`` event; ``None`` for any other error."""
    if not isinstance(exc, RobotFaultError):
        return None
    if on_event:
        on_event("fault", {"t": robot.time, "fault": exc.kind, "message": str(exc)})
    return {"kind": exc.kind, "time_s": exc.time_s, "message": str(exc)}
