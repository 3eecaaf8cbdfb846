"""``SupervisedRtdeRobot``: ur_rtde in a child process, so a crash inside the library is a
fault of the run, not the end of the caller's process.

ur_rtde 1.6.5 kills its process with SIGSEGV when a link comes back within its immediate
reconnect (5 of 13 50 ms blips in the issue's walk). Here the three interfaces and the
whole :class:`~urctl.backends.rtde.RtdeRobot` live in a child
(:mod:`~urctl.backends.rtde.child`, started with ``python -m``, talking over a socket
pair); this object, in the caller's process, forwards each Robot-protocol call to it and
owns the dashboard connection. What ends the child's connection ends it the same way:

- the child reports a lost link (a ``disconnect`` fault), or dies (a signal, any exit), or
  stops answering (no heartbeat for :data:`SILENCE_S`: frozen inside the library): the
  child is killed at once (SIGKILL: ur_rtde can neither reconnect nor upload its script
  again), the program is stopped through the dashboard (``stop``, confirmed by
  ``programState``; asked again for up to :data:`DASHBOARD_BUDGET_S` while it does not
  answer), and one :class:`~urctl.errors.RobotFaultError` (``disconnect``) is raised;
- every streamed run has the controller's watchdog set (``setWatchdog`` at
  :data:`~urctl.backends.rtde.session.WATCHDOG_HZ`; servoJ and the child's kicks while the
  caller plans keep it fed), so the control script stops by itself when the link stays
  down and the dashboard cannot be reached either.

Other faults (a protective stop, a stalled stream) are the child's RtdeRobot's, raised here
unchanged. The cost is one round trip over the socket pair per :meth:`servo` (``q()``,
``qd()`` and ``time`` are answered from the state the child read at the end of the last
call while it is younger than a control period); ``benchmarks/rtde_supervised.py`` measures it.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time as _time
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from urctl import se3
from urctl.backends.base import RobotEvent, Tool
from urctl.backends.rtde import dashboard
from urctl.backends.rtde.interfaces import one_line
from urctl.backends.rtde.link import RtdeLink
from urctl.backends.rtde.pacing import WAIT_SPIN_S
from urctl.backends.rtde.robot import RtdeArgs
from urctl.backends.rtde.session import WATCHDOG_HZ
from urctl.backends.rtde.status import fault_advice
from urctl.backends.rtde.wire import decode_error
from urctl.errors import BackendError, FaultKind, RobotFaultError
from urctl.models import URModel

__all__ = ["DASHBOARD_BUDGET_S", "SILENCE_S", "SupervisedRtdeRobot"]

if TYPE_CHECKING:
    from typing_extensions import Unpack

Array = NDArray[np.float64]
log = logging.getLogger("urctl.rtde")

#: The child is frozen (inside ur_rtde with the interpreter lock held) when it sends
#: nothing for this long (s) while a request runs (it beats every 0.05 s).
SILENCE_S = 0.3
#: How long (s) the program is asked to stop through the dashboard after a lost link (a
#: link back within it gets its script stopped at once; later, the 0.6 s watchdog has).
DASHBOARD_BUDGET_S = 0.65
#: Time (s) allowed for the child to start and connect, beyond ``connect_timeout_s``.
START_MARGIN_S = 30.0
#: close(): how long (s) the child gets for its own orderly close (stopScript, disconnect).
CLOSE_WAIT_S = 1.0
#: Requests whose child must show progress (state checks, waits) while they run.
WATCHED = ("servo", "servo_unpaced", "move_joints")
#: How a request is named to the user (``servo`` asks the child for ``servo_unpaced``).
SHOWN = {"servo_unpaced": "servo"}
#: How often (s) the watcher looks at the socket while no request is out.
WATCH_S = 0.02


def _raise_as(fault: RobotFaultError) -> Any:
    def init(self: RobotFaultError) -> None:
        RobotFaultError.__init__(self, fault.kind, str(fault), fault.time_s)

    return init


#: Marks the classes :meth:`SupervisedRtdeRobot._interrupt_owner` raises asynchronously.
_INTERRUPT_MARK = "_urctl_interrupt"


def _drop_interrupts(previous: Any) -> Any:
    """An unraisable hook that drops a fault raised by :meth:`_interrupt_owner` and hands
    anything else to ``previous``.

    An asynchronous exception lands wherever the owner thread happens to be; inside a
    finalizer (``__del__``, a weakref callback, e.g. llvmlite disposing of an object while
    numba compiles) Python cannot raise it and prints it as "Exception ignored in ...",
    a traceback on the user's screen after a fault that should read as one line. Dropping it
    loses nothing: the fault is kept and raised again by the owner's next robot call."""

    def hook(unraisable: Any) -> None:
        if getattr(unraisable.exc_type, _INTERRUPT_MARK, False):
            log.debug("a robot fault landed in a finalizer; the next robot call raises it")
            return
        previous(unraisable)

    setattr(hook, _INTERRUPT_MARK, True)
    return hook


