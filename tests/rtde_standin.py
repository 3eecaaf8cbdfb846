"""An in-process stand-in for a UR controller reached through ur_rtde.

No physical robot (and no URSim) is attached to this machine. The classes below mirror the
names, signatures and return types of ur_rtde 1.6 (``rtde_control.RTDEControlInterface``,
``rtde_receive.RTDEReceiveInterface``, ``rtde_io.RTDEIOInterface``) for the calls urctl
makes, so :class:`urctl.backends.rtde.RtdeRobot` runs unchanged against them.

The simulated controller (:class:`StandinController`):

- keeps a virtual clock: ``initPeriod()`` returns it as a ``timedelta`` and
  ``waitPeriod(t_start)`` advances it to ``t_start + period`` (no sleeping, so tests run
  fast); the period is 2 ms for an e-Series controller and 8 ms for CB3 (``getStepTime``);
- integrates joint motion ideally: a ``servoJ`` target is reached at the end of its period;
  an asynchronous ``moveJ`` follows a trapezoidal profile of its speed and acceleration;
- records every command (``servoJ``, ``servoStop``, ``moveJ``, ``stopJ``, ``setTcp``, ...)
  with the virtual time and its arguments in :attr:`StandinController.log`, and every
  breach of ur_rtde's rules in :attr:`StandinController.violations` (a target outside
  +-2 pi, lookahead outside 0.03-0.2 s, gain outside 100-2000, ``moveJ`` while a servo
  stream is active, a command after a fault);
- injects faults with :meth:`StandinController.inject`: ``protective_stop``,
  ``emergency_stop``, ``disconnect``, ``stale`` (the receive data freezes while the
  connection still looks up), ``stall`` (the arm stops following), ``overrun``
  (the client's loop is late) and ``program_stopped``, after a given number of calls of a
  given command;
- raises from any call with :meth:`StandinController.raise_on` (the exception types ur_rtde's
  pybind11 bindings raise: ``RuntimeError`` for ``std::runtime_error``/``logic_error``/
  ``system_error``, ``ValueError`` for ``std::range_error``/``invalid_argument``, and the
  ``OSError`` family of a dropped socket);
- fails to connect like ur_rtde (``refuse=True``: ``RuntimeError("Error: Could not connect
  to: HOST at 30004, verify the IP")``; ``remote_control=False``: ``RuntimeError("ur_rtde:
  Please enable remote control on the robot!")``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

import numpy as np

from urctl import se3
from urctl.backends.rtde import RtdeInterfaces
from urctl.kinematics.fk import fk
from urctl.models import model as get_model

HOME = [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]
#: ur_rtde's documented servoJ ranges.
LOOKAHEAD_RANGE = (0.03, 0.2)
GAIN_RANGE = (100.0, 2000.0)
#: Commands (as opposed to state reads) recorded in the log.
COMMANDS = {
    "servoJ",
    "servoStop",
    "moveJ",
    "stopJ",
    "stopScript",
    "setTcp",
    "teachMode",
    "endTeachMode",
    "setStandardDigitalOut",
    "speedJ",
    "moveL",
    "servoL",
}
MOTION = {"servoJ", "moveJ", "speedJ", "moveL", "servoL"}
#: Faults the client can see in the state it reads right away; a motion command after one
#: of them is a violation. (``stall``/``stale`` show only over several periods.)
IMMEDIATE = {"protective_stop", "emergency_stop", "disconnect", "program_stopped"}
#: ur_rtde 1.6's argument ranges (rtde_control_interface.h), checked as the library does
#: (``verifyValueIsWithin`` throws ``std::range_error``, ``ValueError`` in Python).
UR_JOINT_VELOCITY_MAX = 3.14
UR_JOINT_ACCELERATION_MAX = 40.0
FAULT_KINDS = (
    "speed_slider",
    "protective_stop",
    "emergency_stop",
    "disconnect",
    "stale",
    "stall",
    "overrun",
    "program_stopped",
)


@dataclass
class Call:
    """One command received: virtual controller time (s), interface, name, arguments."""

    t: float
    iface: str
    name: str
    args: tuple[Any, ...]


@dataclass
class _Injection:
    kind: str
    after: str
    count: int
    seconds: float = 0.0
    done: bool = False


@dataclass
class _MoveJ:
    q0: np.ndarray
    q1: np.ndarray
    v: float
    a: float
    t0: float
    duration: float


class _AsyncStatus:
    """Mirrors ``rtde_control.AsyncOperationStatus`` (only what urctl reads)."""

    def __init__(self, running: bool, progress: int) -> None:
        self._running = running
        self._progress = progress

    def isAsyncOperationRunning(self) -> bool:
        return self._running

    def progress(self) -> int:
        return self._progress


@dataclass
class StandinController:
    """The simulated UR controller the three interfaces talk to (see the module docstring).

    Args:
        model: urctl model name used for ``getActualTCPPose`` (forward kinematics).
        series: ``"e"`` (500 Hz) or ``"cb3"`` (125 Hz).
        q0: start joints (rad).
        refuse: constructors raise ur_rtde's "could not connect" error.
        remote_control: when False the control interface raises ur_rtde's remote-control error.
        version: the controller software version the interfaces report (default 5.12 for
            ``series="e"``, 3.15 for ``"cb3"``).
    """

    model: str = "ur5e"
    series: str = "e"
    q0: list[float] = field(default_factory=lambda: list(HOME))
    refuse: bool = False
    remote_control: bool = True
    log: list[Call] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    reads: dict[str, int] = field(default_factory=dict)
    version: tuple[int, int, int, int] | None = None

    def __post_init__(self) -> None:
        self.period = 0.002 if self.series == "e" else 0.008
        if self.version is None:
            self.version = (5, 12, 0, 0) if self.series == "e" else (3, 15, 7, 0)
        self.speed_slider = 1.0
        self.hooks: dict[str, Any] = {}
        self.step_time_calls = 0
        self.t = 0.0
        self.q = np.array(self.q0, dtype=float)
        self.qd = np.zeros(6)
        self.tcp = np.zeros(6)
        self.servo_target: np.ndarray | None = None
        self.servoing = False
        self.movej: _MoveJ | None = None
        self.async_running = False
        self.connected = True
        self.stale = False
        self.program_running = True
        self.safety_mode = 1
        self.robot_mode = 7
        self.protective = False
        self.emergency = False
        self.following = True
        self.teach = False
        self.outputs: dict[int, bool] = {}
        self.counts: dict[str, int] = {}
        self.injections: list[_Injection] = []
        self.raises: list[tuple[str, int, BaseException]] = []
        #: len(log) at each raise_on exception (the commands before it were received).
        self.raised_at: list[int] = []
        self.fault_time: float | None = None
        self.fault_kind: str | None = None
        self.fault_log_index: int | None = None
        self.frequencies: list[float] = []
        self.hand_q: np.ndarray | None = None
        self._extra_delay = 0.0
        self._m = get_model(self.model)

    # -- test controls ------------------------------------------------------------------------
    def inject(
        self, kind: str, *, after: str = "servoJ", count: int = 1, seconds: float = 0.1
    ) -> None:
        """Make ``kind`` happen right after the ``count``-th call of ``after``.

        ``overrun`` delays the virtual clock by ``seconds`` after that call's period.
        """
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {kind!r}; one of {FAULT_KINDS}")
        self.injections.append(_Injection(kind, after, int(count), float(seconds)))

    def raise_on(self, name: str, exc: BaseException, *, count: int = 1) -> None:
        """Make the ``count``-th call of ``name`` (a command or a state read) raise ``exc``
        before it has any effect, as ur_rtde does when its C++ side throws."""
        self.raises.append((name, int(count), exc))

    def interfaces(self) -> RtdeInterfaces:
        """Factories with ur_rtde's constructor signatures, bound to this controller."""
        ctl = self

        class RTDEControlInterface(_Control):
            _ctl = ctl

        class RTDEReceiveInterface(_Receive):
            _ctl = ctl

        class RTDEIOInterface(_IO):
            _ctl = ctl

        def version(host: str) -> tuple[int, ...]:
            assert ctl.version is not None
            return tuple(ctl.version)

        return RtdeInterfaces(RTDEControlInterface, RTDEReceiveInterface, RTDEIOInterface, version)

    def move_by_hand(self, q: list[float]) -> None:
        """Freedrive: put the arm at ``q`` (rad), as a person would (only in teach mode)."""
        if not self.teach:
            raise RuntimeError("the stand-in is not in teach mode")
        self.q = np.array(q, dtype=float)

    def commands(self, names: set[str] | None = None) -> list[str]:
        """Names of the commands received, in order (optionally only ``names``)."""
        return [c.name for c in self.log if names is None or c.name in names]

    def motion_after_fault(self) -> list[Call]:
        """Motion commands received after the fault (servoStop/stopJ are not motion)."""
        if self.fault_log_index is None:
            return []
        return [c for c in self.log[self.fault_log_index :] if c.name in MOTION]

    # -- internals ------------------------------------------------------------------------------
    def on_call(self, name: str, fn: Any) -> None:
        """Run ``fn()`` at the start of every call of ``name`` (before it acts): a real
        sleep for a command that blocks in the library, a write to fd 2 for what the
        library prints."""
        self.hooks[name] = fn

    def _record(self, iface: str, name: str, args: tuple[Any, ...]) -> None:
        hook = self.hooks.get(name)
        if hook is not None:
            hook()
        n = self.counts.get(name, 0) + 1
        for i, (after, count, exc) in enumerate(self.raises):
            if after == name and n == count:
                # Raised before anything is sent or read (ur_rtde checks its arguments and
                # the link first): the call is counted but neither logged nor acted on.
                del self.raises[i]
                self.counts[name] = n
                self.raised_at.append(len(self.log))
                raise exc
        if name in COMMANDS:
            self.log.append(Call(self.t, iface, name, args))
            if name in MOTION and self.fault_kind in IMMEDIATE:
                self.violations.append(
                    f"{name} at t={self.t:.4f} after the {self.fault_kind} fault"
                )
        else:
            self.reads[name] = self.reads.get(name, 0) + 1
        self.counts[name] = self.counts.get(name, 0) + 1
        for inj in self.injections:
            if not inj.done and inj.after == name and self.counts[name] >= inj.count:
                inj.done = True
                self._trigger(inj)

    def _trigger(self, inj: _Injection) -> None:
        k = inj.kind
        if k == "overrun":
            self._extra_delay += inj.seconds
            return
        self.fault_time = self.t
        self.fault_kind = k
        self.fault_log_index = len(self.log)
        if k == "protective_stop":
            self.protective = True
            self.safety_mode = 3
            self.program_running = False
        elif k == "emergency_stop":
            self.emergency = True
            self.safety_mode = 7
            self.program_running = False
        elif k == "disconnect":
            self.connected = False
        elif k == "stale":
            self.stale = True
        elif k == "stall":
            self.following = False
        elif k == "program_stopped":
            self.program_running = False
        elif k == "speed_slider":
            self.speed_slider = 0.5
        self._halt()

    def _halt(self) -> None:
        if self.protective or self.emergency:
            self.servoing = False
            self.servo_target = None
            self.movej = None
            self.async_running = False
            self.qd = np.zeros(6)

    def _advance(self, t_new: float) -> None:
        """Integrate ideal motion from ``self.t`` to ``t_new``."""
        if t_new <= self.t:
            return
        dt = t_new - self.t
        stopped = self.protective or self.emergency or not self.following or self.teach
        q_old = self.q.copy()
        if not stopped and self.connected:
            if self.movej is not None:
                self.q = self._movej_q(t_new)
                if t_new >= self.movej.t0 + self.movej.duration:
                    self.q = self.movej.q1.copy()
                    self.movej = None
                    self.async_running = False
            elif self.servoing and self.servo_target is not None:
                self.q = self.servo_target.copy()
        self.qd = (self.q - q_old) / dt
        self.t = t_new  # the clock runs on; after a disconnect the receive data is frozen

    def _movej_q(self, t: float) -> np.ndarray:
        mj = self.movej
        assert mj is not None
        d = mj.q1 - mj.q0
        dist = float(np.max(np.abs(d)))
        if dist == 0.0:
            return mj.q1.copy()
        s = _trapezoid_s(t - mj.t0, dist, mj.v, mj.a) / dist
        return mj.q0 + s * d

    def _check_q(self, q: Any, what: str) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            self.violations.append(f"{what}: malformed target {q!r}")
        elif np.any(np.abs(arr) > 2 * math.pi + 1e-12):
            self.violations.append(f"{what}: target {arr.tolist()} outside +-2 pi")
        return arr


