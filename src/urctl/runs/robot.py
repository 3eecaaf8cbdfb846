"""The robot of a run: built from :class:`~urctl.runs.options.RunOptions`, and what is read
from it at the end (tracking, final state, a fault that never fired)."""

from __future__ import annotations

import dataclasses
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urctl.backends import make_backend
from urctl.backends.base import NO_TOOL, Robot, SupportsObstacles, SupportsTracking, Tool
from urctl.backends.faults import FaultInjectingRobot, parse_inject
from urctl.errors import UrctlError
from urctl.models import URModel
from urctl.runs.options import RunOptions
from urctl.se3 import pose_to_vector

if TYPE_CHECKING:
    from urctl.collision import Scene

__all__ = [
    "add_obstacles",
    "final_state",
    "make_robot",
    "read_robot_joints",
    "tracking_summary",
    "warn_unfired_fault",
]


def make_robot(
    opts: RunOptions, model: URModel, q0: NDArray[np.float64], tool: Tool, **extra: Any
) -> Robot:
    """The backend ``opts.backend`` at joint angles ``q0`` (rad; the real robot starts where
    it is) with ``tool``; with ``opts.inject`` wrapped in the fault injector."""
    if opts.backend == "rtde":
        return make_backend(  # type: ignore[no-any-return]
            "rtde",
            model,
            host=opts.host,
            tool=tool,
            speed_fraction=opts.speed_fraction,
            gripper_output=opts.gripper_output,
            **extra,
        )
    robot = make_backend(opts.backend, model, q0=q0, tool=tool, **extra)
    if opts.inject:
        return FaultInjectingRobot(robot, parse_inject(opts.inject))
    return robot  # type: ignore[no-any-return]


def read_robot_joints(opts: RunOptions, model: URModel) -> NDArray[np.float64]:
    """The real robot's joint angles (rad), read over RTDE and disconnected again (a dry
    run for ``--backend rtde`` starts where the robot is). Nothing moves."""
    robot = make_robot(opts, model, model.home, NO_TOOL)
    try:
        return np.asarray(robot.q(), dtype=np.float64)
    finally:
        robot.close()


def add_obstacles(robot: Any, scene: Scene | None) -> None:
    """Put the scene's obstacles (MuJoCo referees the planner) and its named cameras into a
    simulated backend; both are given in base, so the scene takes the robot's placement."""
    if scene is None or not isinstance(robot, SupportsObstacles):
        return
    if scene.obstacles or scene.cameras:
        T = getattr(robot, "T_world_base", scene.T_world_base)
        robot.add_obstacles(dataclasses.replace(scene, T_world_base=T))


def tracking_summary(robot: Any) -> dict[str, Any] | None:
    """Joint tracking error and effort of a simulated run (None on other backends)."""
    if not isinstance(robot, SupportsTracking):
        return None
    log = robot.tracking_log()
    if len(log) == 0:
        return None
    err = np.abs(log.error)
    eff = np.abs(log.effort)
    return {
        "periods": len(log),
        "max_joint_error_rad": float(err.max()),
        "rms_joint_error_rad": float(np.sqrt(np.mean(err * err))),
        "max_effort_nm": [float(x) for x in eff.max(axis=0)],
    }


def warn_unfired_fault(robot: Any) -> None:
    """Tell the user (stderr) when an injected fault was scheduled after the run ended."""
    if isinstance(robot, FaultInjectingRobot) and robot.faulted_at is None:
        spec = robot.spec
        when = f"step {spec.at_step}" if spec.at_step is not None else f"{spec.at_time_s:g} s"
        sys.stderr.write(
            f"urctl: warning: --inject {spec.kind.cli_name} at {when} never fired: the run "
            f"ended first (at {robot.time:.3f} s, step {robot.steps})\n"
        )


def final_state(robot: Any) -> dict[str, Any]:
    """``final_q`` (rad) and ``final_tcp_pose`` (UR pose vector, m and rad, of the tool's
    TCP) of ``robot`` as lists; None where the robot cannot tell (e.g. after it
    disconnected)."""
    out: dict[str, Any] = {"final_q": None, "final_tcp_pose": None}
    try:
        out["final_q"] = [float(v) for v in robot.q()]
        out["final_tcp_pose"] = [float(v) for v in pose_to_vector(robot.tcp_pose())]
    except (UrctlError, RuntimeError, OSError, ValueError):  # faulted or disconnected: null
        pass
    return out
