"""``RtdeRobot``: a real Universal Robots arm (or URSim) over RTDE, through ur_rtde.

How it maps the :class:`~urctl.backends.base.Robot` protocol to ur_rtde: see the package,
:mod:`urctl.backends.rtde`. What the connection is doing is one :class:`ControlMode` (idle,
streaming servo targets, running a moveJ, freedrive); stopping sends ``servoStop`` or
``stopJ`` accordingly.
"""

from __future__ import annotations

import atexit
import ctypes
import math
import os
import threading
import time as _time
from collections.abc import Callable
from datetime import timedelta
from enum import Enum
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.backends.base import NO_TOOL, RobotEvent, Tool, check_servo_target
from urctl.backends.rtde import dashboard
from urctl.backends.rtde.capture import library_output
from urctl.backends.rtde.interfaces import (
    RtdeInterfaces,
    library_said,
    one_line,
    open_connection,
)
from urctl.backends.rtde.limits import (
    UR_JOINT_ACCELERATION_MAX,
    UR_JOINT_VELOCITY_MAX,
    check_gripper_output,
    check_move_path,
    check_range,
    check_step,
)
from urctl.backends.rtde.probe import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT
from urctl.backends.rtde.status import (
    LINK_ERRORS,
    REJECTED_ERRORS,
    Fault,
    StallWatch,
    fault_advice,
    read_fault,
)
from urctl.errors import (
    BackendError,
    FaultKind,
    InvalidInputError,
    RobotFaultError,
    SafetyError,
)
from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = ["ControlMode", "RtdeRobot"]


#: A joint "moved" in one period when it changed by more than this (rad).
MOVING_STEP_RAD = 1e-6
#: moveJ counts as finished when the async operation ended, every joint is within this of
#: the goal (rad) and slower than :data:`MOVEJ_DONE_QD` (rad/s).
MOVEJ_DONE_TOL_RAD = 1e-3
MOVEJ_DONE_QD = 0.01
#: Deceleration for ``stopJ`` (rad/s^2 of the leading joint): the planning limit of the
#: models (ur_rtde's default is 2.0).
STOPJ_DECEL = 4.0
#: Deceleration for ``servoStop`` (ur_rtde's default and unit).
SERVO_STOP_DECEL = 10.0
#: Largest gap (s) between two servo targets while the arm moves before the stream counts
#: as stalled (the client fell behind; a garbage-collection pause, a busy machine).
MAX_STREAM_GAP_S = 0.05
#: Default stall/stale detection window (s): the measured joints frozen, or the RTDE
#: timestamp not advancing, for this long. 50 ms, not less: on a loaded client machine the
#: receive thread can miss 20-40 ms of packets without anything being wrong.
STALL_WINDOW_S = 0.05
#: A servo call more than this many periods behind its schedule starts a new schedule
#: (fewer: the schedule is kept and the following periods catch up).
RESYNC_PERIODS = 3
#: Bound (s) on one blocking ur_rtde command (servoStop, stopJ, setTcp, teachMode, moveJ's
#: start, stopScript, a digital output): the library itself waits up to 300 s
#: (``UR_EXECUTION_TIMEOUT``) for the script's "done". The call runs in a worker thread
#: and the robot's state is checked once per control period meanwhile, so a fault ends
#: the wait within a period; a call still busy after this long is a fault.
COMMAND_TIMEOUT_S = 2.0
#: close() returns within this (s), also after a lost connection (ur_rtde's disconnect()
#: sleeps 500 ms per interface; they are run in parallel).
CLOSE_BUDGET_S = 0.9
#: How long (s) a dashboard query may take (stopping the program after a lost link,
#: explaining a program-stopped fault).
DASHBOARD_TIMEOUT_S = 0.25
#: Slider positions below this count as "speed slider below 100 %" (RTDE
#: target_speed_fraction, 0..1).
FULL_SPEED_FRACTION = 0.999

#: ur_rtde objects that are never destroyed: their destructor calls disconnect() again,
#: which sleeps 500 ms with the GIL held, and after a lost link it can wait forever on the
#: library's own reconnecting thread. Kept alive (one extra reference each) instead.
_KEPT: list[Any] = []


#: Worker threads that may still be inside ur_rtde (disconnects, abandoned calls). The
#: interpreter waits for them at exit (at most :data:`EXIT_WAIT_S`): a thread still inside
#: the library while the process tears down its C++ runtime can crash it.
_PENDING: list[Any] = []
EXIT_WAIT_S = 5.0


def _wait_pending() -> None:
    t_end = _time.monotonic() + EXIT_WAIT_S
    for th in list(_PENDING):
        th.join(max(0.0, t_end - _time.monotonic()))


atexit.register(_wait_pending)

#: After a lost link, how long (s) the output capture outlives close() at most, waiting
#: for ur_rtde's threads to finish.
RELEASE_WAIT_S = 3.0


def _release_later(pending: list[Any]) -> None:
    t_end = _time.monotonic() + RELEASE_WAIT_S
    for th in pending:
        th.join(max(0.0, t_end - _time.monotonic()))
    library_output.release()


def _keep_forever(obj: Any) -> None:
    if obj is None:
        return
    _KEPT.append(obj)
    try:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
    except (AttributeError, OSError):  # not CPython: the list's reference is all we have
        pass


#: Periods a program-stopped fault waits for the receive interface to show its cause.
WHY_STOPPED_PERIODS = 3


class _Running:
    """Stands in for the control interface in :func:`read_fault` (connected, running), so
    only the receive interface's safety state is read."""

    @staticmethod
    def isConnected() -> bool:
        return True

    @staticmethod
    def isProgramRunning() -> bool:
        return True


