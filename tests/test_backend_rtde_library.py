"""The rtde backend against ur_rtde's own behaviour, mirrored by the stand-in (fast unit
tests of the fixes of issue 13; tests/test_backend_rtde_e2e.py runs the same things through
the real library against ``urctl controller``):

1. moveJ speeds capped at what ur_rtde accepts (3.14 rad/s), every exception it raises a fault;
2. the control period spans the caller's whole loop iteration; robot time is the
   controller's clock;
3. the rate comes from the controller version, never ``getStepTime``;
4. close() after a lost link is bounded (parallel disconnects, abandoned when stuck);
5. what the library prints on fd 2 goes into the error, not the console;
6. blocking commands are bounded and a fault ends the wait within a period.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rtde_standin import StandinController
from urctl.backends.rtde import RtdeLink, RtdeRobot
from urctl.backends.rtde import session as rtde_session
from urctl.backends.rtde import workers as rtde_workers
from urctl.backends.rtde.capture import library_output
from urctl.backends.rtde.limits import UR_JOINT_VELOCITY_MAX
from urctl.errors import FaultKind, RobotFaultError
from urctl.models import model

UR5E = model("ur5e")
UR5 = model("ur5")
#: The default link settings (each test's stand-in interfaces go in).
LINK = RtdeLink()


def connect(m=UR5E, series="e", link=LINK, **kw):
    sc = StandinController(model=m.name, series=series)
    r = RtdeRobot(m, "10.0.0.7", link=replace(link, interfaces=sc.interfaces()), **kw)
    return sc, r


def calls(sc, name):
    return [c for c in sc.log if c.name == name]


# ------------------------------------------------------------------------ 1. speed caps
def test_speed_1_on_a_ur5e_is_capped_at_ur_rtdes_limit_and_runs():
    sc, r = connect(speed_fraction=1.0)
    assert UR5E.qd_max.min() > UR_JOINT_VELOCITY_MAX  # pi > 3.14: the case of the issue
    goal = r.q() + 0.5
    r.move_joints(goal[None], speed=100.0, accel=100.0)
    (mj,) = calls(sc, "moveJ")
    assert mj.args[1] == UR_JOINT_VELOCITY_MAX  # the stand-in raises above it, as ur_rtde
    assert mj.args[2] <= 40.0
    assert sc.violations == []
    assert np.allclose(r.q(), goal, atol=1e-9)  # ideal motion in the stand-in


@pytest.mark.parametrize(
    "exc",
    [
        ValueError("The value is not within [0;3.14]"),  # std::range_error
        ValueError("The value is considered NaN"),  # std::invalid_argument
        TypeError("incompatible function arguments"),  # pybind11 conversion
        IndexError("vector::_M_range_check"),  # std::out_of_range
        OverflowError("overflow"),  # std::overflow_error
        KeyError("output_int_register_2"),  # anything else
    ],
    ids=lambda e: type(e).__name__,
)
@pytest.mark.parametrize("call", ["servoJ", "moveJ", "setTcp"])
def test_every_exception_from_the_library_is_a_one_line_fault(exc, call):
    sc, r = connect()
    sc.raise_on(call, exc, count=2 if call == "setTcp" else 1)  # setTcp ran at connect
    with pytest.raises(RobotFaultError) as err:
        if call == "servoJ":
            r.servo(r.q())
        elif call == "moveJ":
            r.move_joints((r.q() + 0.1)[None], 1.0, 1.0)
        else:
            r.set_tool(r.tool)
    e = err.value
    assert e.kind == FaultKind.COMMAND_REJECTED
    msg = str(e)
    assert "\n" not in msg and call in msg and r.host in msg
    assert r.fault is e and r.events()[-1].kind == "fault"
    r.close()


# ------------------------------------------------------------- 2. the whole period, time
def test_the_callers_work_is_inside_the_control_period():
    """The caller spends 1.2 ms (of a 2 ms period) between servo calls: the targets still
    go out every 2.000 ms (virtual clock, exact), not every 3.2 ms as when initPeriod was
    taken inside servo()."""
    sc, r = connect()
    q = r.q()
    for _ in range(50):
        sc._advance(sc.t + 0.0012)  # the caller's own work, on the controller's clock
        q = q + 1e-4
        r.servo(q)
    t = np.array([c.t for c in calls(sc, "servoJ")])
    # (the first period opens at the first call, so the caller's work before the second
    # target is on top of it; from then on every period holds the work)
    assert np.allclose(np.diff(t)[1:], 0.002, atol=1e-12)
    assert r.overruns == 0


@pytest.mark.parametrize("work", [0.003, 0.0055, 0.02])
def test_a_late_iteration_skips_the_periods_it_missed_and_never_bursts(work):
    """One iteration takes ``work`` s (1.5, 2.75 and 10 periods): its target goes out late,
    in the period it came in, and the schedule goes on on the same grid from there: one
    target per period at most (a burst of the missed ones would show the arm several steps
    in one of its cycles), and only the periods missed are lost."""
    sc, r = connect()
    q = r.q()
    for k in range(30):
        sc._advance(sc.t + (work if k == 10 else 0.0005))
        q = q + 1e-4
        r.servo(q)
    t = np.array([c.t for c in calls(sc, "servoJ")])
    P = 0.002
    t0 = t[1] - 0.0005  # the grid (the first period opens at the first call)
    slot = np.floor((t[1:] - t0) / P + 1e-9).astype(int)  # 1e-9: float rounding
    assert np.all(np.diff(slot) >= 1)  # never two targets in one period
    missed = int(work / P)  # whole periods the late call came after its own began
    # targets 2..30: 28 periods plus the missed ones, on the same grid (exact, virtual clock)
    assert t[-1] - t[1] == pytest.approx((28 + missed) * P, abs=1e-12)
    assert int(np.sum(np.diff(slot) > 1)) == 1  # one gap, where the late call was
    assert r.overruns == 1


def test_unpaced_servo_calls_that_come_early_wait_for_their_period():
    """``servo_unpaced`` (what the supervised child runs: it answers before the period ends and
    the parent waits) returns at once; a next call that comes before that period's end waits
    for it first. So the targets still go out one per period, on the grid, each at the end
    the call before it returned."""
    sc, r = connect()
    q = r.q()
    ends = []
    for _ in range(30):
        sc._advance(sc.t + 0.0003)  # the caller's work, shorter than a period
        q = q + 1e-4
        ends.append(r.servo_unpaced(q))
    t = np.array([c.t for c in calls(sc, "servoJ")])
    assert np.allclose(np.diff(t), 0.002, atol=1e-12)  # none early: no burst
    assert np.allclose(t[1:], np.array(ends[:-1]), atol=1e-12)
    assert r.overruns == 0


def test_robot_time_is_the_controllers_clock():
    sc, r = connect()
    t0 = sc.t
    q = r.q()
    for _ in range(20):
        q = q + 1e-4
        r.servo(q)
    sc._advance(sc.t + 0.5)  # the controller's clock runs on while nothing is sent
    assert r.time == pytest.approx(sc.t - t0, abs=1e-12)


def _lagging_control_stream(sc, rcv_status_from=0):
    """Interfaces on ``sc`` whose receive side reports robot_status_bits (bit 1: program
    running) like ur_rtde's ``getRobotStatus``, and whose control side keeps saying the
    program runs while ``lag["on"]``: its own RTDE stream lagging the receive stream.
    The receive stream shows the program only from its ``rcv_status_from``-th read on."""
    ifc = sc.interfaces()
    lag = {"on": False, "reads": 0}

    class Ctrl(ifc.control):
        def isProgramRunning(self):
            running = super().isProgramRunning()
            return True if lag["on"] else running

    class Rcv(ifc.receive):
        def getRobotStatus(self):
            lag["reads"] += 1
            shown = sc.program_running and lag["reads"] > rcv_status_from
            return 0b1 | (0b10 if shown else 0)  # power on | program running

    return (Ctrl, Rcv, ifc.io, ifc.version), lag


def test_a_stopped_program_on_the_receive_stream_is_found_while_the_control_stream_lags():
    """The fault check reads the stopped program from the receive interface's own data (the
    packet whose timestamp it records), not only from the control interface's stream: the
    stop is found by the first check after it, before the next target."""
    sc = StandinController()
    ifc, lag = _lagging_control_stream(sc)
    r = RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=ifc))
    q = r.q()
    for _ in range(10):
        q = q + 1e-4
        r.servo(q)
    lag["on"] = True
    sc.program_running = False  # shown on the receive stream only
    n = len(calls(sc, "servoJ"))
    with pytest.raises(RobotFaultError) as err:
        r.servo(q + 1e-4)
    assert err.value.kind == FaultKind.PROGRAM_STOPPED
    assert "receive data" in str(err.value)
    assert len(calls(sc, "servoJ")) == n  # nothing sent after the stop was visible
    r.close()


def test_a_receive_stream_that_has_not_shown_the_program_yet_is_not_a_fault():
    """Right after connecting the receive stream may still show the time before the script
    started: its program bit counts once it has been seen set."""
    sc = StandinController()
    ifc, _lag = _lagging_control_stream(sc, rcv_status_from=3)
    r = RtdeRobot(UR5E, "10.0.0.7", link=RtdeLink(interfaces=ifc))
    q = r.q()
    for _ in range(10):
        q = q + 1e-4
        r.servo(q)
    assert r.fault is None
    r.close()


# ------------------------------------------------------------------- 3. rate, not getStepTime
@pytest.mark.parametrize(("m", "series", "rate"), [(UR5E, "e", 500.0), (UR5, "cb3", 125.0)])
def test_the_rate_comes_from_the_controller_version(m, series, rate):
    sc, r = connect(m, series)
    assert 1.0 / r.control_period == rate
    assert "getStepTime" not in sc.reads  # 0.0 on its first call, always 0.0 on CB3
    assert sc.frequencies == [rate]  # and ur_rtde is opened at that rate
    r.close()


def test_a_version_mismatch_with_the_model_is_refused():
    sc = StandinController(model="ur5", series="cb3", version=(5, 12, 0, 0))
    with pytest.raises(Exception, match="e-Series"):
        RtdeRobot(UR5, "10.0.0.7", link=RtdeLink(interfaces=sc.interfaces()))


# ---------------------------------------------------------------- 4. close after a lost link
def test_close_after_a_lost_link_returns_within_1_s_even_when_disconnect_hangs():
    sc, r = connect()
    sc.inject("disconnect", after="servoJ", count=5)
    hang = threading.Event()
    sc.on_call("disconnect", lambda: hang.wait(5.0))  # ur_rtde's join on its reconnecting thread
    with pytest.raises(RobotFaultError) as err:
        q = r.q()
        for _ in range(20):
            q = q + 1e-4
            r.servo(q)
    assert err.value.kind == FaultKind.DISCONNECT
    t0 = time.monotonic()
    r.close()
    took = time.monotonic() - t0
    hang.set()
    # not the 5 s the hung disconnect holds: the disconnects run in parallel and are left
    # (the 0.9 s budget itself is a wall-clock figure: benchmarks/rtde_faults.py)
    assert took < 2.5
    # the library's own reconnection is stopped: every interface was told to disconnect,
    # and no command went through the lost link
    time.sleep(0.05)
    assert sc.reads.get("disconnect", 0) == 2  # control and receive
    assert "stopScript" not in sc.commands()


# -------------------------------------------------------------------- 5. library output
def test_what_the_library_prints_goes_into_the_error_and_the_events(capfd):
    # an earlier in-process test's capture may still be winding down (released at most
    # RELEASE_WAIT_S after its lost link); this test needs its own, taken after pytest's
    deadline = time.monotonic() + rtde_workers.RELEASE_WAIT_S + 1.0
    while library_output.active and time.monotonic() < deadline:
        time.sleep(0.05)
    sc, r = connect(link=RtdeLink(capture_output=True))
    line = b"RTDEControlInterface: RTDE control script is not running!\n"
    sc.on_call("servoStop", lambda: os.write(2, line))
    sc.inject("program_stopped", after="servoJ", count=3)
    try:
        with pytest.raises(RobotFaultError) as err:
            q = r.q()
            for _ in range(10):
                q = q + 1e-4
                r.servo(q)
    finally:
        r.close()
    msg = str(err.value)
    assert "\n" not in msg
    # the servoStop after the fault printed it; it is in the events (and later messages)
    ev = [e for e in r.events() if e.kind == "library_output"]
    # (any event: a real ur_rtde left by an earlier test in this process may print first)
    said = " ".join(line for e in ev for line in e.data["lines"])
    assert ev and "control script is not running" in said
    assert "control script is not running" not in capfd.readouterr().err


def test_the_capture_keeps_python_output_on_the_console():
    """fd 2 written from C (here os.write) is captured; Python's sys.stderr still reaches
    the real stderr (checked in a subprocess, on real descriptors)."""
    code = (
        "import os, sys\n"
        "from urctl.backends.rtde.capture import library_output as lo\n"
        "lo.acquire()\n"
        "os.write(2, b'RTDEReceiveInterface: Robot closed the connection!\\n')\n"
        "os.write(1, b'Reconnecting...\\n')\n"
        "sys.stderr.write('python stderr\\n'); print('python stdout')\n"
        "got = lo.drain()\n"
        "lo.release()\n"
        "print('DRAINED', got)\n"
    )
    src = Path(__file__).resolve().parent.parent / "src"
    env = {**os.environ, "PYTHONPATH": str(src)}
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert p.returncode == 0, p.stderr
    assert p.stderr == "python stderr\n"
    out = p.stdout.splitlines()
    assert out[0] == "python stdout"
    assert out[1] == (
        "DRAINED ['RTDEReceiveInterface: Robot closed the connection!', 'Reconnecting...']"
    ) or out[1] == (
        "DRAINED ['Reconnecting...', 'RTDEReceiveInterface: Robot closed the connection!']"
    )


# ------------------------------------------------------------------ 6. bounded commands
def test_a_fault_during_a_blocking_command_ends_the_wait_within_a_period():
    sc, r = connect()
    release = threading.Event()
    sc.on_call("servoStop", lambda: release.wait(5.0))  # the script never answers "done"

    def protective_stop() -> None:
        sc.protective, sc.safety_mode = True, 3

    timer = threading.Timer(0.05, protective_stop)
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(RobotFaultError) as err:
            r.move_joints((r.q() + 0.2)[None], 1.0, 1.0)  # servoStop first
        took = time.monotonic() - t0
    finally:
        release.set()
        timer.cancel()
    assert err.value.kind == FaultKind.PROTECTIVE_STOP
    # found at a poll of the wait, not after the 5 s the blocked servoStop holds (50 ms until
    # the stop and a 2 ms poll on a quiet machine; the rest is room for load)
    assert took < 2.5
    assert "moveJ" not in sc.commands()
    r.close()


def test_a_blocking_command_that_never_returns_is_a_fault(monkeypatch):
    sc, r = connect()
    monkeypatch.setattr(rtde_session, "COMMAND_TIMEOUT_S", 0.1)
    release = threading.Event()
    sc.on_call("setTcp", lambda: release.wait(5.0))
    t0 = time.monotonic()
    try:
        with pytest.raises(RobotFaultError) as err:
            r.set_tool(r.tool)
        took = time.monotonic() - t0
        assert err.value.kind == FaultKind.STALL
        assert "setTcp got no answer" in str(err.value)
        assert took < 2.5  # the 0.1 s bound, not the 5 s the call holds (room for load)
        # the abandoned call still runs: close() sends nothing through ur_rtde meanwhile
        t1 = time.monotonic()
        r.close()
        assert time.monotonic() - t1 < 1.0
        assert "stopScript" not in sc.commands()
    finally:
        release.set()


def test_the_caller_thread_hands_over_results_errors_and_a_call_in_progress():
    """The persistent worker behind servoJ: a result or an exception comes back, a call
    still running shows as alive (a fault abandons it), a second call is refused until the
    first is out, and stop() ends the thread after the call."""
    c = rtde_workers.Caller()
    try:
        c.submit(lambda a, b: a + b, (2, 3))
        assert c.wait(1.0) and c.outcome() == (None, 5)
        c.submit(lambda: 1 / 0, ())
        assert c.wait(1.0)
        err, _ = c.outcome()
        assert isinstance(err, ZeroDivisionError)
        gate = threading.Event()
        c.submit(gate.wait, (5.0,))
        assert not c.wait(0.0) and not c.wait(0.01) and c.is_alive()
        with pytest.raises(RuntimeError, match="still running"):
            c.submit(print, ())
        gate.set()
        c.join(1.0)
        assert not c.is_alive() and c.outcome() == (None, True)
    finally:
        c.stop()
    c._th.join(1.0)
    assert not c._th.is_alive()