def _verify(value: float, lo: float, hi: float) -> None:
    """ur_rtde's ``verifyValueIsWithin``: NaN is ``std::invalid_argument``, out of range
    ``std::range_error`` (both ``ValueError`` through pybind11), same text."""
    if math.isnan(value):
        raise ValueError("The value is considered NaN")
    if not lo <= value <= hi:
        raise ValueError(f"The value is not within [{lo:g};{hi:g}]")


def _trapezoid_s(t: float, dist: float, v: float, a: float) -> float:
    """Distance covered at time ``t`` of a rest-to-rest trapezoidal move (rad)."""
    if t <= 0:
        return 0.0
    if dist >= v * v / a:
        ta = v / a
        T = dist / v + ta
        if t < ta:
            return 0.5 * a * t * t
        if t < T - ta:
            return 0.5 * a * ta * ta + v * (t - ta)
        if t < T:
            r = T - t
            return dist - 0.5 * a * r * r
        return dist
    ta = math.sqrt(dist / a)
    T = 2 * ta
    if t < ta:
        return 0.5 * a * t * t
    if t < T:
        r = T - t
        return dist - 0.5 * a * r * r
    return dist


def _trapezoid_T(dist: float, v: float, a: float) -> float:
    if dist <= 0:
        return 0.0
    if dist >= v * v / a:
        return dist / v + v / a
    return 2 * math.sqrt(dist / a)