class _Caller:
    """A persistent worker thread for ur_rtde's per-period calls (a new thread per call
    costs more than the 2 ms period allows; a hand-over here takes ~30 us). Duck-types
    ``join``/``is_alive`` of a thread for the call in progress."""

    def __init__(self) -> None:
        self._go = threading.Event()
        self._done = threading.Event()
        self._done.set()
        self._job: tuple[Callable[..., Any], tuple[Any, ...]] | None = None
        self._err: BaseException | None = None
        self._result: Any = None
        self._stopped = False
        self._th = threading.Thread(target=self._run, name="urctl-rtde-rt", daemon=True)
        self._th.start()

    def _run(self) -> None:
        while True:
            self._go.wait()
            self._go.clear()
            job = self._job
            if job is None:
                return
            fn, args = job
            try:
                self._result, self._err = fn(*args), None
            except BaseException as exc:  # handed to the caller
                self._result, self._err = None, exc
            self._done.set()

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self._done.clear()
        self._job = (fn, args)
        self._go.set()

    def wait(self, timeout: float) -> bool:
        return self._done.wait(timeout)

    def outcome(self) -> tuple[BaseException | None, Any]:
        return self._err, self._result

    def join(self, timeout: float | None = None) -> None:
        self._done.wait(timeout)

    def is_alive(self) -> bool:
        return not self._done.is_set()

    def stop(self) -> None:
        """End the thread once its call (if any) has returned."""
        if not self._stopped:
            self._stopped = True
            self._job = None
            self._go.set()


class ControlMode(Enum):
    """What the connection to the controller is doing."""

    IDLE = "idle"
    #: streaming servoJ targets (end with ``servoStop``)
    SERVO = "servo"
    #: an asynchronous moveJ is running (end with ``stopJ``)
    MOVEJ = "movej"
    #: freedrive (``teachMode``; end with ``endTeachMode``)
    TEACH = "teach"


#: The modes in which the arm may be moving (stopping sends servoStop or stopJ).
_MOVING = (ControlMode.SERVO, ControlMode.MOVEJ)


