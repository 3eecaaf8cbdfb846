"""ur_rtde in a supervised child process (:class:`~urctl.backends.rtde.SupervisedRtdeRobot`),
end to end: the real ur_rtde in the child against ``urctl controller``.

What is shown here: the protocol calls cross the process boundary (servo, moveJ, the
cached state, events, close); the controller's watchdog is set; a child that crashes
(SIGSEGV, as ur_rtde 1.6.5's reconnect race does), freezes (SIGSTOP: a C++ call holding
the interpreter lock) or loses its link is a ``disconnect`` fault of the caller, never the
end of the caller's process, and the control script is stopped afterwards, also when the
caller was not inside a robot call (it is interrupted with the fault). Timings (how soon)
are benchmarks/rtde_faults.py's and benchmarks/rtde_supervised.py's; the bounds here are
seconds wide so load cannot break them.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

pytest.importorskip("rtde_control")

import urctl
from controller_proc import running_controller
from urctl.backends.rtde import (
    WATCHDOG_HZ,
    RtdeLink,
    RtdeRobot,
    SupervisedRtdeRobot,
    connect,
)
from urctl.errors import FaultKind, JointLimitError, RobotFaultError

pytestmark = pytest.mark.xdist_group("ur_rtde")

UR5E = urctl.model("ur5e")
#: A fault found while the caller waits must reach it within this (s): the watcher looks
#: every 20 ms and the child is silent for 0.3 s at most; 10 s of room for a loaded machine.
ARRIVAL_BOUND_S = 10.0
#: The control script must show stopped within this (s) of the fault (dashboard answer).
STOPPED_BOUND_S = 5.0


@pytest.fixture(autouse=True)
def _stall_window(monkeypatch):
    # the emulator next to other jobs on 2 shared cores: its stream can pause 20-50 ms
    monkeypatch.setenv("URCTL_RTDE_STALL_S", "1.0")
    monkeypatch.delenv("URCTL_RTDE_IN_PROCESS", raising=False)


def wait_stopped(ctl) -> str:
    t_end = time.monotonic() + STOPPED_BOUND_S
    state = ""
    while time.monotonic() < t_end:
        try:
            state = ctl.dashboard("programState", timeout=1.0)
        except OSError:
            state = ""
        if state.startswith("STOPPED"):
            return state
        time.sleep(0.05)
    return state


def wait_for_fault(robot) -> RobotFaultError:
    """Sleep in small steps (as a caller busy planning) until the fault arrives."""
    t_end = time.monotonic() + ARRIVAL_BOUND_S
    try:
        while time.monotonic() < t_end:
            time.sleep(0.01)
    except RobotFaultError as exc:
        return exc
    pytest.fail(f"no fault reached the caller within {ARRIVAL_BOUND_S} s")


def test_connect_gives_the_supervised_robot_and_a_stand_in_stays_in_process():
    from rtde_standin import StandinController

    r = connect(UR5E, "10.0.0.1", link=RtdeLink(interfaces=StandinController("ur5e").interfaces()))
    try:
        assert isinstance(r, RtdeRobot)
    finally:
        r.close()


def test_calls_cross_the_process_and_the_watchdog_is_set():
    with running_controller(backend="kinematic") as ctl:
        r = connect(UR5E, ctl.host)
        try:
            assert isinstance(r, SupervisedRtdeRobot)
            assert r.watchdog_hz == WATCHDOG_HZ
            assert ctl.state()["watchdog_hz"] == WATCHDOG_HZ
            q0 = r.q()
            np.testing.assert_allclose(q0, UR5E.home, atol=1e-9)
            for k in range(1, 51):
                r.servo(q0 + np.array([0, 0, 0, 0, 0, 2e-4 * k]))
            # the joints the controller reports followed the stream (servoJ lags a little)
            assert r.q()[5] > 0.0
            r.move_joints(np.array([q0 + 0.05]), 0.5, 1.0)
            np.testing.assert_allclose(r.q(), q0 + 0.05, atol=2e-3)
            with pytest.raises(JointLimitError):  # raised in the child, rebuilt here
                r.servo(q0 + np.array([10.0, 0, 0, 0, 0, 0]))
            # the caller plans for a while: the child kicks the watchdog meanwhile
            time.sleep(3.0 / WATCHDOG_HZ)
            assert ctl.dashboard("programState").startswith("PLAYING")
            assert ctl.state()["watchdog_stops"] == 0
            kinds = [e.kind for e in r.events()]
            assert kinds[0] == "connect" and "move_joints" in kinds
        finally:
            r.close()
        assert wait_stopped(ctl).startswith("STOPPED")
        assert r.events()[0].kind == "connect"  # kept after close


@pytest.mark.parametrize("sig", [signal.SIGSEGV, signal.SIGKILL])
def test_a_crash_of_the_library_is_a_disconnect_fault_and_the_script_is_stopped(sig):
    with running_controller(backend="kinematic") as ctl:
        r = connect(UR5E, ctl.host)
        r.interrupt_owner = False  # this test asks for the fault in its own call
        try:
            q0 = r.q()
            for _ in range(20):
                r.servo(q0)
            os.kill(r._proc.pid, sig)
            with pytest.raises(RobotFaultError) as ei:
                for _ in range(5000):
                    r.servo(q0)
            assert ei.value.kind == FaultKind.DISCONNECT
            assert f"crashed ({sig.name})" in str(ei.value)
            assert "\n" not in str(ei.value)
            # the time is the last one the child reported (20 periods and more), not 0
            assert ei.value.time_s >= 19 * r.control_period, str(ei.value)
            with pytest.raises(RobotFaultError):  # every later call: the same fault
                r.q()
        finally:
            r.close()
        assert wait_stopped(ctl).startswith("STOPPED")


def test_a_crash_while_the_caller_plans_interrupts_the_caller():
    with running_controller(backend="kinematic") as ctl:
        r = connect(UR5E, ctl.host)
        try:
            q0 = r.q()
            for _ in range(20):
                r.servo(q0)
            os.kill(r._proc.pid, signal.SIGSEGV)
            exc = wait_for_fault(r)
            assert exc.kind == FaultKind.DISCONNECT and "SIGSEGV" in str(exc)
            assert isinstance(exc, RobotFaultError)
            assert r.fault is not None and r.fault.kind == FaultKind.DISCONNECT
        finally:
            r.close()
        assert wait_stopped(ctl).startswith("STOPPED")


def test_a_frozen_child_is_a_lost_link():
    with running_controller(backend="kinematic") as ctl:
        r = connect(UR5E, ctl.host)
        r.interrupt_owner = False
        try:
            q0 = r.q()
            os.kill(r._proc.pid, signal.SIGSTOP)
            with pytest.raises(RobotFaultError) as ei:
                r.servo(q0)
            assert ei.value.kind == FaultKind.DISCONNECT
            assert "did not answer" in str(ei.value) or "sent nothing" in str(ei.value)
        finally:
            r.close()
        assert r._proc.poll() is not None  # killed, also while stopped
        assert wait_stopped(ctl).startswith("STOPPED")


@pytest.mark.parametrize("kind", ["rtde_drop", "connection_drop"])
def test_a_link_lost_while_the_caller_plans_ends_the_run(kind):
    with running_controller(backend="kinematic") as ctl:
        r = connect(UR5E, ctl.host)
        try:
            q0 = r.q()
            for _ in range(20):
                r.servo(q0)
            assert ctl.command(f"fault {kind} 0.05") == "ok"
            exc = wait_for_fault(r)
            assert exc.kind == FaultKind.DISCONNECT, str(exc)
        finally:
            r.close()
        assert wait_stopped(ctl).startswith("STOPPED")
        st = ctl.state()
        # ur_rtde could not upload its script again behind our back: its process is gone
        assert not st["program_running"]


def test_the_servo_request_is_watched_for_progress(monkeypatch):
    """``servo`` asks the child for ``servo_unpaced``: a child that goes on beating but makes
    no progress inside that request for SILENCE_S is stuck inside the library (a lost link),
    as for every servo call; and the user reads ``servo`` in the message, not the request."""
    from urctl.backends.rtde import supervised

    r = object.__new__(SupervisedRtdeRobot)
    sent = []
    monkeypatch.setattr(r, "_request", lambda method, *args: sent.append(method) or 0.0)
    r.servo(np.zeros(6))
    (method,) = sent
    r._progress = (7, time.monotonic() - 2 * supervised.SILENCE_S)
    assert r._stuck(method, 7)  # the same progress count for twice the silence: stuck
    assert not r._stuck(method, 8)  # progress: not stuck
    assert supervised.SHOWN.get(method, method) == "servo"


class _Finalizer:
    """Raises the interrupt on its own thread from inside ``__del__`` and runs on, so the
    asynchronous fault lands in the finalizer (as it did under load in llvmlite's)."""

    def __init__(self, robot: SupervisedRtdeRobot, fault: RobotFaultError) -> None:
        self.robot, self.fault = robot, fault

    def __del__(self) -> None:
        self.robot._interrupt_owner(self.fault)
        for _ in range(100_000):  # bytecode to run: the pending exception is raised here
            pass


class _Other:
    def __del__(self) -> None:
        raise ValueError("not a robot fault")


def test_a_fault_that_lands_in_a_finalizer_prints_nothing(monkeypatch):
    """No child or controller is needed: the interrupt is the real ``_interrupt_owner`` on a
    robot object that owns this thread. Python reports an exception raised in ``__del__``
    to ``sys.unraisablehook`` (which prints "Exception ignored in ..."); the fault must not
    get there, while other unraisable exceptions still must."""
    seen: list[type] = []
    monkeypatch.setattr("sys.unraisablehook", lambda u: seen.append(u.exc_type))
    robot = object.__new__(SupervisedRtdeRobot)
    robot._closed = False
    robot._owner = __import__("threading").get_ident()
    fault = RobotFaultError(FaultKind.DISCONNECT, "the link was lost", 1.0)
    f = _Finalizer(robot, fault)
    del f
    assert seen == []
    o = _Other()
    del o
    assert seen == [ValueError]
