"""``RtdeRobot``: a real Universal Robots arm (or URSim) over RTDE, through ur_rtde.

How it maps the :class:`~urctl.backends.base.Robot` protocol to ur_rtde: see the package,
:mod:`urctl.backends.rtde`. What the connection is doing is one :class:`ControlMode` (idle,
streaming servo targets, running a moveJ, freedrive); stopping sends ``servoStop`` or
``stopJ`` accordingly.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from datetime import timedelta
from typing import Any, NoReturn, TypedDict

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.backends.base import NO_TOOL, RobotEvent, Tool, check_servo_target
from urctl.backends.rtde.interfaces import one_line, open_connection
from urctl.backends.rtde.limits import (
    DEFAULT_SPEED_FRACTION,
    UR_JOINT_ACCELERATION_MAX,
    UR_JOINT_VELOCITY_MAX,
    check_gripper_output,
    check_move_path,
    check_range,
    check_step,
)
from urctl.backends.rtde.link import RtdeLink
from urctl.backends.rtde.pacing import (
    no_call,
    seconds,
    trapezoid_time,
)
from urctl.backends.rtde.session import (
    _MOVING,
    SERVO_STOP_DECEL,
    STOPJ_DECEL,
    ControlMode,
)
from urctl.backends.rtde.status import LINK_ERRORS, REJECTED_ERRORS, StallWatch
from urctl.backends.rtde.streaming import RtdeStreaming
from urctl.backends.rtde.workers import Caller
from urctl.errors import (
    BackendError,
    FaultKind,
    InvalidInputError,
    RobotFaultError,
    SafetyError,
)
from urctl.models import URModel

Array = NDArray[np.float64]

__all__ = ["ControlMode", "RtdeLink", "RtdeRobot"]


#: A joint "moved" in one period when it changed by more than this (rad).
MOVING_STEP_RAD = 1e-6
#: A gap in the servo stream is a stall only while a joint was commanded faster than this
#: (rad/s): at the end of a timed piece the last step is ~0.5 a dt^2 (0.02 rad/s at
#: 20 rad/s^2 and 2 ms, 0.08 at 8 ms), and the arm holds that last target through a pause
#: (planning the next piece) without a jump; a stall at under 0.1 rad/s lags < 5 mrad / 50 ms.
STREAM_GAP_SPEED = 0.1
#: moveJ counts as finished when the async operation ended, every joint is within this of
#: the goal (rad) and slower than :data:`MOVEJ_DONE_QD` (rad/s).
MOVEJ_DONE_TOL_RAD = 1e-3
MOVEJ_DONE_QD = 0.01


class RtdeArgs(TypedDict, total=False):
    """:class:`RtdeRobot`'s keywords, as :func:`~urctl.backends.rtde.connect` and
    :class:`~urctl.backends.rtde.SupervisedRtdeRobot` pass them on (defaults: its own)."""

    tool: Tool
    speed_fraction: float
    gripper_output: int | None
    link: RtdeLink | None


# --------------------------------------------------------------------------- the backend
class RtdeRobot(RtdeStreaming):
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
        gripper_output: standard digital output (0-7) that closes the gripper when high
            (``None``: no gripper output; ``set_gripper`` only records an event).
        link: how to talk to the controller (servoJ lookahead and gain, rate, ports, probe,
            interfaces, detection windows, captured output, watchdog):
            :class:`~urctl.backends.rtde.link.RtdeLink`, checked where it is built
            (default ``RtdeLink()``).
    """

    name = "rtde"

    def __init__(
        self,
        model: URModel,
        host: str,
        tool: Tool = NO_TOOL,
        speed_fraction: float = DEFAULT_SPEED_FRACTION,
        *,
        gripper_output: int | None = None,
        link: RtdeLink | None = None,
    ) -> None:
        if not isinstance(model, URModel):
            raise InvalidInputError("model must be a urctl URModel, e.g. urctl.model('ur5e')")
        if not isinstance(host, str) or not host.strip():
            raise InvalidInputError(
                "the robot host must be an IP address or name, e.g. --host 192.168.1.10"
            )
        check_range(speed_fraction, 0.0, 1.0, "speed_fraction", open_low=True)
        link = RtdeLink() if link is None else link
        if not isinstance(link, RtdeLink):
            raise InvalidInputError("link must be an RtdeLink, e.g. RtdeLink(gain=500)")
        check_gripper_output(gripper_output)
        if not isinstance(tool, Tool):
            raise InvalidInputError("tool must be a urctl Tool (e.g. GRIPPER, PEN, NO_TOOL)")
        self.model = model
        self.host = host.strip()
        self.speed_fraction = float(speed_fraction)
        self.link = link
        self.lookahead_time = float(link.lookahead_time)
        self.gain = float(link.gain)
        self.gripper_output = gripper_output
        self.max_stream_gap_s = link.stream_gap_s()
        #: the controller's watchdog frequency set on connecting (Hz), ``None``: not set
        self.watchdog_hz: float | None = None
        self._kicked = 0.0
        self._events: list[RobotEvent] = []
        self._closed = False
        self._fault: RobotFaultError | None = None
        self._mode = ControlMode.IDLE
        self._periods = 0
        self._unwaited: Any = None  # the start of a period servo_unpaced did not wait out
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
        self._inflight: threading.Thread | Caller | None = None
        self._caller: Caller | None = None
        self._rt_pending = False
        self._rt_fn: Callable[..., Any] = no_call
        self._rt_t0 = 0.0
        self._rcv_program_seen = False
        self._teardown: threading.Thread | None = None
        self._captured = False
        self._own = False
        self._library_lines: list[str] = []
        self.dashboard_port = link.dashboard_port
        #: servo calls that came after their control period had ended while the arm moved
        #: (the caller's work, or the machine, took longer than a period); each skipped
        #: the periods it missed
        self.overruns = 0

        conn = open_connection(
            self.host,
            link.interfaces,
            link.probe,
            link.frequency,
            link.connect_timeout_s,
            ports=link.ports,
            with_io=gripper_output is not None,
            capture_output=link.capture_output,
        )
        self._ctrl, self._rcv, self._io = conn.ctrl, conn.rcv, conn.io
        self._captured = conn.captured
        self._own = conn.own
        if self._own:
            self._caller = Caller()
        self.controller_version: tuple[int, ...] | None = conn.controller_version
        detected_series = conn.series
        rate = conn.rate_hz if conn.rate_hz is not None else float(model.control_rate_hz)
        if (
            link.frequency is None
            and detected_series is not None
            and detected_series != model.series
        ):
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
        self.stall_periods = link.stall_count(self.control_period)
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
        self._streaming = False  # the last step faster than STREAM_GAP_SPEED
        self._tool = tool
        version = self._version_list()
        data = {"host": self.host, "control_rate_hz": float(rate), "controller_version": version}
        self._events.append(RobotEvent(0.0, "connect", data))
        try:
            self._check_faults()
            self._send_tcp(tool)
            if link.watchdog_hz is not None:
                self._set_watchdog(float(link.watchdog_hz))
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
        closes it. A call that comes after its period has ended skips the periods it missed
        (counted in :attr:`overruns`; see :meth:`_schedule`); later than
        ``max_stream_gap_s`` while the arm moves is a stall fault.

        With ur_rtde's own interfaces the servoJ itself is sent by a persistent caller
        thread and this call does not wait for it: its outcome (``False``: not accepted,
        an exception) is collected at the start of the next call, before the fault check
        (or before any other command), so the thread hand-over never delays the
        schedule."""
        self._wait_period(self._servo_send(q_target))

    def servo_unpaced(self, q_target: NDArray[np.float64]) -> float:
        """:meth:`servo` without the wait for the period's end: returns that end (s, on the
        steady clock of ``time.monotonic`` and of ur_rtde's ``initPeriod``) for the caller to
        wait for. A supervising process calls this in the ur_rtde child and waits itself, so
        the child's answer travels while the period runs instead of after it, off the path
        of the next target. A call that comes before the period it follows has ended waits
        for that end first: at most one target per period."""
        t_start = self._servo_send(q_target)
        self._unwaited = t_start
        return seconds(t_start) + self.control_period

    def _servo_send(self, q_target: NDArray[np.float64]) -> Any:
        """Everything :meth:`servo` does before its wait; returns the period's start."""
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
        if self._unwaited is not None:
            t_prev, self._unwaited = self._unwaited, None
            if seconds(now) < seconds(t_prev) + self.control_period:
                self._wait_period(t_prev)  # early: the last period is not over yet
                now = self._call(ctrl.initPeriod)
        t_start = self._schedule(now)
        if self._mode is ControlMode.MOVEJ:
            self._blocking(ctrl.stopJ, STOPJ_DECEL, False)
        # The last period's servoJ first (it must have left ur_rtde before the control
        # interface is read), then the state, once per period: a fault shown since the
        # last check, or a link lost during the last wait, is found before this target
        # is sent (servoJ would run into ur_rtde's own reconnect, 100+ ms inside it).
        if self._realtime_finish() is False:
            self._not_accepted()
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
            # sent by the caller thread; its outcome is collected next period
            self._realtime_submit(self._caller, ctrl.servoJ, args)
            self._mode = ControlMode.SERVO
            self._kicked = self._rt_t0  # servoJ writes the watchdog's register
        else:
            ok = self._call(ctrl.servoJ, *args)
            self._mode = ControlMode.SERVO
            if ok is False:
                self._not_accepted()
        peak = float(np.max(np.abs(step)))
        self._moving = peak > MOVING_STEP_RAD
        self._streaming = peak > STREAM_GAP_SPEED * self.control_period
        self._q_ref = q_t
        self._t_period = t_start
        self._check_stall(commanded_moving=self._moving)
        self._t_period = t_start + self._dt_td
        self._periods += 1
        return t_start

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
        self._moving = self._streaming = False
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
        expected = trapezoid_time(float(np.max(np.abs(q_goal - q_from))), v, a)
        ts0 = self._timestamp()
        self._mode = ControlMode.MOVEJ
        ok = self._blocking(ctrl.moveJ, [float(x) for x in q_goal], v, a, True)
        if ok is False:
            self._check_faults()
            self._raise_fault(FaultKind.PROGRAM_STOPPED, "moveJ was not accepted")
        polls = 0
        limit = 1.5 * expected + 2.0
        qd_peak = np.zeros(6)  # the measured joint speeds' peaks (rad/s), for the report
        while True:
            t_start = self._call(ctrl.initPeriod)
            self._check_faults()
            q_now = self._read_q()
            qd_now = np.abs(self.qd())
            qd_peak = np.maximum(qd_peak, qd_now)
            polls += 1
            running = self._async_running()
            if (
                not running
                and np.max(np.abs(q_now - q_goal)) < MOVEJ_DONE_TOL_RAD
                and np.max(qd_now) < MOVEJ_DONE_QD
            ):
                break
            self._kick_due()
            if polls * self.control_period > limit:
                self._raise_fault(
                    FaultKind.STALL,
                    f"moveJ did not reach its goal within {limit:.1f} s (expected "
                    f"{expected:.2f} s); joint error {np.max(np.abs(q_now - q_goal)):.3g} rad",
                )
            self._wait_period(t_start)
        ts1 = self._timestamp()
        measured = ts1 - ts0 if (ts0 is not None and ts1 is not None and ts1 > ts0) else None
        self._move_time += measured if measured is not None else polls * self.control_period
        self._mode = ControlMode.IDLE
        took = measured if measured is not None else polls * self.control_period
        data = {
            "q": q_goal.tolist(),
            "speed": v,
            "accel": a,
            "duration_s": took,
            "max_qd": qd_peak.tolist(),
        }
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

    def __repr__(self) -> str:
        return (
            f"RtdeRobot({self.model.name!r}, host={self.host!r}, "
            f"{1.0 / self.control_period:.0f} Hz, speed_fraction={self.speed_fraction})"
        )