# --------------------------------------------------------------------------- the backend
class RtdeRobot:
    """A UR arm over RTDE (ur_rtde), implementing :class:`~urctl.backends.base.Robot`.

    No physical robot or URSim was available while this was written; the behaviour is tested
    through the real ur_rtde against ``urctl controller`` and against
    ``tests/rtde_standin.py`` (ur_rtde's call signatures, ideal joint motion, injected
    faults). Run it against URSim before a real arm.

    Args:
        model: the arm's kinematic data; its joint limits bound every target and its series
            (``"e"``/``"cb3"``) must match the controller found at ``host``.
        host: the controller's IP address or name.
        tool: mounted tool; its ``T_tool0_tcp`` is sent with ``setTcp``.
        speed_fraction: hard cap, in (0, 1], on the fraction of the model's joint speed
            limits used by ``moveJ`` and by the streamed steps (default 0.25 on the robot).
        lookahead_time: servoJ lookahead (s), 0.03-0.2 (default 0.1; smoother, more lag).
        gain: servoJ proportional gain, 100-2000 (default 300).
        frequency: servo rate (Hz); ``None`` detects it (500 e-Series, 125 CB3).
        rtde_port, dashboard_port, script_port: ports probed before connecting (ur_rtde itself
            uses the fixed defaults); ``None`` skips probing that port.
        connect_timeout_s: time allowed for the probe (s).
        gripper_output: standard digital output (0-7) that closes the gripper when high
            (``None``: no gripper output; ``set_gripper`` only records an event).
        interfaces: factories with ur_rtde's signatures (tests pass the stand-in's classes);
            default: :data:`INTERFACE_FACTORY` if set, else ur_rtde itself.
        probe: probe the ports first (default: only when the interfaces are ur_rtde's).
        stall_periods: the stream counts as stalled when the measured joints stay frozen (or
            the robot's timestamp stops) for this many consecutive periods while commanded
            to move (default: :data:`STALL_WINDOW_S` worth, at least 3 periods).
        max_stream_gap_s: largest time between two servo targets while moving (s; default
            :data:`MAX_STREAM_GAP_S`).

        capture_output: capture what the library prints on fd 1/2
            (:mod:`urctl.backends.rtde.capture`) into the fault messages and the
            ``library_output`` events (default: for ur_rtde's own interfaces).

    Environment: ``URCTL_RTDE_STALL_S`` (seconds) replaces the defaults of both detection
    windows (``stall_periods`` worth and ``max_stream_gap_s``), for clients that cannot
    keep 50 ms timing (a loaded machine, the tests running ``urctl controller`` next to
    other jobs); explicit arguments win.
    """

    name = "rtde"

    def __init__(
        self,
        model: URModel,
        host: str,
        tool: Tool = NO_TOOL,
        speed_fraction: float = 0.25,
        lookahead_time: float = 0.1,
        gain: float = 300.0,
        frequency: float | None = None,
        rtde_port: int = RTDE_PORT,
        dashboard_port: int | None = DASHBOARD_PORT,
        script_port: int | None = SCRIPT_PORT,
        connect_timeout_s: float = 5.0,
        gripper_output: int | None = None,
        interfaces: RtdeInterfaces | tuple[Callable[..., Any], ...] | None = None,
        probe: bool | None = None,
        stall_periods: int | None = None,
        max_stream_gap_s: float | None = None,
        capture_output: bool | None = None,
    ) -> None:
        if not isinstance(model, URModel):
            raise InvalidInputError("model must be a urctl URModel, e.g. urctl.model('ur5e')")
        if not isinstance(host, str) or not host.strip():
            raise InvalidInputError(
                "the robot host must be an IP address or name, e.g. --host 192.168.1.10"
            )
        check_range(speed_fraction, 0.0, 1.0, "speed_fraction", open_low=True)
        check_range(lookahead_time, 0.03, 0.2, "lookahead_time (s)")
        check_range(gain, 100.0, 2000.0, "gain")
        if frequency is not None:
            check_range(frequency, 1.0, 500.0, "frequency (Hz)")
        check_range(connect_timeout_s, 0.1, 60.0, "connect_timeout_s (s)")
        window = _env_window()
        if max_stream_gap_s is None:
            max_stream_gap_s = window if window is not None else MAX_STREAM_GAP_S
        check_range(max_stream_gap_s, 0.001, 10.0, "max_stream_gap_s (s)")
        check_gripper_output(gripper_output)
        if not isinstance(tool, Tool):
            raise InvalidInputError("tool must be a urctl Tool (e.g. GRIPPER, PEN, NO_TOOL)")
        self.model = model
        self.host = host.strip()
        self.speed_fraction = float(speed_fraction)
        self.lookahead_time = float(lookahead_time)
        self.gain = float(gain)
        self.gripper_output = gripper_output
        self.max_stream_gap_s = float(max_stream_gap_s)
        self._events: list[RobotEvent] = []
        self._closed = False
        self._fault: RobotFaultError | None = None
        self._mode = ControlMode.IDLE
        self._periods = 0
        self._move_time = 0.0
        self._t_last = 0.0
        self._ts0: float | None = None
        #: robot time (s) of the newest RTDE data the last fault check found clean: a fault
        #: shown first in a later packet is found at the next check (``None`` before one)
        self.last_clean_check_s: float | None = None
        self._ctrl: Any = None
        self._rcv: Any = None
        self._io: Any = None
        #: a blocking ur_rtde call still running in its worker thread (abandoned by a fault)
        self._inflight: threading.Thread | _Caller | None = None
        self._caller: _Caller | None = None
        self._teardown: threading.Thread | None = None
        self._captured = False
        self._own = False
        self._library_lines: list[str] = []
        self.dashboard_port = dashboard_port
        #: control periods that started late (the caller's work took longer than a period)
        self.overruns = 0

        conn = open_connection(
            self.host,
            interfaces,
            probe,
            frequency,
            connect_timeout_s,
            ports=(rtde_port, dashboard_port, script_port),
            with_io=gripper_output is not None,
            capture_output=capture_output,
        )
        self._ctrl, self._rcv, self._io = conn.ctrl, conn.rcv, conn.io
        self._captured = conn.captured
        self._own = conn.own
        if self._own:
            self._caller = _Caller()
        self.controller_version: tuple[int, ...] | None = conn.controller_version
        detected_series = conn.series
        rate = conn.rate_hz if conn.rate_hz is not None else float(model.control_rate_hz)
        if frequency is None and detected_series is not None and detected_series != model.series:
            self.close()
            have = "an e-Series (500 Hz)" if detected_series == "e" else "a CB3 (125 Hz)"
            want = "e-Series" if model.series == "e" else "CB3"
            raise BackendError(
                f"the controller at {self.host} is {have} controller but the model "
                f"{model.name!r} is a {want} arm; pass the robot's own model (e.g. --model "
                f"{model.name.rstrip('e') + ('e' if detected_series == 'e' else '')})"
            )
        #: Seconds per :meth:`servo` call.
        self.control_period = 1.0 / float(rate)
        n_stall = (
            stall_periods
            if stall_periods is not None
            else max(3, round((window or STALL_WINDOW_S) / self.control_period))
        )
        if isinstance(n_stall, bool) or not isinstance(n_stall, int) or n_stall < 2:
            raise InvalidInputError(f"stall_periods must be an integer >= 2, got {stall_periods!r}")
        self.stall_periods = n_stall
        try:
            self._q_ref = self._read_q()
            self._ts0 = self._timestamp()
        except BaseException:
            self.close()
            raise
        self._stall = StallWatch(self._q_ref, self._ts0, self.stall_periods, self.control_period)
        #: start of the open control period (steady clock, as ur_rtde's initPeriod gives it)
        self._t_period: Any = None
        self._dt_td = timedelta(seconds=self.control_period)
        self._moving = False
        self._tool = tool
        version = self._version_list()
        data = {"host": self.host, "control_rate_hz": float(rate), "controller_version": version}
        self._events.append(RobotEvent(0.0, "connect", data))
        try:
            self._check_faults()
            self._send_tcp(tool)
        except BaseException:
            self.close()
            raise

    # -- protocol ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Robot time (s) since connecting, from the controller's own RTDE ``timestamp``
        (``getTimestamp``); without one, the control periods streamed plus the measured
        ``moveJ`` durations."""
        if self._ts0 is not None:
            ts = self._timestamp()
            if ts is not None:
                # never backwards (ur_rtde resets its cached state when it reconnects)
                self._t_last = max(self._t_last, ts - self._ts0)
            return self._t_last
        return self._periods * self.control_period + self._move_time

    @property
    def controller_timestamp0(self) -> float | None:
        """The controller's RTDE ``timestamp`` (s since it started) when this connection
        was opened: :attr:`time` plus this is the controller's own clock."""
        return self._ts0

    @property
    def tool(self) -> Tool:
        return self._tool

    def q(self) -> Array:
        """Measured joint positions (rad), ``getActualQ``."""
        return self._read_q()

    def qd(self) -> Array:
        """Measured joint velocities (rad/s), ``getActualQd``."""
        return self._vec6(self._rcv.getActualQd, "getActualQd")

    def servo(self, q_target: NDArray[np.float64]) -> None:
        """Stream one joint target (rad, ``(6,)``) with ``servoJ`` and return at the end of
        the control period (``waitPeriod``). Raises :class:`~urctl.errors.JointLimitError` /
        :class:`~urctl.errors.SafetyError` (nothing sent) for a target outside the joint
        limits or a step faster than ``speed_fraction`` of the speed limits, and
        :class:`~urctl.errors.RobotFaultError` when the robot faults.

        The period is the whole iteration of the caller's loop: it opens when the previous
        call's ``waitPeriod`` ends (at ``t_start + period``, on a fixed schedule), so the
        caller's own work between two calls is inside it, and this call's ``waitPeriod``
        closes it. A call that comes later than a period after the open one started begins
        a new schedule (counted in :attr:`overruns`); later than ``max_stream_gap_s`` while
        the arm moves is a stall fault."""
        self._usable()
        q_t = check_servo_target(self.model, q_target, "servo target")
        step = q_t - self._q_ref
        try:
            check_step(self.model, step, self.speed_fraction, self.control_period)
        except SafetyError:
            self._stop_motion()
            raise
        ctrl = self._ctrl
        now = self._call(ctrl.initPeriod)
        t_start = self._t_period
        if t_start is None:
            t_start = now
        else:
            late = _seconds(now - t_start)
            if self._moving and late > self.max_stream_gap_s:
                self._raise_fault(
                    FaultKind.STALL,
                    f"the servo stream fell behind: {late * 1000:.0f} ms between two targets "
                    f"while moving (limit {self.max_stream_gap_s * 1000:.0f} ms)",
                    advice="stream_gap",
                )
            if late > self.control_period:
                # behind schedule: keep it (this period is short, the schedule catches
                # up) unless more than RESYNC_PERIODS behind, then start a new one
                if self._moving:
                    self.overruns += 1
                if late > RESYNC_PERIODS * self.control_period:
                    t_start = now
        if self._mode is ControlMode.MOVEJ:
            self._blocking(ctrl.stopJ, STOPJ_DECEL, False)
        # The state first: a link lost during the last wait is found before servoJ, which
        # would otherwise run into ur_rtde's own reconnect (100+ ms inside the call).
        self._check_faults()
        args = (
            [float(v) for v in q_t],
            0.0,
            0.0,
            self.control_period,
            self.lookahead_time,
            self.gain,
        )
        if self._caller is not None:
            ok = self._realtime(ctrl.servoJ, args)
        else:
            ok = self._call(ctrl.servoJ, *args)
        self._mode = ControlMode.SERVO
        self._moving = bool(np.max(np.abs(step)) > MOVING_STEP_RAD)
        self._q_ref = q_t
        self._t_period = t_start
        if ok is False:
            self._check_faults()
            self._raise_fault(FaultKind.PROGRAM_STOPPED, "servoJ was not accepted")
        self._check_faults()
        self._check_stall(commanded_moving=self._moving)
        self._call(ctrl.waitPeriod, t_start)
        self._t_period = t_start + self._dt_td
        self._periods += 1

    def move_joints(self, path: NDArray[np.float64], speed: float, accel: float) -> None:
        """Run ``moveJ`` through the waypoints ``path`` ``(n, 6)`` (rad), one after the other.

        ``speed`` (rad/s) and ``accel`` (rad/s^2) bound the leading joint; they are capped at
        ``speed_fraction`` x the slowest joint speed limit and at the model's acceleration
        limit. Every waypoint is checked against the joint limits before anything is sent.
        ``servoStop`` is sent first (a servo stream must end before moveJ). Each move is sent
        asynchronously and polled once per control period with the fault checks, so a fault
        or Ctrl-C stops it within a period (``stopJ``).
        """
        self._usable()
        P = check_move_path(self.model, path, speed, accel)
        v, a = self.movej_caps(speed, accel)
        ctrl = self._ctrl
        self._blocking(ctrl.servoStop, SERVO_STOP_DECEL)
        self._mode = ControlMode.IDLE
        self._moving = False
        self._t_period = None
        try:
            for q_goal in P:
                self._move_to_waypoint(q_goal, v, a)
        except BaseException:
            # A failed read or Ctrl-C while a moveJ runs: the arm would go on without us.
            if self._fault is None:
                self._stop_motion()
            raise
        self._q_ref = self._read_q()
        self._stall.reset(self._q_ref)

    def _move_to_waypoint(self, q_goal: Array, v: float, a: float) -> None:
        """One asynchronous moveJ to ``q_goal``, polled once per period (see move_joints)."""
        ctrl = self._ctrl
        q_from = self._read_q()
        expected = _trapezoid_time(float(np.max(np.abs(q_goal - q_from))), v, a)
        ts0 = self._timestamp()
        self._mode = ControlMode.MOVEJ
        ok = self._blocking(ctrl.moveJ, [float(x) for x in q_goal], v, a, True)
        if ok is False:
            self._check_faults()
            self._raise_fault(FaultKind.PROGRAM_STOPPED, "moveJ was not accepted")
        polls = 0
        limit = 1.5 * expected + 2.0
        while True:
            t_start = self._call(ctrl.initPeriod)
            self._check_faults()
            q_now = self._read_q()
            polls += 1
            running = self._async_running()
            if (
                not running
                and np.max(np.abs(q_now - q_goal)) < MOVEJ_DONE_TOL_RAD
                and np.max(np.abs(self.qd())) < MOVEJ_DONE_QD
            ):
                break
            if polls * self.control_period > limit:
                self._raise_fault(
                    FaultKind.STALL,
                    f"moveJ did not reach its goal within {limit:.1f} s (expected "
                    f"{expected:.2f} s); joint error {np.max(np.abs(q_now - q_goal)):.3g} rad",
                )
            self._call(ctrl.waitPeriod, t_start)
        ts1 = self._timestamp()
        measured = ts1 - ts0 if (ts0 is not None and ts1 is not None and ts1 > ts0) else None
        self._move_time += measured if measured is not None else polls * self.control_period
        self._mode = ControlMode.IDLE
        took = measured if measured is not None else polls * self.control_period
        data = {"q": q_goal.tolist(), "speed": v, "accel": a, "duration_s": took}
        self._events.append(RobotEvent(self.time, "move_joints", data))

    def movej_caps(self, speed: float, accel: float) -> tuple[float, float]:
        """The moveJ speed (rad/s) and acceleration (rad/s^2) actually sent for the asked
        ``speed``/``accel``: at most ``speed_fraction`` x the slowest joint's speed limit
        and the model's acceleration limit, and never above what ur_rtde accepts
        (:data:`~urctl.backends.rtde.limits.UR_JOINT_VELOCITY_MAX` 3.14 rad/s,
        :data:`~urctl.backends.rtde.limits.UR_JOINT_ACCELERATION_MAX` 40 rad/s^2; a UR5e's
        pi rad/s would make it raise)."""
        v_cap = min(self.speed_fraction * float(np.min(self.model.qd_max)), UR_JOINT_VELOCITY_MAX)
        a_cap = min(float(np.min(self.model.qdd_max)), UR_JOINT_ACCELERATION_MAX)
        return min(float(speed), v_cap), min(float(accel), a_cap)

    def stop(self) -> None:
        """Stop motion now: ``servoStop`` while streaming, ``stopJ`` during a moveJ. A no-op
        when idle, after a fault (the arm was stopped when it was found) or after close."""
        if self._closed or self._fault is not None:
            return
        self._stop_motion()
        self._events.append(RobotEvent(self.time, "stop", {}))

    def set_tool(self, tool: Tool) -> None:
        """Mount ``tool``: ``setTcp`` with ``T_tool0_tcp`` as a UR pose vector (m, rad)."""
        self._usable()
        if not isinstance(tool, Tool):
            raise InvalidInputError("set_tool needs a urctl Tool (e.g. GRIPPER, PEN, NO_TOOL)")
        if self._mode is not ControlMode.IDLE:
            self._stop_motion()
        self._send_tcp(tool)

    def set_gripper(self, closed: bool) -> None:
        """Close (``True``) or open the gripper through ``setStandardDigitalOut``
        (``gripper_output`` high = closed). Without a configured output, only records the
        event (with ``"sent": False``)."""
        self._usable()
        kind = "grip" if closed else "release"
        if self.gripper_output is None:
            note = "no gripper output configured (gripper_output=None)"
            self._events.append(RobotEvent(self.time, kind, {"sent": False, "note": note}))
            return
        ok = self._blocking(self._io.setStandardDigitalOut, int(self.gripper_output), bool(closed))
        if ok is False:
            self._check_faults()
            raise BackendError(
                f"the robot at {self.host} did not set digital output {self.gripper_output}; "
                "check the I/O setup on the pendant"
            )
        data = {"sent": True, "output": int(self.gripper_output), "level": bool(closed)}
        self._events.append(RobotEvent(self.time, kind, data))
        self._check_faults()

    def events(self) -> list[RobotEvent]:
        """Events so far (connect, tool, move_joints, grip, release, stop, fault), oldest first."""
        return list(self._events)

    def close(self) -> None:
        """Stop any motion, stop the control script and disconnect; safe to call twice.

        Returns within :data:`CLOSE_BUDGET_S` (about 0.9 s), also after a lost connection:
        the interfaces are disconnected in parallel worker threads, and one that does not
        finish in time (ur_rtde's disconnect waits on its receive thread, which may be busy
        reconnecting) is left to finish alone and never destroyed. After a lost
        connection or an abandoned command the script is stopped through the dashboard
        server (``stop``, then ``programState`` to confirm), not through ur_rtde.
        """
        if self._closed:
            return
        t_end = _time.monotonic() + CLOSE_BUDGET_S
        self._closed = True
        lost = self._fault is not None and self._fault.kind == FaultKind.DISCONNECT
        try:
            if self._ctrl is not None and not lost and self._settle_inflight(0.1):
                if self._fault is None and self._mode in _MOVING:
                    self._stop_motion()
                if self._mode is ControlMode.TEACH:
                    self._bounded_quiet(self._ctrl.endTeachMode, timeout=0.3)
                if self._inflight is None:
                    self._bounded_quiet(self._ctrl.stopScript, timeout=0.3)
            self._start_teardown()
            by_dashboard = lost or self._inflight is not None
            if by_dashboard:  # meanwhile, not after: the disconnects take 0.5 s
                self._dashboard_stop(t_end)
            if self._teardown is not None:
                self._teardown.join(max(0.0, t_end - _time.monotonic() - 0.15))
            if by_dashboard:
                # once more after the library was told to stop: its own reconnect may have
                # uploaded the script again in between
                self._dashboard_stop(t_end)
        finally:
            if self._caller is not None:
                self._caller.stop()
            self._mode = ControlMode.IDLE
            self._collect_library_lines(0.05)
            settled = (
                not lost
                and self._inflight is None
                and (self._teardown is None or not self._teardown.is_alive())
            )
            if self._captured:
                self._captured = False
                if settled:
                    library_output.release()
                else:
                    # ur_rtde's threads may still print (a reconnect in progress, a call
                    # left running): the capture stays on until they are done (at most
                    # RELEASE_WAIT_S), so what they print goes to the log, not the console
                    pend = [t for t in (self._teardown, self._inflight) if t is not None]
                    threading.Thread(
                        target=_release_later, args=(pend,), name="urctl-rtde-release", daemon=True
                    ).start()

    def script_running(self) -> bool | None:
        """Whether the controller runs a program, asked through the dashboard server
        (``programState``); ``None`` when it did not answer or no dashboard port is set."""
        if self.dashboard_port is None:
            return None
        return dashboard.program_running(self.host, self.dashboard_port, DASHBOARD_TIMEOUT_S)

    def tcp_pose(self) -> Array:
        """``T_base_tcp`` (4x4, m): :meth:`tcp_pose_vector` as a pose matrix."""
        return se3.pose_from_vector(self.tcp_pose_vector())

    # -- extras -----------------------------------------------------------------------------
    def tcp_pose_vector(self) -> Array:
        """The TCP pose the robot reports (``getActualTCPPose``): ``[x, y, z, rx, ry, rz]``
        in ``base`` (m, rad), for the TCP set by :meth:`set_tool`."""
        return self._vec6(self._rcv.getActualTCPPose, "getActualTCPPose")

    def teach_mode(self) -> None:
        """Freedrive (``teachMode``): the arm can be moved by hand."""
        self._usable()
        if self._mode in _MOVING:
            self._stop_motion()
        if self._blocking(self._ctrl.teachMode) is False:
            self._check_faults()
            raise BackendError(f"the robot at {self.host} refused freedrive (teachMode)")
        self._mode = ControlMode.TEACH
        self._events.append(RobotEvent(self.time, "teach_mode", {"on": True}))

    def end_teach_mode(self) -> None:
        """Leave freedrive (``endTeachMode``); a no-op when not in freedrive."""
        if self._mode is not ControlMode.TEACH or self._closed:
            return
        self._bounded_quiet(self._ctrl.endTeachMode)
        self._mode = ControlMode.IDLE
        self._q_ref = self._read_q()
        self._events.append(RobotEvent(self.time, "teach_mode", {"on": False}))

    @property
    def fault(self) -> RobotFaultError | None:
        """The fault that stopped this robot, or ``None``."""
        return self._fault

    def info(self) -> dict[str, Any]:
        return {
            "backend": self.name,
            "host": self.host,
            "control_rate_hz": 1.0 / self.control_period,
            "controller_version": self._version_list(),
            "speed_fraction": self.speed_fraction,
            "lookahead_time_s": self.lookahead_time,
            "gain": self.gain,
            "gripper_output": self.gripper_output,
            "stall_periods": self.stall_periods,
        }

    # -- internals --------------------------------------------------------------------------
    def _why_stopped(self, kind: FaultKind, detail: str) -> tuple[FaultKind, str]:
        """A protective, emergency or safeguard stop behind a stopped program, if the
        receive interface shows one within :data:`WHY_STOPPED_PERIODS` periods."""
        for i in range(WHY_STOPPED_PERIODS + 1):
            found = read_fault(_Running(), self._rcv)
            if found is not None and found.kind != FaultKind.NOT_RUNNING:
                return found.kind, f"{found.detail} ({detail})"
            if i < WHY_STOPPED_PERIODS:
                _time.sleep(self.control_period)
        return kind, detail

    def _asks_dashboard(self) -> bool:
        """Dashboard queries only for ur_rtde's own connections (not a stand-in)."""
        return self._own and self.dashboard_port is not None

    def _version_list(self) -> list[int] | None:
        return list(self.controller_version) if self.controller_version else None

    def _usable(self) -> None:
        if self._closed:
            raise BackendError("this RtdeRobot is closed; connect again")
        if self._fault is not None:
            raise self._fault

    def _call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call ur_rtde; an exception from it (lost connection, script gone) is a fault."""
        try:
            return fn(*args)
        except Exception as exc:
            self._library_exception(fn, exc)

    def _library_exception(self, fn: Callable[..., Any], exc: Exception) -> NoReturn:
        """Every exception ur_rtde raises as a fault: a lost link (``RuntimeError``,
        ``OSError``) is ``disconnect``; anything else (``ValueError`` for its
        ``std::range_error``/``invalid_argument`` checks, ``TypeError``, ``IndexError``,
        ``OverflowError``, ...) is ``command_rejected`` and the arm is stopped."""
        name = getattr(fn, "__name__", "call")
        text = one_line(str(exc)) or type(exc).__name__
        if isinstance(exc, LINK_ERRORS):
            self._raise_fault(FaultKind.DISCONNECT, f"{name} failed: {text}")
        if isinstance(exc, REJECTED_ERRORS):
            self._raise_fault(FaultKind.COMMAND_REJECTED, f"{name} was refused by ur_rtde: {text}")
        self._raise_fault(
            FaultKind.COMMAND_REJECTED,
            f"{name} raised {type(exc).__name__} in ur_rtde: {text}",
        )

    @staticmethod
    def _quiet(fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception:
            return None

    def _run_worker(
        self, fn: Callable[..., Any], args: tuple[Any, ...]
    ) -> tuple[threading.Thread, threading.Event, dict[str, Any]]:
        box: dict[str, Any] = {}
        done = threading.Event()

        def run() -> None:
            try:
                box["result"] = fn(*args)
            except BaseException as exc:  # handed to the caller
                box["error"] = exc
            finally:
                done.set()

        th = threading.Thread(
            target=run, name=f"urctl-rtde-{getattr(fn, '__name__', 'call')}", daemon=True
        )
        th.start()
        return th, done, box

    def _blocking(self, fn: Callable[..., Any], *args: Any, timeout: float | None = None) -> Any:
        """A blocking ur_rtde command, bounded: it runs in a worker thread while the robot's
        state is checked once per control period. A fault found meanwhile, or the command
        still busy after ``timeout`` s, raises (the worker is abandoned; no other command
        is sent through ur_rtde while it runs)."""
        if not self._settle_inflight(self.control_period):
            name = getattr(fn, "__name__", "call")
            self._raise_fault(
                FaultKind.STALL,
                f"{name} not sent: an earlier ur_rtde command is still waiting for the controller",
            )
        th, done, box = self._run_worker(fn, args)
        timeout = COMMAND_TIMEOUT_S if timeout is None else timeout
        t_end = _time.monotonic() + timeout
        while not done.wait(self.control_period):
            # the receive side only: the control interface is inside the call (ur_rtde
            # replaces its cached state when it reconnects in there; reading it now races)
            found = read_fault(_Running(), self._rcv)
            if found is None and _time.monotonic() > t_end:
                found = Fault(
                    FaultKind.STALL,
                    f"{getattr(fn, '__name__', 'call')} got no answer from the controller "
                    f"within {timeout:g} s",
                )
            if found is not None:
                if not done.is_set():
                    self._inflight = th
                self._raise_fault(*found)
        if "error" in box:
            err = box["error"]
            if not isinstance(err, Exception):
                raise err
            self._library_exception(fn, err)
        return box.get("result")

    def _realtime(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
        """A real-time command (servoJ) on the robot's persistent caller thread, waited for
        in control-period slices with the fault checks in between: ur_rtde answers it at
        once, except after a lost link, when it reconnects (and uploads its script again)
        inside the call; the fault is then raised within a period and the call abandoned."""
        caller = self._caller
        if caller is None:
            return self._call(fn, *args)
        if not self._settle_inflight(self.control_period):
            self._raise_fault(
                FaultKind.STALL,
                "servoJ not sent: an earlier ur_rtde command is still waiting for the controller",
            )
        caller.submit(fn, args)
        t0 = _time.monotonic()
        while not caller.wait(self.control_period):
            # the receive side only: the control interface is inside the call (ur_rtde
            # replaces its cached state when it reconnects in there; reading it now races)
            found = read_fault(_Running(), self._rcv)
            if found is None and _time.monotonic() - t0 > self.max_stream_gap_s:
                found = Fault(
                    FaultKind.DISCONNECT if self._library_reconnected() else FaultKind.STALL,
                    f"servoJ blocked for more than {self.max_stream_gap_s * 1000:.0f} ms "
                    "inside ur_rtde",
                )
            if found is not None:
                self._inflight = caller
                self._raise_fault(*found)
        err, result = caller.outcome()
        if err is not None:
            if not isinstance(err, Exception):
                raise err
            self._library_exception(fn, err)
        return result

    def _bounded_quiet(self, fn: Callable[..., Any], *args: Any, timeout: float = 0.5) -> Any:
        """Best effort: ``fn(*args)`` in a worker, at most ``timeout`` s, errors swallowed."""
        if not self._settle_inflight(0.0):
            return None
        th, done, box = self._run_worker(fn, args)
        if not done.wait(timeout):
            self._inflight = th
            return None
        return box.get("result")

    def _settle_inflight(self, wait_s: float) -> bool:
        """True when no abandoned ur_rtde command is still running (waits ``wait_s``)."""
        th = self._inflight
        if th is None:
            return True
        th.join(wait_s)
        if th.is_alive():
            return False
        self._inflight = None
        return True

    def _start_teardown(self) -> None:
        """Disconnect the three interfaces in parallel worker threads (once). Stops the
        library's own reconnecting (its receive thread ends once ``disconnect`` has set its
        stop flag); an interface whose disconnect is still busy at process exit is never
        destroyed (its destructor would wait for it again)."""
        if self._teardown is not None:
            return
        objs = [o for o in (self._ctrl, self._io, self._rcv) if o is not None]
        if self._own:  # ur_rtde's own objects (a stand-in is destroyed as usual)
            for o in objs:
                _keep_forever(o)
        if not objs:
            return

        busy = self._inflight  # a control-interface call still running (abandoned)
        t_end = _time.monotonic() + CLOSE_BUDGET_S

        def teardown() -> None:
            def start(o: Any) -> threading.Thread:
                t = threading.Thread(target=self._quiet, args=(o.disconnect,), daemon=True)
                t.start()
                if self._own:
                    _PENDING.append(t)
                return t

            # the receive and IO interfaces are separate objects: at once
            threads = [start(o) for o in objs if o is not self._ctrl]
            if self._ctrl is not None:
                # never disconnect the control interface while another thread is inside
                # it (ur_rtde reconnecting inside servoJ replaces the very receive thread
                # disconnect() joins: a crash); wait for that call, leaving 0.5 s for
                # disconnect's own sleep, else leave the object alone
                if busy is not None:
                    busy.join(max(0.0, t_end - _time.monotonic() - 0.55))
                if busy is None or not busy.is_alive():
                    threads.append(start(self._ctrl))
            for t in threads:
                t.join(max(0.0, t_end - _time.monotonic()))
            if self._ctrl is not None and busy is not None and busy.is_alive():
                # close() has returned; go on waiting here (the interpreter waits for this
                # thread at exit, EXIT_WAIT_S) and disconnect once the call is out
                busy.join(EXIT_WAIT_S)
                if not busy.is_alive():
                    start(self._ctrl).join(EXIT_WAIT_S)

        self._teardown = threading.Thread(target=teardown, name="urctl-rtde-close", daemon=True)
        self._teardown.start()
        if self._own:
            _PENDING[:] = [t for t in _PENDING if t.is_alive()]
            _PENDING.append(self._teardown)
            if busy is not None:
                _PENDING.append(busy)

    def _dashboard_stop(self, t_end: float) -> None:
        """After a lost link: ``stop`` through the dashboard unless ``programState`` already
        says STOPPED, then ask again (all within the close budget ``t_end``)."""
        port = self.dashboard_port
        if port is None or not self._own:
            return
        for _ in range(2):
            left = t_end - _time.monotonic()
            if left <= 0.02:
                return
            to = min(DASHBOARD_TIMEOUT_S, left / 2)
            if dashboard.program_running(self.host, port, to) is False:
                return
            left = t_end - _time.monotonic()
            if left <= 0.02:
                return
            dashboard.dashboard_command(self.host, "stop", port, min(to, left))

    def _collect_library_lines(self, sync_s: float = 0.2) -> list[str]:
        """What ur_rtde printed since the last look, also recorded as a ``library_output``
        event (and logged on the ``urctl.rtde`` logger by the capture)."""
        if not self._captured:
            return []
        lines = library_output.drain(sync_s)
        if lines:
            self._library_lines.extend(lines)
            self._events.append(RobotEvent(self._time_quiet(), "library_output", {"lines": lines}))
        return lines

    def _library_reconnected(self) -> bool:
        """ur_rtde said it lost the link or reconnected (in what it printed lately)."""
        self._collect_library_lines()
        return any(
            "reconnect" in x.lower() or "lost connection" in x.lower()
            for x in self._library_lines[-20:]
        )

    def _time_quiet(self) -> float:
        try:
            return self.time
        except Exception:
            return self._periods * self.control_period + self._move_time

    def _vec6(self, fn: Callable[[], Any], what: str) -> Array:
        try:
            v = np.asarray(fn(), dtype=np.float64)
        except Exception as exc:
            said = library_said(self._collect_library_lines())
            raise BackendError(
                f"reading {what} from the robot at {self.host} failed: "
                f"{one_line(str(exc)) or type(exc).__name__}{said}"
            ) from None
        if v.shape != (6,) or not np.all(np.isfinite(v)):
            raise BackendError(
                f"the robot at {self.host} returned no valid {what} (got {v.tolist()}); is the "
                "RTDE connection up?"
            )
        return v

    def _read_q(self) -> Array:
        return self._vec6(self._rcv.getActualQ, "getActualQ")

    def _timestamp(self) -> float | None:
        fn = getattr(self._rcv, "getTimestamp", None)
        if fn is None:
            return None
        t = self._quiet(fn)
        return float(t) if isinstance(t, (int, float)) else None

    def _async_running(self) -> bool:
        ex = getattr(self._ctrl, "getAsyncOperationProgressEx", None)
        if ex is not None:
            st = self._call(ex)
            return bool(st.isAsyncOperationRunning())
        return int(self._call(self._ctrl.getAsyncOperationProgress)) >= 0

    def _send_tcp(self, tool: Tool) -> None:
        vec = se3.pose_to_vector(np.asarray(tool.T_tool0_tcp, dtype=np.float64))
        ok = self._blocking(self._ctrl.setTcp, [float(v) for v in vec])
        if ok is False:
            self._check_faults()
            raise BackendError(
                f"the robot at {self.host} refused setTcp({np.round(vec, 4).tolist()})"
            )
        self._tool = tool
        self._events.append(RobotEvent(self.time, "tool", {"name": tool.name, "tcp": vec.tolist()}))

    def _stop_motion(self) -> None:
        """servoStop / stopJ according to the mode, bounded; errors are swallowed (best
        effort). Skipped while an abandoned command still runs in ur_rtde."""
        if self._ctrl is None:
            return
        if self._mode is ControlMode.SERVO:
            self._bounded_quiet(self._ctrl.servoStop, SERVO_STOP_DECEL)
        elif self._mode is ControlMode.MOVEJ:
            self._bounded_quiet(self._ctrl.stopJ, STOPJ_DECEL, False)
        if self._mode is not ControlMode.TEACH:
            self._mode = ControlMode.IDLE
        self._moving = False
        self._t_period = None

    def _check_faults(self) -> None:
        """Read the robot's state (cached RTDE data, no round trip) and raise on a fault."""
        ts = self._timestamp()  # before: ur_rtde's cache only moves forward
        found = read_fault(self._ctrl, self._rcv)
        if found is not None:
            self._raise_fault(*found)
        rcv_speed = getattr(self._rcv, "getTargetSpeedFraction", None)
        if rcv_speed is not None and self._mode is not ControlMode.TEACH:
            frac = self._quiet(rcv_speed)
            if isinstance(frac, (int, float)) and frac < FULL_SPEED_FRACTION:
                self._raise_fault(
                    FaultKind.STALL,
                    f"the speed slider is at {frac * 100:.0f} % (target_speed_fraction)",
                    advice="speed_slider",
                )
        if ts is not None and self._ts0 is not None:
            self.last_clean_check_s = ts - self._ts0

    def _check_stall(self, commanded_moving: bool) -> None:
        found = self._stall.update(self._read_q(), self._timestamp(), commanded_moving)
        if found is not None:
            self._raise_fault(*found)

    def _raise_fault(self, kind: FaultKind, detail: str, advice: str | None = None) -> NoReturn:
        """Stop the arm (unless the connection is gone), record a ``fault`` event, raise.

        A lost link starts the teardown at once (ur_rtde would otherwise reconnect and
        upload its script again by itself). The message is one line and ends with what
        ur_rtde printed meanwhile."""
        t = self._time_quiet()
        if (
            kind in (FaultKind.PROGRAM_STOPPED, FaultKind.STALL, FaultKind.NOT_RUNNING)
            and self._captured
            and self._library_reconnected()
        ):
            # what the state shows right after ur_rtde reconnected by itself (a fresh,
            # empty state, the script not yet running again) is the lost link
            kind, advice = FaultKind.DISCONNECT, None
            detail += "; ur_rtde lost the connection and is reconnecting by itself"
        if kind != FaultKind.DISCONNECT:
            self._stop_motion()
        else:
            self._mode = ControlMode.IDLE
            self._start_teardown()
        if kind == FaultKind.PROGRAM_STOPPED and advice is None:
            # The control and receive interfaces have separate RTDE streams: the script's
            # stop (control) can show a packet before the safety state (receive) that
            # caused it. The arm is stopped already; give the receive side a few periods.
            kind, detail = self._why_stopped(kind, detail)
        if kind == FaultKind.PROGRAM_STOPPED and advice is None and self._asks_dashboard():
            if (
                dashboard.remote_control(self.host, self.dashboard_port or 0, DASHBOARD_TIMEOUT_S)
                is False
            ):
                detail += "; the dashboard says the robot is not in Remote Control"
                advice = "remote_control"
        said = library_said(self._collect_library_lines())
        msg = (
            f"robot at {self.host} stopped at t={t:.3f} s: {one_line(detail)}; "
            f"{fault_advice(kind, advice)}{said}"
        )
        self._fault = RobotFaultError(kind, msg, t)
        data = {"kind": kind, "message": msg, "last_clean_check_s": self.last_clean_check_s}
        self._events.append(RobotEvent(t, "fault", data))
        raise self._fault

    def __repr__(self) -> str:
        return (
            f"RtdeRobot({self.model.name!r}, host={self.host!r}, "
            f"{1.0 / self.control_period:.0f} Hz, speed_fraction={self.speed_fraction})"
        )


def _env_window() -> float | None:
    """``URCTL_RTDE_STALL_S`` (s) when set to a number in [0.01, 10], else ``None``."""
    raw = os.environ.get("URCTL_RTDE_STALL_S")
    if raw is None or not raw.strip():
        return None
    try:
        v = float(raw)
    except ValueError:
        raise InvalidInputError(
            f"URCTL_RTDE_STALL_S must be a number of seconds, got {raw!r}"
        ) from None
    check_range(v, 0.01, 10.0, "URCTL_RTDE_STALL_S (s)")
    return v


def _seconds(dt: Any) -> float:
    return dt.total_seconds() if isinstance(dt, timedelta) else float(dt)


def _trapezoid_time(distance: float, v: float, a: float) -> float:
    """Duration (s) of a rest-to-rest move over ``distance`` (rad) at speed ``v`` and
    acceleration ``a`` (trapezoidal, or triangular when short)."""
    if distance <= 0.0:
        return 0.0
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)
