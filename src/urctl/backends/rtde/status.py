"""What the robot's state says about faults: UR's robot and safety modes, a stalled or stale
stream, and the advice that completes every fault message.

Pure reading: :func:`read_fault` looks at ur_rtde's cached RTDE data (no round trip) and
:class:`StallWatch` counts control periods; both return a :class:`Fault` (or ``None``) and
the backend decides what to do with it (stop the arm, record the event, raise).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from urctl.errors import FaultKind

__all__ = [
    "FROZEN_Q_RAD",
    "ROBOT_MODE_RUNNING",
    "Fault",
    "StallWatch",
    "fault_advice",
    "read_fault",
    "receive_program_running",
]

#: UR robot mode "running" (power on, brakes released): the only mode we move in.
ROBOT_MODE_RUNNING = 7
_ROBOT_MODES = {
    -1: "no controller",
    0: "disconnected",
    1: "confirm safety",
    2: "booting",
    3: "power off",
    4: "power on",
    5: "idle (brakes engaged)",
    6: "backdrive",
    7: "running",
    8: "updating firmware",
}
#: UR safety modes that stop the arm: code -> (fault kind, what the pendant calls it).
_STOP_SAFETY_MODES = {
    3: (FaultKind.PROTECTIVE_STOP, "PROTECTIVE_STOP"),
    4: (FaultKind.SAFETY_FAULT, "RECOVERY"),
    5: (FaultKind.SAFEGUARD_STOP, "SAFEGUARD_STOP"),
    6: (FaultKind.EMERGENCY_STOP, "SYSTEM_EMERGENCY_STOP"),
    7: (FaultKind.EMERGENCY_STOP, "ROBOT_EMERGENCY_STOP"),
    8: (FaultKind.SAFETY_FAULT, "VIOLATION"),
    9: (FaultKind.SAFETY_FAULT, "FAULT"),
    12: (FaultKind.SAFEGUARD_STOP, "AUTOMATIC_MODE_SAFEGUARD_STOP"),
    13: (FaultKind.SAFEGUARD_STOP, "SYSTEM_THREE_POSITION_ENABLING_STOP"),
}

#: What each fault means and what to check (the second half of every fault message); keyed
#: by the fault's kind or a finer cause (``stream_gap``: a stall on the client's side).
_FAULT_ADVICE: dict[str, str] = {
    FaultKind.PROTECTIVE_STOP: (
        "the robot made a protective stop (a collision, or a joint force/speed limit was "
        "hit); check the pendant's log for the cause, clear the path, unlock the protective "
        "stop on the pendant and rerun"
    ),
    FaultKind.EMERGENCY_STOP: (
        "an emergency stop was pressed; release the e-stop button, reset the robot on the "
        "pendant (power on, release the brakes) and rerun"
    ),
    FaultKind.SAFEGUARD_STOP: (
        "a safeguard stop is active (a safety input, e.g. a light curtain or door switch, "
        "stopped the arm); clear the safeguard and rerun"
    ),
    FaultKind.SAFETY_FAULT: (
        "the safety system reports a violation or fault; read the pendant's log, restart "
        "the safety system from the pendant and rerun"
    ),
    FaultKind.DISCONNECT: (
        "the RTDE connection to the robot was lost; check the network cable and switch, "
        "that the controller is still on and that no other client took over the connection"
    ),
    FaultKind.STALL: (
        "the robot did not follow the servo stream; check the speed slider on the pendant "
        "(100 %), that the robot is in Remote Control and that no other program moves the arm"
    ),
    FaultKind.PROGRAM_STOPPED: (
        "the ur_rtde control script is not running on the controller any more (stopped from "
        "the pendant, or replaced by another program); check the pendant, then rerun"
    ),
    "speed_slider": (
        "the speed slider on the pendant is below 100 %, so the arm does not follow the "
        "planned timing; set it to 100 % and rerun"
    ),
    "remote_control": (
        "the robot was switched out of Remote Control on the pendant, which stops external "
        "programs; switch back to Remote Control and rerun"
    ),
    "stream_gap": (
        "the client did not send servo targets in time; close other heavy programs, do not "
        "run the robot from a loaded or sleeping machine, and rerun"
    ),
    FaultKind.NOT_RUNNING: (
        "the robot is not in RUNNING mode; power it on and release the brakes on the pendant"
    ),
    FaultKind.COMMAND_REJECTED: (
        "ur_rtde refused the command's arguments (a value outside its documented range) and "
        "the arm was stopped; check the backend options (lookahead time, gain, gripper "
        "output, speed) and report the message if they are within range"
    ),
}

#: What ur_rtde's pybind11 bindings raise for a lost or broken link: ``RuntimeError`` for
#: ``std::runtime_error``, ``std::logic_error`` and ``boost``/``std::system_error``, and the
#: ``OSError`` family (``ConnectionError``, ``TimeoutError``) of a dropped socket.
LINK_ERRORS: tuple[type[Exception], ...] = (RuntimeError, OSError)
#: What they raise for arguments they refuse: ``ValueError`` for ``std::range_error`` and
#: ``std::invalid_argument`` (ur_rtde's range checks of speed, acceleration, lookahead time,
#: gain, I/O ids) and ``TypeError`` for arguments pybind11 cannot convert.
REJECTED_ERRORS: tuple[type[Exception], ...] = (ValueError, TypeError)


class Fault(NamedTuple):
    """A fault found in the robot's state: its ``kind``, what was seen (``detail``) and,
    when finer than the kind, the key of the advice to give (``stream_gap``)."""

    kind: FaultKind
    detail: str
    advice: str | None = None


def fault_advice(kind: FaultKind, advice: str | None = None) -> str:
    """What the fault means and what to check: the second half of every fault message."""
    return _FAULT_ADVICE.get(advice or kind, "check the pendant")


def read_fault(ctrl: Any, rcv: Any) -> Fault | None:
    """The fault the robot's cached state shows (ur_rtde's control and receive interfaces),
    checked in this order: connection, emergency stop, protective stop, safety mode, robot
    mode, control script; ``None`` when the robot is fine."""
    try:
        if not (bool(ctrl.isConnected()) and bool(rcv.isConnected())):
            return Fault(FaultKind.DISCONNECT, "isConnected() is false")
        if rcv.isEmergencyStopped():
            return Fault(FaultKind.EMERGENCY_STOP, "emergency stop (isEmergencyStopped)")
        if rcv.isProtectiveStopped():
            return Fault(FaultKind.PROTECTIVE_STOP, "protective stop (isProtectiveStopped)")
        mode = int(rcv.getSafetyMode())
        if mode in _STOP_SAFETY_MODES:
            kind, label = _STOP_SAFETY_MODES[mode]
            return Fault(kind, f"safety mode {label}")
        rmode = int(rcv.getRobotMode())
        if rmode != ROBOT_MODE_RUNNING:
            return Fault(
                FaultKind.NOT_RUNNING,
                f"robot mode {_ROBOT_MODES.get(rmode, rmode)} (not running)",
            )
        if not ctrl.isProgramRunning():
            return Fault(FaultKind.PROGRAM_STOPPED, "isProgramRunning() is false")
    except Exception as exc:  # whatever ur_rtde raises while reading its cached state
        text = " ".join(str(exc).split()) or type(exc).__name__
        return Fault(FaultKind.DISCONNECT, f"reading the robot state failed: {text}")
    return None


#: robot_status_bits bit 1: a program is running (UR's RTDE guide; ur_rtde's
#: ``ROBOT_STATUS_PROGRAM_RUNNING``, read by the control interface's isProgramRunning).
PROGRAM_RUNNING_BIT = 1 << 1


def receive_program_running(rcv: Any) -> bool | None:
    """Whether the receive interface's own RTDE data shows a program running
    (``getRobotStatus``, robot_status_bits bit 1); ``None`` when it has no such reading
    (an older library, a stand-in). The same packet carries the timestamp the fault check
    reads, so a stopped program found here is dated on the receive stream's clock; the
    control interface's ``isProgramRunning`` reads its own, separate stream, which can
    lag by a few ms on a busy client."""
    fn = getattr(rcv, "getRobotStatus", None)
    if fn is None:
        return None
    try:
        bits = fn()
    except Exception:  # the check's other reads report a broken link
        return None
    if not isinstance(bits, int):
        return None
    return bool(bits & PROGRAM_RUNNING_BIT)


#: The measured joints count as frozen when no joint changed by more than this (rad).
FROZEN_Q_RAD = 1e-9


class StallWatch:
    """Counts consecutive control periods in which the measured joints stayed frozen while
    commanded to move (a stalled stream) or the robot's timestamp did not advance (stale
    data: the connection is gone); ``stall_periods`` of either is a fault."""

    def __init__(
        self,
        q_act: NDArray[np.float64],
        timestamp: float | None,
        stall_periods: int,
        control_period: float,
    ) -> None:
        self.stall_periods = stall_periods
        self.control_period = control_period
        self.frozen = 0
        self.stale = 0
        self._q_prev = np.array(q_act, dtype=np.float64)
        self._ts_prev = timestamp

    def reset(self, q_act: NDArray[np.float64]) -> None:
        """Start counting frozen periods again from ``q_act`` (after a joint move)."""
        self._q_prev = np.array(q_act, dtype=np.float64)
        self.frozen = 0

    def update(
        self, q_act: NDArray[np.float64], timestamp: float | None, commanded_moving: bool
    ) -> Fault | None:
        """Count one period with the measured joints ``q_act`` (rad) and the robot's
        ``timestamp`` (s, ``None`` when not available)."""
        frozen = float(np.max(np.abs(q_act - self._q_prev))) <= FROZEN_Q_RAD
        self._q_prev = q_act
        self.frozen = self.frozen + 1 if (frozen and commanded_moving) else 0
        if timestamp is not None and self._ts_prev is not None:
            self.stale = self.stale + 1 if timestamp == self._ts_prev else 0
        self._ts_prev = timestamp
        if self.stale >= self.stall_periods:
            return Fault(
                FaultKind.DISCONNECT,
                f"no fresh data from the robot for {self.stale} control periods "
                f"({self.stale * self.control_period * 1000:.0f} ms; getTimestamp stopped)",
            )
        if self.frozen >= self.stall_periods:
            return Fault(
                FaultKind.STALL,
                f"the measured joints did not change for {self.frozen} control periods "
                f"({self.frozen * self.control_period * 1000:.0f} ms) while commanded to move",
            )
        return None