class _Base:
    _ctl: StandinController
    _iface = "?"

    def _rec(self, name: str, *args: Any) -> StandinController:
        self._ctl._record(self._iface, name, args)
        return self._ctl

    def isConnected(self) -> bool:
        return self._rec("isConnected").connected

    def disconnect(self) -> None:
        self._rec("disconnect")
        self._open = False

    def reconnect(self) -> bool:
        c = self._rec("reconnect")
        return c.connected


class _Control(_Base):
    """``rtde_control.RTDEControlInterface`` (subset), same signatures as ur_rtde 1.6."""

    _iface = "control"

    def __init__(
        self,
        hostname: str,
        frequency: float = -1.0,
        flags: int = 1,
        ur_cap_port: int = 50002,
        rt_priority: int = 0,
    ) -> None:
        c = self._ctl
        if c.refuse:
            raise RuntimeError(f"Error: Could not connect to: {hostname} at 30004, verify the IP")
        if not c.remote_control:
            raise RuntimeError("ur_rtde: Please enable remote control on the robot!")
        c.frequencies.append(float(frequency))
        self._open = True

    def initPeriod(self) -> timedelta:
        c = self._rec("initPeriod")
        return timedelta(seconds=c.t)

    def waitPeriod(self, t_cycle_start: timedelta) -> None:
        c = self._rec("waitPeriod")
        target = t_cycle_start.total_seconds() + c.period
        c._advance(max(target, c.t))
        if c._extra_delay:
            d, c._extra_delay = c._extra_delay, 0.0
            c._advance(c.t + d)

    def servoJ(
        self,
        q: list[float],
        speed: float,
        acceleration: float,
        time: float,
        lookahead_time: float,
        gain: float,
    ) -> bool:
        c = self._rec("servoJ", list(q), speed, acceleration, time, lookahead_time, gain)
        arr = c._check_q(q, "servoJ")
        if not LOOKAHEAD_RANGE[0] <= lookahead_time <= LOOKAHEAD_RANGE[1]:
            c.violations.append(f"servoJ lookahead_time {lookahead_time} outside 0.03-0.2 s")
        if not GAIN_RANGE[0] <= gain <= GAIN_RANGE[1]:
            c.violations.append(f"servoJ gain {gain} outside 100-2000")
        _verify(speed, 0.0, UR_JOINT_VELOCITY_MAX)
        _verify(acceleration, 0.0, UR_JOINT_ACCELERATION_MAX)
        if not c.connected:
            return False
        if c.movej is not None:
            c.violations.append("servoJ while a moveJ is running")
        if c.protective or c.emergency or not c.program_running:
            return True  # ur_rtde sends it; the controller ignores it
        c.servoing = True
        c.servo_target = arr.copy()
        return True

    def servoStop(self, a: float = 10.0) -> bool:
        c = self._rec("servoStop", a)
        c.servoing = False
        c.servo_target = None
        return c.connected

    def moveJ(
        self,
        q: list[float],
        speed: float = 1.05,
        acceleration: float = 1.4,
        asynchronous: bool = False,
    ) -> bool:
        c = self._rec("moveJ", list(q), speed, acceleration, asynchronous)
        arr = c._check_q(q, "moveJ")
        if not 0.0 <= speed <= UR_JOINT_VELOCITY_MAX:
            c.violations.append(f"moveJ speed {speed} outside ur_rtde's [0, 3.14] rad/s")
        _verify(speed, 0.0, UR_JOINT_VELOCITY_MAX)
        _verify(acceleration, 0.0, UR_JOINT_ACCELERATION_MAX)
        if c.servoing:
            c.violations.append("moveJ while a servo stream is active (no servoStop)")
        if not c.connected:
            return False
        if c.protective or c.emergency or not c.program_running:
            return False
        dist = float(np.max(np.abs(arr - c.q)))
        mj = _MoveJ(
            c.q.copy(),
            arr.copy(),
            float(speed),
            float(acceleration),
            c.t,
            _trapezoid_T(dist, float(speed), float(acceleration)),
        )
        c.movej = mj
        if asynchronous:
            c.async_running = True
            return True
        c._advance(c.t + mj.duration + 1e-9)
        return True

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> None:
        c = self._rec("stopJ", a, asynchronous)
        c.movej = None
        c.async_running = False

    def stopScript(self) -> None:
        c = self._rec("stopScript")
        c.program_running = False
        c.servoing = False

    def setTcp(self, tcp_offset: list[float]) -> bool:
        c = self._rec("setTcp", list(tcp_offset))
        c.tcp = np.asarray(tcp_offset, dtype=float)
        return c.connected

    def teachMode(self) -> bool:
        c = self._rec("teachMode")
        c.teach = True
        return c.connected

    def endTeachMode(self) -> bool:
        c = self._rec("endTeachMode")
        c.teach = False
        return c.connected

    def isProgramRunning(self) -> bool:
        return self._rec("isProgramRunning").program_running

    def getStepTime(self) -> float:
        # As ur_rtde 1.6 against a controller: 0.0 on the first call (the reply register
        # is written after the real-time command returned), and always 0.0 on CB3.
        c = self._rec("getStepTime")
        c.step_time_calls += 1
        if c.series == "cb3" or c.step_time_calls == 1:
            return 0.0
        return c.period

    def getAsyncOperationProgress(self) -> int:
        c = self._rec("getAsyncOperationProgress")
        return 0 if c.async_running else -1

    def getAsyncOperationProgressEx(self) -> _AsyncStatus:
        c = self._rec("getAsyncOperationProgressEx")
        return _AsyncStatus(c.async_running, 0 if c.async_running else -1)


