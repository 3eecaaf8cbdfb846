"""Preview a plan on the simulator before it runs on a real robot, then ask to confirm.

:func:`preview_then_confirm` runs the same plan on a simulator started at the robot's
measured joints (MuJoCo when installed, else the kinematic backend), refuses a plan that
breaks a joint limit, streams faster than the robot's ``speed_fraction`` allows, collides
or fails, and then asks a person to confirm through the ``ask`` the CLI passes in (in
``RunOptions.ask``; ``--yes`` skips the question). Nothing is sent to the robot here.

It sits above the tasks: it builds simulator backends and judges what a task's run
returned (``success`` / ``converged``); the prompt itself belongs to the CLI.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import (
    NO_TOOL,
    SPEED_CHECK_SLACK,
    RemoteRobot,
    Robot,
    SupportsContacts,
    Tool,
)
from urctl.backends.wrappers import RobotWrapper
from urctl.errors import BackendError, InvalidInputError, PreviewRefused, SafetyError, UrctlError

__all__ = ["PreviewOptions", "PreviewRefused", "PreviewReport", "preview_then_confirm"]


@dataclass
class PreviewReport:
    """What the simulator preview measured (robot time s, speeds as fractions of the limits)."""

    backend: str
    duration_s: float
    steps: int
    max_joint_speed_ratio: float
    min_joint_limit_margin_rad: float
    collisions: int | None
    problems: list[str] = field(default_factory=list)
    confirmed: bool = False

    def summary(self) -> str:
        col = (
            "not checked (MuJoCo not installed)"
            if self.collisions is None
            else str(self.collisions)
        )
        return (
            f"preview on the {self.backend} backend: {self.duration_s:.2f} s of motion, "
            f"{self.steps} targets, max joint speed {self.max_joint_speed_ratio:.2f} x limit, "
            f"closest joint limit {self.min_joint_limit_margin_rad:.2f} rad, collisions {col}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "backend": self.backend,
            "duration_s": self.duration_s,
            "steps": self.steps,
            "max_joint_speed_ratio": self.max_joint_speed_ratio,
            "min_joint_limit_margin_rad": self.min_joint_limit_margin_rad,
            "collisions": self.collisions,
            "problems": list(self.problems),
            "confirmed": self.confirmed,
        }


class _PreviewWatch(RobotWrapper):
    """Wraps the preview backend: checks each streamed target against the joint limits and
    ``speed_fraction`` of the speed limits, and records the margins. The rest of the Robot
    protocol and the backend's optional capabilities (``add_cube``, ``add_paper``,
    ``collisions`` ...) are forwarded (:class:`~urctl.backends.wrappers.RobotWrapper`)."""

    def __init__(self, inner: Robot, speed_fraction: float) -> None:
        super().__init__(inner)
        self._frac = speed_fraction
        self.steps = 0
        self.max_ratio = 0.0
        self.min_margin = math.inf
        self.problems: list[str] = []
        self._q_prev = np.asarray(inner.q(), float).copy()

    def servo(self, q_target: NDArray[np.float64]) -> None:
        q = np.asarray(q_target, dtype=np.float64)
        m = self.model
        margin = float(np.min(np.minimum(q - m.q_min, m.q_max - q)))
        self.min_margin = min(self.min_margin, margin)
        if margin < 0 and len(self.problems) < 5:
            j = int(np.argmin(np.minimum(q - m.q_min, m.q_max - q)))
            self.problems.append(f"joint {j + 1} target {q[j]:.4g} rad is outside its limits")
        ratio = float(np.max(np.abs(q - self._q_prev) / (m.qd_max * self.control_period)))
        self.max_ratio = max(self.max_ratio, ratio)
        if ratio > self._frac * (1.0 + SPEED_CHECK_SLACK) + 1e-9 and len(self.problems) < 5:
            self.problems.append(
                f"a step at t={self.time:.3f} s needs {ratio:.2f} x the joint speed limit, over "
                f"the robot's speed fraction {self._frac:g}"
            )
        self._q_prev = q.copy()
        self.steps += 1
        self.inner.servo(q)


def _preview_backend(robot: Robot, tool: Tool, backend: str | None) -> Robot:
    import importlib.util

    q0 = np.asarray(robot.q(), dtype=np.float64)
    rate = 1.0 / float(robot.control_period)
    name = backend or ("sim" if importlib.util.find_spec("mujoco") is not None else "kinematic")
    if name == "sim":
        from urctl.backends.sim import SimRobot

        return SimRobot(robot.model, tool=tool, q0=q0, control_rate_hz=rate)
    if name == "kinematic":
        from urctl.backends.kinematic import KinematicRobot

        return KinematicRobot(robot.model, q0=q0, control_rate_hz=rate, tool=tool)
    raise InvalidInputError(f"preview backend must be 'sim' or 'kinematic', got {name!r}")


def _default_judge(result: Any) -> str | None:
    for attr in ("success", "converged"):
        if getattr(result, attr, None) is False:
            return str(getattr(result, "message", "") or f"the run did not report {attr}")
    return None


@dataclass(frozen=True)
class PreviewOptions:
    """How :func:`preview_then_confirm` previews and asks.

    Attributes:
        tool: tool mounted in the preview.
        yes: skip the question (``--yes``); the preview itself still runs and can refuse.
        setup: called with the preview backend before ``run`` (e.g. ``add_paper``).
        judge: ``result -> reason or None``; default: refuse when ``result.success`` or
            ``result.converged`` is ``False``.
        backend: ``"sim"`` or ``"kinematic"``; default MuJoCo when installed (collisions are
            only checked there).
        ask: asks a person the question and returns the answer (the CLI passes
            :func:`input` when stdin is a terminal); ``None`` when nobody can answer, so
            the run needs ``yes``.
        stream: where the summary goes (default stderr).
    """

    tool: Tool = NO_TOOL
    yes: bool = False
    setup: Callable[[Any], None] | None = None
    judge: Callable[[Any], str | None] | None = None
    backend: str | None = None
    ask: Callable[[str], str] | None = None
    stream: TextIO | None = None


def preview_then_confirm(
    run: Callable[[Robot], Any], robot: Robot, options: PreviewOptions | None = None
) -> PreviewReport:
    """Run ``run`` (the same plan the robot will run) on a simulator started at the robot's
    measured joints, refuse when it breaks a limit, collides or fails, then ask.

    Args:
        run: runs the whole job on the backend it is given (e.g. a closure calling
            ``Controller(r, ...).move_to(...)``, ``run_pick_place(r, ...)`` or
            ``run_drawing(r, ...)``); its result goes to ``judge``.
        robot: the connected real robot (:class:`~urctl.backends.rtde.RtdeRobot`): its model,
            control period, measured joints and ``speed_fraction`` (the preview's speed cap)
            are used; nothing is sent to it.
        options: the tool, the question, the setup and the judge
            (:class:`PreviewOptions`; default: no tool, nobody to ask).

    Returns the :class:`PreviewReport` when the run may go ahead. Raises
    :class:`PreviewRefused` (exit code 1) otherwise, with the reasons in one line.
    """
    opt = options or PreviewOptions()
    out = sys.stderr if opt.stream is None else opt.stream
    frac = float(robot.speed_fraction) if isinstance(robot, RemoteRobot) else 1.0
    sim = _preview_backend(robot, opt.tool, opt.backend)
    try:
        if opt.setup is not None:
            opt.setup(sim)
        report = _try_on(sim, run, frac, opt.judge or _default_judge)
    finally:
        sim.close()
    host = robot.host if isinstance(robot, RemoteRobot) else "the robot"
    if report.problems:
        raise PreviewRefused(
            f"the simulator preview refused the run, nothing was sent to the robot at {host}: "
            + "; ".join(report.problems)
        )
    out.write(report.summary() + "\n")
    if not opt.yes:
        _confirm(opt.ask, host, frac)
    report.confirmed = True
    return report


def _try_on(
    sim: Robot, run: Callable[[Robot], Any], frac: float, judge: Callable[[Any], str | None]
) -> PreviewReport:
    """Run ``run`` on the simulator ``sim`` under :class:`_PreviewWatch`; the report lists
    every problem found (an error of the run, a limit broken, a failed result, a collision)."""
    watch = _PreviewWatch(sim, frac)
    problems: list[str] = []
    t0 = watch.time
    result: Any = None
    try:
        result = run(watch)
    except NotImplementedError as exc:
        problems.append(f"the preview could not run: {exc}")
    except (SafetyError, InvalidInputError, BackendError) as exc:
        problems.append(str(exc))
    except Exception as exc:
        if not isinstance(exc, UrctlError):
            raise
        problems.append(str(exc))
    problems.extend(watch.problems)
    if result is not None:
        why = judge(result)
        if why:
            problems.append(why)
    collisions: int | None = None
    if isinstance(sim, SupportsContacts):
        c = sim.collisions()
        collisions = int(c.get("total", 0)) if sim.name == "sim" else None
        if collisions:
            detail = ", ".join(f"{k} {v}" for k, v in c.items() if k != "total" and v)
            problems.append(f"the arm collides in the simulation ({detail} control periods)")
    return PreviewReport(
        backend=str(sim.name),
        duration_s=watch.time - t0,
        steps=watch.steps,
        max_joint_speed_ratio=watch.max_ratio,
        min_joint_limit_margin_rad=watch.min_margin if watch.steps else math.nan,
        collisions=collisions,
        problems=problems,
    )


def _confirm(ask: Callable[[str], str] | None, host: str, frac: float) -> None:
    """Ask a person to confirm the run (:class:`PreviewRefused` unless they answer yes)."""
    if ask is None:
        raise PreviewRefused(
            "the preview passed but there is nobody to confirm (stdin is not a terminal); "
            "rerun with --yes to run on the robot without the question"
        )
    try:
        answer = ask(f"Run this on the robot at {host} (speed fraction {frac:g})? [y/N] ")
    except EOFError:
        answer = ""
    if answer.strip().lower() not in ("y", "yes"):
        raise PreviewRefused(f"not confirmed; nothing was sent to the robot at {host}")
