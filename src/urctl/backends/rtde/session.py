"""The connection machinery behind :class:`~urctl.backends.rtde.RtdeRobot`: bounded calls
into ur_rtde on worker threads, the fault checks and what a fault does, the teardown after
a lost link and ``close()``.

ur_rtde is not written for calls from several threads at once; the rules kept here: a
control-interface call runs on one worker at a time (:class:`Caller` for servoJ, a fresh
thread for a blocking command); while one is in flight only the receive interface is read
(and the control interface's ``initPeriod``/``waitPeriod``, which only read the steady
clock and sleep); the servoJ handed over in one period is collected before the next
period's fault check or any other command;
the control interface is never disconnected while a call is inside it; threads that may
still be inside the library are waited for at interpreter exit (:data:`EXIT_WAIT_S`).
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Callable
from enum import Enum
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from urctl.backends.base import RobotEvent
from urctl.backends.rtde import dashboard
from urctl.backends.rtde.capture import library_output
from urctl.backends.rtde.interfaces import library_said, one_line, quiet
from urctl.backends.rtde.status import (
    Fault,
    StallWatch,
    fault_advice,
    read_fault,
    receive_program_running,
)
from urctl.backends.rtde.workers import (
    EXIT_WAIT_S,
    PENDING,
    WHY_STOPPED_S,
    Caller,
    Running,
    keep_forever,
    release_later,
)
from urctl.errors import BackendError, FaultKind, RobotFaultError

Array = NDArray[np.float64]

#: Deceleration for ``stopJ`` (rad/s^2 of the leading joint): the planning limit of the
#: models (ur_rtde's default is 2.0).
STOPJ_DECEL = 4.0
#: Deceleration for ``servoStop`` (ur_rtde's default and unit).
SERVO_STOP_DECEL = 10.0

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
#: How long (s) a command waits at most for the servoJ handed over last period to leave
#: ur_rtde before the command is given up (ur_rtde answers servoJ within microseconds;
#: longer means it is reconnecting inside the call).
RT_SETTLE_S = 0.01
#: The watchdog's minimum kick frequency (Hz) a supervised connection sets (``setWatchdog``):
#: the control script stops when no RTDE write of the command register reached the
#: controller for 0.6 s. With the dashboard stop retried for 0.65 s after a lost link
#: (supervised.DASHBOARD_BUDGET_S) every loss is covered: a link back within the retries
#: gets its script stopped by the dashboard, a longer loss has had it stopped by the
#: watchdog (1 Hz and 0.5 s left 0.5 s all-ports losses PLAYING when the controller answered
#: again: 3 of 3 in the library fault matrix). Slower than any synchronous command the
#: client waits on (a ``servoStop``, a ``stopJ`` from the capped speed: under 0.25 s); 2 Hz
#: stopped a starved client (nice 10, load 12) once.
WATCHDOG_HZ = 1.0 / 0.6
#: What ur_rtde prints (lower case) when its link is gone: its reconnect messages and the
#: socket errors of its receive threads ("RTDEReceiveInterface boost system Exception:
#: (asio.misc:2) End of file" after a 50 ms cut, with no reconnect line yet). A stalled
#: or program-stopped state seen with one of them is the lost link, not a stall.
LOST_LINK_WORDS = (
    "reconnect",
    "lost connection",
    "end of file",
    "could not receive",
    "is disconnected",
    "connection reset",
    "broken pipe",
)
#: How often (s) the watchdog is kicked while a moveJ is polled (servoJ kicks it itself).
KICK_PERIOD_S = 0.05
#: Slider positions below this count as "speed slider below 100 %" (RTDE
#: target_speed_fraction, 0..1).
FULL_SPEED_FRACTION = 0.999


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


class RtdeSession:
    """What :class:`~urctl.backends.rtde.RtdeRobot` is made of besides the Robot protocol
    (a base class; the attributes are set by RtdeRobot's constructor)."""

    host: str
    control_period: float
    max_stream_gap_s: float
    dashboard_port: int | None
    last_clean_check_s: float | None
    _ctrl: Any
    _rcv: Any
    _io: Any
    _closed: bool
    _fault: RobotFaultError | None
    _mode: ControlMode
    _moving: bool
    _streaming: bool
    _t_period: Any
    _inflight: threading.Thread | Caller | None
    _caller: Caller | None
    #: a servoJ handed to the caller thread whose outcome is not collected yet
    _rt_pending: bool
    _rt_fn: Callable[..., Any]
    _rt_t0: float
    #: the receive interface has shown the program running since connecting
    _rcv_program_seen: bool
    _teardown: threading.Thread | None
    _captured: bool
    _own: bool
    _library_lines: list[str]
    _events: list[RobotEvent]
    _ts0: float | None
    _t_last: float
    _periods: int
    _move_time: float
    _stall: StallWatch
    watchdog_hz: float | None
    #: counts the state checks and waits of every call (read by the child's heartbeat: a
    #: call stuck inside ur_rtde stops it)
    progress: int = 0
    controller_version: tuple[int, ...] | None
    _kicked: float

    @property
    def time(self) -> float:  # pragma: no cover - RtdeRobot's
        raise NotImplementedError

    def _call(self, fn: Callable[..., Any], *args: Any) -> Any:  # pragma: no cover
        raise NotImplementedError

    def _library_exception(self, fn: Callable[..., Any], exc: Exception) -> NoReturn:
        raise NotImplementedError  # pragma: no cover - RtdeRobot's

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
                self._dashboard_stop(t_end - 0.25)
            if self._teardown is not None:
                self._teardown.join(max(0.0, t_end - _time.monotonic() - 0.15))
            if by_dashboard:
                # once more after the library was told to stop: its own reconnect may have
                # uploaded the script again in between (0.06 s left for the rest)
                self._dashboard_stop(t_end - 0.06)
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
                        target=release_later, args=(pend,), name="urctl-rtde-release", daemon=True
                    ).start()

    def script_running(self) -> bool | None:
        """Whether the controller runs a program, asked through the dashboard server
        (``programState``); ``None`` when it did not answer or no dashboard port is set."""
        if self.dashboard_port is None:
            return None
        return dashboard.program_running(self.host, self.dashboard_port, DASHBOARD_TIMEOUT_S)

    def kick_watchdog(self, every: float = 0.0) -> None:
        """Kick the controller's watchdog (``kickWatchdog``) and check the robot's state, when
        a watchdog is set, no command runs (a servoJ handed over last period is collected
        first) and the last write of the command register (a kick or a servoJ) is at least
        ``every`` s old. Raises :class:`~urctl.errors.RobotFaultError` for a fault found (a
        lost link); a no-op after a fault, after close and without a watchdog. The
        supervising process calls it between the caller's requests
        (:mod:`~urctl.backends.rtde.child`)."""
        if self.watchdog_hz is None or self._closed or self._fault is not None:
            return
        if _time.monotonic() - self._kicked < every or self._mode is ControlMode.MOVEJ:
            return
        if not self._settle_inflight(self.control_period):
            return
        self._call(self._ctrl.kickWatchdog)
        self._kicked = _time.monotonic()
        self._check_faults()

    def _set_watchdog(self, hz: float) -> None:
        """``setWatchdog(hz)``: the control script stops when the command register is not
        written at ``hz`` (servoJ and kickWatchdog write it). Only where ur_rtde has it."""
        fn = getattr(self._ctrl, "setWatchdog", None)
        if fn is None or getattr(self._ctrl, "kickWatchdog", None) is None:
            return
        if self._blocking(fn, hz) is False:
            self._check_faults()
            raise BackendError(f"the robot at {self.host} refused setWatchdog({hz:g})")
        self.watchdog_hz = hz
        self._kicked = _time.monotonic()

    def _kick_due(self) -> None:
        """A kick during a moveJ's polling (nothing else writes the command register then)."""
        if self.watchdog_hz is not None and _time.monotonic() - self._kicked >= KICK_PERIOD_S:
            self._call(self._ctrl.kickWatchdog)
            self._kicked = _time.monotonic()

    def _version_list(self) -> list[int] | None:
        return list(self.controller_version) if self.controller_version else None

    def _why_stopped(self, kind: FaultKind, detail: str) -> tuple[FaultKind, str]:
        """A protective, emergency or safeguard stop behind a stopped program, if the
        receive interface shows one within :data:`WHY_STOPPED_S`."""
        t_end = _time.monotonic() + WHY_STOPPED_S
        while True:
            found = read_fault(Running(), self._rcv)
            if found is not None and found.kind != FaultKind.NOT_RUNNING:
                return found.kind, f"{found.detail} ({detail})"
            if _time.monotonic() >= t_end:
                return kind, detail
            _time.sleep(self.control_period)

    def _asks_dashboard(self) -> bool:
        """Dashboard queries only for ur_rtde's own connections (not a stand-in)."""
        return self._own and self.dashboard_port is not None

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
            self.progress += 1
            # the receive side only: the control interface is inside the call (ur_rtde
            # replaces its cached state when it reconnects in there; reading it now races)
            found = read_fault(Running(), self._rcv)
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
        """True when no ur_rtde command is still running: neither an abandoned one nor the
        last servoJ handed to the caller thread (waits ``wait_s``, for that servoJ at least
        :data:`RT_SETTLE_S`; its outcome is dropped here: the fault checks or the next
        command see what it saw)."""
        if self._rt_pending:
            caller = self._caller
            self._rt_pending = False
            if caller is not None and not caller.wait(max(wait_s, RT_SETTLE_S)):
                self._inflight = caller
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
                keep_forever(o)
        if not objs:
            return

        busy = self._inflight  # a control-interface call still running (abandoned)
        t_end = _time.monotonic() + CLOSE_BUDGET_S

        def teardown() -> None:
            def start(o: Any) -> threading.Thread:
                t = threading.Thread(target=quiet, args=(o.disconnect,), daemon=True)
                t.start()
                if self._own:
                    PENDING.append(t)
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
            PENDING[:] = [t for t in PENDING if t.is_alive()]
            PENDING.append(self._teardown)
            if busy is not None:
                PENDING.append(busy)

    def _dashboard_stop(self, t_end: float) -> None:
        """After a lost link: ``stop`` through the dashboard unless ``programState`` already
        says STOPPED, and ask again until it does. A dashboard that does not answer (the
        link still down) is asked again every :data:`~urctl.backends.rtde.dashboard.RETRY_S`, all within the
        close budget ``t_end``: a link back within it gets its script stopped."""
        port = self.dashboard_port
        if port is None or not self._own:
            return
        dashboard.stop_program(self.host, port, t_end)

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
            any(word in x.lower() for word in LOST_LINK_WORDS) for x in self._library_lines[-20:]
        )

    def _time_quiet(self) -> float:
        try:
            return self.time
        except Exception:
            return self._periods * self.control_period + self._move_time

    def _timestamp(self) -> float | None:
        fn = getattr(self._rcv, "getTimestamp", None)
        if fn is None:
            return None
        t = quiet(fn)
        return float(t) if isinstance(t, (int, float)) else None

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
        self._moving = self._streaming = False
        self._t_period = None

    def _check_faults(self) -> None:
        """Read the robot's state (cached RTDE data, no round trip) and raise on a fault.

        A stopped program is looked for on both RTDE streams: the control interface's
        (``isProgramRunning``) and the receive interface's robot_status_bits, whose
        timestamp :attr:`last_clean_check_s` records; the latter counts once it has shown
        the program running (right after connecting it may still show the time before
        the script started)."""
        self.progress += 1  # the supervisor's sign that this process is not stuck
        ts = self._timestamp()  # before: ur_rtde's cache only moves forward
        found = read_fault(self._ctrl, self._rcv)
        if found is not None:
            self._raise_fault(*found)
        running = receive_program_running(self._rcv)
        if running:
            self._rcv_program_seen = True
        elif running is False and self._rcv_program_seen:
            self._raise_fault(
                FaultKind.PROGRAM_STOPPED, "the receive data shows no program running"
            )
        rcv_speed = getattr(self._rcv, "getTargetSpeedFraction", None)
        if rcv_speed is not None and self._mode is not ControlMode.TEACH:
            frac = quiet(rcv_speed)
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

    def _read_q(self) -> Array:
        return self._vec6(self._rcv.getActualQ, "getActualQ")

    def _async_running(self) -> bool:
        ex = getattr(self._ctrl, "getAsyncOperationProgressEx", None)
        if ex is not None:
            st = self._call(ex)
            return bool(st.isAsyncOperationRunning())
        return int(self._call(self._ctrl.getAsyncOperationProgress)) >= 0