class _Receive(_Base):
    """``rtde_receive.RTDEReceiveInterface`` (subset), same signatures as ur_rtde 1.6.

    After a ``disconnect`` fault the data freezes (ur_rtde keeps returning the last values).
    """

    _iface = "receive"

    def __init__(
        self,
        hostname: str,
        frequency: float = -1.0,
        variables: list[str] | None = None,
        verbose: bool = False,
        use_upper_range_registers: bool = False,
        rt_priority: int = 0,
    ) -> None:
        c = self._ctl
        if c.refuse:
            raise RuntimeError(f"Error: Could not connect to: {hostname} at 30004, verify the IP")
        self._open = True
        self._frozen: dict[str, Any] = {}

    def _data(self, name: str, value: Any) -> Any:
        if self._ctl.connected and not self._ctl.stale:
            self._frozen[name] = value
            return value
        return self._frozen.get(name, value)

    def getActualQ(self) -> list[float]:
        c = self._rec("getActualQ")
        return list(self._data("q", c.q.tolist()))

    def getActualQd(self) -> list[float]:
        c = self._rec("getActualQd")
        return list(self._data("qd", c.qd.tolist()))

    def getActualTCPPose(self) -> list[float]:
        c = self._rec("getActualTCPPose")
        T = fk(c._m, c.q, frame="tcp", T_tool0_tcp=se3.pose_from_vector(c.tcp))
        return list(self._data("tcp", se3.pose_to_vector(T).tolist()))

    def getTimestamp(self) -> float:
        c = self._rec("getTimestamp")
        return float(self._data("t", c.t))

    def getRobotMode(self) -> int:
        c = self._rec("getRobotMode")
        return int(self._data("robot_mode", c.robot_mode))

    def getSafetyMode(self) -> int:
        c = self._rec("getSafetyMode")
        return int(self._data("safety_mode", c.safety_mode))

    def isProtectiveStopped(self) -> bool:
        c = self._rec("isProtectiveStopped")
        return bool(self._data("ps", c.protective))

    def isEmergencyStopped(self) -> bool:
        c = self._rec("isEmergencyStopped")
        return bool(self._data("es", c.emergency))

    def getTargetSpeedFraction(self) -> float:
        c = self._rec("getTargetSpeedFraction")
        return float(self._data("speed_slider", c.speed_slider))


class _IO(_Base):
    """``rtde_io.RTDEIOInterface`` (subset), same signatures as ur_rtde 1.6."""

    _iface = "io"

    def __init__(
        self, hostname: str, verbose: bool = False, use_upper_range_registers: bool = False
    ) -> None:
        if self._ctl.refuse:
            raise RuntimeError(f"Error: Could not connect to: {hostname} at 30004, verify the IP")
        self._open = True

    def setStandardDigitalOut(self, output_id: int, signal_level: bool) -> bool:
        c = self._rec("setStandardDigitalOut", output_id, signal_level)
        if not c.connected:
            return False
        c.outputs[int(output_id)] = bool(signal_level)
        return True