def _install_drop_hook() -> None:
    """Put :func:`_drop_interrupts` in front of the current unraisable hook (once)."""
    if not getattr(sys.unraisablehook, _INTERRUPT_MARK, False):
        sys.unraisablehook = _drop_interrupts(sys.unraisablehook)


class SupervisedRtdeRobot:
    """A UR arm over RTDE with ur_rtde in a child process (see the module docstring).

    Takes :class:`~urctl.backends.rtde.RtdeRobot`'s arguments (the interfaces are always
    ur_rtde's own; ``link.watchdog_hz`` ``None`` sets :data:`WATCHDOG_HZ`) and implements the same protocol: ``servo``, ``move_joints``, ``q``,
    ``qd``, ``time``, ``tcp_pose``, ``tcp_pose_vector``, ``stop``, ``set_tool``,
    ``set_gripper``, ``teach_mode``, ``end_teach_mode``, ``events``, ``info``, ``close``.
    """

    name = "rtde"
    #: raise a fault found while no call is out in the thread that connected (see
    #: :meth:`_interrupt_owner`); set it to False to learn of it at the next call only
    interrupt_owner = True

    def __init__(self, model: URModel, host: str, **kwargs: Unpack[RtdeArgs]) -> None:
        link = kwargs.get("link") or RtdeLink()
        if link.watchdog_hz is None:
            link = dataclasses.replace(link, watchdog_hz=WATCHDOG_HZ)
        self.host = str(host).strip()
        self.dashboard_port: int | None = link.dashboard_port
        self._closed = False
        self._fault: RobotFaultError | None = None
        self._unanswered = 0
        self._snap: tuple[float, Array, Array, float] | None = None
        self._t_robot = 0.0  # robot time (s) of the last state the child sent
        self._events_cache: list[RobotEvent] = []
        self._stderr: list[str] = []
        #: held while a request is out (the caller's thread reads its own answer); the
        #: watcher thread reads the socket only while it can take it
        self._io = threading.Lock()
        self._last_heard = _time.monotonic()
        self._progress: tuple[int | None, float] = (None, self._last_heard)
        self._owner = threading.get_ident()
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        src = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [src, env.get("PYTHONPATH")]))
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "urctl.backends.rtde.child", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=env,
            start_new_session=False,
        )
        theirs.close()
        self._sock = ours
        self._conn = Connection(os.dup(ours.fileno()))
        threading.Thread(
            target=self._drain_stderr, name="urctl-rtde-child-err", daemon=True
        ).start()
        self._conn.send({"model": model, "host": host, **kwargs, "link": link})
        timeout = float(link.connect_timeout_s) + START_MARGIN_S
        with self._io:
            info = self._wait_reply("connect", timeout)
        self.model: URModel = info["model"]
        self.control_period: float = float(info["control_period"])
        self.speed_fraction: float = float(info["speed_fraction"])
        self.lookahead_time: float = float(info["lookahead_time"])
        self.gain: float = float(info["gain"])
        self.gripper_output: int | None = info["gripper_output"]
        self.max_stream_gap_s: float = float(info["max_stream_gap_s"])
        self.stall_periods: int = int(info["stall_periods"])
        self.controller_version: tuple[int, ...] | None = info["controller_version"]
        self.controller_timestamp0: float | None = info["controller_timestamp0"]
        self.watchdog_hz: float | None = info["watchdog_hz"]
        self._tool: Tool = info["tool"]
        self._watcher = threading.Thread(target=self._watch, name="urctl-rtde-watch", daemon=True)
        self._watcher.start()

    # -- the protocol ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Robot time (s) since connecting (the controller's RTDE timestamp)."""
        snap = self._fresh()
        if snap is not None:
            return snap[3]
        return float(self._request("time"))

    @property
    def tool(self) -> Tool:
        return self._tool

    @property
    def fault(self) -> RobotFaultError | None:
        """The fault that stopped this robot, or ``None``."""
        return self._fault

    @property
    def overruns(self) -> int:
        return int(self._request("overruns"))

    def q(self) -> Array:
        """Measured joint positions (rad)."""
        snap = self._fresh()
        return snap[1].copy() if snap is not None else np.asarray(self._request("q"))

    def qd(self) -> Array:
        """Measured joint velocities (rad/s)."""
        snap = self._fresh()
        return snap[2].copy() if snap is not None else np.asarray(self._request("qd"))

    def servo(self, q_target: NDArray[np.float64]) -> None:
        """One servoJ target (rad), returning at the end of the control period (see
        :meth:`RtdeRobot.servo <urctl.backends.rtde.RtdeRobot.servo>`). The child answers
        once the target is handed over (``servo_unpaced``) and this process waits out the
        period: the answer's trip is then inside the period, not on the next target's path."""
        t_end = float(self._request("servo_unpaced", np.asarray(q_target, dtype=np.float64)))
        left = t_end - WAIT_SPIN_S - _time.monotonic()
        if left > 0.0:
            _time.sleep(left)
        while _time.monotonic() < t_end:  # the last WAIT_SPIN_S: a sleep wakes too late
            pass

    def move_joints(self, path: NDArray[np.float64], speed: float, accel: float) -> None:
        """moveJ through ``path`` ``(n, 6)`` (rad) at ``speed`` (rad/s), ``accel`` (rad/s^2)."""
        self._request("move_joints", np.asarray(path, dtype=np.float64), speed, accel)

    def movej_caps(self, speed: float, accel: float) -> tuple[float, float]:
        result = self._request("movej_caps", speed, accel)
        return float(result[0]), float(result[1])

    def stop(self) -> None:
        """Stop motion now (a no-op when idle, after a fault or after close)."""
        if self._closed or self._fault is not None:
            return
        self._request("stop")

    def set_tool(self, tool: Tool) -> None:
        self._request("set_tool", tool)
        self._tool = tool

    def set_gripper(self, closed: bool) -> None:
        self._request("set_gripper", bool(closed))

    def events(self) -> list[RobotEvent]:
        """Events so far, oldest first (the child's, kept here once it is gone)."""
        if not self._closed and self._fault is None:
            with contextlib.suppress(BackendError):
                self._events_cache = list(self._request("events"))
        return list(self._events_cache)

    def tcp_pose(self) -> Array:
        """``T_base_tcp`` (4x4, m) as the robot reports it."""
        return se3.pose_from_vector(self.tcp_pose_vector())

    def tcp_pose_vector(self) -> Array:
        """The TCP pose the robot reports, ``[x, y, z, rx, ry, rz]`` in ``base`` (m, rad)."""
        return np.asarray(self._request("tcp_pose_vector"), dtype=np.float64)

    def teach_mode(self) -> None:
        self._request("teach_mode")

    def end_teach_mode(self) -> None:
        if not self._closed and self._fault is None:
            self._request("end_teach_mode")

    def info(self) -> dict[str, Any]:
        out = dict(self._request("info")) if self._fault is None else {"backend": self.name}
        out["supervised"] = True
        return out

    def close(self) -> None:
        """Stop motion and the control script, and end the child; safe to call twice.
        After a fault that lost the link the child is gone already."""
        if self._closed:
            return
        self._closed = True
        lost = self._fault is not None and self._fault.kind == FaultKind.DISCONNECT
        if self._proc.poll() is None and not lost:
            with contextlib.suppress(BaseException):
                self._events_cache = list(self._exchange("events", (), CLOSE_WAIT_S))
                self._exchange("close", (), CLOSE_WAIT_S)
        with self._io:
            self._kill()

    def __repr__(self) -> str:
        rate = 1.0 / self.control_period
        return f"SupervisedRtdeRobot({self.model.name!r}, host={self.host!r}, {rate:.0f} Hz)"

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            if self._proc.poll() is None:
                self._proc.kill()

    # -- the link to the child ---------------------------------------------------------------
    def _fresh(self) -> tuple[float, Array, Array, float] | None:
        snap = self._snap
        if snap is None or _time.monotonic() - snap[0] > self.control_period:
            return None
        return snap

    def _request(self, method: str, *args: Any) -> Any:
        if self._closed:
            raise BackendError("this robot connection is closed; connect again")
        if self._fault is not None:
            raise self._fault
        return self._exchange(method, args, None)

    def _exchange(self, method: str, args: tuple[Any, ...], timeout: float | None) -> Any:
        with self._io:
            if self._fault is not None and method not in ("events", "close"):
                raise self._fault  # found by the watcher meanwhile
            return self._send_and_wait(method, args, timeout)

    def _send_and_wait(self, method: str, args: tuple[Any, ...], timeout: float | None) -> Any:
        self._snap = None
        self._progress = (None, _time.monotonic())  # the first beat sets the baseline
        try:
            self._conn.send((method, args))
        except OSError:  # the child closed its end: found at the send, between two calls
            self._lost(self._death(method))
        return self._wait_reply(method, timeout)

    def _wait_reply(self, method: str, timeout: float | None) -> Any:
        """The answer to the last request; beats in between are skipped. A dead or silent
        child is a lost link (:meth:`_lost`)."""
        t_end = None if timeout is None else _time.monotonic() + timeout
        shown = SHOWN.get(method, method)
        self._unanswered += 1
        while True:
            wait = SILENCE_S if t_end is None else min(SILENCE_S, t_end - _time.monotonic())
            try:
                ready = self._conn.poll(max(0.0, wait))
                msg = self._conn.recv() if ready else None
            except (EOFError, OSError):
                self._lost(self._death(method))
            if msg is None:
                if t_end is not None and _time.monotonic() < t_end:
                    continue
                if t_end is None and _time.monotonic() - self._last_heard < SILENCE_S:
                    continue
                self._lost(
                    f"the ur_rtde client process did not answer {shown} within "
                    f"{SILENCE_S if t_end is None else timeout:g} s"
                )
            self._last_heard = _time.monotonic()
            if msg[0] == "beat":
                if self._stuck(method, msg[1]):
                    self._lost(
                        f"the ur_rtde client process is stuck inside the library ({shown} "
                        f"made no progress for {SILENCE_S:g} s)"
                    )
                continue
            if msg[0] == "fault":
                break  # found while idle, read here first: the answer is skipped later
            self._unanswered -= 1
            if self._unanswered > 0:
                continue  # the answer to a request interrupted earlier (Ctrl-C)
            break
        kind, payload, snap = msg
        self._keep_snapshot(snap)
        if kind == "ok":
            return payload
        err = decode_error(payload)
        if isinstance(err, RobotFaultError):
            self._fault = err
            if err.kind == FaultKind.DISCONNECT:
                self._end_after_loss()
        raise err

    def _stuck(self, method: str, progress: int | None) -> bool:
        """A servo or moveJ request whose child made no progress (no state check, no wait
        slice) for :data:`SILENCE_S`: inside a ur_rtde call that does not come back."""
        now = _time.monotonic()
        if progress is None or progress != self._progress[0] or method not in WATCHED:
            self._progress = (progress, now)
            return False
        return now - self._progress[1] > SILENCE_S

    def _keep_snapshot(self, snap: Any) -> None:
        if snap is not None:
            self._snap = (_time.monotonic(), np.asarray(snap[0]), np.asarray(snap[1]), snap[2])
            self._t_robot = float(snap[2])

    def _watch(self) -> None:
        """While no request is out: read what the child sends unasked (beats, a fault found
        while the caller plans), notice its death or silence, and act at once: the fault
        is handled (the child ended and the program stopped after a lost link) and raised
        in the thread that connected (:meth:`_interrupt_owner`)."""
        while not self._closed and self._fault is None:
            _time.sleep(WATCH_S)
            if not self._io.acquire(blocking=False):
                continue  # a request is out: its thread reads the socket
            try:
                if self._closed or self._fault is not None:
                    return
                found = self._watch_once()
            finally:
                self._io.release()
            if found is not None:
                self._interrupt_owner(found)
                return

    def _watch_once(self) -> RobotFaultError | None:
        try:
            while self._conn.poll(0):
                msg = self._conn.recv()
                self._last_heard = _time.monotonic()
                if msg[0] == "fault":
                    self._keep_snapshot(msg[2])
                    err = decode_error(msg[1])
                    if not isinstance(err, RobotFaultError):
                        return None
                    self._fault = err
                    if err.kind == FaultKind.DISCONNECT:
                        self._end_after_loss()
                    return err
        except (EOFError, OSError):
            detail = self._death("planning")
        else:
            if _time.monotonic() - self._last_heard < SILENCE_S:
                return None
            detail = f"the ur_rtde client process sent nothing for {SILENCE_S:g} s"
        try:
            self._lost(detail)
        except RobotFaultError as exc:
            return exc
        return None

    def _interrupt_owner(self, fault: RobotFaultError) -> None:
        """Raise ``fault`` in the thread that connected, as Ctrl-C would raise
        KeyboardInterrupt: a caller busy planning between two robot calls learns of it at
        once, not at its next call (which raises it as well). Where it cannot be raised (in a
        finalizer) it is dropped quietly (:func:`_drop_interrupts`), and that next call
        raises it."""
        if self._closed or not self.interrupt_owner:
            return
        cls = type(
            "RobotFaultError",
            (RobotFaultError,),
            {
                "__init__": _raise_as(fault),
                "__module__": RobotFaultError.__module__,
                _INTERRUPT_MARK: True,
            },
        )
        _install_drop_hook()
        ctypes.pythonapi.PyThreadState_SetAsyncExc(
            ctypes.c_ulong(self._owner), ctypes.py_object(cls)
        )

    def _death(self, method: str) -> str:
        method = SHOWN.get(method, method)
        rc = None
        with contextlib.suppress(subprocess.TimeoutExpired):
            rc = self._proc.wait(0.05)
        if rc is not None and rc < 0:
            try:
                sig = signal.Signals(-rc).name
            except ValueError:
                sig = f"signal {-rc}"
            return f"the ur_rtde client process crashed ({sig}) during {method}"
        if rc is None:
            return f"the ur_rtde client process is gone (its end closed at {method})"
        return f"the ur_rtde client process ended (exit code {rc}) during {method}"

    def _lost(self, detail: str) -> NoReturn:
        """The link is lost (the child died or froze): end the child, stop the program
        through the dashboard, raise one ``disconnect`` fault."""
        # the last robot time the child reported (a request out clears the snapshot; a lost
        # link mid-request said t=0.000 s)
        t = self._snap[3] if self._snap is not None else self._t_robot
        msg = (
            f"robot at {self.host} stopped at t={t:.3f} s: {one_line(detail)}; "
            f"{fault_advice(FaultKind.DISCONNECT)}"
        )
        self._fault = RobotFaultError(FaultKind.DISCONNECT, msg, t)
        self._events_cache.append(
            RobotEvent(t, "fault", {"kind": FaultKind.DISCONNECT, "message": msg})
        )
        tail = [x for x in self._stderr[-3:] if x.strip()]
        if tail:
            log.debug("ur_rtde client process stderr: %s", " | ".join(tail))
        self._end_after_loss()
        raise self._fault

    def _end_after_loss(self) -> None:
        """Kill the child (after taking its events, if it still answers at once) and stop
        the program through the dashboard."""
        if self._proc.poll() is None and self._unanswered == 0:
            with contextlib.suppress(BaseException):
                self._events_cache = list(self._send_and_wait("events", (), 0.05))
        self._kill()
        if self.dashboard_port is not None:
            dashboard.stop_program(
                self.host, self.dashboard_port, _time.monotonic() + DASHBOARD_BUDGET_S
            )

    def _kill(self) -> None:
        if self._proc.poll() is None:
            with contextlib.suppress(OSError):
                self._proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._proc.wait(0.5)
        for c in (self._conn, self._sock):
            with contextlib.suppress(OSError):
                c.close()

    def _drain_stderr(self) -> None:
        stream = self._proc.stderr
        if stream is None:
            return
        for raw in stream:
            line = raw.decode("utf-8", "replace").rstrip("\n")
            self._stderr.append(line)
            del self._stderr[:-50]
            log.debug("ur_rtde client process: %s", line)
